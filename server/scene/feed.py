"""Feeding a session's simulation into its viser scene (≤ ``scene_rate`` Hz, from the worker thread)."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from omr_core.engine import Simulation
from omr_core.trajectories import path_span, sample

from .scene import LAYERS, TRAIL_POINTS, LaneStyle, LaneView, PlanView, SessionScene

REF_POINTS = 2000
TRAIL_EVERY = 4  # trail points are re-sent every fourth scene update (5 Hz at the default 20 Hz)


class SceneFeed:
    """Reads the simulation, hands plain :class:`LaneView` objects to the scene."""

    def __init__(self, scene: SessionScene | None, rate: float) -> None:
        self.scene = scene
        self.error_gain = 100.0
        self.trail_seconds = 20.0
        self.options: dict[str, Any] = {
            "camera": "fit",
            "follow_lane": 0,
            "robot": "translucent",
            "robot_scale": "auto",
            **{f"show_{k}": True for k in LAYERS},
        }
        self._auto = 1.0  # the scale 'auto' resolves to for the current reference and start pose
        self._last = 0.0
        self._last_wall = time.perf_counter()
        self._count = 0
        self.rate = rate  # at most this many updates per second (Settings.scene_rate)
        self._columns: list[list[int]] = []  # per lane: recorder columns of X, Y, Xref, Yref

    @property
    def port(self) -> int | None:
        """The viser server's port, if any."""
        return None if self.scene is None else self.scene.port

    def view(self) -> dict[str, Any]:
        """Current display options (the fields of ``ViewPublic``)."""
        return {
            "error_gain": self.error_gain,
            "trail_seconds": self.trail_seconds,
            **self.options,
            "robot_scale_shown": self.shown_scale,
        }

    @property
    def shown_scale(self) -> float:
        """The robot's display scale ('auto' resolved)."""
        s = self.options["robot_scale"]
        return self._auto if s == "auto" else float(s)

    def set_view(
        self, error_gain: float | None = None, trail_seconds: float | None = None, **options: Any
    ) -> dict[str, Any]:
        """Change display options (``None``: keep); the keys of ``options`` are ``ViewPatch`` fields."""
        if error_gain is not None:
            self.error_gain = float(error_gain)
            if self.scene is not None:
                self.scene.error_gain = self.error_gain
        if trail_seconds is not None:
            self.trail_seconds = float(trail_seconds)
        self.options.update({k: v for k, v in options.items() if v is not None and k in self.options})
        camera = options.get("camera") is not None or options.get("follow_lane") is not None
        self._apply(camera=camera)
        return self.view()

    def _apply(self, camera: bool) -> None:
        """Hand the options to the scene (and, if ``camera``, re-aim every viewer)."""
        if self.scene is None:
            return
        o = self.options
        self.scene.set_display(o["robot"], self.shown_scale, {k: o[f"show_{k}"] for k in LAYERS})
        if camera:
            self.scene.set_camera(o["camera"], o["follow_lane"])

    def due(self, now: float) -> bool:
        """Whether an update is due at ``now`` (perf_counter seconds)."""
        return self.scene is not None and now - self._last >= 0.95 / self.rate and self.scene.has_clients

    def rebuild(self, sim: Simulation, hidden: list[bool]) -> None:
        """Rebuild lanes (``hidden[j]``: lane j is hidden) and the reference after a reset or a lane change."""
        if self.scene is None:
            return
        at = sim.signal_columns()
        self._columns = [[at[f"L{j}.{name}"] for name in ("X", "Y", "Xref", "Yref")] for j in range(len(sim.lanes))]
        r = sim.config.scenario.robot
        styles = [LaneStyle(lane.config.name, lane.config.colour, hidden[j]) for j, lane in enumerate(sim.lanes)]
        self.scene.set_lanes({"R": r.R, "lx": r.lx, "ly": r.ly}, styles)
        self.scene.error_gain = self.error_gain
        self.reference(sim)
        pose = sim.config.scenario.initial_pose
        self._auto = self.scene.auto_scale((pose.X, pose.Y))
        self.update(sim, time.perf_counter(), trail=True)
        self._apply(camera=True)

    def reference(self, sim: Simulation) -> None:
        """Redraw the reference path Pd over one period (open curves: over the horizon, ≤ 60 s)."""
        if self.scene is None:
            return
        T = path_span(sim.traj, sim.config.scenario.horizon)
        x, y, _, _ = sample(sim.traj, np.linspace(0.0, T, REF_POINTS))
        self.scene.set_reference(np.column_stack([x, y]))

    def update(self, sim: Simulation, now: float, trail: bool | None = None) -> None:
        """Push the current poses, wheel speeds, errors, trails and plans."""
        if self.scene is None:
            return
        self._count += 1
        if trail is None:
            trail = self._count % TRAIL_EVERY == 0
        rows = sim.recorder.rows
        rate = sim.config.scenario.record_rate
        k = max(2, int(self.trail_seconds * rate)) if self.trail_seconds > 0 else 1
        recent = rows[-k:]
        recent = recent[::-1][:: max(1, math.ceil(len(recent) / TRAIL_POINTS))][::-1]  # newest kept
        views = []
        for j, lane in enumerate(sim.lanes):
            x, y, theta, *omega = lane.state[:7].tolist()  # Python floats in one call
            ix, iy, ixr, iyr = self._columns[j]
            tr = np.zeros((len(recent) if trail else 0, 2))
            tr[:, 0], tr[:, 1] = recent[: len(tr), ix], recent[: len(tr), iy]  # no fancy index: keeps the GIL
            xref, yref = (recent[-1].item(ixr), recent[-1].item(iyr)) if len(recent) else (x, y)
            views.append(LaneView(x, y, theta, tuple(omega), xref, yref, tr, self._plan(sim, lane)))
        wall_dt = min(now - self._last_wall, 0.2)
        self._last_wall = self._last = now
        self.scene.update(views, wall_dt, trail=trail)

    @staticmethod
    def _plan(sim: Any, lane: Any) -> PlanView | None:
        if not lane.plan[0] or not lane.plans:
            return None
        p = lane.plans[-1]
        mx, my, _, _ = sample(sim.traj, np.array([p.t_map], dtype=np.float64))
        return PlanView(tuple(p.p0), tuple(p.p_vir), tuple(p.p_ety), (float(mx[0]), float(my[0])))

    def set_hidden(self, lane: int, hidden: bool) -> None:
        """Hide or show a lane."""
        if self.scene is not None:
            self.scene.set_hidden(lane, hidden)

    def stop(self) -> None:
        """Stop the viser server."""
        if self.scene is not None:
            self.scene.stop()
