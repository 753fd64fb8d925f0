"""What a run file packed with tiny keys costs ``load_run``: its time and the longest stall of another thread.

Issue 19 item 3: a valid export whose ``samples`` (or top level, or a lane record) holds many tiny keys. For
each file, median of ``--repeats`` of: the wall time of ``load_run`` until its refusal, and the longest gap of
a thread that sleeps 1 ms in a loop meanwhile (the GIL held by the parse stalls it, as it stalls a session's
worker). The last line loads the legitimate export itself, the floor of the machine at that moment.

    PYTHONPATH=. python benchmarks/import_keys.py [--keys 1500000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time

from omr_core.config import RunConfig
from omr_core.engine import Simulation
from omr_core.runs import RunError, dumps, export_run, load_run
from omr_core.scenarios import get_preset


def _files(n: int) -> dict[str, bytes]:
    cfg = get_preset("fig8_figure_eight")
    cfg = RunConfig.model_validate({**cfg.model_dump(), "scenario": {**cfg.scenario.model_dump(), "horizon": 0.2}})
    sim = Simulation(cfg)
    sim.run_to_end()
    text = dumps(export_run(sim))
    keys = ",".join(f'"k{i}":0' for i in range(n))
    i = text.index('"samples":') + len('"samples":')
    j = text.rindex('"lanes":') + len('"lanes":') + 1
    return {
        f"{n} keys in samples": (text[:i] + "{" + keys + "," + text[i + 1 :]).encode(),
        f"{n} keys at the top level": ("{" + keys + "," + text[1:]).encode(),
        f"{n} keys in a lane record": (text[:j] + "{" + keys + "}," + text[j:]).encode(),
        "the export itself (floor)": text.encode(),
    }


def _measure(data: bytes) -> tuple[float, float, str]:
    gaps: list[float] = []
    stop = threading.Event()

    def ticker() -> None:
        last = time.perf_counter()
        while not stop.is_set():
            time.sleep(0.001)
            now = time.perf_counter()
            gaps.append(now - last)
            last = now

    t = threading.Thread(target=ticker)
    t.start()
    time.sleep(0.05)
    t0 = time.perf_counter()
    try:
        load_run(data)
        verdict = "loaded"
    except RunError as exc:
        verdict = f"refused {exc.kind} {exc.field}"
    elapsed = time.perf_counter() - t0
    stop.set()
    t.join()
    return elapsed, max(gaps), verdict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--keys", type=int, default=1_500_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    for name, data in _files(args.keys).items():
        runs = [_measure(data) for _ in range(args.repeats)]
        el = statistics.median(r[0] for r in runs)
        gap = statistics.median(r[1] for r in runs)
        size = f"{len(data) / 2**20:7.1f} MiB"
        print(f"{name:30s} {size}  load_run {el * 1e3:8.1f} ms  longest stall {gap * 1e3:7.1f} ms  {runs[0][2]}")


if __name__ == "__main__":
    main()
