"""What break on event costs a session's stepping: A/B of the same run unarmed and armed.

A (unarmed): ``Simulation.advance`` in chunks, as the session steps when no break is armed (the same call as
before breaks existed). B (armed, rule birth and divergence): per chunk ``omr_core.breaks.advance_to_event`` as
the session calls it (a growing look-ahead on copies of the lanes, then the advance to the event's step), the
birth reports, and on (as if "continue" were pressed at every pause). Chunks of 333 steps (1× at dt = 1e-4
and 30 frames per second) and 20,000 (run to end). Both lanes of the Fig. 8 preset (SMC + SOFNN-SMC),
dt = 1e-4, for the first ``--seconds`` simulated seconds. Runs interleaved (A, B, A, B, ...); this thread's
CPU time; prints medians and B/A, the number of pauses, and whether B's digest equals A's (it must: a break is
not a run event).

    python benchmarks/break_cost.py [--repeats 5] [--seconds 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from omr_core import Simulation, get_preset, warm
from omr_core.breaks import advance_to_event, birth_report
from omr_core.config import RunConfig


def config(seconds: float) -> RunConfig:
    """The Fig. 8 race (SMC and SOFNN-SMC lanes), cut to ``seconds``."""
    cfg = get_preset("fig8_figure_eight")
    return cfg.model_copy(update={"scenario": cfg.scenario.model_copy(update={"horizon": seconds})})


def unarmed(cfg: RunConfig, chunk: int) -> tuple[float, str, int]:
    """CPU time, digest and pauses (0) of a run stepped in chunks."""
    sim = Simulation(cfg)
    t0 = time.thread_time()
    while not sim.finished:
        sim.advance(chunk)
    return time.thread_time() - t0, sim.digest(), 0


def armed(cfg: RunConfig, chunk: int) -> tuple[float, str, int]:
    """CPU time, digest and number of pauses of the same run with rule-birth and divergence breaks armed."""
    sim = Simulation(cfg)
    pauses = 0
    t0 = time.thread_time()
    while not sim.finished:
        end = min(sim.step_index + chunk, sim.total_steps)
        while sim.step_index < end:  # the session's loop: a pause, then "continue" to the chunk's end
            stop = advance_to_event(sim, end - sim.step_index, births=True, divergence=True)
            if stop is not None:
                for b in stop.births:
                    birth_report(sim, b)
                pauses += 1
    return time.thread_time() - t0, sim.digest(), pauses


def main() -> None:
    """Interleave unarmed and armed runs; print medians, the ratio, the pauses and the digest check."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    warm()
    cfg = config(args.seconds)
    for chunk in (333, 20_000):
        a_times, b_times, same, pauses = [], [], True, 0
        for _ in range(args.repeats):
            ta, da, _ = unarmed(cfg, chunk)
            tb, db, pauses = armed(cfg, chunk)
            a_times.append(ta)
            b_times.append(tb)
            same &= da == db
        a, b = statistics.median(a_times), statistics.median(b_times)
        ratios = statistics.median(tb / ta for ta, tb in zip(a_times, b_times, strict=True))
        print(
            f"chunks of {chunk} steps, {args.seconds:g} s of Fig. 8 (2 lanes): unarmed median CPU {a:.3f} s, armed "
            f"{b:.3f} s (B/A {b / a:.2f}, median of run-by-run ratios {ratios:.2f}); {pauses} pauses on a rule "
            f"birth; same digest armed and unarmed: {'yes' if same else 'NO'}"
        )


if __name__ == "__main__":
    main()
