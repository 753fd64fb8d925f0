"""Soak: one session running an hour of simulated time (accelerated), memory sampled throughout.

Starts ``omr-dashboard`` in a subprocess, creates one 2-lane session with a 3600 s horizon, attaches a
dashboard websocket client (subscribed with a decimation so that it keeps up) and a fake viser browser,
plays at ``--speed`` × real time (default 30: an hour in two minutes; ``--speed 1`` is the real thing),
changes a gain every few seconds, and samples the server's RSS. It prints the RSS curve and the growth per
session over the idle server.

Bar (design.md §6): memory bounded, ≤ 100 MB per session.

    python benchmarks/soak_server.py [--speed 30] [--sim-seconds 3600]
"""

from __future__ import annotations

import argparse
import asyncio
import time

import httpx
from _harness import ServerProcess, SessionStats, dashboard_client, viser_client


async def run(speed: float, sim_seconds: float, sample_every: float) -> int:
    server = ServerProcess()
    rss: list[tuple[float, float, float]] = []
    try:
        server.wait_ready()
        rss0 = server.rss_mb()
        async with httpx.AsyncClient(base_url=server.base, timeout=30) as http:
            config = (await http.get("/api/presets/fig8_figure_eight")).json()["config"]
            config["scenario"]["horizon"] = sim_seconds
            sid = (await http.post("/api/sessions", json={"config": config})).json()["id"]
            st, stop = SessionStats(sid), asyncio.Event()
            decimation = max(1, int(speed // 2))
            tasks = [
                asyncio.create_task(dashboard_client(server.ws_base, st, stop, set_every=3.0, decimation=decimation)),
                asyncio.create_task(viser_client(server.ws_base, st, stop)),
            ]
            await asyncio.sleep(1.0)
            await http.post(f"/api/sessions/{sid}/transport", json={"command": "speed", "speed": speed})
            await http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
            t0 = time.perf_counter()
            while True:
                info = (await http.get(f"/api/sessions/{sid}")).json()
                rss.append((time.perf_counter() - t0, info["t"], server.rss_mb()))
                if info["status"] == "finished":
                    break
                await asyncio.sleep(sample_every)
            export = await http.get(f"/api/sessions/{sid}/export.json")
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)
    finally:
        server.stop()
    print(
        f"\none session × 2 lanes, {sim_seconds:.0f} s simulated at {speed:g}x "
        f"({rss[-1][0]:.0f} s wall); client decimation {decimation}"
    )
    print(f"{'wall s':>7} {'sim s':>8} {'RSS MB':>7}")
    step = max(1, len(rss) // 12)
    for w, t, m in rss[::step] + [rss[-1]]:
        print(f"{w:7.0f} {t:8.0f} {m:7.0f}")
    peak = max(m for _, _, m in rss)
    late = [m for w, _, m in rss if w > rss[-1][0] / 2]
    print(
        f"\nidle server {rss0:.0f} MB; peak {peak:.0f} MB; growth per session {peak - rss0:.0f} MB; second half "
        f"of the run {min(late):.0f}–{max(late):.0f} MB; frames received {len(st.frame_times)}, sets applied "
        f"{len(st.latencies)}, resyncs {st.resyncs}, export {len(export.content) / 1e6:.1f} MB"
    )
    ok = peak - rss0 <= 100.0
    print(f"bar: ≤ 100 MB per session [{peak - rss0:.0f}] {'ok' if ok else 'FAIL'}")
    return 0 if ok else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=30.0)
    parser.add_argument("--sim-seconds", type=float, default=3600.0)
    parser.add_argument("--sample-every", type=float, default=2.0)
    args = parser.parse_args()
    raise SystemExit(asyncio.run(run(args.speed, args.sim_seconds, args.sample_every)))


if __name__ == "__main__":
    main()
