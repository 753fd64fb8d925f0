"""Session commands that change things: parameters, transport, lanes, view (run in the worker thread).

Mixed into :class:`server.sessions.session.Session`; every ``_cmd_*`` method is the worker-side body of one
command of the table :data:`server.sessions.session.COMMANDS` (docs/protocol.md §5.1) and raises
:class:`~server.api.errors.ApiError` for a refused input, leaving the session exactly as it was.
"""

from __future__ import annotations

import math
import time
from typing import Any

from pydantic import ValidationError

from omr_core.config import SPEED_RANGE, ConfigError, RunConfig, apply_change, is_live
from omr_core.cost import check_run
from omr_core.engine import Simulation
from omr_core.errors import Allowed
from omr_core.runs import MAX_EVENTS

from ..api import messages
from ..api.errors import ApiError, api_error
from . import frames

PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")


def config_api_error(exc: ConfigError, scope: str, lane: int | None) -> ApiError:
    """The protocol error of a refused change: its field named from the session's root (``lanes[0].k1``).

    A command's own argument (``lane``, ``scope``) and a field already named from the root stay as they are.
    """
    rooted = exc.field in ("lane", "scope") or exc.field.startswith(("scenario", "lanes"))
    return api_error(exc, None if rooted else "scenario" if scope == "scenario" else f"lanes[{lane}]")


def check_cost(config: RunConfig, settings: Any, prefix: str | None = None) -> None:
    """Refuse a session's configuration above the server's budget (omr_core.cost), its field under ``prefix``."""
    try:
        check_run(config, settings.budget)
    except ConfigError as exc:
        raise api_error(exc, prefix) from None


class ChangeMixin:
    """Worker-side commands of a session (see :class:`server.sessions.session.Session`)."""

    # --- parameters ----------------------------------------------------------------------------------

    def _cmd_set(
        self,
        scope: str,
        path: str,
        value: Any,
        lane: int | None = None,
        cid: Any = None,
        origin: int | None = None,
        drag: bool = False,
    ) -> dict[str, Any]:
        if scope == "lane" and lane is None:
            raise ApiError("invalid_message", "a lane parameter needs 'lane' (the lane index)", "lane")
        idx = lane if scope == "lane" else None
        if idx is not None and not 0 <= idx < len(self.sim.lanes):
            raise ApiError(
                "not_found",
                f"no lane {idx}: the session has {len(self.sim.lanes)} lane(s)",
                "lane",
                {"min": 0, "max": len(self.sim.lanes) - 1},
            )
        try:
            live = is_live(scope, path)
        except ConfigError as exc:
            raise config_api_error(exc, scope, idx) from None
        if not live:
            return self._resetting_set(scope, idx, path, value, cid, origin)
        self._check_room()
        try:
            event = self.sim.set("scenario" if idx is None else idx, path, value, drag=drag)
        except ConfigError as exc:
            raise config_api_error(exc, scope, idx) from None
        self.scheduled.clear()  # a change made after seeking back drops the later events
        if scope == "scenario" and path == "speed":
            self.speed = float(event.new)
            self._anchor()
        return self._announce_set(event, cid, origin)

    def _check_room(self) -> None:
        if len(self.sim.events) >= MAX_EVENTS:
            raise ApiError(
                "limit",
                f"at most {MAX_EVENTS} changes in one run (its file holds them all); reset to start a new run",
                "path",
                {"max": MAX_EVENTS},
            )

    def _cmd_restart_lane(self, lane: int, cid: Any = None, origin: int | None = None) -> dict[str, Any]:
        """Restart one lane at the current step (``Simulation.restart_lane``); the other lanes go on."""
        if not 0 <= lane < len(self.sim.lanes):
            raise ApiError("not_found", f"no lane {lane}", "lane", {"min": 0, "max": len(self.sim.lanes) - 1})
        self._check_room()
        try:
            event = self.sim.restart_lane(lane)
        except ConfigError as exc:
            raise api_error(exc, code="wrong_state") from None
        self.scheduled.clear()  # as any change made after seeking back
        return self._announce_set(event, cid, origin)

    def _announce_set(self, event: Any, cid: Any, origin: int | None, silent: bool = False) -> dict[str, Any]:
        msg = self._event(self._event_body(event), cid, origin, silent)
        if not silent:
            self._applied.append({"id": msg["id"], "cid": cid})
        self._break_on_replan()
        sim = self.sim
        self._stability = [frames.clean(sim.stability(j)) for j in range(len(sim.lanes))]
        if event.path.startswith("trajectory") or event.path in ("name", "colour"):
            if event.path in ("name", "colour"):
                self.feed.rebuild(self.sim, self.hidden)
            else:
                self.feed.reference(self.sim)
                self._emit_reference()
        if not silent and self.mode != "running":
            self._emit_plans()
            self.feed.update(self.sim, time.perf_counter())
            self._flush_frame()  # the new ratios reach the page now, not at the next play
        return msg

    def _resetting_set(
        self, scope: str, idx: int | None, path: str, value: Any, cid: Any, origin: int | None
    ) -> dict[str, Any]:
        try:
            config = apply_change(self.sim.config, scope, idx, path, value)
        except ConfigError as exc:
            raise config_api_error(exc, scope, idx) from None
        old = self.sim.config
        self._reset(config)
        body = messages.SetEventBody(
            step=0,
            t=0.0,
            scope=scope,
            lane=idx,
            path=path,
            old=_plain(old, scope, idx, path),
            new=_plain(config, scope, idx, path),
            resets=True,
        )
        msg = self._event(body, cid, origin)
        self._hello_all()
        return msg

    def _reset(self, config: RunConfig, hidden: list[bool] | None = None) -> None:
        check_cost(config, self.settings)  # before any work: the session stays as it was
        self.sim = Simulation(config)
        self._announced = len(self.sim.disturbances)
        self.scheduled.clear()
        self.mode, self.run_to_end = "ready", False
        self.hidden = hidden if hidden is not None else (self.hidden + [False] * 8)[: len(config.lanes)]
        self._reset_stream()
        self.feed.rebuild(self.sim, self.hidden)

    # --- transport -----------------------------------------------------------------------------------

    def _cmd_transport(
        self,
        command: str,
        cid: Any = None,
        origin: int | None = None,
        n: int | None = None,
        speed: float | None = None,
        t: float | None = None,
        drop_later: bool = False,
    ) -> dict[str, Any]:
        status = self.status
        extra: dict[str, Any] = {}
        if command in ("play", "run_to_end"):
            if status == "finished":
                raise ApiError(
                    "wrong_state",
                    f"cannot {command}: the run is finished; reset or seek first",
                    "type",
                    {"states": ["ready", "paused", "running"]},
                )
            if self.mode != "running" or self.run_to_end != (command == "run_to_end"):
                self.mode, self.run_to_end = "running", command == "run_to_end"
                self._anchor()
                self._next_tick = 0.0
        elif command == "pause":
            if self.mode == "running":
                self.mode, self.run_to_end = "paused", False
                self._after_advance(force_frame=True, force_scene=True)
        elif command == "step":
            if status not in ("ready", "paused"):
                raise ApiError(
                    "wrong_state", f"cannot step while {status}: pause first", "type", {"states": ["ready", "paused"]}
                )
            n = n or self.sim.decim
            if n > self.settings.max_step:
                raise ApiError(
                    "out_of_range",
                    f"n: at most {self.settings.max_step} steps per 'step' (asked {n}); run_to_end or seek go further",
                    "n",
                    {"min": 1, "max": self.settings.max_step},
                )
            self._advance(n)
            self.mode = "paused"
            self._after_advance(force_frame=True, force_scene=True)
            extra["n"] = n
        elif command == "reset":
            self._reset(self.sim.config, self.hidden)
            msg = self._event(messages.ResetEventBody(step=0, t=0.0, status=self.status), cid, origin)
            self._hello_all()
            return msg
        elif command == "speed":
            lo, hi = SPEED_RANGE
            if speed is None or not math.isfinite(speed) or not lo <= speed <= hi:
                raise ApiError(
                    "out_of_range",
                    f"speed must be between {lo:g} and {hi:g} (× real time)",
                    "speed",
                    Allowed.interval(lo, hi),
                )
            self.speed = float(speed)
            self._anchor()
        elif command == "seek":
            extra["dropped"] = self._seek(t, drop_later)
        else:
            raise ApiError(
                "invalid_message",
                f"unknown command {command!r}",
                "command",
                {"choices": ["play", "pause", "step", "reset", "speed", "run_to_end", "seek"]},
            )
        body = messages.TransportEventBody(
            **self._now(), command=command, status=self.status, speed=self.speed, **extra
        )
        return self._event(body, cid, origin)

    def _seek(self, t: float | None, drop_later: bool = False) -> int:
        """Re-simulate to ``t``; the recorded changes after it stay scheduled unless ``drop_later``.

        Returns the number of changes dropped.
        """
        sim = self.sim
        horizon = sim.total_steps * sim.dt
        if t is None or not math.isfinite(t) or t < 0 or t > horizon + 1e-9:
            raise ApiError(
                "out_of_range", f"seek time must be within [0, {horizon:g}] s", "t", {"min": 0.0, "max": horizon}
            )
        target = min(sim.total_steps, int(round(t / sim.dt)))
        was = self.mode
        self.mode, self.run_to_end = "seeking", False
        try:
            if target < sim.step_index:
                pending = sorted([*sim.events, *self._live(sim.disturbances), *self.scheduled], key=lambda e: e.step)
                self.sim = Simulation(sim.initial_config)
                self._announced = len(self.sim.disturbances)
                self.scheduled.clear()
                self.scheduled.extend(pending)
            while self.sim.step_index < target and not self._stop and not self._done():
                self._advance(min(200_000, target - self.sim.step_index))
            dropped = len(self.scheduled) if drop_later else 0
            if drop_later:
                self.scheduled.clear()  # what is not applied yet is at or after the target step
        finally:
            self.mode = "paused" if was != "ready" or target > 0 else "ready"
        self._reset_stream()
        self._resync_all("seek")
        self.feed.update(self.sim, time.perf_counter(), trail=True)
        return dropped

    # --- view and lanes --------------------------------------------------------------------------------

    def _cmd_view(self, cid: Any = None, origin: int | None = None, **options: Any) -> dict[str, Any]:
        view = self.feed.set_view(**options)
        self.feed.update(self.sim, time.perf_counter(), trail=True)
        self._event(messages.ViewEventBody(**self._now(), **view), cid, origin)
        return view

    def _cmd_lane_add(
        self, config: dict[str, Any] | None = None, clone: int | None = None, name: str | None = None
    ) -> dict[str, Any]:
        lanes = [lane.model_dump() for lane in self.sim.config.lanes]
        if len(lanes) >= self.settings.max_lanes:
            raise ApiError(
                "limit",
                f"at most {self.settings.max_lanes} lanes per session",
                "lanes",
                {"max": self.settings.max_lanes},
            )
        if clone is not None:
            if not 0 <= clone < len(lanes):
                raise ApiError("not_found", f"no lane {clone} to clone", "clone", {"min": 0, "max": len(lanes) - 1})
            new = dict(lanes[clone], name=name or _unique(f"{lanes[clone]['name']} copy", lanes))
            action = "clone"
        else:
            new = dict(config or {})
            new["name"] = name or new.get("name") or _unique("Lane", lanes, numbered=True)
            action = "add"
        if "colour" not in (config or {}) or clone is not None:
            used = {lane["colour"].lower() for lane in lanes}
            new["colour"] = next((c for c in PALETTE if c.lower() not in used), PALETTE[len(lanes) % 8])
        hidden = [*self.hidden, False]
        return self._lanes_changed([*lanes, new], hidden, action, len(lanes))

    def _cmd_lane_remove(self, lane: int) -> dict[str, Any]:
        lanes = [x.model_dump() for x in self.sim.config.lanes]
        if not 0 <= lane < len(lanes):
            raise ApiError("not_found", f"no lane {lane}", "lane", {"min": 0, "max": len(lanes) - 1})
        if len(lanes) == 1:
            raise ApiError("limit", "a session keeps at least one lane", "lane", {"min": 1})
        hidden = [h for j, h in enumerate(self.hidden) if j != lane]
        return self._lanes_changed([x for j, x in enumerate(lanes) if j != lane], hidden, "remove", lane)

    def _lanes_changed(self, lanes: list[dict[str, Any]], hidden: list[bool], action: str, j: int) -> dict[str, Any]:
        data = self.sim.config.model_dump()
        data["lanes"] = lanes
        try:
            config = RunConfig.model_validate(data)
        except ValidationError as exc:
            raise api_error(exc) from None
        if action == "remove":
            del self.lane_start[j]
        else:  # an added lane's "changed" baseline: its own start, not a preset lane or the schema's default
            self.lane_start.append(config.lanes[j].model_dump(mode="json"))
        self._reset(config, hidden)
        self._event(messages.LaneEventBody(step=0, t=0.0, action=action, lane=j, resets=True))
        self._hello_all()
        return self.public()

    def _cmd_lane_patch(
        self, lane: int, name: str | None = None, colour: str | None = None, hidden: bool | None = None
    ) -> dict[str, Any]:
        if not 0 <= lane < len(self.sim.lanes):
            raise ApiError("not_found", f"no lane {lane}", "lane", {"min": 0, "max": len(self.sim.lanes) - 1})
        for path, value, action in (("name", name, "rename"), ("colour", colour, "colour")):
            if value is not None:
                old = getattr(self.sim.lanes[lane].config, path)
                self._cmd_set("lane", path, value, lane=lane)
                body = messages.LaneEventBody(**self._now(), action=action, lane=lane, old=old, new=value, resets=False)
                self._event(body)
        if hidden is not None:
            self.hidden[lane] = bool(hidden)
            self.feed.set_hidden(lane, bool(hidden))
            body = messages.LaneEventBody(**self._now(), action="hide", lane=lane, hidden=bool(hidden), resets=False)
            self._event(body)
        return self.public()


def _unique(base: str, lanes: list[dict[str, Any]], numbered: bool = False) -> str:
    names = {lane["name"] for lane in lanes}
    if not numbered and base not in names:
        return base
    k = len(lanes) + 1 if numbered else 2
    while f"{base} {k}" in names:
        k += 1
    return f"{base} {k}"[:40]


def _plain(config: RunConfig, scope: str, lane: int | None, path: str) -> Any:
    from omr_core.config import get_value

    return get_value(config, scope, lane, path)
