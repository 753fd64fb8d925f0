"""Load: N sessions × 2 lanes at 1x, each with a dashboard websocket client and a viser client.

Starts ``omr-dashboard`` in a subprocess on a free loopback port, creates the sessions (preset
``fig8_figure_eight``), connects one protocol client (decoding every frame, sending a live ``set`` every
second) and one fake viser browser (through the proxied ``/viser-ws/{sid}``, decoding viser's batches) per
session, plays them all, measures for ``--seconds``, and prints per session: real-time ratio (from the
server clock stamped on each frame), p50/p99 frame gap and p95 set→frame latency (both as the client sees
them), plus the server's CPU and memory, the machine's load average, and diagnostics (server-side frame
emission gaps, transit times, event-loop round trip) that tell a slow server from a busy machine.

Bars (design.md §6): real time ≥ 0.98, p99 frame gap ≤ 100 ms, p95 set→frame ≤ 50 ms.

    python benchmarks/load_server.py [--sessions 10] [--seconds 30]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time

import httpx
from _harness import (
    ServerProcess,
    SessionStats,
    ViserClients,
    dashboard_client,
    machine_freezes,
    machine_stalls,
    percentile,
)


async def run(n_sessions: int, seconds: float, warmup: float, env: dict[str, str], scene: bool) -> int:
    load0 = os.getloadavg()[0]
    server = ServerProcess(**env)
    try:
        server.wait_ready()
        rss0 = server.rss_mb()
        async with httpx.AsyncClient(base_url=server.base, timeout=30) as http:
            config = (await http.get("/api/presets/fig8_figure_eight")).json()["config"]
            config["scenario"]["horizon"] = seconds + warmup + 30
            stats = []
            for _ in range(n_sessions):
                r = await http.post("/api/sessions", json={"config": config})
                r.raise_for_status()
                stats.append(SessionStats(r.json()["id"]))
            stop = asyncio.Event()
            tasks = [asyncio.create_task(dashboard_client(server.ws_base, st, stop, set_every=1.0)) for st in stats]
            viewers = ViserClients(server.ws_base, [st.sid for st in stats]) if scene else None
            await asyncio.sleep(1.0)
            if viewers is not None:
                await asyncio.to_thread(viewers.wait_connected)
            for st in stats:
                await http.post(f"/api/sessions/{st.sid}/transport", json={"command": "play"})
            await asyncio.sleep(warmup)
            for st in stats:  # measure from here
                st.reset()
            cpu0, wall0, own0, epoch0 = server.cpu_seconds(), time.perf_counter(), time.process_time(), time.time()
            lag: list[float] = []
            t_end = time.perf_counter() + seconds
            while time.perf_counter() < t_end:
                t0 = time.perf_counter()
                await http.get("/api/health")
                lag.append(time.perf_counter() - t0)
                await asyncio.sleep(0.25)
            wall = time.perf_counter() - wall0
            cpu = server.cpu_seconds() - cpu0
            own = time.process_time() - own0
            rss1 = server.rss_mb()
            load1 = os.getloadavg()[0]
            epoch1 = time.time()
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)
            if viewers is not None:
                await asyncio.to_thread(viewers.stop)
    finally:
        server.stop()

    print(
        f"\n{n_sessions} sessions × 2 lanes at 1x, {seconds:.0f} s measured after {warmup:.0f} s warm-up; "
        f"{os.cpu_count()} CPUs, load average {load0:.1f} before, {load1:.1f} at the end"
    )
    print(
        f"{'session':10} {'real-time':>9} {'gap p50':>8} {'gap p99':>8} {'set→frame p95':>14} "
        f"{'frames/s':>9} {'viser msg/s':>11} {'resyncs':>7} {'errors':>6}"
    )
    all_lat, worst_rt, worst_gap = [], 9.9, 0.0

    def viewed(sid: str) -> int:
        return viewers.messages(sid, epoch0, epoch1) if viewers is not None else 0

    for st in stats:
        gaps = [b - a for a, b in zip(st.frame_times, st.frame_times[1:], strict=False)]
        # real-time ratio from the server's own clock on each frame (immune to transport delays)
        rt = (st.frame_t[-1] - st.frame_t[0]) / (st.emit[-1] - st.emit[0]) if len(st.emit) > 1 else 0.0
        p50, p99 = percentile(gaps, 50) * 1e3, percentile(gaps, 99) * 1e3
        p95 = percentile(st.latencies, 95) * 1e3
        all_lat += st.latencies
        worst_rt, worst_gap = min(worst_rt, rt), max(worst_gap, p99)
        print(
            f"{st.sid[:8]:10} {rt:9.3f} {p50:7.1f}m {p99:7.1f}m {p95:13.1f}m {len(st.frame_times) / wall:9.1f} "
            f"{viewed(st.sid) / wall:11.0f} {st.resyncs:7d} {len(st.errors):6d}"
        )
    p95_all = percentile(all_lat, 95) * 1e3
    tr = [x for st in stats for x in st.transit]
    eg = [b - a for st in stats for a, b in zip(st.emit, st.emit[1:], strict=False)]
    print(
        f"transit p50 {percentile(tr, 50) * 1e3:.1f} p99 {percentile(tr, 99) * 1e3:.1f} ms; emit gap p50 "
        f"{percentile(eg, 50) * 1e3:.1f} p99 {percentile(eg, 99) * 1e3:.1f} ms"
    )
    tf = [x for st in stats for x in st.to_frame]
    print(f"set sent → frame built: p50 {percentile(tf, 50) * 1e3:.1f} p95 {percentile(tf, 95) * 1e3:.1f} ms")
    print(f"health round trip p50 {percentile(lag, 50) * 1e3:.1f} ms, max {max(lag) * 1e3:.1f} ms")
    print(
        f"\nserver CPU {100 * cpu / wall:.0f} % of one core; RSS {rss0:.0f} MB idle → {rss1:.0f} MB "
        f"({(rss1 - rss0) / n_sessions:.1f} MB per session); set→frame p95 over all sessions {p95_all:.1f} ms "
        f"({len(all_lat)} sets); dashboard clients used {100 * own / wall:.0f} % of one core"
    )
    ok = worst_rt >= 0.98 and worst_gap <= 100.0 and p95_all <= 50.0
    print(
        f"bars: real time ≥ 0.98 [{worst_rt:.3f}] {'ok' if worst_rt >= 0.98 else 'FAIL'}; "
        f"p99 gap ≤ 100 ms [{worst_gap:.1f}] {'ok' if worst_gap <= 100 else 'FAIL'}; "
        f"p95 set→frame ≤ 50 ms [{p95_all:.1f}] {'ok' if p95_all <= 50 else 'FAIL'}"
    )
    return 0 if ok else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument("--frame-rate", type=float, default=None, help="server OMR_FRAME_RATE [Hz]")
    parser.add_argument("--scene-rate", type=float, default=None, help="server OMR_SCENE_RATE [Hz]")
    parser.add_argument("--no-scene", action="store_true", help="no viser servers and no viser clients")
    args = parser.parse_args()
    env = {k: str(v) for k, v in (("OMR_FRAME_RATE", args.frame_rate), ("OMR_SCENE_RATE", args.scene_rate)) if v}
    if args.no_scene:
        env["OMR_SCENE"] = "false"
    p99, worst = machine_stalls()
    print(f"machine baseline (bare 30 Hz sleep loop, 10 s, no server): gap p99 {p99:.1f} ms, max {worst:.1f} ms")
    fz = machine_freezes()
    print(
        f"machine-wide freezes (every CPU stopped at once, 10 s, no server): {fz['count']}, longest "
        f"{fz['longest_ms']:.0f} ms, {fz['frozen_pct']:.1f} % of the time; an ideal 30 Hz server would have seen "
        f"gap p99 {fz['ideal_p99']:.1f} ms, max {fz['ideal_max']:.1f} ms"
    )
    raise SystemExit(asyncio.run(run(args.sessions, args.seconds, args.warmup, env, not args.no_scene)))


if __name__ == "__main__":
    main()
