"""What importing a run file costs the server: peak memory for a large file, replay time, refusals, cancel.

Starts ``omr-dashboard`` in a subprocess (no 3D scene) and measures, by reading its ``/proc`` entries:

1. peak RSS while importing the largest export a session can make (8 lanes, a full sample buffer, thinned to
   ``EXPORT_MAX_ROWS`` rows), relative to the file's size (the kernel's high-water mark is reset through
   ``/proc/PID/clear_refs`` just before the upload);
2. the wall time of importing a run that costs the whole default budget (``max_replay_steps`` lane-steps,
   the fig8 preset's SMC and SOFNN-SMC lanes), median of ``--repeats``, against the same run simulated
   directly in the benchmark's process (the machine's speed at that moment);
3. the time to refuse a forged 2-lane, 3600 s run (a few kB) over the budget, median of ``--repeats``;
4. the server's CPU time in the seconds after a client that uploaded a long replay (budget raised for it)
   disconnects: near zero when the replay is cancelled.

    python benchmarks/import_cost.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import time
from pathlib import Path

import httpx
from _harness import ServerProcess

from omr_core.config import RunConfig
from omr_core.engine import Simulation
from omr_core.runs import EXPORT_MAX_ROWS, dumps, export_run
from omr_core.scenarios import get_preset
from server.config import Settings

BUDGET = Settings().max_replay_steps


def _config(horizon: float, n_lanes: int = 2, **scenario: float) -> RunConfig:
    """The fig8 preset with ``horizon`` and ``n_lanes`` lanes (its two lanes repeated, renamed)."""
    cfg = get_preset("fig8_figure_eight").model_dump(mode="json")
    cfg["scenario"].update(horizon=horizon, **scenario)
    cfg["lanes"] = [dict(cfg["lanes"][j % 2], name=f"lane {j}") for j in range(n_lanes)]
    return RunConfig.model_validate(cfg)


def largest_export(record_rate: float = 2000.0) -> bytes:
    """An 8-lane run that fills the export's rows (the largest file a session exports), recorded densely so
    that its replay stays within the default budget."""
    sim = Simulation(_config(EXPORT_MAX_ROWS / record_rate, 8, record_rate=record_rate))
    sim.run_to_end()
    return dumps(export_run(sim)).encode()


def forged(horizon: float, n_lanes: int = 2) -> bytes:
    """A small hand-made record whose replay is long (no samples: it would not reproduce)."""
    cfg = _config(horizon, n_lanes)
    steps = round(horizon / cfg.scenario.dt)
    lane = {"name": "x", "controller": "smc", "status": "finished", "reason": "", "plans": [], "rule_bases": []}
    record = {
        "format": "omr-run",
        "version": 1,
        "software": {},
        "config": cfg.model_dump(mode="json"),
        "events": [],
        "steps": steps,
        "inputs_digest": "",
        "lanes": [dict(lane, metrics={}) for _ in range(n_lanes)],
        "samples": {},
        "digest": "0" * 64,
    }
    return json.dumps(record).encode()


def _status(pid: int, key: str) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _import(http: httpx.Client, data: bytes) -> httpx.Response:
    return http.post("/api/runs/import", content=data, headers={"content-type": "application/json"})


def memory(data: bytes) -> None:
    server = ServerProcess(OMR_SCENE="false")
    try:
        server.wait_ready()
        pid = server.proc.pid
        with httpx.Client(base_url=server.base, timeout=600) as http:
            _import(http, forged(1.0)).raise_for_status()  # warm the import path once
            before = _status(pid, "VmRSS")
            Path(f"/proc/{pid}/clear_refs").write_text("5")  # reset the peak RSS (VmHWM) to the current RSS
            t0 = time.perf_counter()
            r = _import(http, data)
            wall = time.perf_counter() - t0
            peak = _status(pid, "VmHWM")
        r.raise_for_status()
        mb = len(data) / 2**20
        verdict = r.json()["replay"].get("reason") or ""
        print(f"import of the largest export: {mb:.1f} MiB file, replay {verdict[:40]}…")
        print(f"  server RSS before {before:.0f} MiB, peak during the import {peak:.0f} MiB")
        print(f"  peak increase {peak - before:.0f} MiB = {(peak - before) / mb:.2f} × the file size; {wall:.1f} s")
    finally:
        server.stop()


def replay_times(repeats: int) -> None:
    server = ServerProcess(OMR_SCENE="false")
    try:
        server.wait_ready()
        full = forged(BUDGET // 2 * 1e-4)  # 2 lanes × BUDGET/2 steps of dt = 1e-4
        over = forged(3600.0)
        with httpx.Client(base_url=server.base, timeout=600) as http:
            spent, refused = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                r = _import(http, full)
                spent.append(time.perf_counter() - t0)
                r.raise_for_status()
                http.delete(f"/api/sessions/{r.json()['session']['id']}")
                t0 = time.perf_counter()
                r = _import(http, over)
                refused.append(time.perf_counter() - t0)
                assert r.status_code == 409, r.text
        direct = []
        for _ in range(repeats):  # the machine's speed right now: the same run simulated in this process
            t0 = time.perf_counter()
            Simulation(_config(BUDGET // 2 * 1e-4)).run_to_end()
            direct.append(time.perf_counter() - t0)
        med, ref = statistics.median(spent), statistics.median(direct)
        print(f"replay of a run at the budget ({BUDGET} lane-steps, SMC + SOFNN-SMC):")
        print(f"  import median {med:.2f} s over {repeats} ({', '.join(f'{s:.2f}' for s in spent)})")
        print(f"  the same run simulated directly: median {ref:.2f} s; import / direct = {med / ref:.2f}")
        print(f"forged {len(over)} byte, 3600 s 2-lane run ({36_000_000 * 2} lane-steps) refused:")
        print(f"  median {1000 * statistics.median(refused):.1f} ms; message: {r.json()['message']}")
    finally:
        server.stop()


def cancel_on_disconnect() -> None:
    server = ServerProcess(OMR_SCENE="false", OMR_MAX_REPLAY_STEPS=str(10**9))
    try:
        server.wait_ready()
        body = forged(3600.0)
        head = (
            f"POST /api/runs/import HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
        ).encode()
        with socket.create_connection(("127.0.0.1", server.port)) as sock:
            sock.sendall(head + body)
            time.sleep(2.0)  # the replay is under way (it would take minutes)
            cpu_busy = server.cpu_seconds()
        time.sleep(0.5)  # the server polls for the disconnect every 0.1 s
        cpu0, t0 = server.cpu_seconds(), time.perf_counter()
        time.sleep(3.0)
        share = (server.cpu_seconds() - cpu0) / (time.perf_counter() - t0)
        print("a client uploads a 72 M lane-step replay (budget raised) and disconnects after 2 s:")
        print(f"  server CPU before the disconnect {cpu_busy:.1f} s; in the 3 s after it {100 * share:.0f} % of a core")
    finally:
        server.stop()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    print("(a shared machine: figures are indicative)")
    memory(largest_export())
    replay_times(args.repeats)
    cancel_on_disconnect()


if __name__ == "__main__":
    main()
