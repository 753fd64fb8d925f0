"""What a session's tick costs when many sessions share the server process.

N sessions of the Fig. 8 preset (2 lanes, 1x, 30 Hz ticks, no scene) run in this process, each with one
dashboard client whose queue is emptied on the event loop (no sockets: the client side is not measured).
For every tick it records the worker thread's CPU time (``time.thread_time``) and its wall time; prints per
run the ticks per second, the CPU and wall time per tick, the process's CPU share and how often the worker
threads woke the event loop (``call_soon_threadsafe``, a system call each), then the medians over the runs.
The server's threads share one GIL: CPU time per tick counts the GIL hand-offs as well as the work, so it is
the figure to compare between versions (``benchmarks/load_server.py`` measures what clients see).
``--history S`` seeks every session to S s of simulated time first, as a session some minutes into a lab is
(its recorded samples, which the live metrics read, up to the sample cap).

    python benchmarks/tick_cost.py [--sessions 10] [--seconds 10] [--repeats 3] [--history 0]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import threading
import time
from typing import Any

import numpy as np

from omr_core import get_preset
from server.config import Settings
from server.sessions.hub import Client
from server.sessions.session import Session


class TickClock:
    """CPU and wall time of each tick of the sessions it wraps, while ``recording`` is set."""

    def __init__(self) -> None:
        self.recording = threading.Event()
        self.cpu: list[float] = []
        self.wall: list[float] = []

    def wrap(self, session: Session) -> None:
        tick = session._tick

        def timed() -> None:
            c, w = time.thread_time(), time.perf_counter()
            tick()
            if self.recording.is_set():
                self.cpu.append(time.thread_time() - c)
                self.wall.append(time.perf_counter() - w)

        session._tick = timed  # the worker looks the method up on the instance at every tick


def run(n: int, seconds: float, history: float = 0.0) -> dict[str, float]:
    """One run of ``n`` sessions for ``seconds`` after a 4 s warm-up, from ``history`` s of simulated time."""
    loop = asyncio.new_event_loop()
    wakes = count_wakes(loop)
    threading.Thread(target=loop.run_forever, daemon=True).start()
    clock = TickClock()
    config = get_preset("fig8_figure_eight")
    scenario = config.scenario.model_copy(update={"horizon": max(config.scenario.horizon, history + seconds + 30)})
    config = config.model_copy(update={"scenario": scenario})
    sessions = [Session(config, Settings(scene=False), loop) for _ in range(n)]
    for s in sessions:
        clock.wrap(s)
        loop.call_soon_threadsafe(s.hub.add, Client(None, "edit", 10**9), "{}")

    stop = threading.Event()

    async def drain() -> None:
        while not stop.is_set():
            for s in sessions:
                for c in list(s.hub.clients.values()):
                    c.queue.clear()
            await asyncio.sleep(0.05)

    drainer = asyncio.run_coroutine_threadsafe(drain(), loop)
    for s in sessions:
        if history:
            s.submit("transport", command="seek", t=history).result(300)
        s.submit("transport", command="play").result(30)
    time.sleep(4.0)
    clock.recording.set()
    c0, w0, n0 = time.process_time(), time.perf_counter(), len(wakes)
    time.sleep(seconds)
    clock.recording.clear()
    wall = time.perf_counter() - w0
    process, woken = (time.process_time() - c0) / wall, (len(wakes) - n0) / wall
    for s in sessions:
        s.stop()
    stop.set()
    drainer.result(5)
    loop.call_soon_threadsafe(loop.stop)
    cpu, wall = np.array(clock.cpu), np.array(clock.wall)
    return {
        "ticks/s": len(cpu) / seconds,
        "cpu p50": 1e3 * float(np.median(cpu)),
        "cpu mean": 1e3 * float(cpu.mean()),
        "wall p50": 1e3 * float(np.median(wall)),
        "wall p99": 1e3 * float(np.percentile(wall, 99)),
        "process %": 100 * process,
        "wakes/s": woken,
    }


def count_wakes(loop: asyncio.AbstractEventLoop) -> list[None]:
    """A list that grows by one at every ``loop.call_soon_threadsafe`` (a wake-up of the loop's thread)."""
    wakes: list[None] = []
    schedule = loop.call_soon_threadsafe

    def counted(*args: Any, **kwargs: Any) -> Any:
        wakes.append(None)
        return schedule(*args, **kwargs)

    loop.call_soon_threadsafe = counted  # type: ignore[method-assign]
    return wakes


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sessions", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--history", type=float, default=0.0, help="simulated seconds before the ticks measured")
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    for i in range(args.repeats):
        rows.append(run(args.sessions, args.seconds, args.history))
        print(f"run {i + 1}: " + "  ".join(f"{k} {v:.2f}" for k, v in rows[-1].items()), flush=True)
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    figures = "  ".join(f"{k} {v:.2f}" for k, v in med.items())
    print(f"{args.sessions} sessions from {args.history:g} s, median of {args.repeats} runs: {figures}")


if __name__ == "__main__":
    main()
