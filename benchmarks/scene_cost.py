"""What one 3D scene update of a session costs: CPU and wall time, and where the wall time goes.

One Fig. 8 session with its viser server and one fake viewer (connected straight to viser, registered by a
camera message, reading every batch) is stepped 50 ms of simulated time per update, ``--updates`` times per
repeat; prints per repeat the CPU time (``time.thread_time``) and wall time of ``SceneFeed.update``, the
medians, then with ``--profile`` the functions taking most of the wall time of one more repeat (cProfile).

    python benchmarks/scene_cost.py [--updates 600] [--repeats 3] [--profile]
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import pstats
import statistics
import sys
import threading
import time
from pathlib import Path

from websockets.asyncio.client import connect

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from omr_core import get_preset  # noqa: E402
from server.config import Settings  # noqa: E402
from server.scene.scene import SessionScene  # noqa: E402
from server.sessions.session import Session  # noqa: E402
from tests.server.viser_wire import PROTOCOL, camera_message  # noqa: E402


async def viewer(port: int) -> None:
    """A viewer of the viser server on ``port`` that reads every batch."""
    async with connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_size=None) as ws:
        await ws.send(camera_message())
        while True:
            await ws.recv()


def updates(session: Session, n: int, profile: cProfile.Profile | None = None) -> tuple[float, float]:
    """CPU and wall time [µs] per scene update over ``n`` updates, 50 ms of simulated time apart."""
    sim, cpu, wall = session.sim, 0.0, 0.0
    for _ in range(n):
        sim.advance(round(0.05 / sim.dt))
        time.sleep(0.005)  # the viewer's loop drains, as between a session's updates
        c, w = time.thread_time(), time.perf_counter()
        if profile is not None:
            profile.enable()
        session.feed.update(sim, time.perf_counter())
        if profile is not None:
            profile.disable()
        cpu, wall = cpu + time.thread_time() - c, wall + time.perf_counter() - w
    return 1e6 * cpu / n, 1e6 * wall / n


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--updates", type=int, default=600)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args(argv)
    loop = asyncio.new_event_loop()
    threading.Thread(target=loop.run_forever, daemon=True).start()
    config = get_preset("fig8_figure_eight")
    horizon = (args.repeats + 2) * args.updates * 0.05 + 1.0
    config = config.model_copy(update={"scenario": config.scenario.model_copy(update={"horizon": horizon})})
    session = Session(config, Settings(), loop, scene=SessionScene())
    asyncio.run_coroutine_threadsafe(viewer(session.viser_port), loop)
    deadline = time.monotonic() + 10
    while not session.feed.scene.has_clients and time.monotonic() < deadline:
        time.sleep(0.05)
    rows = []
    try:
        updates(session, 20)  # warm-up
        for i in range(args.repeats):
            rows.append(updates(session, args.updates))
            print(f"run {i + 1}: {rows[-1][0]:.0f} µs CPU, {rows[-1][1]:.0f} µs wall per scene update", flush=True)
        cpu, wall = (statistics.median(r[k] for r in rows) for k in (0, 1))
        print(f"median of {args.repeats}: {cpu:.0f} µs CPU, {wall:.0f} µs wall per scene update")
        if args.profile:
            profile = cProfile.Profile()
            updates(session, args.updates, profile)
            pstats.Stats(profile).sort_stats("cumulative").print_stats(25)
    finally:
        session.stop()


if __name__ == "__main__":
    main()
