"""Page figures of design.md §6, measured in headless Debian Chromium (software WebGL) at 1366×768.

Prints:

- time from opening the page to the first chart frame drawn (server warm), bar ≤ 2 s, for a session that
  is already running (``/s/{sid}``) and for a fresh page (``/``, which creates a session and draws its
  first samples when they arrive);
- while 2 lanes stream at 1x: long tasks (PerformanceObserver ``longtask`` in the page and in the viser
  iframe), bar: none > 50 ms; chart work per animation frame (``performance.now`` around the batch of
  ``setData`` calls, the ``chart-batch`` measures of ``web/js/chartset.js``), bar ≤ 8 ms; the scene's
  frame rate (``requestAnimationFrame`` inside the viser iframe), bar ≥ 15 fps.

With ``--lag``, instead: the lag of the displayed time (the page's ``body[data-t]`` against the server's ``t``,
read right after each other every 0.25 s) while 2 lanes play at 4x on a busy machine (``--hogs`` CPU-bound
processes beside it, each ended after the run), with the 3D viewer and with its iframe blocked; bar: median and
95th percentile <= 0.5 s with the viewer. The page's and the viewer's frame rates go beside it. The run plays as
soon as the viewer has its nodes (a page opened on a playing run: the viewer's first frames, its shader compiles,
fall in the run), or ``--warm`` seconds later (a page opened before the teacher plays). ``--compositing gpu``
starts Chromium without ``--disable-gpu``: it then composites the page in its GPU process (SwiftShader here) as a
browser with a graphics card does, so the viewer's canvas is drawn into the page there instead of being read back
(``ReadPixels``) into the page's software compositor on every frame; the default, ``software``, is what the
browser tests run.

Usage: ``python benchmarks/page_perf.py [--url http://127.0.0.1:8000] [--seconds 15]
[--lag [--hogs 2] [--warm 8] [--quality 2] [--compositing gpu]]``.
Without ``--url`` a server is started on a free port (``omr-dashboard``, as a user runs it) and stopped at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import urllib.request

from _harness import CHROMIUM, CHROMIUM_ARGS, ServerProcess, percentile

# Runs in every frame (page and viser iframe) before its scripts.
INIT = """
(() => {
  window.__perf = { longtasks: [], rafs: [] };
  try {
    new PerformanceObserver((l) => {
      for (const e of l.getEntries()) window.__perf.longtasks.push({ d: e.duration, who: e.name });
    }).observe({ type: 'longtask', buffered: true });
  } catch (e) {}
  if (location.pathname.startsWith('/viewer/')) {
    const tick = (t) => { window.__perf.rafs.push(t); requestAnimationFrame(tick); };
    requestAnimationFrame(tick);
  } else {
    window.__perf.batches = [];
    try {
      new PerformanceObserver((l) => {
        for (const e of l.getEntries()) if (e.name === 'chart-batch') window.__perf.batches.push(e.duration);
      }).observe({ type: 'measure', buffered: true });
    } catch (e) {}
  }
})();
"""


def request(url: str, body: dict | None = None, method: str | None = None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(
        url, data=data, method=method or ("POST" if data else "GET"), headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=10) as r:  # noqa: S310 (local server)
        return json.loads(r.read() or b"null")


def first_frame_ms(page, url: str) -> float:
    page.goto(url)
    page.wait_for_function("() => document.body.dataset.firstFrame === '1'", timeout=30_000)
    return page.evaluate("performance.getEntriesByName('first-frame-drawn')[0].startTime")


PAGE_FPS = """() => new Promise((done) => { const t0 = performance.now(); let n = 0;
  const tick = () => { n += 1; if (performance.now() - t0 < 2000) requestAnimationFrame(tick);
    else done((n * 1000) / (performance.now() - t0)); }; requestAnimationFrame(tick); })"""


def display_lag(
    browser, base: str, preset: str, seconds: float, viewer: bool, warm: float = 0.0, quality: str = "auto"
) -> dict:
    """Play ``preset`` (its horizon long enough to play through) at 4x in a fresh page, ``warm`` seconds after
    its viewer has its nodes, and sample server t − displayed t for ``seconds`` (after 4 s)."""
    config = request(f"{base}/api/presets/{preset}")["config"]
    config["scenario"]["horizon"] = 4 * (seconds + 15)
    sid = request(f"{base}/api/sessions", {"config": config})["id"]
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    ctx.add_init_script(INIT)
    page = ctx.new_page()
    if not viewer:
        page.route("**/viewer/**", lambda route: route.abort())
    page.goto(f"{base}/s/{sid}")
    page.wait_for_selector("#conn[data-level='ok']", timeout=60_000)
    if viewer:
        page.wait_for_function(
            "() => { const f = document.getElementById('scene').contentWindow;"
            " return f && f.__viserMutable && Object.keys(f.__viserMutable.nodeRefFromName || {}).length > 3; }",
            timeout=60_000,
        )
    page.select_option("#scene-quality", quality)
    page.wait_for_timeout(warm * 1000)  # the viewer's first frames (shader compiles) before the run plays
    request(f"{base}/api/sessions/{sid}/transport", {"command": "speed", "speed": 4.0})
    request(f"{base}/api/sessions/{sid}/transport", {"command": "play"})
    page.wait_for_timeout(4000)  # the viewer adapts its render scale, the charts fill
    lags, fps = [], []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t_server = request(f"{base}/api/sessions/{sid}")["t"]
        lags.append(t_server - float(page.evaluate("Number(document.body.dataset.t || 0)")))
        if len(lags) % 8 == 0:
            fps.append(page.evaluate(PAGE_FPS))
        time.sleep(0.25)
    scale = page.evaluate("document.body.dataset.sceneScale")
    scene = next((f for f in page.frames if "/viewer/" in f.url), None) if viewer else None
    rafs = scene.evaluate("window.__perf.rafs.slice(-200)") if scene else []
    scene_fps = (len(rafs) - 1) / ((rafs[-1] - rafs[0]) / 1000) if len(rafs) > 1 else float("nan")
    request(f"{base}/api/sessions/{sid}", method="DELETE")
    ctx.close()
    page_fps = statistics.median(fps) if fps else float("nan")
    return {"lags": lags, "page_fps": page_fps, "scene_fps": scene_fps, "scale": scale}


def chromium_args(args) -> list[str]:
    """The browser tests' Chromium flags; ``--compositing gpu``: without ``--disable-gpu`` (GPU compositing)."""
    return [a for a in CHROMIUM_ARGS if args.compositing == "software" or a != "--disable-gpu"]


def lag_main(base: str, args) -> None:
    """The --lag figures: two runs each with the viewer and with it blocked, alternating, hogs running."""
    from playwright.sync_api import sync_playwright

    hog = f"import time\nend = time.time() + {8 * (args.seconds + 20)}\nwhile time.time() < end: pass"
    hogs = [subprocess.Popen([sys.executable, "-c", hog]) for _ in range(args.hogs)]
    runs = {True: [], False: []}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=chromium_args(args))
            for viewer in (True, False, True, False):
                runs[viewer].append(
                    display_lag(browser, base, args.preset, args.seconds, viewer, args.warm, args.quality)
                )
            browser.close()
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    print(
        f"displayed-time lag at 4x (headless Chromium, software WebGL, {args.compositing} compositing, 1366x768,"
        f" {args.hogs} CPU hogs beside it;"
        f" play {args.warm:g} s after the viewer has its nodes)"
    )
    for viewer, label in ((True, "with the 3D viewer"), (False, "viewer blocked    ")):
        for r in runs[viewer]:
            lags = r["lags"]
            print(
                f"  {label}: lag median {statistics.median(lags):.3f} s, p95 {percentile(lags, 95):.3f} s,"
                f" max {max(lags):.3f} s over {len(lags)} samples; page {r['page_fps']:.0f} fps,"
                f" viewer {r['scene_fps']:.1f} fps at render scale 1/{r['scale']}   (bar: median and p95 <= 0.5 s)"
            )
    print(f"  machine load average (1 min) at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--url", default=None, help="use a running server instead of starting one")
    ap.add_argument("--seconds", type=float, default=15.0, help="measurement window while streaming")
    ap.add_argument("--preset", default="fig8_figure_eight", help="a preset with 2 lanes")
    ap.add_argument("--scene-rate", type=float, default=None, help="OMR_SCENE_RATE of the started server [Hz]")
    ap.add_argument("--lag", action="store_true", help="measure the displayed-time lag at 4x instead")
    ap.add_argument("--hogs", type=int, default=2, help="CPU-bound processes beside --lag")
    ap.add_argument("--quality", default="auto", help="--lag: the 3D render quality (auto, 1, 1.5, 2)")
    ap.add_argument("--compositing", choices=("software", "gpu"), default="software", help="Chromium's compositor")
    ap.add_argument("--warm", type=float, default=0.0, help="--lag: seconds the viewer draws before the run plays")
    args = ap.parse_args()
    server = None
    base = args.url
    if base is None:
        server = ServerProcess(**({"OMR_SCENE_RATE": str(args.scene_rate)} if args.scene_rate else {}))
        server.wait_ready()
        base = server.base
    if args.lag:
        try:
            lag_main(base, args)
        finally:
            if server is not None:
                server.stop()
        return
    from playwright.sync_api import sync_playwright

    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=chromium_args(args))
            ctx = browser.new_context(viewport={"width": 1366, "height": 768})
            ctx.add_init_script(INIT)
            page = ctx.new_page()
            # Warm-up: one full page load so the server and the browser caches are warm.
            page.goto(base + "/")
            page.wait_for_selector("#conn[data-level='ok']", timeout=30_000)
            # 1) Opening a running session: first frame drawn.
            s = request(base + "/api/sessions", {"preset": args.preset})
            request(f"{base}/api/sessions/{s['id']}/transport", {"command": "play"})
            time.sleep(1.0)
            t_running = first_frame_ms(page, f"{base}/s/{s['id']}")
            # 2) Opening a fresh page: it creates a session; the first frame is drawn when samples exist.
            page.goto("about:blank")
            page.goto(base + f"/?preset={args.preset}")
            page.wait_for_selector("#conn[data-level='ok']", timeout=30_000)
            page.click("#btn-play")
            page.wait_for_function("() => document.body.dataset.firstFrame === '1'", timeout=30_000)
            t_fresh = page.evaluate("performance.getEntriesByName('first-frame-drawn')[0].startTime")
            # 3) Streaming at 1x with 2 lanes: long tasks, chart work per frame, scene fps.
            page.goto(f"{base}/s/{s['id']}")
            page.wait_for_selector("#conn[data-level='ok']", timeout=30_000)
            page.wait_for_function(
                "() => { const f = document.getElementById('scene').contentWindow;"
                " return f && f.__viserMutable && Object.keys(f.__viserMutable.nodeRefFromName || {}).length > 3; }",
                timeout=30_000,
            )
            request(f"{base}/api/sessions/{s['id']}/transport", {"command": "reset"})
            time.sleep(0.3)
            request(f"{base}/api/sessions/{s['id']}/transport", {"command": "speed", "speed": 1.0})
            request(f"{base}/api/sessions/{s['id']}/transport", {"command": "play"})
            page.wait_for_timeout(6000)  # settle: the reset rebuilds the charts, the scene adapts its render scale
            reset = "window.__perf.longtasks = []; window.__perf.batches = [];"
            page.evaluate(reset)
            scene = next(f for f in page.frames if "/viewer/" in f.url)
            scene.evaluate("window.__perf.longtasks = []; window.__perf.rafs = [];")
            t0 = request(f"{base}/api/sessions/{s['id']}")["t"]
            page.wait_for_timeout(args.seconds * 1000)
            t1 = request(f"{base}/api/sessions/{s['id']}")["t"]
            scale = page.evaluate("document.body.dataset.sceneScale")
            page_perf = page.evaluate("window.__perf")
            scene_perf = scene.evaluate("({rafs: window.__perf.rafs})")
            browser.close()
    finally:
        if server is not None:
            server.stop()

    batches = page_perf["batches"]
    rafs = scene_perf["rafs"]
    fps = (len(rafs) - 1) / ((rafs[-1] - rafs[0]) / 1000) if len(rafs) > 1 else 0.0
    # The page and the same-origin viser iframe share one main thread: the page's observer sees every long
    # task, named "self" when the page's own code ran it and "same-origin-descendant" when the scene did.
    long_page = [e["d"] for e in page_perf["longtasks"] if e["who"] == "self"]
    long_scene = [e["d"] for e in page_perf["longtasks"] if e["who"] != "self"]
    long_all = long_page + long_scene
    rtf = (t1 - t0) / args.seconds
    print("page figures (headless Chromium, software WebGL, 1366x768, 2 lanes at 1x)")
    print(f"  open running session -> first frame drawn : {t_running:8.0f} ms   (bar <= 2000 ms)")
    print(f"  open fresh page -> first frame drawn      : {t_fresh:8.0f} ms   (includes creating the session and play)")
    print(
        f"  streaming window                          : {args.seconds:.0f} s wall,"
        f" {t1 - t0:.2f} s simulated (rtf {rtf:.2f})"
    )
    print(
        f"  long tasks > 50 ms                        : {len(long_all)}"
        f" (page's own code {len(long_page)}, longest {max(long_page, default=0):.0f} ms;"
        f" viser iframe {len(long_scene)}, longest {max(long_scene, default=0):.0f} ms)   (bar: none)"
    )
    mean = statistics.fmean(batches) if batches else float("nan")
    print(
        f"  chart work per animation frame            : mean {mean:.2f} ms, p95 {percentile(batches, 95):.2f} ms,"
        f" max {max(batches, default=float('nan')):.2f} ms over {len(batches)} frames   (bar <= 8 ms)"
    )
    print(
        f"  scene frame rate (rAF in viser iframe)    : {fps:.1f} fps   (bar >= 15 fps;"
        f" adaptive render scale 1/{scale} per axis)"
    )
    print(f"  machine load average (1 min) at the end   : {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
