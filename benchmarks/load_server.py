"""Load: N sessions × 2 lanes at 1x, and a classroom (one session watched by many clients).

Each mode starts ``omr-dashboard`` in a subprocess on a free loopback port, creates its sessions (preset
``fig8_figure_eight``), connects per session one or more protocol clients (decoding every frame; some of them
send a live ``set`` every second) and as many fake viser browsers (through the proxied ``/viser-ws/{sid}``,
decoding viser's batches, in a process of their own; the dashboard clients in processes of ten, as pages are
processes of their own), plays them all, measures for ``--seconds``, and prints
per session (or per client in the classroom): real-time ratio (from the server clock stamped on each frame),
p50/p99 frame gap and p95 set→frame latency (both as the client sees them), plus the server's CPU and memory,
the machine's load average, and diagnostics (server-side frame emission gaps, transit times, event-loop round
trip) that tell a slow server from a busy machine.

Modes (``--mode``, both by default):

- ``sessions``: ``--sessions`` (10) sessions, each with one dashboard client (sending a ``set`` every second)
  and one viser client;
- ``lab``: the same with ``--sessions`` (30) sessions on ``omr-dashboard --workers`` (one per core) worker
  processes behind HAProxy (docs/deploy.md §3), a lab where every student tunes a robot of their own; the
  server's CPU is that of the command, its workers and HAProxy together, also per session;
- ``classroom``: one session with ``--clients`` (40) dashboard clients and as many viser clients; ``--setters``
  (4) of the dashboard clients send a ``set`` every second (staggered), the others only watch.
- ``watch``: the classroom on a server with ``--token`` and ``--watch-token``, as a lecture runs it: the setters
  on the control link, the other dashboard clients and every viser client on the watch link (a watcher's
  viewer gets batches without drag bindings, ``server.scene.viser_proxy.passive_frame``).
- ``sweep``: one live session as in ``sessions`` (one dashboard client sending a ``set`` every second, one
  viser client) while a tuning job of the same server sweeps k1 of the Fig. 8 SOFNN-SMC lane
  (``POST /api/tune/jobs``, the server's default worker threads): the page must stay responsive during a
  sweep (issue 12). ``sweep-off`` is the same session without the job, measured in the same run as its
  reference (``--mode sweep`` runs both).

Before each mode the machine's own floor is measured with no server running: a bare 30 Hz sleep loop, and the
moments when every CPU stops at once with the frame gaps an ideal zero-work 30 Hz server would have seen. During
the measurement, the machine's busy CPU (/proc/stat, every process) is counted beside the server's: on a machine
shared with other work, what was not the server tells a starved server from a slow one.

``--paused`` leaves the sessions paused, their clients connected: what the server costs at rest (with and
without ``--no-scene``: its viser servers and their connections).

Bars (design.md §6), in both modes: real time ≥ 0.98, p99 frame gap ≤ 100 ms, p95 set→frame ≤ 50 ms.

    python benchmarks/load_server.py [--mode both|sessions|classroom|sweep|lab] [--seconds 30] [--workers N]
        [--no-scene] [--paused] [--scene-rate HZ] [--frame-rate HZ]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
from _harness import (
    ROOT,
    ClientSpec,
    DashboardClients,
    ServerProcess,
    SessionStats,
    ViserClients,
    machine_busy_seconds,
    machine_freezes,
    machine_stalls,
    percentile,
)

BAR_RT, BAR_GAP, BAR_SET = 0.98, 100.0, 50.0
TOKENS = {"OMR_TOKEN": "load-teacher", "OMR_WATCH_TOKEN": "load-class"}  # the ``watch`` mode's server
CLIENTS_PER_PROC = 10  # dashboard clients per client process (a classroom's forty in four)


@dataclass(frozen=True)
class Mode:
    """One load shape: ``sessions`` sessions, each watched by ``clients`` dashboard + viser clients."""

    name: str
    sessions: int
    clients: int
    setters: int
    sweep: bool = False
    watch: bool = False  # tokens: setters control, everyone else (the viser clients too) on the watch link
    workers: int = 1  # server worker processes (OMR_WORKERS; > 1: behind HAProxy, docs/deploy.md §3)


@dataclass
class Result:
    """What one mode measured (times in ms)."""

    rt: float
    gap_p50: float
    gap_p99: float
    gap_p99_median: float
    set_p95: float
    n_sets: int
    cpu_pct: float
    cpu_per_session: float
    cpu_per_session_1x: float
    busy_pct: float
    rss_idle: float
    rss: float
    resyncs: int
    errors: int
    viser_rate: float
    floor_loop_p99: float
    floor_ideal_p99: float
    floor_frozen_pct: float

    def ok(self) -> bool:
        return self.rt >= BAR_RT and self.gap_p99 <= BAR_GAP and self.set_p95 <= BAR_SET


def floor() -> tuple[float, float, float]:
    """The machine's own floor, printed: bare-loop gap p99, ideal server's gap p99 [ms], % of time frozen."""
    p99, worst = machine_stalls()
    print(f"machine baseline (bare 30 Hz sleep loop, 10 s, no server): gap p99 {p99:.1f} ms, max {worst:.1f} ms")
    fz = machine_freezes()
    print(
        f"machine-wide freezes (every CPU stopped at once, 10 s, no server): {fz['count']}, longest "
        f"{fz['longest_ms']:.0f} ms, {fz['frozen_pct']:.1f} % of the time; an ideal 30 Hz server would have seen "
        f"gap p99 {fz['ideal_p99']:.1f} ms, max {fz['ideal_max']:.1f} ms"
    )
    return p99, fz["ideal_p99"], fz["frozen_pct"]


def gaps_of(st: SessionStats) -> list[float]:
    return [b - a for a, b in zip(st.frame_times, st.frame_times[1:], strict=False)]


async def run(
    mode: Mode, seconds: float, warmup: float, env: dict[str, str], scene: bool, root: Path, play: bool = True
) -> Result:
    """Start a server, load it as ``mode`` says, measure, print the details and return the figures
    (``play=False``: the sessions stay paused, their clients connected)."""
    fl = floor()
    load0 = os.getloadavg()[0]
    server = ServerProcess(root, **env, **(TOKENS if mode.watch else {}), OMR_WORKERS=str(mode.workers))
    tree = mode.workers > 1  # CPU and memory of the command, its workers and HAProxy
    control, watch = (f"?token={TOKENS[k]}" if mode.watch else "" for k in ("OMR_TOKEN", "OMR_WATCH_TOKEN"))
    headers = {"Authorization": f"Bearer {TOKENS['OMR_TOKEN']}"} if mode.watch else {}
    try:
        server.wait_ready()
        rss0 = server.rss_mb(tree)
        async with httpx.AsyncClient(base_url=server.base, timeout=30, headers=headers) as http:
            config = (await http.get("/api/presets/fig8_figure_eight")).json()["config"]
            config["scenario"]["horizon"] = seconds + warmup + 30
            sids = []
            for _ in range(mode.sessions):
                r = await http.post("/api/sessions", json={"config": config})
                r.raise_for_status()
                sids.append(r.json()["id"])
            specs = [
                ClientSpec(
                    sid,
                    set_every=1.0 if i < mode.setters else None,
                    first_set=1.0 + i / max(1, mode.setters),
                    name=f".{i}",
                    query=control if i < mode.setters else watch,
                )
                for sid in sids
                for i in range(mode.clients)
            ]
            dashboards = DashboardClients(server.ws_base, specs, max(1, math.ceil(len(specs) / CLIENTS_PER_PROC)))
            viewers = ViserClients(server.ws_base, [s.sid for s in specs], watch) if scene else None
            await asyncio.to_thread(dashboards.wait_connected)
            if viewers is not None:
                await asyncio.to_thread(viewers.wait_connected)
            job = await start_sweep(http, config) if mode.sweep else None
            if play:
                for sid in sids:
                    (await http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})).raise_for_status()
            await asyncio.sleep(warmup)
            dashboards.reset()  # measure from here
            parts0, wall0, epoch0 = server.cpu_by_part(tree), time.perf_counter(), time.time()
            busy0 = machine_busy_seconds()
            lag: list[float] = []
            t_end = time.perf_counter() + seconds
            while time.perf_counter() < t_end:
                t0 = time.perf_counter()
                await http.get("/api/health")
                lag.append(time.perf_counter() - t0)
                await asyncio.sleep(0.25)
            wall = time.perf_counter() - wall0
            busy = machine_busy_seconds() - busy0
            parts = {k: v - parts0[k] for k, v in server.cpu_by_part(tree).items()}
            cpu = sum(parts.values())
            rss1 = server.rss_mb(tree)
            load1 = os.getloadavg()[0]
            epoch1 = time.time()
            done = (await http.get(f"/api/tune/jobs/{job}")).json()["done"] if job else 0
            if job:
                await http.post(f"/api/tune/jobs/{job}/cancel")
            stats, own = await asyncio.to_thread(dashboards.stop)
            if viewers is not None:
                await asyncio.to_thread(viewers.stop)
    finally:
        server.stop()

    print(
        f"\n{mode.name}: {mode.sessions} session(s) × 2 lanes at 1x in {mode.workers} worker process(es), "
        f"{mode.clients} dashboard + viser client(s) "
        f"each, {mode.setters} sending a set every second; {seconds:.0f} s measured after {warmup:.0f} s warm-up; "
        f"{os.cpu_count()} CPUs, load average {load0:.1f} before, {load1:.1f} at the end"
    )
    print(
        f"{'client':14} {'real-time':>9} {'gap p50':>8} {'gap p99':>8} {'set→frame p95':>14} "
        f"{'frames/s':>9} {'viser msg/s':>11} {'resyncs':>7} {'errors':>6}"
    )
    all_lat, rts, p99s, p50s = [], [], [], []
    viser_rates = []
    for i, st in enumerate(stats):
        gaps = gaps_of(st)
        # real-time ratio from the server's own clock on each frame (immune to transport delays)
        rt = (st.frame_t[-1] - st.frame_t[0]) / (st.emit[-1] - st.emit[0]) if len(st.emit) > 1 else 0.0
        p50, p99 = percentile(gaps, 50) * 1e3, percentile(gaps, 99) * 1e3
        all_lat += st.latencies
        rts.append(rt)
        p99s.append(p99)
        p50s.append(p50)
        viser_rates.append(viewers.messages(i, epoch0, epoch1) / wall if viewers is not None else 0.0)
        if mode.clients <= 1 or i < 5 or i == len(stats) - 1:  # the classroom prints a few of its 40
            p95 = percentile(st.latencies, 95) * 1e3
            print(
                f"{st.sid[:8]}/{i % mode.clients:<5d} {rt:9.3f} {p50:7.1f}m {p99:7.1f}m {p95:13.1f}m "
                f"{len(st.frame_times) / wall:9.1f} {viser_rates[-1]:11.0f} {st.resyncs:7d} {len(st.errors):6d}"
            )
        elif i == 5:
            print(f"{'…':14}")
    tr = [x for st in stats for x in st.transit]
    eg = [b - a for st in stats[:: mode.clients] for a, b in zip(st.emit, st.emit[1:], strict=False)]
    print(
        f"transit p50 {percentile(tr, 50) * 1e3:.1f} p99 {percentile(tr, 99) * 1e3:.1f} ms; emit gap p50 "
        f"{percentile(eg, 50) * 1e3:.1f} p99 {percentile(eg, 99) * 1e3:.1f} ms"
    )
    tf = [x for st in stats for x in st.to_frame]
    print(f"set sent → frame built: p50 {percentile(tf, 50) * 1e3:.1f} p95 {percentile(tf, 95) * 1e3:.1f} ms")
    if tree:
        print(
            "server CPU by part: " + ", ".join(f"{k} {100 * v / wall:.1f} %" for k, v in parts.items()) + " of a core"
        )
    print(f"health round trip p50 {percentile(lag, 50) * 1e3:.1f} ms, max {max(lag) * 1e3:.1f} ms")
    if mode.sweep:
        print(f"sweep job in the same server: {done} of 1600 points finished by the end of the measurement")
    res = Result(
        rt=min(rts),
        gap_p50=statistics.median(p50s),
        gap_p99=max(p99s),
        gap_p99_median=statistics.median(p99s),
        set_p95=percentile(all_lat, 95) * 1e3,
        n_sets=len(all_lat),
        cpu_pct=100 * cpu / wall,
        cpu_per_session=100 * cpu / wall / mode.sessions,
        # by the simulated time the sessions reached; a starved session ticks (frames, scene) less often than at
        # 1x, so this is a lower bound of what a session at 1x costs
        cpu_per_session_1x=100 * cpu / wall / max(1e-9, sum(rts) / mode.clients),
        busy_pct=100 * busy / wall,
        rss_idle=rss0,
        rss=rss1,
        resyncs=sum(st.resyncs for st in stats),
        errors=sum(len(st.errors) for st in stats),
        viser_rate=min(viser_rates),
        floor_loop_p99=fl[0],
        floor_ideal_p99=fl[1],
        floor_frozen_pct=fl[2],
    )
    print(
        f"server CPU {res.cpu_pct:.0f} % of one core; RSS {rss0:.0f} MB idle → {rss1:.0f} MB; set→frame p95 over "
        f"all clients {res.set_p95:.1f} ms ({res.n_sets} sets); dashboard client processes used {100 * own / wall:.0f} "
        "% of one core"
    )
    return res


async def start_sweep(http: httpx.AsyncClient, config: dict) -> str:
    """Start a long sweep job in the server (k1 × H of the Fig. 8 SOFNN-SMC lane of ``config``); its id."""
    lane = next(j for j, la in enumerate(config["lanes"]) if la["controller"] == "sofnn_smc")
    axes = [
        {"name": "lane.k1", "low": 2.0, "high": 8.0, "steps": 40},
        {"name": "lane.H", "low": 10.0, "high": 40.0, "steps": 40},
    ]
    spec = {"kind": "sweep", "lane": lane, "axes": axes}  # 1600 points: longer than the measurement on 2 free cores
    r = await http.post("/api/tune/jobs", json={"preset": "fig8_figure_eight", "spec": spec})
    r.raise_for_status()
    return r.json()["id"]


def summary(results: dict[str, Result]) -> None:
    """The table of both modes, bars and floor side by side."""
    rows = [
        ("real-time ratio, worst", lambda r: f"{r.rt:.3f}", f"≥ {BAR_RT}"),
        ("frame gap p50 (median client)", lambda r: f"{r.gap_p50:.1f} ms", ""),
        ("frame gap p99, worst client", lambda r: f"{r.gap_p99:.1f} ms", f"≤ {BAR_GAP:.0f} ms"),
        ("frame gap p99, median client", lambda r: f"{r.gap_p99_median:.1f} ms", ""),
        ("set → first frame p95", lambda r: f"{r.set_p95:.1f} ms ({r.n_sets})", f"≤ {BAR_SET:.0f} ms"),
        ("server CPU", lambda r: f"{r.cpu_pct:.0f} % of a core", ""),
        ("server CPU per session", lambda r: f"{r.cpu_per_session:.1f} % of a core", ""),
        ("  … per simulated second (≤ at 1x)", lambda r: f"{r.cpu_per_session_1x:.1f} % of a core", ""),
        ("machine busy, every process", lambda r: f"{r.busy_pct:.0f} % of a core (of {100 * os.cpu_count()})", ""),
        ("  … not the server", lambda r: f"{r.busy_pct - r.cpu_pct:.0f} % of a core", ""),
        ("server RSS idle → loaded", lambda r: f"{r.rss_idle:.0f} → {r.rss:.0f} MB", ""),
        ("viser msg/s, slowest viewer", lambda r: f"{r.viser_rate:.0f}", ""),
        ("resyncs, errors", lambda r: f"{r.resyncs}, {r.errors}", ""),
        ("floor: bare 30 Hz loop gap p99", lambda r: f"{r.floor_loop_p99:.1f} ms", ""),
        ("floor: ideal server gap p99", lambda r: f"{r.floor_ideal_p99:.1f} ms", ""),
        ("floor: machine frozen", lambda r: f"{r.floor_frozen_pct:.1f} %", ""),
        ("bars met", lambda r: "yes" if r.ok() else "NO", ""),
    ]
    names = list(results)
    print("\nsummary" + "".join(f" | {n:>22}" for n in names) + " | bar")
    for label, fmt, bar in rows:
        print(f"{label:31}" + "".join(f" | {fmt(results[n]):>22}" for n in names) + f" | {bar}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("both", "sessions", "classroom", "watch", "sweep", "lab"), default="both")
    parser.add_argument("--sessions", type=int, default=None, help="sessions of 'sessions' (10) and 'lab' (30)")
    parser.add_argument(
        "--workers", type=int, default=len(os.sched_getaffinity(0)), help="worker processes of 'lab' (one per core)"
    )
    parser.add_argument("--clients", type=int, default=40, help="clients of the classroom's session")
    parser.add_argument("--setters", type=int, default=4, help="classroom clients that send a set every second")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument("--frame-rate", type=float, default=None, help="server OMR_FRAME_RATE [Hz]")
    parser.add_argument("--scene-rate", type=float, default=None, help="server OMR_SCENE_RATE [Hz]")
    parser.add_argument("--no-scene", action="store_true", help="no viser servers and no viser clients")
    parser.add_argument(
        "--paused",
        action="store_true",
        help="the sessions stay paused, their clients connected: the server's cost at rest (its viser servers "
        "and connections; compare with --no-scene); the latency bars do not apply",
    )
    parser.add_argument(
        "--server-root", type=Path, default=ROOT, help="checkout whose server runs (compare two versions)"
    )
    args = parser.parse_args()
    env = {k: str(v) for k, v in (("OMR_FRAME_RATE", args.frame_rate), ("OMR_SCENE_RATE", args.scene_rate)) if v}
    if args.no_scene:
        env["OMR_SCENE"] = "false"
    modes = {
        "sessions": Mode(f"{args.sessions or 10} sessions", args.sessions or 10, 1, 1),
        "lab": Mode(f"lab of {args.sessions or 30}", args.sessions or 30, 1, 1, workers=args.workers),
        "classroom": Mode("classroom", 1, args.clients, min(args.setters, args.clients)),
        "watch": Mode("classroom on a watch link", 1, args.clients, min(args.setters, args.clients), watch=True),
        "sweep-off": Mode("sweep-off", 1, 1, 1),
        "sweep": Mode("sweep", 1, 1, 1, sweep=True),
    }
    chosen = {"both": ["sessions", "classroom"], "sweep": ["sweep-off", "sweep"]}.get(args.mode, [args.mode])
    results = {}
    for name in chosen:
        print(f"\n=== {modes[name].name} ===")
        results[modes[name].name] = asyncio.run(
            run(modes[name], args.seconds, args.warmup, env, not args.no_scene, args.server_root, not args.paused)
        )
    summary(results)
    raise SystemExit(0 if all(r.ok() for r in results.values()) else 1)


if __name__ == "__main__":
    main()
