"""The event loop's gaps while run files are parsed in a thread of its process vs. in a child process.

Issue 19, many-key import: msgspec holds the GIL for a whole parse, so a parse on a thread of the server
(before) stalls the event loop that paces the live sessions' frames; the server now parses in a child process
(server.sessions.manager._parser_pool). A 30 Hz asyncio probe (the frame pacing) measures its own gap p99 in
``--windows`` windows of ``--seconds`` each: with nothing else (the floor of the machine at that moment), while
a thread runs ``load_run`` on a valid export whose ``samples`` holds ``--keys`` tiny keys back to back, and
while a child process does. Printed: the median p99 of each and its windows.

    PYTHONPATH=. python benchmarks/import_parse_gil.py [--keys 1500000] [--seconds 8] [--windows 3]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

from omr_core import runs
from omr_core.engine import Simulation
from omr_core.scenarios import get_preset


def many_keys(n: int) -> bytes:
    """A valid export of 200 steps whose ``samples`` holds ``n`` tiny keys."""
    sim = Simulation(get_preset("fig8_figure_eight"))
    sim.advance(200)
    record = json.loads(runs.dumps(runs.export_run(sim)))
    record["samples"] = {f"k{i}": 0 for i in range(n)}
    return json.dumps(record).encode()


def parse(body: bytes) -> str:
    """The field ``load_run`` refuses (``ok`` if none)."""
    try:
        runs.load_run(body, max_bytes=256 * 2**20)
    except runs.RunError as exc:
        return exc.field
    return "ok"


async def probe(seconds: float) -> float:
    """Gap p99 [ms] of a 30 Hz asyncio loop over ``seconds``."""
    gaps, last, end = [], time.perf_counter(), time.perf_counter() + seconds
    while (now := time.perf_counter()) < end:
        await asyncio.sleep(max(0.0, 1 / 30 - (now - last)))
        t = time.perf_counter()
        gaps.append((t - last) * 1e3)
        last = t
    return sorted(gaps)[int(0.99 * (len(gaps) - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keys", type=int, default=1_500_000, help="tiny keys in the export's samples")
    ap.add_argument("--seconds", type=float, default=8.0, help="length of each window")
    ap.add_argument("--windows", type=int, default=3, help="windows of each case")
    args = ap.parse_args()
    body = many_keys(args.keys)
    stop = threading.Event()
    with ProcessPoolExecutor(1) as pool:
        pool.submit(parse, b"{}").result()  # the child is up before its windows

        def in_thread() -> None:
            while not stop.is_set():
                parse(body)

        def in_process() -> None:
            while not stop.is_set():
                pool.submit(parse, body).result()

        cases: list[tuple[str, Callable[[], None] | None]] = [
            ("nothing", None),
            ("thread parse", in_thread),
            ("process parse", in_process),
        ]
        print(f"{len(body) / 2**20:.1f} MiB, {args.keys} keys: refused at {parse(body)!r}")
        for name, work in cases:
            p99s = []
            for _ in range(args.windows):
                stop.clear()
                worker = threading.Thread(target=work) if work else None
                if worker:
                    worker.start()
                p99s.append(asyncio.run(probe(args.seconds)))
                stop.set()
                if worker:
                    worker.join()
            windows = ", ".join(f"{x:.1f}" for x in p99s)
            print(f"{name:<14} loop gap p99 median {statistics.median(p99s):6.1f} ms (windows {windows})", flush=True)


if __name__ == "__main__":
    main()
