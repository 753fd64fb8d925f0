"""Fan-out of a session's messages: the worker → loop outbox, and every client getting the same frames."""

from __future__ import annotations

import asyncio
import gc
import json
import threading
import weakref

from websockets.sync.client import connect

from omr_core import get_preset
from server.config import Settings
from server.sessions.hub import Outbox
from server.sessions.session import Session
from tests.server.util import new_session


def counted_wakeups(loop: asyncio.AbstractEventLoop) -> list:
    """The callbacks ``loop.call_soon_threadsafe`` is given from now on (each a wake-up of the loop)."""
    wakeups = []
    schedule = loop.call_soon_threadsafe

    def counting(fn, *args):
        wakeups.append(fn)
        return schedule(fn, *args)

    loop.call_soon_threadsafe = counting  # type: ignore[method-assign]
    return wakeups


def test_outbox_runs_calls_in_order_with_one_wakeup_per_batch():
    """Calls posted from a thread while the loop is busy run in order, after one wake-up of the loop."""
    loop = asyncio.new_event_loop()
    wakeups, ran = counted_wakeups(loop), []
    outbox = Outbox(loop)

    def worker() -> None:
        for k in range(100):
            outbox.post(ran.append, k)

    def boom() -> None:
        raise ValueError("a failing call")

    errors = []
    loop.set_exception_handler(lambda _loop, ctx: errors.append(ctx["exception"]))
    t = threading.Thread(target=worker)
    t.start()
    t.join()  # the loop is not running yet: everything waits for one run
    outbox.post(boom)
    outbox.post(ran.append, 100)
    loop.call_soon(loop.stop)
    loop.run_forever()
    assert ran == list(range(101))
    assert len(wakeups) == 1 and isinstance(errors[0], ValueError)
    outbox.post(ran.append, 101)  # after a run, the next post wakes the loop again
    loop.call_soon(loop.stop)
    loop.run_forever()
    assert ran[-1] == 101 and len(wakeups) == 2
    loop.close()
    outbox.post(ran.append, 102)  # a closed loop (shutting down): dropped, no error
    assert ran[-1] == 101


def test_the_sessions_on_one_loop_share_its_outbox():
    """What several sessions' workers post while the loop is busy runs after one wake-up of the loop, each
    session's calls in the order it posted them."""
    loop = asyncio.new_event_loop()
    wakeups, ran = counted_wakeups(loop), []
    sessions = [Session(get_preset("fig8_figure_eight"), Settings(scene=False), loop) for _ in range(3)]
    try:
        assert sessions[0].outbox is sessions[1].outbox is sessions[2].outbox is Outbox.of(loop)
        posters = [
            threading.Thread(target=lambda s=s, i=i: [s._post(ran.append, (i, k)) for k in range(50)])
            for i, s in enumerate(sessions)
        ]
        for t in posters:
            t.start()
        for t in posters:
            t.join()
        loop.call_soon(loop.stop)
        loop.run_forever()
    finally:
        for s in sessions:
            s.stop()
    assert len(wakeups) == 1
    for i in range(3):
        assert [k for j, k in ran if j == i] == list(range(50))
    loop.close()


def test_a_loops_outbox_does_not_keep_the_loop_alive():
    """The loops' outboxes are kept by weak key: a closed loop that nothing else holds is freed with its outbox (an
    outbox holding its loop strongly kept every test server's loop for the process's life), and a post to an
    outbox whose loop is gone is dropped without an error."""
    loop = asyncio.new_event_loop()
    outbox = Outbox.of(loop)
    gone = weakref.ref(loop)
    loop.close()
    del loop
    gc.collect()
    assert gone() is None
    outbox.post(print, "never")


def test_every_client_of_a_session_gets_the_same_frames(live, http):
    """Each frame is encoded once per tick: the clients of one session receive identical text per ``seq``."""
    sid = new_session(http, horizon=30.0)["id"]
    origin = f"http://127.0.0.1:{live.port}"
    clients = [connect(f"{live.ws_base}/ws/{sid}", max_size=None, origin=origin) for _ in range(3)]
    try:
        for ws in clients:
            assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
        seen: list[dict[int, str]] = []
        for ws in clients:
            frames: dict[int, str] = {}
            while len(frames) < 10:
                text = ws.recv(timeout=10)
                msg = json.loads(text)
                if msg["type"] == "frame":
                    frames[msg["seq"]] = text
            seen.append(frames)
        common = set(seen[0]) & set(seen[1]) & set(seen[2])
        assert len(common) >= 5  # joined before play: all three saw the same first frames
        for seq in common:
            assert seen[0][seq] == seen[1][seq] == seen[2][seq]
    finally:
        for ws in clients:
            ws.close()
        http.delete(f"/api/sessions/{sid}")
