"""Screenshots of the running dashboard in Debian's Chromium (the README's; with ``--trust`` safety and roles).

``python scripts/screenshot.py`` starts a server on a free port, plays the Fig. 8 preset to t = 14 s, pauses and
writes ``docs/screenshot.png`` (1366×768, the README's) and ``artifacts/dashboard-1920.png`` (1920×1080).

``--trust`` also writes, at both sizes, ``artifacts/trust-hostile-*.png`` (lanes and a saved run named with
markup, shown as text), and from a second server run with ``--token``: ``artifacts/trust-control-*.png``
(the role pill and the copied watch link), ``artifacts/trust-watcher-*.png`` (the watch link's page) and
``artifacts/trust-denied-*.png`` (a link without a token).

``--lecture`` also writes what a class sees (``artifacts/lecture-*.png``): the Fig. 16 preset's four lanes named
with 40 characters, two of them diverged (H = 150), at 1366×768, 1920×1080 and 125 % zoom (1093×614 CSS px at a
device scale of 1.25), from the control link and from a watch link (a second server run with tokens); the 1366
shots once more with lane 1's H typed into. The browser tests never write into the tree.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.browser.chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: E402
from tests.browser.conftest import start_server, stop_server, wait_dashboard  # noqa: E402

SIZES = ((1366, 768), (1920, 1080))
ARTIFACTS = ROOT / "artifacts"
HOSTILE = ['"><img src=x onerror=document.title=7>', "<script>window.__pwned=2</script>"]
TOKENS = {"OMR_TOKEN": "teacher-secret", "OMR_WATCH_TOKEN": "class-watch"}
HOSTILE_RUN = "\"><img src=x onerror=window.__pwned=3> run & <b>'bold'</b>"


def post(base: str, path: str, body: dict, token: str | None = None) -> dict:
    """POST JSON to the server."""
    req = urllib.request.Request(base + path, data=json.dumps(body).encode(), method="POST")
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    with urllib.request.urlopen(req, timeout=30) as r:  # noqa: S310 (local server)
        return json.loads(r.read())


def get(base: str, path: str) -> dict:
    """GET JSON from the server."""
    with urllib.request.urlopen(base + path, timeout=30) as r:  # noqa: S310 (local server)
        return json.loads(r.read())


def new_page(browser, size: tuple[int, int], errors: list[str], **context):
    """A page of the given size whose console errors go to ``errors``."""
    ctx = browser.new_context(viewport={"width": size[0], "height": size[1]}, **context)
    ctx.set_default_timeout(120_000)  # two software-WebGL viewers on a shared machine can be slow to answer
    pg = ctx.new_page()
    pg.on("console", lambda m: m.type == "error" and errors.append(m.text))
    pg.on("pageerror", lambda e: errors.append(str(e)))
    return ctx, pg


def shoot(pg, path: Path) -> None:
    """Screenshot the page to ``path`` and say so."""
    pg.screenshot(path=str(path))
    print(f"wrote {path.relative_to(ROOT)}")


def readme_shots(browser, base: str) -> list[str]:
    """docs/screenshot.png and artifacts/dashboard-1920.png; returns the console errors seen."""
    errors: list[str] = []
    for size, path in zip(SIZES, (ROOT / "docs" / "screenshot.png", ARTIFACTS / "dashboard-1920.png"), strict=True):
        ctx, pg = new_page(browser, size, errors)
        pg.goto(f"{base}/?preset=fig8_figure_eight")
        wait_dashboard(pg, timeout=120_000)
        pg.click("#btn-play")
        # Pause on the server once the server is at t = 14 s (a busy page lags seconds behind it, 11 s seen on a
        # shared machine): the shot shows t ≈ 14 s however slow the machine is, never a finished run.
        sid = pg.url.split("/s/")[1]
        while get(base, f"/api/sessions/{sid}")["t"] <= 14:
            time.sleep(0.05)
        post(base, f"/api/sessions/{sid}/transport", {"command": "pause"})
        pg.wait_for_function("() => document.getElementById('status').textContent.startsWith('paused')")
        shoot(pg, path)
        ctx.close()
    return errors


def hostile_shots(browser, base: str) -> list[str]:
    """Lanes and a library run named with markup: they must show as text."""
    errors: list[str] = []
    cfg = get(base, "/api/presets/fig8_figure_eight")["config"]
    for lane, name in zip(cfg["lanes"], HOSTILE, strict=True):
        lane["name"] = name
    sid = post(base, "/api/sessions", {"config": cfg})["id"]
    post(base, f"/api/sessions/{sid}/transport", {"command": "seek", "t": 4.0})
    post(base, "/api/runs", {"session": sid, "name": HOSTILE_RUN})
    post(base, f"/api/sessions/{sid}/transport", {"command": "play"})
    for w, h in SIZES:
        ctx, pg = new_page(browser, (w, h), errors)
        pg.goto(f"{base}/s/{sid}")
        wait_dashboard(pg, timeout=120_000)
        pg.wait_for_function("() => Number(document.body.dataset.t || 0) > 4.5", timeout=120_000)
        pg.click("#sidebar [data-tab='runs']")
        pg.locator(".run-item").first.wait_for(timeout=30_000)
        assert pg.evaluate("() => document.title") == "Mecanum SOFNN-SMC tuner", "a name ran as script"
        path = ARTIFACTS / f"trust-hostile-{w}.png"
        shoot(pg, path)
        ctx.close()
    return errors


def role_shots(browser, base: str, control: str, watch: str) -> list[str]:
    """The control page with its watch link, the watcher's page and a page without a token."""
    errors: list[str] = []
    for w, h in SIZES:
        ctx, pg = new_page(browser, (w, h), errors, permissions=["clipboard-read", "clipboard-write"])
        pg.goto(f"{base}/?token={control}")
        wait_dashboard(pg, timeout=120_000)
        pg.click("#btn-play")
        pg.click("#btn-watch-link")
        pg.locator(".toast").filter(has_text="Watch link copied").wait_for(timeout=30_000)
        link = pg.evaluate("() => navigator.clipboard.readText()")
        pg.wait_for_function("() => Number(document.body.dataset.t || 0) > 3", timeout=120_000)
        pg.screenshot(path=str(ARTIFACTS / f"trust-control-{w}.png"))
        wctx, wpg = new_page(browser, (w, h), errors)
        wpg.goto(link)
        wait_dashboard(wpg, timeout=120_000)
        wpg.click("#sidebar [data-tab='runs']")
        wpg.wait_for_function("() => Number(document.body.dataset.t || 0) > 4", timeout=120_000)
        wpg.screenshot(path=str(ARTIFACTS / f"trust-watcher-{w}.png"))
        dctx, dpg = new_page(browser, (w, h), [])  # its 401s are logged by Chromium as console errors
        dpg.goto(link.split("?")[0])
        dpg.locator(".toast.error").first.wait_for(timeout=30_000)
        dpg.screenshot(path=str(ARTIFACTS / f"trust-denied-{w}.png"))
        for c in (ctx, wctx, dctx):
            c.close()
        print(f"wrote artifacts/trust-control-{w}.png, trust-watcher-{w}.png, trust-denied-{w}.png")
    return errors


LONG_NAMES = [f"Lane {k} of four, named long for the class" for k in range(1, 5)]  # 40 characters each
LECTURE_SIZES = {"1366": ((1366, 768), 1.0), "1920": ((1920, 1080), 1.0), "125pct": ((1093, 614), 1.25)}


REASON = "#stability .margin-row details.reason:not([hidden])"  # a diverged lane's line


def wait_scene(pg) -> None:
    """Until the 3D viewer has loaded and drawn (viser fades its first frames in over about a second).

    At once on a server without the scene (``OMR_SCENE=false``: the page hides the viewer's frame and says so).
    """
    pg.wait_for_function("() => document.getElementById('scene-msg').hidden || document.getElementById('scene').hidden")
    if pg.locator("#scene").is_hidden():
        return
    pg.frame_locator("#scene").locator("canvas").first.wait_for()
    time.sleep(2.0)  # a screenshot, not a test: let the fade-in end


def lecture_session(base: str, token: str | None = None) -> str:
    """A Fig. 16 session whose four lanes have 40-character names, lanes 1 and 2 diverged; played to t = 3 s."""
    cfg = get(base, "/api/presets/fig16_entry_sweep")["config"]
    for lane, name in zip(cfg["lanes"], LONG_NAMES, strict=True):
        lane["name"] = name
    for j in (1, 2):
        cfg["lanes"][j]["H"] = 150.0
    sid = post(base, "/api/sessions", {"config": cfg}, token)["id"]
    post(base, f"/api/sessions/{sid}/transport", {"command": "seek", "t": 3.0}, token)
    return sid


def lecture_shots(browser, base: str, sid: str, who: str, query: str = "") -> list[str]:
    """The session at each lecture size (and, from the control link, with lane 1's H typed into)."""
    errors: list[str] = []
    for size_name, (size, scale) in LECTURE_SIZES.items():
        ctx, pg = new_page(browser, size, errors, device_scale_factor=scale)
        pg.goto(f"{base}/s/{sid}{query}")
        wait_dashboard(pg, timeout=120_000)
        pg.wait_for_function(
            "() => document.querySelectorAll('#stability .margin-row .reason:not([hidden])').length === 2"
        )
        wait_scene(pg)
        shoot(pg, ARTIFACTS / f"lecture-{who}-{size_name}.png")
        if who == "control" and size_name != "125pct":  # the ratio columns: every lane ÷ lane 1
            pg.select_option("#metrics-ref", "0")
            pg.wait_for_function("() => document.querySelectorAll('#metrics .ratio-head').length === 3")
            shoot(pg, ARTIFACTS / f"lecture-{who}-{size_name}-ratios.png")
            pg.select_option("#metrics-ref", "-1")
        if who == "control" and size_name == "1366":
            box = pg.locator(".cell[data-path='H'][data-lane='1'] input[type=text]").first
            box.fill("151")
            shoot(pg, ARTIFACTS / f"lecture-{who}-{size_name}-typed-H.png")
        ctx.close()
    return errors


def main(argv: list[str] | None = None) -> int:
    """Take the screenshots; returns 1 if a page logged a console error."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trust", action="store_true", help="also the safety and role screenshots")
    parser.add_argument("--lecture", action="store_true", help="also four long-named lanes, diverged, zoom, roles")
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="omr-shots-"))
    servers = [start_server(tmp / "data", tmp / "server.log")]
    errors: list[str] = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            errors += readme_shots(browser, servers[0][1])
            if args.trust:
                errors += hostile_shots(browser, servers[0][1])
            if args.trust or args.lecture:
                servers.append(start_server(tmp / "data2", tmp / "server2.log", env=TOKENS))
            if args.trust:
                errors += role_shots(browser, servers[1][1], TOKENS["OMR_TOKEN"], TOKENS["OMR_WATCH_TOKEN"])
            if args.lecture:
                base, control, watch = servers[1][1], TOKENS["OMR_TOKEN"], TOKENS["OMR_WATCH_TOKEN"]
                sid = lecture_session(base, control)
                errors += lecture_shots(browser, base, sid, "control", f"?token={control}")
                errors += lecture_shots(browser, base, sid, "watcher", f"?token={watch}")
            browser.close()
    finally:
        for proc, _ in servers:
            stop_server(proc)
    for e in errors:
        print(f"console error: {e}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
