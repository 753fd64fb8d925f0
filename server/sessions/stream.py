"""What a session sends: frames, events, plans, rules, and the hello/resync snapshots (worker side).

Mixed into :class:`server.sessions.session.Session`. Everything here runs in the session's worker thread, reads
the simulation, serialises once, and posts the text to the session's hub on the event loop, so messages
reach clients in the order the worker produced them (a snapshot's history meets the next frame exactly).
"""

from __future__ import annotations

import math
import random
import time
from collections import deque
from typing import Any

from omr_core.engine import RESTART

from ..api import messages
from . import frames
from .hub import Client

PL_ACTIVE = 0  # preview.PL_ACTIVE: the lane's plan array is in use
METRICS_PERIOD = 0.2  # live metrics are recomputed at most 5 times per second [s]


class StreamMixin:
    """Worker-side message production of a session (see :class:`server.sessions.session.Session`)."""

    def _reset_stream(self) -> None:
        sim = self.sim
        self._sample_seq = sim.recorder.appended
        self._frame_seq = 0
        self._applied: list[dict[str, Any]] = []
        self._last_frame = 0.0
        self._last_rules = 0.0
        self._rules_sent = [None] * len(sim.lanes)
        self._plans_sent = [len(lane.plans) for lane in sim.lanes]
        self._replans_seen = [lane.replans for lane in sim.lanes]
        self._plan_active = [bool(lane.plan[PL_ACTIVE]) for lane in sim.lanes]
        self._statuses = [lane.status for lane in sim.lanes]
        self._stability = [frames.clean(sim.stability(j)) for j in range(len(sim.lanes))]
        self._margin_sent = [0] * len(sim.lanes)
        self._layout = frames.Layout(sim)
        self._metrics: list[dict[str, Any]] = []
        self._last_metrics = 0.0
        self._anchor_wall, self._anchor_step = time.perf_counter(), sim.step_index
        self._next_tick = 0.0
        self._phase = random.random()  # where in each frame period this session ticks (see Session._tick_slot)
        self._rte_chunk = 20_000
        self._rtf_hist: deque[tuple[float, float]] = deque(maxlen=64)

    def _anchor(self) -> None:
        self._anchor_wall, self._anchor_step = time.perf_counter(), self.sim.step_index

    def _post(self, fn: Any, *args: Any) -> None:
        """Run ``fn(*args)`` on the event loop, after everything posted before (see :class:`hub.Outbox`)."""
        self.outbox.post(fn, *args)

    def _broadcast(self, msg: dict[str, Any] | dict[int, str]) -> None:
        self._post(self.hub.broadcast, msg if _is_texts(msg) else frames.dumps(msg))

    def _now(self) -> dict[str, Any]:
        """``step`` and ``t`` of an event happening at the current step."""
        return {"step": self.sim.step_index, "t": self.sim.step_index * self.sim.dt}

    def _event(
        self, body: messages.EventBodyModel, cid: Any = None, origin: int | None = None, silent: bool = False
    ) -> dict[str, Any]:
        """Send an event (a model of :mod:`server.api.messages`) to every client; returns it as ``EventPublic``."""
        self._event_id += 1
        msg = {"type": "event", "v": 1, "id": self._event_id, "cid": None, **body.model_dump()}
        if not silent:
            text_origin = frames.dumps({**msg, "cid": cid}) if cid is not None else None
            self._post(self.hub.event, frames.dumps(msg), origin, text_origin)
        return {k: v for k, v in msg.items() if k not in ("type", "v", "cid")}

    def _emit_statuses(self) -> None:
        for j, lane in enumerate(self.sim.lanes):
            if lane.status != self._statuses[j] and lane.status in ("diverged", "finished", "rule capacity reached"):
                self._event(
                    messages.StatusEventBody(**self._now(), lane=j, status=lane.status, reason=lane.reason or None)
                )
            self._statuses[j] = lane.status

    def _emit_frame(self, now: float) -> None:
        sim = self.sim
        if not self.hub.clients:  # nobody is watching: skip the work, keep the stream position
            self._sample_seq, self._applied, self._last_frame = sim.recorder.appended, [], now
            self._margin_sent = [lane.margin.n for lane in sim.lanes]
            return
        rows, nxt = sim.recorder.since(self._sample_seq)
        first = nxt - len(rows)
        self._sample_seq = nxt
        self._frame_seq += 1
        self._rtf_hist.append((now, sim.time))
        t_old, s_old = self._rtf_hist[0]
        rtf = (sim.time - s_old) / (now - t_old) if now - t_old > 0.2 else self.speed
        if now - self._last_metrics >= METRICS_PERIOD or not self._metrics:
            self._metrics = [frames.clean(sim.metrics(j)) for j in range(len(sim.lanes))]
            self._last_metrics = now
        lanes = []
        for j, lane in enumerate(sim.lanes):
            status = "paused" if lane.status == "running" and self.mode != "running" else lane.status
            lanes.append(
                {
                    "index": j,
                    "status": status,
                    "reason": lane.reason or None,
                    "diverged_at": lane.diverged_at,
                    "metrics": self._metrics[j],
                    "access": sim.last_access(j),  # plain floats and ints; the encoder nulls a non-finite ω
                    "n_rules": lane.rules["n_rules"].tolist(),
                    "stability": self._stability[j],
                    "margin": self._margin_frame(j),
                }
            )
        base = {
            "type": "frame",
            "seq": self._frame_seq,
            "wall": time.time(),
            "step": sim.step_index,
            "t": sim.time,
            "status": self.status,
            "speed": self.speed,
            "rtf": rtf if math.isfinite(rtf) else None,
            "lanes": lanes,
            "applied": self._applied,
        }
        texts = {}
        for d in self.hub.decimations:
            texts[d] = frames.frame_text(base, self._layout, rows, frames.decimation_mask(first, len(rows), d))
        self._applied = []
        self._last_frame = now
        self._broadcast(texts)

    def _margin_frame(self, j: int) -> dict[str, Any]:
        """A lane's margin checks since the previous frame, the level of the latest one, and its summary."""
        series = self.sim.lanes[j].margin
        new = series.since(self._margin_sent[j])
        self._margin_sent[j] = series.n
        return frames.margin_dict(series, new)

    def _emit_plans(self) -> None:
        for j, lane in enumerate(self.sim.lanes):
            active = bool(lane.plan[PL_ACTIVE])
            if len(lane.plans) > self._plans_sent[j]:
                for plan in lane.plans[self._plans_sent[j] :]:
                    self._broadcast(
                        {
                            "type": "plan",
                            "lane": j,
                            "step": self.sim.step_index,
                            "plan": frames.plan_dict(plan, self.sim.traj),
                        }
                    )
                self._plans_sent[j] = len(lane.plans)
            elif self._plan_active[j] and not active:
                self._broadcast({"type": "plan", "lane": j, "step": self.sim.step_index, "plan": None})
            self._plan_active[j] = active

    def _reference_body(self) -> dict[str, Any]:
        return frames.reference_path(self.sim.traj, self.sim.config.scenario.horizon)

    def _emit_reference(self) -> None:
        """Send the reference path (after a live change of the trajectory; a hello or resync carries it too)."""
        self._broadcast({"type": "reference", **self._reference_body()})

    def _emit_rules(self, force: bool = False) -> None:
        if not self.hub.clients:
            return
        for j, lane in enumerate(self.sim.lanes):
            n = tuple(int(x) for x in lane.rules["n_rules"])
            if sum(n) == 0 and self._rules_sent[j] is None and not force:
                continue
            key = (n, self.sim.step_index)
            if key == self._rules_sent[j] and not force:
                continue
            full = self._rules_sent[j] is None or self._rules_sent[j][0] != n or force
            self._broadcast(frames.rules_message(j, self.sim.step_index, self.sim.rule_bases(j), full))
            self._rules_sent[j] = key

    # --- snapshots for hello / resync ----------------------------------------------------------------

    def _snapshot(self, client: Client, kind: str, reason: str | None = None) -> str:
        sim = self.sim
        cols = sim.samples()
        msg: dict[str, Any] = {
            "type": kind,
            "session": self.public(),
            "step": sim.step_index,
            "t": sim.time,
            "status": self.status,
            "events": sorted(
                [*(self._event_body(e).model_dump() for e in sim.events), *self._disturbance_events()],
                key=lambda e: e["step"],
            ),
            "plans": [[frames.plan_dict(p, sim.traj) for p in lane.plans] for lane in sim.lanes],
            "reference": self._reference_body(),
            "rules": [frames.rules_message(j, sim.step_index, sim.rule_bases(j), True) for j in range(len(sim.lanes))],
            "history": frames.history(cols, sim.time, client.window, self._history_rows(client, len(cols))),
            "margins": [frames.margin_history(lane.margin, sim.time, client.window) for lane in sim.lanes],
            "stability": self._stability,
            "view": self.feed.view(),
            # the run's metrics so far: a finished run opened sends no frames, and the table needs them
            "metrics": [frames.clean(sim.metrics(j)) for j in range(len(sim.lanes))],
        }
        if kind == "hello":
            msg.update(schema_version=1, role=client.role, columns=list(cols))
        else:
            msg["reason"] = reason
        return frames.dumps(msg)

    def _history_rows(self, client: Client, columns: int) -> int:
        """The client's history rows, within ``max_history_values`` (lanes added since it subscribed count)."""
        return max(10, min(client.max_points, self.settings.max_history_values // columns))

    def _event_body(self, e: Any) -> messages.SetEventBody | messages.RestartEventBody:
        """A recorded event of the engine as a ``set`` (or ``restart``) event."""
        lane = None if e.scope == "scenario" else int(e.scope)
        where = {
            "step": e.step,
            "t": e.step * self.sim.dt,
            "scope": "scenario" if lane is None else "lane",
            "lane": lane,
            "resets": False,
        }
        if e.kind == RESTART:
            return messages.RestartEventBody(**where)
        old, new = frames.clean(e.old), frames.clean(e.new)
        return messages.SetEventBody(**where, path=e.path, old=old, new=new, drag=True if e.drag else None)

    def _request_resync(self, client: Client) -> None:
        self.submit("resync", client=client)

    def _flush_frame(self) -> None:
        """Send pending samples to everyone else, so that a snapshot's history meets the next frame."""
        if self.sim.recorder.appended > self._sample_seq or self._applied:
            self._emit_frame(time.perf_counter())

    def _cmd_resync(self, client: Client, reason: str = "slow_client") -> None:
        self._flush_frame()
        self._post(self.hub.deliver, client.id, self._snapshot(client, "resync", reason), True)

    def _cmd_join(self, client: Client) -> None:
        self._flush_frame()
        self._post(self.hub.add, client, self._snapshot(client, "hello"))

    def _hello_all(self) -> None:
        self._flush_frame()
        for client in list(self.hub.clients.values()):
            self._post(self.hub.deliver, client.id, self._snapshot(client, "hello"))

    def _resync_all(self, reason: str) -> None:
        self._flush_frame()
        for client in list(self.hub.clients.values()):
            self._post(self.hub.deliver, client.id, self._snapshot(client, "resync", reason), True)


def _is_texts(msg: Any) -> bool:
    return isinstance(msg, dict) and bool(msg) and all(isinstance(k, int) for k in msg)
