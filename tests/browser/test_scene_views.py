"""The 3D scene at the paper's scale: first views frame the reference and the plan, the view controls move
every viewer's camera (top down, follow, fit) and change the robot, in Debian's Chromium at 1366×768.

The camera is read in the viser page itself (three.js camera and orbit target of ``__viserMutable``); world
points are carried into three.js by the ``/reference`` node's matrix (the node sits at the world origin).
"""

from __future__ import annotations

import json
import urllib.request

import numpy as np
import pytest

from omr_core.engine import Simulation
from omr_core.scenarios import get_preset
from omr_core.trajectories import path_span, sample

from .conftest import (
    ARTIFACTS,
    WAIT_FLOOR_MS,
    get_json,
    recorded_page,
    start_server,
    stop_server,
    until,
    wait_dashboard,
)

READY = """() => { const w = document.getElementById('scene').contentWindow;
  return !!(w && w.__viserMutable && w.__viserMutable.nodeRefFromName['/lane0/robot/outline']); }"""
# world points → normalised device coordinates of the viewer's camera (inside the image: |x|, |y| < 1, z < 1)
PROJECT = """(pts) => { const m = document.getElementById('scene').contentWindow.__viserMutable;
  const ref = m.nodeRefFromName['/reference']; ref.updateMatrixWorld(true); m.camera.updateMatrixWorld(true);
  const V = m.camera.position.constructor;
  return pts.map(([x, y, z]) => new V(x, y, z).applyMatrix4(ref.matrixWorld).project(m.camera).toArray()); }"""
# camera position and orbit target in world coordinates
CAMERA = """() => { const m = document.getElementById('scene').contentWindow.__viserMutable;
  const ref = m.nodeRefFromName['/reference']; ref.updateMatrixWorld(true);
  const V = m.camera.position.constructor; const inv = ref.matrixWorld.clone().invert();
  const t = m.cameraControl.getTarget(new V());
  return {pos: m.camera.position.clone().applyMatrix4(inv).toArray(), look: t.applyMatrix4(inv).toArray()}; }"""


def reference_points(preset: str, n: int = 60) -> list[list[float]]:
    """Pd over one period (open paths: the horizon, ≤ 60 s), as the scene draws it."""
    sim = Simulation(get_preset(preset))
    T = path_span(sim.traj, sim.config.scenario.horizon)
    x, y, _, _ = sample(sim.traj, np.linspace(0.0, T, n))
    return [[float(a), float(b), 0.0] for a, b in zip(x, y, strict=True)]


def plan_points(base: str, sid: str) -> list[list[float]]:
    """Control points of every lane's latest plan (start, virtual point, entry)."""
    with urllib.request.urlopen(f"{base}/api/sessions/{sid}/export.json", timeout=30) as r:  # noqa: S310
        run = json.loads(r.read())
    return [
        [*p[k], 0.0]
        for lane in run["lanes"]
        if lane["plans"]
        for p in lane["plans"][-1:]
        for k in ("p0", "p_vir", "p_ety")
    ]


def session_id(pg) -> str:
    return pg.evaluate("() => new URL(document.getElementById('scene').src).pathname.split('/')[2]")


def open_preset(pg, base: str, preset: str) -> str:
    pg.goto(f"{base}/?preset={preset}")
    wait_dashboard(pg)
    pg.wait_for_function(READY, timeout=60_000)
    return session_id(pg)


def in_view(pg, pts: list[list[float]]) -> np.ndarray:
    ndc = np.array(pg.evaluate(PROJECT, pts))
    return ndc[:, :2]


def framed(pg, pts: list[list[float]]) -> bool:
    """All points inside the image, and together spanning at least half of one image axis."""
    xy = in_view(pg, pts)
    return bool(np.all(np.abs(xy) < 1.0) and np.max(xy.max(axis=0) - xy.min(axis=0)) > 1.0)


def wait_framed(pg, pts: list[list[float]]) -> None:
    deadline = pg.evaluate("() => performance.now()") + WAIT_FLOOR_MS
    while not framed(pg, pts):
        assert pg.evaluate("() => performance.now()") < deadline, f"not framed: {in_view(pg, pts).round(2).tolist()}"
        pg.wait_for_timeout(200)


def play_to(pg, t: float) -> None:
    pg.click("#btn-play")
    pg.wait_for_function(f"() => Number(document.body.dataset.t || 0) > {t}", timeout=60_000)
    pg.click("#btn-play")


@pytest.mark.parametrize("preset", ["fig8_figure_eight", "fig15_line_preview"])
def test_first_view_frames_the_reference_and_the_plan(page, live_server, preset):
    """The first view holds the whole reference (and, with preview, the re-planned entry) at a useful size."""
    sid = open_preset(page, live_server, preset)
    ref = reference_points(preset)
    wait_framed(page, ref)
    if preset == "fig15_line_preview":
        play_to(page, 0.5)
        plan = plan_points(live_server, sid)
        assert plan, "the preview lane has a plan"
        assert np.all(np.abs(in_view(page, plan)) < 1.0)
        assert framed(page, ref)  # still the first view after playing
    shown = get_json(f"{live_server}/api/sessions/{sid}")
    assert shown["preset"] == preset
    assert page.omr_log.console_errors == []


def test_a_resized_viewer_is_framed_again(page, live_server):
    """A fit is sized for one canvas shape: narrowing the window (a projector, a side-by-side window)
    re-frames the view for the new shape, so the reference stays whole and large."""
    open_preset(page, live_server, "fig15_line_preview")
    ref = reference_points("fig15_line_preview")
    wait_framed(page, ref)
    before = page.evaluate(CAMERA)
    page.set_viewport_size({"width": 900, "height": 900})
    page.wait_for_function(
        """(first) => { const m = document.getElementById('scene').contentWindow.__viserMutable;
           const ref = m.nodeRefFromName['/reference']; const inv = ref.matrixWorld.clone().invert();
           const p = m.camera.position.clone().applyMatrix4(inv).toArray();
           return Math.abs(p[0] - first[0]) + Math.abs(p[1] - first[1]) + Math.abs(p[2] - first[2]) > 1e-3; }""",
        arg=before["pos"],
        timeout=20_000,
    )
    wait_framed(page, ref)
    assert page.omr_log.console_errors == []


def test_view_controls_move_the_camera_and_the_robot(page, live_server):
    """Top down, follow and fit change the viewer's camera as described; outline hides the chassis."""
    open_preset(page, live_server, "fig8_figure_eight")
    ref = reference_points("fig8_figure_eight")
    wait_framed(page, ref)
    first = page.evaluate(CAMERA)
    page.select_option("#scene-view", "top")
    page.wait_for_function(
        """(first) => { const m = document.getElementById('scene').contentWindow.__viserMutable;
           const ref = m.nodeRefFromName['/reference']; const inv = ref.matrixWorld.clone().invert();
           const p = m.camera.position.clone().applyMatrix4(inv).toArray();
           return Math.abs(p[0] - first[0]) + Math.abs(p[1] - first[1]) + Math.abs(p[2] - first[2]) > 1e-3; }""",
        arg=first["pos"],
        timeout=20_000,
    )
    wait_framed(page, ref)
    top = page.evaluate(CAMERA)
    dx, dy, dz = np.subtract(top["pos"], top["look"])
    assert dz > 0 and np.hypot(dx, dy) < 0.01 * dz  # straight down
    page.select_option("#scene-view", "follow:0")
    play_to(page, 1.0)
    page.wait_for_function(
        """() => { const m = document.getElementById('scene').contentWindow.__viserMutable;
           const ref = m.nodeRefFromName['/reference']; const inv = ref.matrixWorld.clone().invert();
           const V = m.camera.position.constructor;
           const r = m.nodeRefFromName['/lane0/robot'].getWorldPosition(new V()).applyMatrix4(inv);
           const t = m.cameraControl.getTarget(new V()).applyMatrix4(inv);
           return Math.hypot(r.x - t.x, r.y - t.y) < 0.005; }""",
        timeout=20_000,
    )
    page.select_option("#scene-view", "fit")
    wait_framed(page, ref)
    fit = page.evaluate(CAMERA)
    dx, dy, dz = np.subtract(fit["pos"], fit["look"])
    assert dz > 0 and np.hypot(dx, dy) > 0.3 * dz  # oblique again
    page.select_option("#scene-robot", "outline")
    page.wait_for_function(
        """() => { const n = document.getElementById('scene').contentWindow.__viserMutable.nodeRefFromName;
           return n['/lane0/robot/chassis'].visible === false && n['/lane0/robot/outline'].visible === true; }""",
        timeout=20_000,
    )
    page.uncheck("#scene-show_trail")
    page.wait_for_function(
        """() => document.getElementById('scene').contentWindow.__viserMutable
                 .nodeRefFromName['/lane0/trail'].visible === false""",
        timeout=20_000,
    )
    assert page.omr_log.console_errors == []


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
def test_scene_view_screenshots(browser, live_server, size):
    """Screenshots of the first views of Fig. 8 and Fig. 15, top down, follow and outline robots (artifacts/)."""
    w, h = size
    ctx = browser.new_context(viewport={"width": w, "height": h})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("console", lambda m: m.type == "error" and errors.append(m.text))
    ARTIFACTS.mkdir(exist_ok=True)
    try:
        for preset in ("fig8_figure_eight", "fig15_line_preview"):
            open_preset(pg, live_server, preset)
            ref = reference_points(preset)
            wait_framed(pg, ref)
            play_to(pg, 2.0)
            pg.wait_for_timeout(800)
            pg.screenshot(path=str(ARTIFACTS / f"scene-{preset}-first-{w}.png"))
            for view, name in (("top", "top"), ("follow:0", "follow")):
                pg.select_option("#scene-view", view)
                pg.wait_for_timeout(1500)
                pg.screenshot(path=str(ARTIFACTS / f"scene-{preset}-{name}-{w}.png"))
            pg.select_option("#scene-view", "fit")
            pg.select_option("#scene-robot", "outline")
            pg.wait_for_timeout(1500)
            pg.screenshot(path=str(ARTIFACTS / f"scene-{preset}-outline-{w}.png"))
        assert errors == []
    finally:
        ctx.close()


# every drawn vertex of lane j's robot (chassis, wheels, marks; a screen-space line's segment ends, not its unit
# quad) → normalised device coordinates of the camera
ROBOT_NDC = """(j) => { const m = document.getElementById('scene').contentWindow.__viserMutable;
  m.camera.updateMatrixWorld(true); const V = m.camera.position.constructor; const out = [];
  m.nodeRefFromName[`/lane${j}/robot`].traverseVisible((o) => {
    const g = o.isMesh && o.geometry; if (!g) return;
    const a = g.attributes; const ends = a.instanceStart ? [a.instanceStart, a.instanceEnd] : [a.position];
    for (const p of ends) for (let i = 0; i < p.count; i++)
      out.push(new V().fromBufferAttribute(p, i).applyMatrix4(o.matrixWorld).project(m.camera).toArray()); });
  return out; }"""


# the three.js camera stands where the orbit controls put it (they move it on the next rendered frame)
RENDERED = """() => { const m = document.getElementById('scene').contentWindow.__viserMutable;
  return m.cameraControl.getPosition(new m.camera.position.constructor()).distanceTo(m.camera.position) < 1e-6; }"""
# every lane's robot centre (x, y) in world coordinates
ROBOTS = """() => { const m = document.getElementById('scene').contentWindow.__viserMutable;
  const inv = m.nodeRefFromName['/reference'].matrixWorld.clone().invert(); const V = m.camera.position.constructor;
  return Object.keys(m.nodeRefFromName).filter((n) => /^\\/lane\\d+\\/robot$/.test(n)).sort()
    .map((n) => m.nodeRefFromName[n].getWorldPosition(new V()).applyMatrix4(inv).toArray().slice(0, 2)); }"""


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
@pytest.mark.parametrize("preset", ["fig15_line_preview", "fig16_circle_preview"])
def test_the_plan_close_up_holds_the_robots_and_the_entry_at_t0(browser, live_server, preset, size):
    """Fig. 15/16 at t = 0 in the plan close-up: every drawn vertex of every robot (its whole body, not its
    centre) and the plan's control polygon (start, virtual point, entry: the Bezier curve lies in it) project
    inside the viewer's image through the camera the server set (artifacts/scene-plan-*.png)."""
    w, h = size
    ctx, pg = recorded_page(browser, live_server, w, h)
    try:
        sid = open_preset(pg, live_server, preset)
        plan = until(pg, lambda: plan_points(live_server, sid), what="the preview lane's plan at t = 0")
        fit = np.array(pg.evaluate(CAMERA)["look"][:2])
        pg.select_option("#scene-view", "plan")
        robots = pg.evaluate(ROBOTS)
        assert len(robots) == 2
        near = np.array([p[:2] for p in plan] + robots)
        lo, hi = near.min(axis=0) - 0.3, near.max(axis=0) + 0.3

        def aimed() -> bool:  # the camera looks at the plan (not the fit's whole line / circle) and has rendered so
            look = np.array(pg.evaluate(CAMERA)["look"][:2])
            near_plan = np.all(look > lo) and np.all(look < hi) and np.linalg.norm(look - fit) > 1e-3
            return bool(near_plan and pg.evaluate(RENDERED))

        until(pg, aimed, what="the plan close-up's camera")
        ARTIFACTS.mkdir(exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / f"scene-plan-{preset}-{w}.png"))
        for j in range(len(robots)):
            ndc = np.array(pg.evaluate(ROBOT_NDC, j))
            assert len(ndc), f"lane {j}'s robot has no drawn vertex"
            worst = np.abs(ndc[:, :2]).max()
            assert worst < 1.0, f"lane {j}'s robot reaches {worst:.2f} of the half image (1 = the edge)"
        assert np.all(np.abs(in_view(pg, plan)) < 1.0), in_view(pg, plan).round(2).tolist()
        assert pg.omr_log.console_errors == []
    finally:
        ctx.close()


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)], ids=["1366", "1920"])
def test_a_server_without_the_scene_says_so_in_its_place(browser, tmp_path, size):
    """``omr-dashboard --no-scene``: the scene card says that this server runs without it (no viewer page or
    socket is asked for), its view controls are hidden and its other controls disabled with that reason on
    hover, and the charts play the run."""
    proc, base = start_server(tmp_path / "data", tmp_path / "server.log", env={"OMR_SCENE": "false"})
    ctx, pg = recorded_page(browser, base, *size)
    asked: list[str] = []
    pg.on("request", lambda r: asked.append(r.url))
    pg.on("websocket", lambda ws: asked.append(ws.url))
    try:
        pg.goto(f"{base}/?preset=fig8_figure_eight")
        wait_dashboard(pg)
        no_scene = pg.evaluate("import('/js/ui/scene.js').then((m) => m.NO_SCENE)")
        assert "--no-scene" in no_scene
        pg.wait_for_function("(text) => document.getElementById('scene-msg').textContent === text", arg=no_scene)
        assert pg.locator("#scene").is_hidden() and pg.locator("#scene-msg").is_visible()
        assert pg.locator("#scene-tools").is_hidden()  # the camera and display controls have nothing to act on
        controls = pg.locator("#scene-card select, #scene-card input, #scene-card button")
        assert pg.locator("#scene-card .card-head input, #scene-card .card-head select").count() == 2
        for k in range(controls.count()):
            c = controls.nth(k)
            assert c.is_disabled() and c.get_attribute("title") == no_scene, c.evaluate("e => e.outerHTML")
        pg.click("#btn-play")
        pg.wait_for_function("() => Number(document.body.dataset.t || 0) > 0.5")
        ARTIFACTS.mkdir(exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / f"scene-none-{size[0]}.png"))
        assert any("/ws/" in u for u in asked) and not [u for u in asked if "/viewer/" in u or "/viser-ws/" in u]
        assert pg.omr_log.console_errors == [] and pg.omr_log.foreign == []
    finally:
        ctx.close()
        stop_server(proc)
