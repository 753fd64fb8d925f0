"""The viser scene wrapper with fake poses (no engine): nodes, poses, wheel spin, plan, port freed."""

from __future__ import annotations

import math
import socket
import typing

import numpy as np
import pytest
from websockets.sync.client import connect

from server.scene import scene as scene_module
from server.scene.camera import fit_view
from server.scene.scene import (
    TRAIL_POINTS,
    LaneNodes,
    LaneStyle,
    LaneView,
    PlanView,
    RobotNodes,
    SessionScene,
    auto_scale,
    robot_reach,
    speed_colour,
    yaw_wxyz,
)
from tests.server.viser_wire import PROTOCOL, camera_message, collect

ROBOT = {"R": 0.05, "lx": 0.20, "ly": 0.15}


@pytest.fixture
def scene():
    s = SessionScene(ROBOT)
    s.set_reference(np.column_stack([np.cos(np.linspace(0, 6.3, 50)), np.sin(np.linspace(0, 6.3, 50))]))
    s.set_lanes(ROBOT, [LaneStyle("A", "#ff0000"), LaneStyle("B", "#00ff00", hidden=True)])
    yield s
    s.stop()


def view(x: float, y: float, th: float, omega=(10.0, -10.0, 0.0, 50.0), plan=None) -> LaneView:
    trail = np.column_stack([np.linspace(0, x, 20), np.linspace(0, y, 20)])
    return LaneView(x, y, th, omega, x + 0.001, y - 0.002, trail, plan)


def test_nodes_and_poses(scene):
    """Robot, wheels, trail, error vector and plan nodes exist and follow the given poses."""
    plan = PlanView((0.0, 0.0), (0.5, 0.5), (1.0, 0.0), (1.2, 0.1))
    scene.update([view(1.0, 2.0, 0.5, plan=plan), view(-1.0, 0.5, -1.0)], wall_dt=1 / 30)
    get = scene.server.scene.get_handle_by_name
    for name in (
        "/grid",
        "/reference",
        "/lane0/robot",
        "/lane0/robot/chassis",
        "/lane0/robot/heading",
        "/lane0/trail",
        "/lane0/error",
        "/lane0/plan/curve",
        "/lane0/plan/polygon",
        "/lane0/plan/mapping",
        *(f"/lane0/robot/wheel{i}/{part}" for i in range(1, 5) for part in ("tyre", "stripe")),
    ):
        assert get(name) is not None, name
    robot = get("/lane0/robot")
    assert np.allclose(robot.position, (1.0, 2.0, ROBOT["R"]))
    assert np.allclose(robot.wxyz, yaw_wxyz(0.5), atol=1e-6)
    assert np.allclose(get("/lane1/robot").position[:2], (-1.0, 0.5))
    assert get("/lane1").visible is False and get("/lane0").visible is True
    err = get("/lane0/error").points
    assert np.allclose(err[0, 1, :2] - err[0, 0, :2], (100 * 0.001, 100 * -0.002), atol=1e-5)
    assert get("/lane0/trail").points.shape == (TRAIL_POINTS, 3)
    assert get("/lane0/plan").visible is True
    assert np.allclose(get("/lane0/plan/mapping").position[:2], (1.2, 0.1))
    assert np.allclose(get("/lane0/plan/polygon").points[0, 1, :2], (0.5, 0.5))


def test_wheel_spin_is_rate_limited_and_coloured(scene):
    """Displayed spin steps stay far below aliasing (≤ 0.3 rad + one update); colour encodes the true speed."""
    handle = scene.server.scene.get_handle_by_name("/lane0/robot/wheel4")
    angles, before = [], np.array(handle.wxyz)
    for _ in range(30):  # one wall second at 30 Hz, wheel 4 at 500 rad/s
        scene.update([view(0, 0, 0, omega=(0, 0, 0, 500.0)), view(0, 0, 0)], wall_dt=1 / 30)
        after = np.array(handle.wxyz)
        angles.append(2 * math.acos(min(1.0, abs(float(np.dot(before, after))))))
        before = after
    steps = [a for a in angles if a > 1e-9]
    assert steps and max(steps) <= 0.3 + math.pi / 30 + 1e-6
    assert math.pi * 0.9 < sum(angles) <= math.pi + 1e-6  # about half a turn per second at full speed
    assert speed_colour(500.0)[0] > 200 and speed_colour(-500.0)[2] > 200
    assert scene.server.scene.get_handle_by_name("/lane0/robot/wheel4/tyre").color == speed_colour(500.0)


def test_error_gain_and_hide(scene):
    """The error magnification scales the vector; hiding a lane hides its root."""
    scene.error_gain = 1000.0
    scene.update([view(0, 0, 0), view(0, 0, 0)], wall_dt=0.03)
    err = scene.server.scene.get_handle_by_name("/lane0/error").points
    assert np.allclose(err[0, 1, :2], (1.0, -2.0), atol=1e-4)
    scene.set_hidden(0, True)
    assert scene.server.scene.get_handle_by_name("/lane0").visible is False


def test_wire_messages_reach_a_client(scene):
    """A fake viser browser receives the scene nodes and pose updates."""
    with connect(f"ws://127.0.0.1:{scene.port}", subprotocols=[PROTOCOL], max_size=None) as ws:
        ws.send(camera_message())
        msgs = collect(ws, 0.5)
        scene.update([view(0.3, 0.4, 0.1), view(0, 0, 0)], wall_dt=0.03)
        msgs += collect(ws, 0.5)
    names = {m.get("name") for m in msgs}
    assert {"/lane0/robot", "/lane0/robot/wheel1/tyre", "/reference", "/lane0/trail"} <= names
    assert any(
        m["type"] == "SetPositionMessage" and m.get("name") == "/lane0/robot" and abs(m["position"][0] - 0.3) < 1e-6
        for m in msgs
    )


def test_stop_frees_the_port():
    """Stopping the scene stops viser and frees its port."""
    s = SessionScene(ROBOT)
    port = s.port
    s.stop()
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", port))


def test_display_options_set_the_nodes(scene):
    """Robot look and display scale, and the four layers, reach the viser nodes (visible, scale, opacity)."""
    get = scene.server.scene.get_handle_by_name
    plan = PlanView((0.0, 0.0), (0.5, 0.5), (1.0, 0.0), (1.2, 0.1))
    scene.update([view(1.0, 2.0, 0.5, plan=plan), view(0, 0, 0)], wall_dt=0.03)
    scene.set_display("outline", 0.25, {"trail": False, "reference": False, "plan": True, "error": False})
    for j in (0, 1):
        chassis = get(f"/lane{j}/robot/chassis")
        assert np.allclose(chassis.dimensions, (0.25 * 0.33, 0.25 * 0.28, 0.25 * 0.05))  # sizes scaled by 0.25
        assert np.allclose(get(f"/lane{j}/robot/wheel1").position, (0.25 * 0.15, 0.25 * 0.20, 0.0))
        assert get(f"/lane{j}/robot/wheel1/tyre").radius == pytest.approx(0.25 * 0.05)
        assert get(f"/lane{j}/robot/chassis").visible is False and get(f"/lane{j}/robot/outline").visible is True
        assert all(get(f"/lane{j}/robot/wheel{i}").visible is False for i in range(1, 5))
        assert get(f"/lane{j}/trail").visible is False and get(f"/lane{j}/error").visible is False
    assert get("/reference").visible is False
    assert get("/lane0/plan").visible is True and get("/lane1/plan").visible is False  # lane 1 has no plan
    scene.update([view(1.0, 2.0, 0.5, plan=plan), view(0, 0, 0)], wall_dt=0.03)
    assert get("/lane0/robot").position[2] == pytest.approx(0.25 * ROBOT["R"])  # wheels stay on the ground
    scene.set_display("translucent", 1.0, {"plan": False, "reference": True})
    assert get("/lane0/robot/chassis").visible is True and get("/lane0/robot/chassis").opacity == pytest.approx(0.35)
    assert get("/lane0/robot/wheel1/tyre").opacity == pytest.approx(0.35)
    assert get("/lane0/plan").visible is False and get("/reference").visible is True
    scene.update([view(1.0, 2.0, 0.5, plan=PlanView((0, 0), (0.4, 0.6), (1, 0), (1, 0))), view(0, 0, 0)], 0.03)
    assert get("/lane0/plan").visible is False  # a new plan keeps the layer off
    scene.set_display("solid", 1.0, {"plan": True})
    assert get("/lane0/robot/outline").visible is False and get("/lane0/robot/chassis").opacity == pytest.approx(0.9)
    assert get("/lane0/plan").visible is True


def test_auto_scale_keeps_the_robot_small_beside_the_path():
    """auto_scale = clip(0.15·feature / robot length, 0.08, 1): the feature is the path's extent or twice
    the start's gap to it (the entry a plan draws), the robot length 2·max(lx, ly) + 2R = 0.5 m here."""
    s = np.linspace(0, 2 * np.pi, 400)
    eight = np.column_stack([0.1 * np.sin(2 * s), 0.2 * np.sin(s)])  # eq. (28): 0.2 m × 0.4 m
    assert auto_scale(eight, (0.0, 0.0), ROBOT) == pytest.approx(0.15 * 0.4 / 0.5, rel=1e-3)
    line = np.column_stack([np.linspace(0, 10, 400), np.full(400, 2.0)])
    assert auto_scale(line, (1.0, 1.5), ROBOT) == pytest.approx(0.15 * 1.0 / 0.5, rel=1e-3)
    big = np.column_stack([np.linspace(0, 50, 400), np.zeros(400)])
    assert auto_scale(big, (0.0, 0.0), ROBOT) == 1.0
    assert auto_scale(eight * 0.01, (0.0, 0.0), ROBOT) == 0.08


def _ndc(pos: np.ndarray, look: np.ndarray, fov: float, aspect: float, p: np.ndarray) -> np.ndarray:
    """Normalised image coordinates of world point ``p`` for a pinhole camera (up = +z)."""
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    d = p - pos
    t = math.tan(fov / 2)
    return np.array([d @ right / (d @ fwd) / (t * aspect), d @ up / (d @ fwd) / t])


@pytest.mark.parametrize("top", [False, True])
@pytest.mark.parametrize(("box", "aspect"), [(((0, 1.75), (10, 2.25)), 2.4), (((-0.1, -0.2), (0.1, 0.2)), 1.6)])
def test_fit_view_frames_the_box(box, aspect, top):
    """Every corner of the box lands inside the image, and the box fills most of one image axis."""
    box = np.array(box, dtype=float)
    fov = math.radians(50)
    pos, look = fit_view(box, aspect, fov, top=top)
    corners = [np.array([x, y, 0.0]) for x in box[:, 0] for y in box[:, 1]]
    ndc = np.array([_ndc(pos, look, fov, aspect, c) for c in corners])
    assert np.all(np.abs(ndc) < 1.0)
    assert np.max(np.abs(ndc)) > 0.6
    assert np.allclose(look[:2], box.mean(axis=0))


def test_fit_view_frames_what_stands_on_the_box():
    """Raised by ``height``, the box's corners at that height land inside the image too (a far robot's top)."""
    box, fov, aspect = np.array([[0.0, 0.0], [0.4, 0.2]]), math.radians(75), 3.3
    pos, look = fit_view(box, aspect, fov, height=0.1)
    corners = [np.array([x, y, z]) for x in box[:, 0] for y in box[:, 1] for z in (0.0, 0.1)]
    ndc = np.array([_ndc(pos, look, fov, aspect, c) for c in corners])
    assert np.all(np.abs(ndc) < 1.0)
    flat, _ = fit_view(box, aspect, fov)
    assert np.linalg.norm(flat - look) < np.linalg.norm(pos - look)  # the raised corners needed a step back


def test_the_plan_view_frames_each_robots_whole_footprint(scene):
    """A plan close-up's box holds every shown robot's footprint at any heading (centre ± its reach), not just
    its centre: a robot at the box's edge stays whole in the image."""
    plan = PlanView((0.0, 0.0), (0.5, 0.5), (1.0, 0.0), (1.2, 0.1))
    scene.update([view(0.0, 0.0, 0.3, plan=plan), view(-1.0, 0.5, -1.0)], wall_dt=1 / 30)
    reach, height = robot_reach(ROBOT, scene.scale)
    k = scene.scale
    assert reach >= math.hypot(ROBOT["ly"] + ROBOT["R"], ROBOT["lx"]) * k and height >= 2 * ROBOT["R"] * k
    box = scene.view_box("plan")
    assert np.allclose(box, [[-reach, -reach], [1.2, 0.5]])  # lane 1 is hidden; plan and mapping reach (1.2, 0.5)
    pos, look = scene.framed("plan", 2.0, 1.0)
    assert np.allclose(look[:2], box.mean(axis=0))


def test_camera_views_reach_a_client(scene):
    """A fake viser browser gets the fit camera when it connects, then top-down and follow views."""
    from server.scene.camera import follow_view

    scene.update([view(0.3, 0.4, 0.1), view(0, 0, 0)], wall_dt=0.03)
    with connect(f"ws://127.0.0.1:{scene.port}", subprotocols=[PROTOCOL], max_size=None) as ws:
        ws.send(camera_message())

        def cameras(msgs: list[dict]) -> tuple[list, list]:
            pos = [m["position"] for m in msgs if m["type"] == "SetCameraPositionMessage"]
            look = [m["look_at"] for m in msgs if m["type"] == "SetCameraLookAtMessage"]
            return pos, look

        pos, look = cameras(collect(ws, 0.6))
        box = scene.view_box("fit")
        assert look and np.allclose(look[-1][:2], box.mean(axis=0), atol=1e-6)  # the first view: fit
        scene.set_camera("top")
        pos, look = cameras(collect(ws, 0.5))
        assert pos[-1][2] > 1.0 and np.hypot(pos[-1][0] - look[-1][0], pos[-1][1] - look[-1][1]) < 0.01
        scene.set_camera("follow", 0)
        scene.update([view(0.8, -0.2, 0.1), view(0, 0, 0)], wall_dt=0.03)
        pos, look = cameras(collect(ws, 0.5))
        want_pos, want_look = follow_view(0.8, -0.2, scene.scale)
        assert np.allclose(look[-1], want_look, atol=1e-6) and np.allclose(pos[-1], want_pos, atol=1e-6)
        scene.set_camera("free")
        scene.update([view(1.5, 1.0, 0.1), view(0, 0, 0)], wall_dt=0.03)
        assert cameras(collect(ws, 0.4)) == ([], [])


def _hinted(value, hint) -> bool:
    """Whether ``value`` is of the annotation ``hint`` (a class, ``list[C]`` or a tuple/union type: not checked)."""
    if typing.get_origin(hint) is list:
        (item,) = typing.get_args(hint)
        return isinstance(value, list) and all(_hinted(v, item) for v in value)
    return not isinstance(hint, type) or isinstance(value, hint)


def test_lane_nodes_are_typed_viser_handles(scene):
    """Each lane's nodes are named attributes of viser's handle types (no dict of objects), and the handles are
    the scene's nodes of the documented names, also after the robots are rebuilt at a new display scale."""
    import viser

    names = {**vars(scene_module), **{n: getattr(viser, n) for n in dir(viser) if n.endswith("Handle")}}
    get = scene.server.scene.get_handle_by_name
    for rescale in (False, True):
        if rescale:
            scene.set_display("solid", 0.5, {})
        for j, nodes in enumerate(scene._lanes):
            assert isinstance(nodes, LaneNodes) and isinstance(nodes.body, RobotNodes)
            for obj in (nodes, nodes.body):
                for name, hint in typing.get_type_hints(type(obj), names).items():
                    assert _hinted(getattr(obj, name), hint), (j, name, hint, type(getattr(obj, name)))
            p = f"/lane{j}"
            assert nodes.root is get(p) and nodes.trail is get(f"{p}/trail") and nodes.curve is get(f"{p}/plan/curve")
            assert nodes.body.robot is get(f"{p}/robot") and nodes.body.chassis is get(f"{p}/robot/chassis")
            assert nodes.body.tyres == [get(f"{p}/robot/wheel{i}/tyre") for i in range(1, 5)]


def test_scene_renders_without_shadow_maps_environment_map_or_logo(scene):
    """What a browser draws per frame stays small (issue 23): the default lights cast no shadows (viser's three
    cascaded 1024² shadow maps were 50 times the scene card's pixels) and no environment map is prefiltered;
    and no viser logo sits in the canvas's corner (over the robots of a plan close-up)."""
    with connect(f"ws://127.0.0.1:{scene.port}", subprotocols=[PROTOCOL], max_size=None) as ws:
        ws.send(camera_message())
        msgs = collect(ws, 0.5)
    lights = [m for m in msgs if m["type"] == "EnableLightsMessage"]
    env = [m for m in msgs if m["type"] == "EnvironmentMapMessage"]
    theme = [m for m in msgs if m["type"] == "ThemeConfigurationMessage"]
    assert lights and lights[-1]["enabled"] and not lights[-1]["cast_shadow"]
    assert env and env[-1]["hdri_data"] is None
    assert theme and not theme[-1]["show_logo"] and not theme[-1]["show_share_button"]
