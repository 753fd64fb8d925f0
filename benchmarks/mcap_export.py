"""What the MCAP export costs: wall time and size of the file, beside the JSON export of the same record.

Two records: the Fig. 8 preset run to its horizon (2 lanes, 5027 samples, a common export) and the largest
record a session exports (8 lanes, ``EXPORT_MAX_ROWS`` samples; ``import_cost.largest_export``). For each,
the median of ``--repeats`` runs of ``omr_core.mcapfile.mcap_bytes`` (the REST route's work) and of
``runs.dumps`` (the JSON export's), their ratio, the messages written, and the machine's floor measured in
the same run: a fixed pure-Python loop of 10 M additions (its time scales with how busy the machine is).

    PYTHONPATH=. python benchmarks/mcap_export.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import time

from import_cost import largest_export
from mcap.reader import make_reader

from omr_core.engine import Simulation
from omr_core.mcapfile import mcap_bytes
from omr_core.runs import dumps, export_run
from omr_core.scenarios import get_preset


def _floor() -> float:
    t0 = time.perf_counter()
    total = 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - t0


def _median(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def measure(name: str, record: dict, repeats: int) -> None:
    t_mcap, data = _median(lambda: mcap_bytes(record), repeats)
    t_json, text = _median(lambda: dumps(record), repeats)
    stats = make_reader(io.BytesIO(data)).get_summary().statistics
    print(
        f"{name}: {len(record['lanes'])} lanes × {len(record['samples']['t'])} samples, "
        f"{stats.message_count} messages; MCAP {t_mcap:.2f} s, {len(data) / 2**20:.1f} MiB "
        f"({t_mcap / stats.message_count * 1e6:.1f} µs per message); JSON {t_json:.2f} s, "
        f"{len(text) / 2**20:.1f} MiB; MCAP / JSON time {t_mcap / t_json:.1f}×, size {len(data) / len(text):.2f}×"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    floor = statistics.median(_floor() for _ in range(args.repeats))
    print(f"floor: 10 M pure-Python additions {floor:.2f} s (median of {args.repeats})")
    sim = Simulation(get_preset("fig8_figure_eight"))
    sim.run_to_end()
    measure("fig8_figure_eight", export_run(sim), args.repeats)
    measure("largest export", json.loads(largest_export()), args.repeats)
    print(f"floor again: {statistics.median(_floor() for _ in range(args.repeats)):.2f} s")


if __name__ == "__main__":
    main()
