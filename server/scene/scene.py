"""The 3D scene of one session: a viser server on 127.0.0.1 with an OS-chosen port (design.md §5).

The scene has no viser GUI controls; every control lives in the page, except one gesture: an editor's drag
from a robot kicks it (:mod:`server.scene.kick`, through :attr:`SessionScene.kick_sink`). The session's worker
thread builds a :class:`LaneView` per lane from the simulation (numbers only, no viser types) and calls
:meth:`SessionScene.update` at most ``scene_rate`` times per second; each update is one ``server.atomic()``
block that reuses node names, so viser's buffer stays bounded.

Node names (``{j}`` the lane index):

======================================  ======================================================
``/grid``                               ground grid (xy plane) around the reference (:func:`grid_for`)
``/reference``                          reference path Pd, line segments over one period
``/lane{j}``                            lane root (hidden lanes: ``visible = False``)
``/lane{j}/robot``                      robot frame: position (X, Y, R), yaw θ
``/lane{j}/robot/chassis``              chassis box in the lane colour
``/lane{j}/robot/outline``              footprint outline and heading stroke (screen-thin lines)
``/lane{j}/robot/heading``              heading marker at the front (+x body)
``/lane{j}/robot/wheel{i}``             wheel frame i = 1..4 (FL, FR, RR, RL), spun at a display rate
``/lane{j}/robot/wheel{i}/tyre``        tyre cylinder, coloured by speed (blue −, grey 0, red +)
``/lane{j}/robot/wheel{i}/stripe``      roller stripe that shows the (display-rate) spin
``/lane{j}/trail``                      trail of the last ``trail_seconds`` (fixed point count)
``/lane{j}/error``                      error vector robot → robot + gain·(P_ref − P)
``/lane{j}/plan/curve``                 re-planned quadratic Bezier (as a cubic), preview lanes
``/lane{j}/plan/polygon``               its control polygon: start, virtual point, entry point
``/lane{j}/plan/mapping``               the mapping point Pd(t_map)
======================================  ======================================================

Display options (:meth:`SessionScene.set_display`): the robot frame's ``scale`` is the display scale
(``auto``: :func:`auto_scale`), the body is solid, translucent (``TRANSLUCENT`` opacity, outline on) or an
outline only (chassis and wheels hidden); the layers trail, reference, plan and error toggle those nodes'
``visible``. Camera views (:meth:`SessionScene.set_camera`, geometry in :mod:`server.scene.camera`) are set
on every viser client, including the proxy's shared relay connection, whose batches reach every attached
viewer (docs/protocol.md §6); a viewer that connects later gets the current view when viser registers it.
Viser's initial camera is never set: its client resets the camera to the initial one once, in a React effect
after the replay, which can land after the server's aim and undo it.

Wheel spin is shown without aliasing: the stripe turns at ``SPIN_MAX·tanh(ω/OMEGA_REF)`` rad per wall
second (at most half a turn per second, in steps of ``SPIN_SEND`` = 0.3 rad, far below the Nyquist limit
of π rad per message), and the tyre colour gives the true speed (saturating at ``OMEGA_REF`` rad/s).
"""

from __future__ import annotations

import atexit
import contextlib
import io
import math
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from omr_core.disturbances import Kick

from ..refs import weak_callback
from .camera import bounds, fit_view, follow_view
from .kick import LANE_ONLY, drag_kick

if TYPE_CHECKING:  # viser is imported when a scene starts (it is slow to import)
    from viser import (
        BoxHandle,
        CylinderHandle,
        FrameHandle,
        IcosphereHandle,
        LineSegmentsHandle,
        PointCloudHandle,
        SceneNodeHandle,
        SplineCubicBezierHandle,
    )

TRAIL_POINTS = 166  # 498 numbers: numpy (ours and viser's) keeps the GIL below 500 (a hand-off per operation above)
REF_SEGMENTS = 400
SPIN_MAX = math.pi  # display spin rate at full speed [rad/s of wall time]
OMEGA_REF = 40.0  # wheel speed shown at full colour [rad/s]
CHASSIS_Z = 0.05
CHASSIS_LONG = 1.1  # chassis half length / ly
CHASSIS_WIDE = 0.7  # chassis half width / lx
NOSE = 1.5  # the outline's heading stroke / the chassis half length
TYRE_WIDTH = 0.6  # tyre width / R
HEADING_Z = 0.012  # heading marker's thickness at scale 1 [m]
SPIN_SEND = 0.3  # a stripe's new angle is sent once it moved this far [rad] (≤ 10 Hz at full spin)
COLOUR_LEVELS = 8  # tyre colour steps per direction (a colour message only when the step changes)
TRANSLUCENT = 0.35  # body opacity of the translucent robot
SOLID = 0.9  # body opacity of the solid robot
AUTO_SHARE = 0.15  # auto scale: the robot spans this share of the path's smallest feature
AUTO_MIN = 0.08  # smallest auto scale
LAYERS = ("trail", "reference", "plan", "error")
RESHAPE = 0.01  # a viewer whose canvas aspect changes by more than this (relative) is re-framed


@dataclass
class PlanView:
    """A lane's current preview plan in world coordinates [m]."""

    p0: tuple[float, float]
    p_vir: tuple[float, float]
    p_ety: tuple[float, float]
    mapping: tuple[float, float]


@dataclass
class LaneView:
    """What the scene shows of one lane at one instant (plain numbers)."""

    X: float
    Y: float
    theta: float
    omega: tuple[float, float, float, float]
    Xref: float
    Yref: float
    trail: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    plan: PlanView | None = None


@dataclass
class LaneStyle:
    """Static appearance of a lane."""

    name: str
    colour: str
    hidden: bool = False


RGB = tuple[int, int, int]


@dataclass
class RobotNodes:
    """The viser handles of one lane's robot, rebuilt when the display scale changes (``/lane{j}/robot``)."""

    robot: FrameHandle
    chassis: BoxHandle
    outline: LineSegmentsHandle
    wheels: list[FrameHandle]  # wheel frames 1..4 (FL, FR, RR, RL), spun
    tyres: list[CylinderHandle]  # their tyres, coloured by speed


@dataclass
class LaneNodes:
    """The viser handles of one lane (``/lane{j}``) and what was last sent to them."""

    root: FrameHandle
    body: RobotNodes
    rgb: RGB
    trail: PointCloudHandle
    error: LineSegmentsHandle
    plan: FrameHandle
    curve: SplineCubicBezierHandle
    poly: LineSegmentsHandle
    mapping: IcosphereHandle
    has_plan: bool = False
    plan_key: tuple[tuple[float, float], ...] | None = None  # the plan last drawn
    colours: list[RGB] = field(default_factory=lambda: [speed_colour(0.0)] * 4)  # tyre colours last sent
    spin: list[float] = field(default_factory=lambda: [0.0] * 4)  # display spin angle of each wheel [rad]
    shown: list[float] = field(default_factory=lambda: [0.0] * 4)  # the angle last sent


def _rgb(colour: str) -> tuple[int, int, int]:
    c = colour.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def _finite(a: float) -> float:
    """``a``, or 0 when it is not finite (a diverged lane's pose)."""
    return a if math.isfinite(a) else 0.0


def yaw_wxyz(theta: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``theta`` about +z."""
    return (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))


def _spin_wxyz(phi: float) -> tuple[float, float, float, float]:
    """Quaternion of a rotation by ``phi`` about the wheel axle (+y)."""
    return (math.cos(phi / 2), 0.0, math.sin(phi / 2), 0.0)


def _trail_points(trail: np.ndarray) -> np.ndarray:
    """A trail's (x, y) rows as ``TRAIL_POINTS`` points just above the ground, padded with its oldest point."""
    pts = np.empty((TRAIL_POINTS, 3), np.float32)
    pad = TRAIL_POINTS - len(trail)
    pts[pad:, :2] = trail
    pts[:pad, :2] = trail[0]
    pts[:, 2] = 0.004
    return pts if np.isfinite(pts).all() else np.nan_to_num(pts, copy=False)


def _level_colour(a: float) -> RGB:
    """The colour at ``a`` ∈ [−1, 1] of the way from grey to blue (a < 0) or red (a > 0)."""
    end = (220.0, 40.0, 40.0) if a >= 0 else (40.0, 90.0, 230.0)
    r, g, b = (int(90.0 + abs(a) * (e - 90.0)) for e in end)
    return r, g, b


SPEED_COLOURS = tuple(_level_colour(k / COLOUR_LEVELS) for k in range(-COLOUR_LEVELS, COLOUR_LEVELS + 1))


def speed_colour(omega: float) -> RGB:
    """Tyre colour of a wheel speed: blue (backwards) through grey (still) to red (forwards), in steps."""
    return SPEED_COLOURS[round(max(-1.0, min(1.0, omega / OMEGA_REF)) * COLOUR_LEVELS) + COLOUR_LEVELS]


def auto_scale(ref_xy: np.ndarray, start: tuple[float, float], robot: dict[str, float]) -> float:
    """Display scale that keeps the robot small beside the path (1 = true size, never enlarged).

    The path's feature size is its larger extent, or twice the start's distance from the path when that
    is smaller (the entry a preview plan draws); the robot (length 2·max(lx, ly) + 2R) is shown at
    ``AUTO_SHARE`` of it, clipped to [``AUTO_MIN``, 1].
    """
    length = 2 * max(robot["lx"], robot["ly"]) + 2 * robot["R"]
    if len(ref_xy) < 2:
        return 1.0
    feature = float(np.max(ref_xy.max(axis=0) - ref_xy.min(axis=0)))
    gap = float(np.min(np.hypot(ref_xy[:, 0] - start[0], ref_xy[:, 1] - start[1])))
    if gap > 0.01:
        feature = min(feature, 2 * gap)
    return float(np.clip(AUTO_SHARE * feature / length, AUTO_MIN, 1.0))


def robot_reach(robot: dict[str, float], scale: float) -> tuple[float, float]:
    """Radius about its centre that holds a robot's footprint at any heading, and its height [m], at ``scale``.

    The farthest points are the tyres' outer corners, (ly + R, lx + ``TYRE_WIDTH``·R/2) from the centre, or
    the outline's heading stroke; the top is the tyres' (2R) or the heading marker's (R + chassis + marker).
    """
    R, lx, ly = robot["R"], robot["lx"], robot["ly"]
    radius = max(math.hypot(ly + R, lx + TYRE_WIDTH * R / 2), NOSE * CHASSIS_LONG * ly)
    return scale * radius, scale * max(2 * R, R + CHASSIS_Z + HEADING_Z)


def grid_for(xy: np.ndarray) -> tuple[tuple[float, float], float, float]:
    """Centre, side and cell of a square ground grid around the points ``xy``.

    Cells are 0.1 m for paths under 1.5 m across and 0.5 m otherwise; the side is the path's extent plus a
    margin of four cells on each side, rounded up to whole cells.
    """
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    extent = float(np.max(hi - lo))
    cell = 0.1 if extent < 1.5 else 0.5
    side = math.ceil(extent / cell + 8) * cell
    c = np.round((lo + hi) / 2 / cell) * cell
    return (float(c[0]), float(c[1])), side, cell


def _close(value: tuple[float, ...], current: list[float]) -> bool:
    """``np.allclose(value, current)`` of finite or NaN floats, in plain Python (rtol 1e-5, atol 1e-8)."""
    for a, b in zip(value, current, strict=True):
        if not abs(a - b) <= 1e-8 + 1e-5 * abs(b):  # not '>': NaN is close to nothing
            return False
    return True


class _Writes:
    """The writes of :meth:`SessionScene.update`: what viser's setters store and send, without their overhead.

    Viser 1.1.1's ``position`` / ``wxyz`` setters cast the value, compare it with ``np.allclose`` and queue a
    ``SetPositionMessage`` / ``SetOrientationMessage``; its prop setter casts an array, copies it twice and
    compares it with ``np.array_equal`` before it queues a ``SceneNodeUpdateMessage``: most of a scene update's
    CPU (``benchmarks/scene_cost.py --profile``). These store the same value and queue the same message after
    the same check, done in plain Python or one numpy comparison, for values already of the stored type.

    Private viser API (``handle._impl``, ``SceneApi._queue_scene_message``, ``viser._messages``), read against
    viser 1.1.1 (pinned in requirements/): tests/server/test_scene_oracle.py fails if these send anything else
    than the public setters would.
    """

    def __init__(self) -> None:
        from viser import _messages

        self._messages = {"position": _messages.SetPositionMessage, "wxyz": _messages.SetOrientationMessage}
        self._update = _messages.SceneNodeUpdateMessage

    @staticmethod
    def _impl(handle: SceneNodeHandle):  # noqa: ANN205 - viser's private _SceneNodeHandleState
        if handle._impl.removed:  # viser's setters refuse a removed node too (no ghost node on the client)
            raise RuntimeError(f"Cannot assign to a removed node {handle.name!r}.")
        return handle._impl

    def vector(self, handle: SceneNodeHandle, name: str, value: tuple[float, ...]) -> None:
        """``handle.position = value`` (``name`` "position") or ``handle.wxyz = value``, a tuple of Python floats."""
        impl = self._impl(handle)
        current = getattr(impl, name)
        if _close(value, current.tolist()):
            return
        current[:] = value
        impl.api._queue_scene_message(self._messages[name](impl.name, value))

    def points(self, handle: SceneNodeHandle, value: np.ndarray) -> None:
        """``handle.points = value``; ``value`` is not changed afterwards (the message holds it)."""
        impl = self._impl(handle)
        current = impl.props.points
        if current.shape != value.shape or current.dtype != value.dtype:
            handle.points = value  # viser casts or replaces the array
            return
        if (current == value).all():  # np.array_equal of two arrays of one shape (NaN differs from NaN)
            return
        current[:] = value
        impl.api._queue_scene_message(self._update(impl.name, {"points": value}))


def _quiet():
    """Swallow viser's start/stop banners (they name an internal port the user never needs)."""
    return contextlib.redirect_stdout(io.StringIO())


class SessionScene:
    """One viser server and the nodes of one session.

    Parameters
    ----------
    robot : dict
        ``R``, ``lx``, ``ly`` of the robot [m] (sizes of chassis and wheels).
    """

    def __init__(self, robot: dict[str, float] | None = None) -> None:
        import viser

        with _quiet():
            self.server = viser.ViserServer(host="127.0.0.1", port=0, label="omr-tuner", verbose=False)
        self.port: int = self.server.get_port()
        # No viser logo: its "About Viser" link sat in the canvas's lower left corner, over the robots of a plan
        # close-up (the page's ?hideViserLogo no longer hides it in viser 1.1).
        self.server.gui.configure_theme(show_share_button=False, dark_mode=False, show_logo=False)
        # What a browser draws per frame stays small (issue 23): viser's default key light casts shadows through
        # three cascaded 1024² depth maps, redrawn every frame (about 50 times the scene card's pixels), and its
        # environment map is prefiltered (PMREM) while the viewer starts; in software WebGL the page's main thread
        # waits on both. The default lights stay (the robots are lit), without shadows or environment map.
        self.server.scene.configure_default_lights(cast_shadow=False)
        self.server.scene.configure_environment_map(hdri=None)
        self._lock = threading.Lock()
        self.error_gain = 100.0
        self._robot = robot or {"R": 0.05, "lx": 0.20, "ly": 0.15}
        self._lanes: list[LaneNodes] = []
        self._stopped = False
        self._first = True
        self.server.scene.add_grid("/grid", width=10.0, height=10.0, cell_size=0.5)
        self._ref: LineSegmentsHandle | None = None
        self._ref_xy = np.zeros((0, 2))
        self.look = "translucent"
        self.scale = 1.0
        self.layers = dict.fromkeys(LAYERS, True)
        self.camera = "fit"
        self.follow_lane = 0
        self._poses: list[tuple[float, float]] = []
        self._followed: tuple[float, float] | None = None
        self.kick_sink: Callable[[Kick, list[int] | None], None] | None = None  # where a drag's kick goes
        self.server.on_client_connect(weak_callback(self._on_connect))  # viser's server must not hold the scene
        self._writes = _Writes()

    # --- structure ---------------------------------------------------------------------------------------

    def set_reference(self, xy: np.ndarray) -> None:
        """Draw the reference path through the points ``xy`` (shape (n, 2), n ≥ 2)."""
        xy = np.asarray(xy, dtype=np.float64)
        self._ref_xy = xy
        idx = np.linspace(0, len(xy) - 1, REF_SEGMENTS + 1).round().astype(int)
        pts = np.column_stack([xy[idx], np.full(len(idx), 0.002)])
        segs = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
        centre, side, cell = grid_for(xy)
        with self.server.atomic():
            self.server.scene.add_grid(
                "/grid", width=side, height=side, cell_size=cell, section_size=5 * cell, position=(*centre, 0.0)
            )
            if self._ref is None:
                colours = np.tile(np.array([[60, 60, 60]], dtype=np.uint8), (len(segs), 2, 1))
                self._ref = self.server.scene.add_line_segments(
                    "/reference", points=segs, colors=colours, thickness=0.006, visible=self.layers["reference"]
                )
            else:
                self._ref.points = segs

    def set_lanes(self, robot: dict[str, float], styles: list[LaneStyle]) -> None:
        """(Re)build every lane's nodes; names are reused so clients keep their view."""
        s = self.server.scene
        with self._lock:
            for j in range(len(styles), len(self._lanes)):
                s.remove_by_name(f"/lane{j}")
            self._robot = dict(robot)
            self._lanes = []
            for j, st in enumerate(styles):
                rgb, p = _rgb(st.colour), f"/lane{j}"
                root = s.add_frame(p, show_axes=False, visible=not st.hidden)
                body = self._build_robot(p, rgb)
                self._draggable(j, body)
                trail = s.add_point_cloud(
                    f"{p}/trail",
                    points=np.zeros((TRAIL_POINTS, 3), np.float32),
                    colors=np.tile(np.array(rgb, np.uint8), (TRAIL_POINTS, 1)),
                    point_size=0.012,
                    precision="float32",
                )
                error = s.add_line_segments(
                    f"{p}/error",
                    points=np.zeros((1, 2, 3), np.float32),
                    colors=np.tile(np.array([230, 30, 30], np.uint8), (1, 2, 1)),
                    thickness=0.008,
                )
                plan = s.add_frame(f"{p}/plan", show_axes=False, visible=False)
                curve = s.add_spline_cubic_bezier(
                    f"{p}/plan/curve",
                    points=np.zeros((2, 3)),
                    control_points=np.zeros((2, 3)),
                    color=rgb,
                    thickness=0.01,
                )
                poly = s.add_line_segments(
                    f"{p}/plan/polygon",
                    points=np.zeros((2, 2, 3), np.float32),
                    colors=np.tile(np.array([120, 120, 120], np.uint8), (2, 2, 1)),
                    thickness=0.004,
                )
                mapping = s.add_icosphere(f"{p}/plan/mapping", radius=0.02, color=(240, 160, 0))
                self._lanes.append(LaneNodes(root, body, rgb, trail, error, plan, curve, poly, mapping))
            self._poses = [(0.0, 0.0)] * len(styles)
            self._first = True
            self._apply_display()

    # --- display options and camera -----------------------------------------------------------------------

    def auto_scale(self, start: tuple[float, float]) -> float:
        """:func:`auto_scale` for this scene's reference and robot."""
        return auto_scale(self._ref_xy, start, self._robot)

    def set_display(self, look: str, scale: float, layers: dict[str, bool]) -> None:
        """Robot ``look`` (solid, translucent, outline), display ``scale`` and layer visibility (``LAYERS``)."""
        with self._lock:
            self.look = look
            if not math.isclose(scale, self.scale):
                self.scale = float(scale)
                self._rebuild_robots()
            self.layers.update({k: bool(v) for k, v in layers.items() if k in LAYERS})
            self._apply_display()

    def _rebuild_robots(self) -> None:
        """Rebuild every lane's robot at the current display scale (caller holds the lock)."""
        with self.server.atomic():
            for j, nodes in enumerate(self._lanes):
                nodes.body = self._build_robot(f"/lane{j}", nodes.rgb)
                self._draggable(j, nodes.body)
                nodes.colours = [speed_colour(0.0)] * 4
        self._first = True  # the new wheels get their spin angle and colour on the next update

    def _apply_display(self) -> None:
        """Push the display options to every lane's nodes (caller holds the lock)."""
        body = SOLID if self.look == "solid" else TRANSLUCENT
        with self.server.atomic():
            if self._ref is not None:
                self._ref.visible = self.layers["reference"]
            for nodes in self._lanes:
                robot = nodes.body
                robot.chassis.visible = self.look != "outline"
                robot.chassis.opacity = body
                robot.outline.visible = self.look != "solid"
                for w, tyre in zip(robot.wheels, robot.tyres, strict=True):
                    w.visible = self.look != "outline"
                    tyre.opacity = body
                nodes.trail.visible = self.layers["trail"]
                nodes.error.visible = self.layers["error"]
                nodes.plan.visible = nodes.has_plan and self.layers["plan"]

    def set_camera(self, mode: str, lane: int = 0) -> None:
        """Camera view for every viewer: ``fit``, ``plan``, ``top``, ``follow`` (``lane``) or ``free``."""
        with self._lock:
            self.camera, self.follow_lane, self._followed = mode, int(lane), None
        for client in list(self.server.get_clients().values()):
            self._aim(client)

    def view_box(self, mode: str) -> np.ndarray | None:
        """Ground box a ``fit`` / ``top`` (reference, plans, robots) or ``plan`` (plans, robots) view frames.

        A robot counts with its whole footprint (:func:`robot_reach`), not its centre alone.
        """
        reach, _ = robot_reach(self._robot, self.scale)
        with self._lock:
            shown = [j for j, n in enumerate(self._lanes) if n.root.visible]
            centres = np.array([self._poses[j] for j in shown]).reshape(-1, 1, 2)
            robots = (centres + reach * np.array([[-1.0, -1.0], [1.0, 1.0]])).reshape(-1, 2)
            plans = [np.array(self._lanes[j].plan_key).reshape(-1, 2) for j in shown if self._lanes[j].has_plan]
            ref = self._ref_xy
        if mode == "plan" and plans:
            return bounds(robots, *plans)
        return bounds(ref, robots, *plans)

    def framed(self, mode: str, aspect: float, fov: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Camera ``(position, look_at)`` of a ``fit`` / ``plan`` / ``top`` view, or None without anything to frame.

        :func:`fit_view` of :meth:`view_box` for a canvas of ``aspect`` and vertical ``fov``, its corners raised
        by the robots' height too (:func:`robot_reach`).
        """
        box = self.view_box(mode)
        if box is None:
            return None
        _, height = robot_reach(self._robot, self.scale)
        return fit_view(box, aspect, fov, top=mode == "top", height=height)

    def _aim(self, client) -> None:  # noqa: ANN001 - a viser ClientHandle
        """Set one client's camera to the current view (``free``: leave it)."""
        mode = self.camera
        if mode == "free":
            return
        if mode == "follow":
            j = min(self.follow_lane, max(len(self._poses) - 1, 0))
            if not self._poses:
                return
            pos, look = follow_view(*self._poses[j], self.scale)
        else:
            view = self.framed(mode, client.camera.aspect, client.camera.fov)
            if view is None:
                return
            pos, look = view
        if client._websock_connection.get_message_buffer().done:  # left since get_clients() (viser 1.1, private)
            return
        with contextlib.suppress(ValueError, AssertionError):  # a client without a camera state yet
            client.camera.position = pos
            client.camera.look_at = look

    def _on_connect(self, client) -> None:  # noqa: ANN001 - a viser ClientHandle
        """A new viser client (a viewer, or the proxy's relay) starts with the current view.

        It gets the view again whenever its canvas changes shape (a resized window or card): a fit is sized
        for one aspect.
        """
        self._aim(client)
        shape = {"aspect": _aspect(client)}
        aim = weak_callback(self._aim)  # the client (viser's) must not hold the scene

        def on_camera(_camera) -> None:  # noqa: ANN001 - a viser CameraHandle
            aspect = _aspect(client)
            if aspect is not None and (shape["aspect"] is None or abs(aspect / shape["aspect"] - 1.0) > RESHAPE):
                shape["aspect"] = aspect
                aim(client)

        client.camera.on_update(on_camera)

    def _build_robot(self, p: str, rgb: RGB) -> RobotNodes:
        """(Re)build lane ``p``'s robot at the display scale: chassis, outline, heading marker, four wheels.

        The sizes themselves are scaled (viser's client does not scale a frame's children), so a robot
        shown at scale k has the chassis, wheels and wheel positions of a robot k times as large.
        """
        s, k = self.server.scene, self.scale
        R, lx, ly = (k * self._robot[n] for n in ("R", "lx", "ly"))
        z_body = k * CHASSIS_Z
        robot = s.add_frame(f"{p}/robot", show_axes=False, position=(0.0, 0.0, R))
        chassis = s.add_box(
            f"{p}/robot/chassis",
            color=rgb,
            dimensions=(2 * ly * CHASSIS_LONG, 2 * lx * CHASSIS_WIDE, z_body),
            position=(0.0, 0.0, z_body / 2),
            opacity=SOLID,
        )
        hx, hy = ly * CHASSIS_LONG, lx * CHASSIS_WIDE
        corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]])
        ring = np.column_stack([corners, np.full(5, z_body * 1.05)])
        nose = ([0.0, 0.0, ring[0, 2]], [hx * NOSE, 0.0, ring[0, 2]])
        strokes = [*zip(ring[:-1], ring[1:], strict=True), nose]
        outline = s.add_line_segments(
            f"{p}/robot/outline",
            points=np.array(strokes, dtype=np.float32),
            colors=np.tile(np.array(rgb, np.uint8), (len(strokes), 2, 1)),
            thickness=2.5,
            thickness_units="screen",
            visible=False,
        )
        s.add_box(
            f"{p}/robot/heading",
            color=(250, 250, 250),
            dimensions=(k * 0.06, k * 0.03, k * HEADING_Z),
            position=(hx, 0.0, z_body + k * HEADING_Z / 2),
        )
        wheels, tyres = [], []
        # wheels 1..4: FL, FR, RR, RL (x forward = ly, y left = lx)
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, -1), (-1, 1)), start=1):
            wheels.append(s.add_frame(f"{p}/robot/wheel{i}", show_axes=False, position=(sx * ly, sy * lx, 0.0)))
            tyres.append(
                s.add_cylinder(
                    f"{p}/robot/wheel{i}/tyre",
                    radius=R,
                    height=TYRE_WIDTH * R,
                    color=speed_colour(0.0),
                    wxyz=(0.7071068, 0.7071068, 0, 0),
                )
            )
            s.add_box(
                f"{p}/robot/wheel{i}/stripe",
                color=(250, 250, 250),
                dimensions=(0.25 * R, 0.62 * R, 0.2 * R),
                position=(0.0, 0.0, 0.85 * R),
            )
        return RobotNodes(robot, chassis, outline, wheels, tyres)

    def _draggable(self, j: int, robot: RobotNodes) -> None:
        """Let lane ``j``'s chassis and tyres be dragged: a drag's end is a kick (:mod:`server.scene.kick`)."""
        scene = weakref.ref(self)  # the nodes (viser's) must not hold the scene: no cycle outlives a session

        async def on_drag(event) -> None:  # noqa: ANN001 - a viser SceneNodeDragEvent; runs on viser's loop
            sink = getattr(scene(), "kick_sink", None)
            if event.phase != "end" or sink is None:
                return
            kick = drag_kick(event.start_position, event.end_position)
            if kick is not None:
                sink(kick, [j] if event.modifier == LANE_ONLY else None)

        for node in (robot.chassis, *robot.tyres):
            node.on_drag("left")(on_drag)
            node.on_drag("left", modifier=LANE_ONLY)(on_drag)

    def set_hidden(self, lane: int, hidden: bool) -> None:
        """Hide or show one lane."""
        with self._lock:
            if 0 <= lane < len(self._lanes):
                self._lanes[lane].root.visible = not hidden

    # --- per-tick update -----------------------------------------------------------------------------------

    @property
    def has_clients(self) -> bool:
        """Whether any viewer is connected (without one, updates are skipped)."""
        return bool(self.server.get_clients())

    def update(self, views: list[LaneView], wall_dt: float, trail: bool = True) -> None:
        """Move every lane to its view; one atomic block (call at ≤ 30 Hz).

        Only what changed is sent: tyre colours are quantised (``COLOUR_LEVELS``), a wheel's stripe only
        turns once it moved by ``SPIN_SEND``, a plan is drawn when it changed, and the poses and points go
        through :class:`_Writes` (what viser's setters would send, at a fraction of their cost).
        """
        with self._lock:
            if self._stopped:
                return
            z, g = self._robot["R"] * self.scale, self.error_gain
            write = self._writes
            with self.server.atomic():
                for j, v in enumerate(views[: len(self._lanes)]):
                    nodes = self._lanes[j]
                    x, y, th = _finite(v.X), _finite(v.Y), _finite(v.theta)
                    ex, ey = _finite(v.Xref - v.X), _finite(v.Yref - v.Y)
                    self._poses[j] = (x, y)
                    write.vector(nodes.body.robot, "position", (x, y, z))
                    write.vector(nodes.body.robot, "wxyz", yaw_wxyz(th))
                    self._turn_wheels(nodes, v.omega, wall_dt)
                    write.points(nodes.error, np.array([[[x, y, z], [x + g * ex, y + g * ey, z]]], dtype=np.float32))
                    if trail and len(v.trail):
                        write.points(nodes.trail, _trail_points(np.asarray(v.trail)[-TRAIL_POINTS:]))
                    self._show_plan(nodes, v.plan, self.layers["plan"])
            self._first = False
        self._follow()

    def _turn_wheels(self, nodes: LaneNodes, omega: tuple[float, float, float, float], wall_dt: float) -> None:
        """Spin each wheel's stripe at its display rate (sent once it moved ``SPIN_SEND``) and colour its tyre."""
        robot = nodes.body
        for i in range(4):
            w = _finite(omega[i])
            spin = (nodes.spin[i] + wall_dt * SPIN_MAX * math.tanh(w / OMEGA_REF)) % (2 * math.pi)
            nodes.spin[i] = spin
            if self._first or abs((spin - nodes.shown[i] + math.pi) % (2 * math.pi) - math.pi) >= SPIN_SEND:
                self._writes.vector(robot.wheels[i], "wxyz", _spin_wxyz(spin))
                nodes.shown[i] = spin
            colour = speed_colour(w)
            if colour != nodes.colours[i]:
                robot.tyres[i].color = colour
                nodes.colours[i] = colour

    def _follow(self) -> None:
        """Move every client's camera with the followed robot (once it moved by a millimetre)."""
        if self.camera != "follow" or not self._poses:
            return
        at = self._poses[min(self.follow_lane, len(self._poses) - 1)]
        if self._followed is not None and math.hypot(at[0] - self._followed[0], at[1] - self._followed[1]) < 1e-3:
            return
        self._followed = at
        for client in list(self.server.get_clients().values()):
            self._aim(client)

    @staticmethod
    def _show_plan(nodes: LaneNodes, plan: PlanView | None, layer: bool) -> None:
        """Draw a lane's plan (curve, control polygon, mapping point) when it changed; hide it when gone."""
        if plan is None:
            if nodes.has_plan:
                nodes.plan.visible = False
                nodes.has_plan = False
            return
        key = (plan.p0, plan.p_vir, plan.p_ety, plan.mapping)
        if key == nodes.plan_key and nodes.has_plan:
            return
        nodes.plan_key = key
        p0, pv, pe = (np.array([*p, 0.003]) for p in (plan.p0, plan.p_vir, plan.p_ety))
        c1, c2 = p0 + 2.0 / 3.0 * (pv - p0), pe + 2.0 / 3.0 * (pv - pe)  # quadratic → cubic control points
        nodes.curve.points = np.stack([p0, pe])
        nodes.curve.control_points = np.stack([c1, c2])
        nodes.poly.points = np.array([[p0, pv], [pv, pe]], dtype=np.float32)
        nodes.mapping.position = (plan.mapping[0], plan.mapping[1], 0.003)
        if not nodes.has_plan:
            nodes.plan.visible = layer
            nodes.has_plan = True

    def stop(self) -> None:
        """Stop the viser server and free its port."""
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
        with _quiet():
            self.server.stop()
        atexit.unregister(self.server.stop)


def _aspect(client) -> float | None:  # noqa: ANN001 - a viser ClientHandle
    """A client's canvas width / height, or None before its first camera message."""
    try:
        return float(client.camera.aspect)
    except (AssertionError, ZeroDivisionError):
        return None
