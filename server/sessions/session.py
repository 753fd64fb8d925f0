"""One live session: a :class:`~omr_core.engine.Simulation` owned by a worker thread, paced to wall time.

Every command (parameter change, transport, lane edit, export, a client joining) is queued to the worker,
which runs it between chunks, so the simulation is only ever touched by one thread and a change lands at a
chunk boundary. The compiled kernel releases the GIL, so sessions step in parallel and the event loop is
never blocked. Messages go out through the session's :class:`~server.sessions.hub.Hub` on the event loop.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from omr_core import runs
from omr_core.config import RunConfig
from omr_core.engine import Simulation

from ..api import messages
from ..api.errors import ApiError
from ..config import Settings
from ..refs import weak_callback
from ..scene.feed import SceneFeed
from ..scene.scene import SessionScene
from .breaks import BreakMixin
from .changes import ChangeMixin
from .disturb import DisturbMixin
from .hub import Hub, Outbox
from .ids import new_id
from .stream import StreamMixin


class Session(ChangeMixin, DisturbMixin, StreamMixin, BreakMixin):
    """A scenario, its lanes and their transport, stepped by one worker thread.

    Parameters
    ----------
    config : RunConfig
        The validated configuration.
    settings : Settings
        Rates and limits.
    loop : asyncio.AbstractEventLoop
        The server's event loop (messages are posted to it).
    scene : SessionScene or None
        The viser scene (None: no 3D scene).
    scheduled : list of runs.EventRecord and runs.DisturbanceRecord, optional
        Events and live disturbances to apply at their steps (an imported run replays them).
    replay : dict, optional
        The digest comparison of an imported run.
    """

    def __init__(
        self,
        config: RunConfig,
        settings: Settings,
        loop: asyncio.AbstractEventLoop,
        scene: SessionScene | None = None,
        scheduled: list[Any] | None = None,
        replay: dict[str, Any] | None = None,
    ) -> None:
        self.id = new_id(settings.node)
        self.settings = settings
        self.loop = loop
        self.created = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        self.replay = replay
        self.hub = Hub(weak_callback(self._request_resync), settings.client_timeout)
        self.outbox = Outbox.of(loop)
        self.feed = SceneFeed(scene, settings.scene_rate)
        if scene is not None:
            scene.kick_sink = weak_callback(self._kick_from_scene)
        self.sim = Simulation(config)
        self._announced = len(self.sim.disturbances)
        self.hidden = [False] * len(config.lanes)
        self.lane_start: list[dict[str, Any] | None] = [None] * len(config.lanes)  # see SessionPublic lanes[j].start
        self.scheduled: deque[Any] = deque(sorted(scheduled or [], key=lambda e: e.step))
        self.mode = "ready"  # ready | running | paused | seeking
        self.run_to_end = False
        self.speed = float(config.scenario.speed)
        self.last_activity = time.monotonic()
        self._event_id = 0
        self._init_breaks()
        self._cmds: queue.SimpleQueue[tuple[str, dict[str, Any], concurrent.futures.Future]] = queue.SimpleQueue()
        self._wake = threading.Event()
        self._stop = False
        self._reset_stream()
        self.feed.rebuild(self.sim, self.hidden)
        self.thread = threading.Thread(target=self._run, name=f"session-{self.id[:6]}", daemon=True)
        self.thread.start()

    # --- public, thread-safe ---------------------------------------------------------------------------

    def submit(self, _cmd: str, /, **args: Any) -> concurrent.futures.Future:
        """Queue a command of :data:`COMMANDS` for the worker; the future holds its result or an :class:`ApiError`."""
        self.last_activity = time.monotonic()
        fut: concurrent.futures.Future = concurrent.futures.Future()
        if _cmd not in COMMANDS:
            fut.set_exception(
                ApiError("invalid_message", f"unknown session command {_cmd!r}", "command", {"choices": list(COMMANDS)})
            )
            return fut
        if self._stop:
            fut.set_exception(ApiError("not_found", "the session was closed", "sid"))
            return fut
        self._cmds.put((_cmd, args, fut))
        self._wake.set()
        return fut

    async def call(self, _cmd: str, /, **args: Any) -> Any:
        """Run a command in the worker and await its result."""
        return await asyncio.wrap_future(self.submit(_cmd, **args))

    @property
    def status(self) -> str:
        """Session status: ready, running, paused, seeking or finished."""
        if self.mode == "seeking":
            return "seeking"
        if self._done():
            return "finished"
        return self.mode

    def public(self) -> dict[str, Any]:
        """The ``SessionPublic`` view."""
        sim, status = self.sim, self.status
        lanes = []
        for j, lane in enumerate(sim.lanes):
            st = lane.status
            if st == "running" and status in ("paused", "seeking"):
                st = "paused"
            lanes.append(
                {
                    "index": j,
                    "name": lane.config.name,
                    "controller": lane.config.controller,
                    "colour": lane.config.colour,
                    "hidden": self.hidden[j] if j < len(self.hidden) else False,
                    "status": st,
                    "reason": lane.reason or None,
                    "diverged_at": lane.diverged_at,
                    "start": self.lane_start[j] if j < len(self.lane_start) else None,
                    "down": [list(span) for span in lane.down],
                }
            )
        scene = self.viser_port is not None  # as the viewer's routes decide it
        return {
            "id": self.id,
            "status": status,
            "step": sim.step_index,
            "t": sim.time,
            "total_steps": sim.total_steps,
            "horizon": sim.config.scenario.horizon,
            "speed": self.speed,
            "run_to_end": self.run_to_end,
            "created": self.created,
            "preset": sim.config.preset,
            "replay": self.replay,
            "lanes": lanes,
            "config": sim.config.model_dump(mode="json"),
            "viewer": f"/viewer/{self.id}/" if scene else None,  # None: a server without the 3D scene
            "viser_ws": f"/viser-ws/{self.id}" if scene else None,
            "ws": f"/ws/{self.id}",
            "clients": len(self.hub.clients),
            "breaks": dict(self.breaks),
            "paused_on": self.paused_on(),
        }

    @property
    def viser_port(self) -> int | None:
        """Port of the session's viser server (loopback only)."""
        return self.feed.port

    def stop(self) -> None:
        """Stop the worker and the scene (blocking; call from a thread)."""
        self._stop = True
        self._wake.set()
        if threading.current_thread() is not self.thread:
            self.thread.join(timeout=10)
        self.feed.stop()
        while not self._cmds.empty():
            _, _, fut = self._cmds.get_nowait()
            if not fut.done():
                fut.set_exception(ApiError("not_found", "the session was closed", "sid"))

    # --- worker ------------------------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop:
            timeout = None
            if self.mode == "running":
                timeout = 0.0 if self.run_to_end else max(0.0, self._next_tick - time.perf_counter())
            self._wake.wait(timeout)
            self._wake.clear()
            self._drain()
            if self._stop:
                break
            if self.mode == "running":
                try:
                    self._tick()
                except Exception as exc:  # noqa: BLE001 - a bug must not kill the session silently
                    self.mode, self.run_to_end = "paused", False
                    err = ApiError("internal", f"the simulation stopped: {exc!r}", None)
                    self._broadcast({"type": "error", "cid": None, **err.to_dict()})

    def _drain(self) -> None:
        while True:
            try:
                name, args, fut = self._cmds.get_nowait()
            except queue.Empty:
                return
            if fut.set_running_or_notify_cancel():
                try:
                    fut.set_result(COMMANDS[name](self, **args))
                except ApiError as exc:
                    fut.set_exception(exc)
                except Exception as exc:  # noqa: BLE001
                    fut.set_exception(exc)

    def _tick(self) -> None:
        sim, now = self.sim, time.perf_counter()
        if self.run_to_end:
            deadline = now + 1.0 / self.settings.frame_rate
            while time.perf_counter() < deadline and not self._done() and self._cmds.empty() and self.run_to_end:
                self._advance(self._rte_chunk)
        else:
            target = self._anchor_step + int((now - self._anchor_wall) * self.speed / sim.dt)
            n, n_max = target - sim.step_index, max(1, int(0.25 * self.speed / sim.dt))
            if n > n_max:  # fell behind by more than 0.25 s: drop the debt instead of spiralling
                self._anchor_step -= n - n_max
                n = n_max
            if n > 0:
                self._advance(n)
        self._after_advance(force_frame=bool(self._applied))
        self._next_tick = self._tick_slot(now)

    def _tick_slot(self, now: float) -> float:
        """The next tick on this session's own grid of frame periods, at least half a period after ``now``.

        The grid gives a steady frame rate whatever a tick costs, and its random phase spreads the sessions'
        ticks over the period, so they do not all wake together and queue for the GIL (nor after a stall).
        """
        period = 1.0 / self.settings.frame_rate
        return (math.ceil((now + 0.5 * period) / period - self._phase) + self._phase) * period

    def _advance(self, n: int) -> int:
        """Advance up to ``n`` steps, applying scheduled events exactly at their steps."""
        sim = self.sim
        end = min(sim.step_index + n, sim.total_steps)
        self._broke = False
        while sim.step_index < end and not self._done() and not self._stop:
            while self.scheduled and self.scheduled[0].step <= sim.step_index:
                self._apply_scheduled(self.scheduled.popleft())
            if self._broke:  # a scheduled change re-planned a lane (break on re-plan)
                break
            stop = min(end, self.scheduled[0].step) if self.scheduled else end
            stop = min(stop, sim.step_index + 200_000)  # stays responsive to stop() on long steps
            t0 = time.perf_counter()
            self._advance_watching(stop - sim.step_index)
            self._announce_disturbances()
            if self._broke:
                break
            if self.run_to_end and stop > 0:
                spent = time.perf_counter() - t0
                self._rte_chunk = int(min(200_000, max(1000, self._rte_chunk * (0.005 / max(spent, 1e-5)) ** 0.5)))
        return sim.step_index

    def _apply_scheduled(self, ev: Any) -> None:
        if hasattr(ev, "disturbance"):
            self._apply_scheduled_disturbance(ev)
            self._announce_disturbances()
            return
        event = self.sim.apply_event(ev)
        self._announce_set(event, None, None, silent=self.mode == "seeking")

    def _done(self) -> bool:
        sim = self.sim
        return sim.finished or all(lane.status in ("diverged", "finished") for lane in sim.lanes)

    def _after_advance(self, force_frame: bool = False, force_scene: bool = False) -> None:
        """Emit status events, the frame, plans, rules and the scene update that are due."""
        now = time.perf_counter()
        self._emit_statuses()
        if force_frame or now - self._last_frame >= 0.5 / self.settings.frame_rate or self._done():
            self._emit_frame(now)
        self._emit_plans()
        if now - self._last_rules >= 0.25:
            self._emit_rules()
            self._last_rules = now
        if force_scene or self.feed.due(now):
            self.feed.update(self.sim, now, trail=True if force_scene else None)
        if self._done() and self.mode == "running":
            self.mode, self.run_to_end = "paused", False
            reason = "the horizon is reached" if self.sim.finished else "every lane has stopped"
            self._event(messages.StatusEventBody(**self._now(), lane=None, status="finished", reason=reason))

    # --- exports -----------------------------------------------------------------------------------------

    def _cmd_export(self) -> dict[str, Any]:
        return runs.export_run(self.sim)

    def _cmd_export_csv(self) -> str:
        return runs.samples_csv(self.sim)


COMMANDS: dict[str, Callable[..., Any]] = {
    "set": Session._cmd_set,
    "restart_lane": Session._cmd_restart_lane,
    "disturb": Session._cmd_disturb,
    "breaks": Session._cmd_breaks,
    "transport": Session._cmd_transport,
    "view": Session._cmd_view,
    "lane_add": Session._cmd_lane_add,
    "lane_remove": Session._cmd_lane_remove,
    "lane_patch": Session._cmd_lane_patch,
    "export": Session._cmd_export,
    "export_csv": Session._cmd_export_csv,
    "join": Session._cmd_join,
    "resync": Session._cmd_resync,
}
"""The commands a session's worker runs (:meth:`Session.submit`), by name: the worker-side body of each."""
