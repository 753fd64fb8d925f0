"""SessionScene.update sends what viser sends when every value is set through its public setters, every time.

Two scenes are driven through the same generated sequences (synthetic lanes that wander, diverge to inf and NaN,
change plans and trails, with layers, looks, scales, hidden lanes and lane counts changed on the way; then the
Fig. 8, Fig. 15 and Fig. 16 presets through a SceneFeed). One is the real scene; the other's update is the
reference below, which computes each node's value and assigns it with viser's public setters unconditionally, so
viser alone decides what is unchanged. At every checkpoint the two must have queued the same messages for their
viewers since the last one, and hold the same scene state (what a viewer that connects then receives), both
decoded from viser's own recordings (``get_scene_serializer``). The real scene skips setters and writes some
values through viser's private API (viser 1.1.1): this test fails if that sends other messages.
"""

from __future__ import annotations

import math
import random
import time
from typing import Any

import numpy as np
import pytest

from omr_core import get_preset
from omr_core.engine import Simulation
from server.scene.feed import SceneFeed
from server.scene.scene import (
    OMEGA_REF,
    SPIN_MAX,
    SPIN_SEND,
    TRAIL_POINTS,
    LaneStyle,
    LaneView,
    PlanView,
    SessionScene,
    _finite,
    _spin_wxyz,
    _trail_points,
    yaw_wxyz,
)
from tests.server.viser_wire import decode_recording

ROBOT = {"R": 0.05, "lx": 0.20, "ly": 0.15}
STYLES = [LaneStyle("A", "#ff0000"), LaneStyle("B", "#00aa00"), LaneStyle("C", "#0000ff", hidden=True)]


def reference_colour(omega: float) -> tuple[int, int, int]:
    """Tyre colour of a wheel speed, computed as the scene's contract says (8 steps each way, grey at rest)."""
    a = round(max(-1.0, min(1.0, omega / OMEGA_REF)) * 8) / 8
    grey = np.array([90.0, 90.0, 90.0])
    end = np.array([220.0, 40.0, 40.0]) if a >= 0 else np.array([40.0, 90.0, 230.0])
    c = grey + abs(a) * (end - grey)
    return int(c[0]), int(c[1]), int(c[2])


class ReferenceScene(SessionScene):
    """A SessionScene whose update assigns every node's value through viser's public setters, unconditionally."""

    def update(self, views: list[LaneView], wall_dt: float, trail: bool = True) -> None:
        """Every lane's robot, wheels, tyres, error vector, trail (when ``trail``) and plan."""
        z = self._robot["R"] * self.scale
        with self.server.atomic():
            for j, v in enumerate(views[: len(self._lanes)]):
                nodes, robot = self._lanes[j], self._lanes[j].body
                omega = [_finite(w) for w in v.omega]
                for i in range(4):
                    nodes.spin[i] = (nodes.spin[i] + wall_dt * SPIN_MAX * math.tanh(omega[i] / OMEGA_REF)) % (
                        2 * math.pi
                    )
                    moved = abs((nodes.spin[i] - nodes.shown[i] + math.pi) % (2 * math.pi) - math.pi)
                    if moved >= SPIN_SEND or self._first:
                        nodes.shown[i] = nodes.spin[i]
                x, y, th = _finite(v.X), _finite(v.Y), _finite(v.theta)
                ex, ey = _finite(v.Xref - v.X), _finite(v.Yref - v.Y)
                self._poses[j] = (x, y)
                robot.robot.position = (x, y, z)
                robot.robot.wxyz = yaw_wxyz(th)
                for i in range(4):
                    robot.wheels[i].wxyz = _spin_wxyz(nodes.shown[i])
                    robot.tyres[i].color = reference_colour(omega[i])
                g = self.error_gain
                nodes.error.points = np.array([[[x, y, z], [x + g * ex, y + g * ey, z]]], dtype=np.float32)
                if trail and len(v.trail):
                    nodes.trail.points = _trail_points(np.asarray(v.trail)[-TRAIL_POINTS:])
                self._reference_plan(nodes, v.plan)
            self._first = False

    def _reference_plan(self, nodes: Any, plan: PlanView | None) -> None:  # noqa: ANN401 - LaneNodes
        """The plan's nodes (a quadratic Bézier drawn as a cubic), or the plan hidden without one."""
        nodes.has_plan = plan is not None
        if plan is None:
            nodes.plan.visible = False
            return
        nodes.plan_key = (plan.p0, plan.p_vir, plan.p_ety, plan.mapping)
        p0, pv, pe = (np.array([*p, 0.003]) for p in (plan.p0, plan.p_vir, plan.p_ety))
        nodes.curve.points = np.stack([p0, pe])
        nodes.curve.control_points = np.stack([p0 + 2.0 / 3.0 * (pv - p0), pe + 2.0 / 3.0 * (pv - pe)])
        nodes.poly.points = np.array([[p0, pv], [pv, pe]], dtype=np.float32)
        nodes.mapping.position = (plan.mapping[0], plan.mapping[1], 0.003)
        nodes.plan.visible = self.layers["plan"]


class Tee:
    """Stands for the real and the reference scene: every call and assignment reaches both (the first answers)."""

    def __init__(self, *scenes: SessionScene) -> None:
        object.__setattr__(self, "scenes", scenes)
        object.__setattr__(self, "recorders", [s.server.get_scene_serializer() for s in scenes])
        object.__setattr__(self, "checked", 0)

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401 - any SessionScene attribute
        values = [getattr(s, name) for s in self.scenes]
        if not callable(values[0]):
            return values[0]
        return lambda *a, **k: [f(*a, **k) for f in values][0]

    def __setattr__(self, name: str, value: Any) -> None:  # noqa: ANN401 - any SessionScene attribute
        for s in self.scenes:
            setattr(s, name, value)

    def checkpoint(self) -> list[dict[str, Any]]:
        """Assert both scenes sent the same messages since the last checkpoint and hold the same state now."""
        sent = [decode_recording(r.serialize()) for r in self.recorders]
        _same(*sent, "messages sent")
        held = [decode_recording(s.server.get_scene_serializer().serialize()) for s in self.scenes]
        _same(*held, "scene state")
        object.__setattr__(self, "recorders", [s.server.get_scene_serializer() for s in self.scenes])
        object.__setattr__(self, "checked", self.checked + len(sent[0]))
        return sent[0]


def _same(got: list[dict[str, Any]], want: list[dict[str, Any]], what: str) -> None:
    """Fail with the first message that differs (the real scene's against the reference's)."""
    for k, (a, b) in enumerate(zip(got, want, strict=False)):
        assert a == b, f"{what}, message {k} of {len(want)}: {a} instead of {b}"
    assert len(got) == len(want), f"{what}: {len(got)} messages instead of {len(want)}"


@pytest.fixture
def tee():
    scenes = [SessionScene(ROBOT), ReferenceScene(ROBOT)]
    yield Tee(*scenes)
    for s in scenes:
        s.stop()


def _plan(rng: random.Random) -> PlanView:
    def point() -> tuple[float, float]:
        return rng.uniform(-1, 1), rng.uniform(-1, 1)

    return PlanView(point(), point(), point(), point())


def _views(rng: random.Random, step: int, lanes: list[list[float]], plans: list[PlanView | None]) -> list[LaneView]:
    """One update's views: lanes wander (lane 1 diverges to inf and NaN, then recovers), wheels spin."""
    views = []
    for j, pose in enumerate(lanes):
        r = rng.random()
        if r < 0.6:
            pose[:] = [pose[0] + rng.gauss(0, 0.01), pose[1] + rng.gauss(0, 0.01), pose[2] + rng.gauss(0, 0.05)]
        elif r < 0.85:  # a move about viser's tolerance (np.allclose: atol 1e-8, rtol 1e-5), else it stands still
            pose[rng.randrange(3)] += rng.choice((-1, 1)) * rng.choice((1e-9, 2e-8, 1e-6, 1e-5, 1e-4))
        x, y, th = pose
        if j == 1 and 120 <= step < 160:  # lane 1 diverges: its pose grows without bound, is inf, then NaN
            grow = 10.0 ** (step - 120)
            x, y, th = (
                (grow, -grow, grow)
                if step < 140
                else (math.inf, -math.inf, math.nan)
                if step < 150
                else (math.nan,) * 3
            )
        omega = tuple(rng.choice((0.0, rng.uniform(-80, 80), rng.uniform(-5, 5), math.nan)) for _ in range(4))
        n = rng.choice((0, 1, 7, TRAIL_POINTS, TRAIL_POINTS + 40))
        trail = np.column_stack([np.linspace(0, x if math.isfinite(x) else 0, n), np.full(n, y)])
        ref = (x + rng.gauss(0, 1e-3), y + rng.choice((0.0, rng.gauss(0, 1e-3))))
        views.append(LaneView(x, y, th, omega, *ref, trail, plans[j]))
    return views


def test_updates_send_what_every_public_setter_sends(tee):
    """Synthetic lanes over 400 updates, with every display option changed on the way: the same messages."""
    rng = random.Random(22)
    tee.set_reference(np.column_stack([np.cos(np.linspace(0, 6.3, 50)), np.sin(np.linspace(0, 6.3, 50))]))
    tee.set_lanes(ROBOT, STYLES)
    lanes = [[rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0] for _ in STYLES]
    plans: list[PlanView | None] = [None] * len(STYLES)
    kinds: set[str] = set()
    for step in range(400):
        for j in range(len(plans)):
            r = rng.random()
            plans[j] = None if r < 0.03 else _plan(rng) if r < 0.1 else plans[j]
        if step % 50 == 25:
            look = rng.choice(("solid", "translucent", "outline"))
            tee.set_display(look, rng.choice((1.0, 0.5, 0.2)), {k: rng.random() < 0.6 for k in tee.layers})
            tee.set_hidden(rng.randrange(3), rng.random() < 0.5)
            tee.error_gain = rng.choice((1.0, 100.0, 1000.0))
        if step == 300:
            tee.set_lanes(ROBOT, STYLES[:2])
            lanes, plans = lanes[:2], plans[:2]
        dt = rng.choice((0.0, 0.05, rng.uniform(0, 0.2)))
        tee.update(_views(rng, step, lanes, plans), dt, trail=step % 4 == 0)
        if step % 20 == 19:
            kinds |= {m["type"] for m in tee.checkpoint()}
    assert {"SetPositionMessage", "SetOrientationMessage", "SceneNodeUpdateMessage"} <= kinds
    assert tee.checked > 5000


@pytest.mark.parametrize("preset", ["fig8_figure_eight", "fig15_line_preview", "fig16_circle_preview"])
def test_presets_through_the_feed_send_what_every_public_setter_sends(tee, preset):
    """A preset's run through a SceneFeed (trails every fourth update, layers toggled): the same messages."""
    config = get_preset(preset)
    config = config.model_copy(update={"scenario": config.scenario.model_copy(update={"horizon": 12.0})})
    sim = Simulation(config)
    feed = SceneFeed(tee, rate=20.0)
    feed.rebuild(sim, [False] * len(sim.lanes))
    now, names = time.perf_counter(), set()
    for step in range(200):
        sim.advance(round(0.05 / sim.dt))
        now += 0.05
        if step % 60 == 30:
            feed.set_view(show_trail=step != 30, show_plan=step != 90, show_error=step != 150, robot="outline")
        feed.update(sim, now)
        if step % 25 == 24:
            names |= {m.get("name") for m in tee.checkpoint()}
    assert {"/lane0/robot", "/lane1/robot", "/lane0/trail", "/lane0/error"} <= names
    if "preview" in preset:
        assert any(str(n).endswith("/plan/curve") for n in names)
