"""Kick by click-and-drag in the 3D view (issue 13), in Debian's Chromium with a token server: the editor's
drag from a robot kicks every lane and the page lists it like a panel kick; the same drag on a watch link
reaches nothing (the proxy passes a watcher's camera only)."""

from __future__ import annotations

import math

import pytest

from .conftest import CONTROL_TOKEN, WATCH_TOKEN, until, wait_dashboard
from .test_dashboard import call, open_with

pytestmark = pytest.mark.browser

READY = """() => { const w = document.getElementById('scene').contentWindow;
  return !!(w && w.__viserMutable && w.__viserMutable.nodeRefFromName['/lane0/robot/chassis']); }"""
# the chassis centre, a point 0.3 m further along world +x, and the chassis's ground point, in the page's pixels
SCREEN = """() => { const f = document.getElementById('scene'); const m = f.contentWindow.__viserMutable;
  const node = m.nodeRefFromName['/lane0/robot/chassis']; const ref = m.nodeRefFromName['/reference'];
  node.updateMatrixWorld(true); ref.updateMatrixWorld(true); m.camera.updateMatrixWorld(true);
  const V = m.camera.position.constructor; const box = f.getBoundingClientRect();
  const c = new V().setFromMatrixPosition(node.matrixWorld);
  const world = c.clone().applyMatrix4(ref.matrixWorld.clone().invert());
  const along = world.clone().add(new V(0.3, 0, 0)).applyMatrix4(ref.matrixWorld);
  const ground = new V(world.x, world.y, 0).applyMatrix4(ref.matrixWorld);
  const px = (p) => { const q = p.clone().project(m.camera);
    return [box.left + (q.x + 1) / 2 * box.width, box.top + (1 - q.y) / 2 * box.height]; };
  return [px(c), px(along), px(ground), [box.left + box.width / 2, box.top + box.height / 2]]; }"""
RECENT = "(n) => document.querySelectorAll('#disturb-recent li').length >= n"
# resolves after the viewer's n-th animation frame from now (its requestAnimationFrame, capped by the page)
FRAMES = """(n) => new Promise((done) => { const w = document.getElementById('scene').contentWindow; let k = 0;
  const tick = () => (++k >= n ? done() : w.requestAnimationFrame(tick)); w.requestAnimationFrame(tick); })"""


def settled(pg, timeout: float = 30_000) -> list[list[float]]:
    """SCREEN's chassis and +x points once the server has aimed the follow camera (lane 0's ground point at
    the view's centre: until then the page shows its own first view, which the server's aim then replaces) and
    the camera has stopped moving (two reads two of the viewer's frames apart within half a pixel: the camera
    moves only when the viewer draws, a few times a second while it yields to a busy page)."""
    reads = [pg.evaluate(SCREEN)]

    def still() -> list[list[float]] | None:
        pg.evaluate(FRAMES, 2)
        last, now = reads[-1], pg.evaluate(SCREEN)
        reads.append(now)
        (gx, gy), (cx, cy) = now[2], now[3]
        moved = max(abs(a - b) for p, q in zip(now, last, strict=True) for a, b in zip(p, q, strict=True))
        return now[:2] if moved < 0.5 and math.hypot(gx - cx, gy - cy) < 2.0 else None

    return until(pg, still, timeout, "the follow camera to settle on lane 0")


def drag_from_robot(pg, pixels: float = 120.0) -> None:
    """Press on lane 0's chassis and drag ``pixels`` along the screen image of world +x, then release."""
    (x0, y0), (x1, y1) = settled(pg)
    box = pg.locator("#scene").bounding_box()
    assert box["x"] < x0 < box["x"] + box["width"] and box["y"] < y0 < box["y"] + box["height"], (x0, y0, box)
    n = math.hypot(x1 - x0, y1 - y0)
    ux, uy = (x1 - x0) / n, (y1 - y0) / n
    pg.mouse.move(x0, y0)
    pg.mouse.down()
    pg.mouse.move(x0 + ux * pixels, y0 + uy * pixels, steps=15)
    pg.mouse.up()


def test_an_editors_drag_kicks_a_watchers_does_not(browser, token_server):
    sid = call(token_server, "POST", "/api/sessions", {"preset": "fig8_figure_eight"}, token=CONTROL_TOKEN)["id"]
    view = {"camera": "follow", "follow_lane": 0, "robot_scale": 0.25}  # lane 0 in the middle, big enough
    call(token_server, "POST", f"/api/sessions/{sid}/view", view, token=CONTROL_TOKEN)
    contexts = []
    try:
        ctx, watcher = open_with(browser, token_server, f"/s/{sid}?token={WATCH_TOKEN}")
        contexts.append(ctx)
        wait_dashboard(watcher)
        watcher.wait_for_function(READY, timeout=60_000)  # the watch token got the viewer in
        assert watcher.locator("#scene-kick-hint").is_hidden()
        drag_from_robot(watcher)

        ctx, editor = open_with(browser, token_server, f"/s/{sid}?token={CONTROL_TOKEN}")
        contexts.append(ctx)
        wait_dashboard(editor)
        editor.wait_for_function(READY, timeout=60_000)
        assert editor.locator("#scene-kick-hint").is_visible()
        drag_from_robot(editor)
        editor.wait_for_function(RECENT, arg=1, timeout=30_000)
        run = call(token_server, "GET", f"/api/sessions/{sid}/export.json", token=CONTROL_TOKEN)
        (d,) = run["disturbances"]  # the editor's drag only
        kick = d["disturbance"]
        assert d["lanes"] == [0, 1] and kick["kind"] == "kick" and 0.0 < kick["impulse"] <= 100.0
        assert abs(kick["direction"]) < 10.0  # along world +x, as dragged
        text = editor.evaluate("() => document.getElementById('disturb-recent').textContent")
        assert f"kick {kick['impulse']:g} N·s" in text and "all lanes" in text
        watcher.wait_for_function(RECENT, arg=1, timeout=30_000)  # every page shows it, the watcher's too
        # the editor's viewer made viser's preventDefault on the press effective (viser_proxy.ACTIVE_POINTERDOWN),
        # so Chromium logged no passive-listener note; the watcher's was declared nothing draggable
        # (viser_proxy.passive_frame), so its drag only turned the camera
        assert editor.omr_log.console_errors == []
        assert watcher.omr_log.console_errors == []
    finally:
        for ctx in contexts:
            ctx.close()
        call(token_server, "DELETE", f"/api/sessions/{sid}", token=CONTROL_TOKEN)
