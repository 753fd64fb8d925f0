"""CPU time of one whole-run metrics read of a lane, as the live stream reads them (5 Hz per lane).

A Fig. 8 run is advanced to ``--history`` s, then ``--reads`` times by 200 ms of steps, each followed by a
``Simulation.metrics(j)`` of every lane; prints per repeat the CPU time (``time.thread_time``) per lane read
and the recorded rows, then the median.

    python benchmarks/metrics_read.py [--history 240] [--reads 50] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from omr_core import get_preset
from omr_core.engine import Simulation


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--history", type=float, default=240.0)
    parser.add_argument("--reads", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    config = get_preset("fig8_figure_eight")
    horizon = args.history + args.repeats * args.reads * 0.2 + 1.0
    config = config.model_copy(update={"scenario": config.scenario.model_copy(update={"horizon": horizon})})
    sim = Simulation(config)
    sim.advance(round(args.history / sim.dt))
    per_read = []
    for i in range(args.repeats):
        cpu = 0.0
        for _ in range(args.reads):
            sim.advance(round(0.2 / sim.dt))
            c = time.thread_time()
            for j in range(len(sim.lanes)):
                sim.metrics(j)
            cpu += time.thread_time() - c
        per_read.append(1e6 * cpu / args.reads / len(sim.lanes))
        print(f"run {i + 1}: {per_read[-1]:.0f} µs CPU per lane read ({sim.recorder.n} rows recorded)", flush=True)
    print(f"from {args.history:g} s, median of {args.repeats}: {statistics.median(per_read):.0f} µs per lane read")


if __name__ == "__main__":
    main()
