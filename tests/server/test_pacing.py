"""Pacing: a session keeps real time at its speed, and a stall is dropped, never caught up later."""

from __future__ import annotations

import asyncio
import threading
import time
from types import SimpleNamespace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from omr_core.scenarios import get_preset
from server.config import Settings
from server.sessions.session import Session


@pytest.fixture
def session():
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    cfg = get_preset("fig8_figure_eight")
    s = Session(cfg, Settings(scene=False), loop)
    yield s
    s.stop()
    loop.call_soon_threadsafe(loop.stop)
    thread.join(5)
    loop.close()


def test_real_time_at_speed(session):
    """At 2x, simulated time advances twice as fast as the wall clock."""
    session.submit("transport", command="speed", speed=2.0).result(5)
    session.submit("transport", command="play").result(5)
    time.sleep(0.2)
    t0, w0 = session.sim.time, time.perf_counter()
    time.sleep(1.5)
    rate = (session.sim.time - t0) / (time.perf_counter() - w0)
    assert 1.7 < rate < 2.2  # (lower bound loose: a busy shared machine may starve the worker briefly)


def test_stall_debt_is_dropped(session):
    """After a 1 s stall the session resumes at 1x from where it was (at most 0.25 s is caught up)."""
    session.submit("transport", command="play").result(5)
    time.sleep(0.2)
    block = threading.Event()
    session._cmds.put(("_stall", {}, _Stall(block)))  # the worker sits in a command for 1 s
    session._wake.set()
    time.sleep(1.0)
    t_stalled = session.sim.time
    block.set()
    time.sleep(0.5)
    # resumed (a dead or stuck worker would leave 0), with at most 0.25 s caught up (a kept 1 s debt: ~1.5)
    assert 0.25 < session.sim.time - t_stalled < 0.25 + 0.5 + 0.1
    t1, w1 = session.sim.time, time.perf_counter()
    time.sleep(1.0)
    # 1x plus at most the 0.25 s a machine stall may leave owing (a kept 1 s debt would give about 2); the lower
    # bound only says it still runs (loose: a busy shared machine may starve the worker briefly)
    assert 0.5 < (session.sim.time - t1) / (time.perf_counter() - w1) < 1.3
    assert session.thread.is_alive()


class _Stall:
    """A fake future whose command blocks the worker until released."""

    def __init__(self, event: threading.Event) -> None:
        self.event = event

    def set_running_or_notify_cancel(self) -> bool:
        self.event.wait(5)
        return False

    def done(self) -> bool:
        return True


@given(
    now=st.floats(min_value=0.0, max_value=1e6),
    phase=st.floats(min_value=0.0, max_value=1.0, exclude_max=True),
    rate=st.sampled_from([1.0, 20.0, 30.0, 60.0]),
)
def test_tick_slot_is_on_the_session_grid(now: float, phase: float, rate: float) -> None:
    """The next tick is on the session's own grid (period 1/rate, its phase) and ½ to 1½ periods ahead."""
    fake = SimpleNamespace(settings=SimpleNamespace(frame_rate=rate), _phase=phase)
    slot = Session._tick_slot(fake, now)
    period = 1.0 / rate
    k = slot / period - phase
    assert abs(k - round(k)) < 1e-6 * max(1.0, abs(k))
    assert 0.5 * period - 1e-9 * max(1.0, now) <= slot - now < 1.5 * period + 1e-9 * max(1.0, now)
