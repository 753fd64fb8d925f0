"""Break on event: a session pauses at the step of a rule birth, a divergence or a re-plan (worker side).

Mixed into :class:`server.sessions.session.Session`. The armed breaks are the session's (every viewer sees them, only a
controller sets them) and are a viewing aid, not a run event: nothing is recorded, and the run continues from
the pause exactly as it would have gone on (docs/protocol.md §5.4). With no break armed the session advances
as before (one ``Simulation.advance``); armed, it looks ahead on copies of the lanes
(:func:`omr_core.breaks.advance_to_event`) and advances exactly to the end of the event's step.
"""

from __future__ import annotations

import time
import weakref
from typing import Any

from omr_core.breaks import KINDS, Stop, advance_to_event, birth_report, divergence_report

from ..api import messages
from . import frames


def _no_lag(lane: Any, j: int) -> dict[str, Any]:
    """A re-plan that found no start lag (method.md §7.5): the lane follows Pd from τ_now, λ ≤ ε_lag."""
    lag, phase = lane.lag
    return {"lane": j, "lag": lag, "eps_lag": lane.config.eps_lag, "phase": phase}


class BreakMixin:
    """Worker-side break on event of a session (see :class:`server.sessions.session.Session`)."""

    def _init_breaks(self) -> None:
        self.breaks = dict.fromkeys(KINDS, False)
        self._broke = False  # set when the current advance stopped on a break
        self._paused_on: tuple[weakref.ref, dict[str, Any]] | None = None

    def paused_on(self) -> dict[str, Any] | None:
        """The body of the break the session is paused on, while it is still paused at that step of this run."""
        if self._paused_on is None or self.status != "paused":
            return None
        ref, body = self._paused_on
        return body if ref() is self.sim and body["step"] == self.sim.step_index else None

    def _cmd_breaks(self, cid: Any = None, origin: int | None = None, **on: bool | None) -> dict[str, Any]:
        self.breaks.update({k: bool(v) for k, v in on.items() if k in KINDS and v is not None})
        self._event(messages.BreaksEventBody(**self._now(), **self.breaks), cid, origin)
        return dict(self.breaks)

    def _advance_watching(self, n: int) -> None:
        """Advance ``n`` steps, or fewer: up to the end of the step of the first armed event."""
        sim = self.sim
        births, divergence = self.breaks["rule_birth"], self.breaks["divergence"]
        if self.mode == "seeking" or not (births or divergence):
            sim.advance(n)
            return
        stop = advance_to_event(sim, n, births, divergence)
        if stop is not None:
            self._pause_on(stop)

    def _break_on_replan(self) -> None:
        """After a change was applied: pause if a preview lane re-planned and the re-plan break is armed."""
        sim = self.sim
        decided = [j for j, lane in enumerate(sim.lanes) if lane.replans > self._replans_seen[j]]
        self._replans_seen = [lane.replans for lane in sim.lanes]
        if not self.breaks["replan"] or self.mode == "seeking" or not decided:
            return
        lanes = [j for j in decided if len(sim.lanes[j].plans) > self._plans_sent[j]]
        plans = [frames.plan_dict(sim.lanes[j].plans[-1], sim.traj) for j in lanes]
        kept = [_no_lag(sim.lanes[j], j) for j in decided if j not in lanes]
        self._pause({"on": "replan", "event_step": sim.step_index, "lanes": decided, "plans": plans, "kept": kept})

    def _pause_on(self, stop: Stop) -> None:
        sim = self.sim
        body: dict[str, Any] = {"on": stop.kind, "event_step": stop.step}
        body["lanes"] = sorted({b.lane for b in stop.births} | set(stop.diverged))
        body["births"] = [birth_report(sim, b) for b in stop.births]
        body["diverged"] = [divergence_report(sim, j) for j in stop.diverged]
        self._pause(body)

    def _pause(self, body: dict[str, Any]) -> None:
        """Pause the run here and tell every viewer why (the frame of this step first, then the event)."""
        self._broke = True
        self.mode, self.run_to_end = "paused", False
        self._emit_frame(time.perf_counter())
        msg = self._event(messages.BreakEventBody(**self._now(), **frames.clean(body)))
        self._paused_on = (weakref.ref(self.sim), msg)
