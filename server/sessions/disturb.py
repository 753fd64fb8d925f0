"""Session commands for disturbances (issue 13): apply one now, announce those the run applied (worker side).

Mixed into :class:`server.sessions.session.Session`. A live disturbance lands before the current step, like a live
``set``; one from the configuration's schedule, an imported run or a seek is applied by the engine or by
``Session._advance`` at its step, and announced here as an ``event`` of kind ``disturb`` (docs/protocol.md).
"""

from __future__ import annotations

import time
from typing import Any

from omr_core.config import ConfigError
from omr_core.disturbances import MAX_DISTURBANCES, Applied

from ..api import messages
from ..api.errors import ApiError, api_error
from . import frames


def disturbance_event(d: Any, dt: float) -> messages.DisturbEventBody:
    """The ``event`` body of an applied disturbance (an :class:`~omr_core.disturbances.Applied` or a record)."""
    return messages.DisturbEventBody(
        step=d.step,
        t=d.step * dt,
        lanes=list(d.lanes),
        disturbance=d.disturbance.model_dump(),
        scheduled=bool(d.scheduled),
    )


class DisturbMixin:
    """Worker-side disturbance commands of a session (see :class:`server.sessions.session.Session`)."""

    def _cmd_disturb(
        self, disturbance: Any, lanes: list[int] | None = None, cid: Any = None, origin: int | None = None
    ) -> dict[str, Any]:
        sim = self.sim
        if self.status == "finished":
            raise ApiError(
                "wrong_state",
                "cannot disturb a finished run: reset or seek first",
                "type",
                {"states": ["ready", "paused", "running"]},
            )
        bad = [j for j in lanes or [] if j >= len(sim.lanes)]
        if bad:
            raise ApiError(
                "not_found",
                f"no lane {bad[0]}: the session has {len(sim.lanes)} lane(s)",
                "lanes",
                {"min": 0, "max": len(sim.lanes) - 1},
            )
        if len(sim.disturbances) >= MAX_DISTURBANCES:
            raise ApiError(
                "limit",
                f"at most {MAX_DISTURBANCES} disturbances in one run (its file holds them all); reset to start anew",
                "disturbance",
                {"max": MAX_DISTURBANCES},
            )
        try:
            applied = sim.disturb(disturbance, lanes)
        except ConfigError as exc:
            raise api_error(exc, code="invalid_value") from None
        self.scheduled.clear()  # as a set: a change made after seeking back drops the later events
        self._announced = len(sim.disturbances)
        msg = self._event(disturbance_event(applied, sim.dt), cid, origin)
        self._applied.append({"id": msg["id"], "cid": cid})
        if self.mode != "running":
            self.feed.update(self.sim, time.perf_counter())
            self._flush_frame()
        return msg

    _kick_refused: str | None = None  # the last refusal of a scene kick told to the clients (None: kicks land)

    def _kick_from_scene(self, kick: Any, lanes: list[int] | None) -> None:
        """Apply a kick dragged in the 3D view (any thread: :attr:`SessionScene.kick_sink`), as ``disturb``.

        The event reaches every page like a panel kick's. A refusal (e.g. a finished run, or the
        disturbance cap) goes to every editor as an ``error`` without ``cid`` (the drag had no request id),
        once: the same refusal again is not repeated until a scene kick lands (a flood of drags must not
        become a flood of errors on every page).
        """
        self.submit("disturb", disturbance=kick, lanes=lanes).add_done_callback(self._scene_kick_done)

    def _scene_kick_done(self, fut: Any) -> None:
        """Runs in the worker (the future is set there), so ``_kick_refused`` has one writer."""
        exc = fut.exception()
        if not isinstance(exc, ApiError):
            self._kick_refused = None
            return
        if exc.message != self._kick_refused:
            self._kick_refused = exc.message
            self._post(self.hub.to_role, "control", frames.dumps({"type": "error", "cid": None, **exc.to_dict()}))

    def _announce_disturbances(self) -> None:
        """Send an event for each disturbance the engine applied since the last call (a schedule's)."""
        sim = self.sim
        for d in sim.disturbances[self._announced :]:
            self._event(disturbance_event(d, sim.dt), silent=self.mode == "seeking")
        self._announced = len(sim.disturbances)

    def _apply_scheduled_disturbance(self, d: Any) -> None:
        """Apply a recorded live disturbance (an imported run's or one replayed by a seek) at its step."""
        self.sim.disturb(d.disturbance, list(d.lanes))

    def _disturbance_events(self) -> list[dict[str, Any]]:
        """Every applied disturbance as an event body, for hello and resync."""
        return [disturbance_event(d, self.sim.dt).model_dump() for d in self.sim.disturbances]

    @staticmethod
    def _live(disturbances: list[Applied]) -> list[Applied]:
        """The live disturbances of a run (the schedule's are re-applied by the engine itself)."""
        return [d for d in disturbances if not d.scheduled]
