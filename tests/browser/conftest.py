"""Browser-test fixtures: a live server on a free port, Debian's Chromium via Playwright, and a page.

- ``live_server``: ``uvicorn --factory server.main:create_app`` in a subprocess on a free 127.0.0.1 port,
  with its own data directory; waits for ``/api/health`` to say ``ready``.
- ``browser``: headless ``/usr/bin/chromium`` (never a downloaded browser), software WebGL.
- ``page``: a 1366×768 page that records console errors, page errors and every request to another origin,
  and fails its test on any Content-Security-Policy refusal; on failure a screenshot and the HTML go to
  ``artifacts/``.
- ``dashboard``: ``page`` opened on the dashboard, waiting until the session websocket is open and the
  first ``hello`` has been drawn.
"""

from __future__ import annotations

import functools
import json
import os
import re
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import pytest

from .chromium import CHROMIUM, CHROMIUM_ARGS

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "artifacts"


# A wait's timeout bounds a wait on the page's state; it never measures the page. On the shared 2-core machine under
# load (the browser suite beside two busy loops, benchmarks/browser_under_load.py; load averages of 8-28) correct
# pages outlasted the 10-60 s bounds written in the tests, so every Playwright wait, action and wait_async gets at
# least this bound (OMR_BROWSER_WAIT_S; 0 would mean no bound in Playwright and is kept as written).
WAIT_FLOOR_MS = float(os.environ.get("OMR_BROWSER_WAIT_S", "180")) * 1000
WAITS = ("wait_for_function", "wait_for_selector", "wait_for_url", "wait_for_load_state")


def _at_least_the_floor(method):
    @functools.wraps(method)
    def wait(self, *args, timeout=None, **kw):
        return method(self, *args, timeout=timeout if timeout == 0 else max(timeout or 0, WAIT_FLOOR_MS), **kw)

    return wait


def _contexts_at_the_floor(new_context):
    @functools.wraps(new_context)
    def make(self, *args, **kw):
        ctx = new_context(self, *args, **kw)
        ctx.set_default_timeout(WAIT_FLOOR_MS)
        return ctx

    return make


def floor_the_waits(mp: pytest.MonkeyPatch) -> None:
    """Raise every Playwright wait's timeout, and every new context's default, to :data:`WAIT_FLOOR_MS`."""
    from playwright.sync_api import Browser, Frame, Locator, Page

    for cls, names in ((Page, WAITS), (Frame, WAITS), (Locator, ("wait_for",))):
        for name in names:
            mp.setattr(cls, name, _at_least_the_floor(getattr(cls, name)))
    mp.setattr(Browser, "new_context", _contexts_at_the_floor(Browser.new_context))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get_json(url: str, timeout: float = 5.0):
    with urllib.request.urlopen(url, timeout=timeout) as r:  # noqa: S310 (local test server)
        return json.loads(r.read())


def start_server(
    data_dir: Path, log_path: Path, port: int | None = None, env: dict[str, str] | None = None
) -> tuple[subprocess.Popen, str]:
    """Start uvicorn with the app factory (on a free port by default, ``env`` added to its environment, e.g.
    ``OMR_TOKEN``); return (process, base URL) when ready."""
    port = port or free_port()
    base_env = {"OMR_DATA_DIR": str(data_dir), "OMR_MAX_SESSIONS": "1000", "PYTHONUNBUFFERED": "1"}
    env = {**os.environ, **base_env, **(env or {})}  # `env` may override the defaults (OMR_MAX_SESSIONS)
    log = open(log_path, "wb")  # noqa: SIM115 (closed by stop_server)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "--factory",
            "server.main:create_app",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    proc._omr_log = log  # type: ignore[attr-defined]
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            stop_server(proc)
            raise RuntimeError(f"server exited early:\n{log_path.read_text(errors='replace')[-4000:]}")
        try:
            if get_json(f"{base}/api/health", 2).get("status") == "ready":
                return proc, base
        except Exception:  # noqa: BLE001 (not up yet)
            pass
        time.sleep(0.25)
    stop_server(proc)
    raise RuntimeError("server did not become ready in 240 s")


def stop_server(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    proc._omr_log.close()  # type: ignore[attr-defined]


def ensure_uplot() -> None:
    """The page loads uPlot from web/node_modules (npm); install it from the lockfile when missing."""
    dist = ROOT / "web" / "node_modules" / "uplot" / "dist" / "uPlot.esm.js"
    if dist.exists():
        return
    try:
        subprocess.run(["npm", "ci", "--no-audit", "--no-fund"], cwd=ROOT / "web", check=True, timeout=300)
    except (OSError, subprocess.SubprocessError) as e:
        pytest.fail(f"uPlot is missing ({dist}); run `npm ci` in web/ ({e})")


@pytest.fixture(scope="session")
def live_server(tmp_path_factory):
    """Base URL of a live dashboard server (one per test session)."""
    ensure_uplot()
    tmp = tmp_path_factory.mktemp("omr-server")
    proc, base = start_server(tmp / "data", tmp / "server.log")
    yield base
    stop_server(proc)


CONTROL_TOKEN, WATCH_TOKEN = "teacher-secret", "class-watch"


@pytest.fixture(scope="session")
def token_server(tmp_path_factory):
    """Base URL of a second live server run with a control and a watch token."""
    ensure_uplot()
    tmp = tmp_path_factory.mktemp("omr-token-server")
    env = {"OMR_TOKEN": CONTROL_TOKEN, "OMR_WATCH_TOKEN": WATCH_TOKEN}
    proc, base = start_server(tmp / "data", tmp / "server.log", env=env)
    yield base
    stop_server(proc)


@pytest.fixture(scope="session")
def browser():
    """Headless Debian Chromium through Playwright (no downloaded browser)."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p, pytest.MonkeyPatch.context() as mp:
        floor_the_waits(mp)
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


class PageLog:
    """What a page said and asked for."""

    def __init__(self, origin: str) -> None:
        self.origin = origin
        self.console_errors: list[str] = []
        self.foreign: list[str] = []

    def on_console(self, msg) -> None:
        if msg.type == "error":
            self.console_errors.append(f"{msg.text} @ {msg.location}")

    @property
    def csp_violations(self) -> list[str]:
        """Console errors that are Content-Security-Policy refusals (of the page or the viewer iframe)."""
        return [m for m in self.console_errors if "Content Security Policy" in m]

    def on_request(self, req) -> None:
        u = urlparse(req.url)
        if u.scheme in ("data", "blob", "about", "chrome-extension"):
            return
        if f"{u.scheme}://{u.netloc}".replace("ws://", "http://").replace("wss://", "https://") != self.origin:
            self.foreign.append(req.url)


def recorded_page(browser, origin: str, width: int = 1366, height: int = 768, **context):
    """A new context and page whose console errors, page errors and foreign requests go to ``page.omr_log``."""
    ctx = browser.new_context(viewport={"width": width, "height": height}, accept_downloads=True, **context)
    # Actions wait for the page's state (visible, stable, the click delivered); with software WebGL in the
    # viewer iframe on a shared 2-CPU machine that took over 30 s at a load average of 20: the context's default
    # timeout is WAIT_FLOOR_MS (floor_the_waits).
    pg = ctx.new_page()
    log = PageLog(origin)
    pg.on("console", log.on_console)
    pg.on("pageerror", lambda e: log.console_errors.append(f"pageerror: {e}"))
    pg.on("request", log.on_request)
    pg.on("websocket", lambda ws: log.on_request(type("R", (), {"url": ws.url})()))
    pg.omr_log = log  # type: ignore[attr-defined]
    return ctx, pg


@pytest.fixture
def page(browser, live_server, request):
    """A 1366×768 page recording console errors and foreign requests; artifacts saved on failure."""
    ctx, pg = recorded_page(browser, live_server)
    log = pg.omr_log
    yield pg
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        ARTIFACTS.mkdir(exist_ok=True)
        name = request.node.name.replace("/", "_")
        try:
            pg.screenshot(path=str(ARTIFACTS / f"{name}.png"))
            (ARTIFACTS / f"{name}.html").write_text(pg.content())
            (ARTIFACTS / f"{name}.console.txt").write_text("\n".join(log.console_errors + log.foreign))
        except Exception:  # noqa: BLE001 (best effort)
            pass
    ctx.close()
    assert log.csp_violations == [], "a Content-Security-Policy refusal in the console"


def until(pg, probe, timeout: float = 30_000, what: str = "the state"):
    """Poll ``probe()`` (the server's or the page's state) until its value is truthy; return that value.

    Like every Playwright wait here, the bound is at least :data:`WAIT_FLOOR_MS` (``timeout`` in ms, as
    Playwright's); between polls ``pg.wait_for_timeout`` lets Playwright deliver the page's events (websocket
    frames, console messages) that a probe may read.
    """
    bound = max(timeout, WAIT_FLOOR_MS) / 1000
    deadline = time.monotonic() + bound
    while not (value := probe()):
        assert time.monotonic() < deadline, f"still false after {bound:.0f} s: {what}"
        pg.wait_for_timeout(100)
    return value


# The plot boxes (uPlot's .u-over) of the chart shown, [width, height] each, three frames on, or 'folded'
# where the chart area folded (web/js/ui/fold.js).
SHOWN_PLOTS = """() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(() =>
  requestAnimationFrame(() => done(document.body.dataset.folded === '1' ? 'folded'
    : [...document.querySelectorAll('#charts .chart-pane.active .u-over')].filter((e) => e.offsetParent !== null)
        .map((e) => { const r = e.getBoundingClientRect();
          return [Math.round(r.width), Math.round(r.height)]; }))))))"""


def shown_plots(pg):
    """SHOWN_PLOTS once the page has settled: two reads agree and the page has decided whether it folds."""
    last: list = [None]

    def settled():
        now = pg.evaluate(SHOWN_PLOTS)
        same, last[0] = now == last[0], now
        return same and pg.evaluate("() => document.body.dataset.foldSettled === '1'") and now

    return until(pg, settled, what="the chart's plots settled")


def wait_async(pg, fn: str, arg=None, timeout: float = 30_000):
    """Poll an async page function (one returning a Promise, e.g. a fetch) until its value is truthy.

    Playwright's ``wait_for_function`` takes a returned Promise for a truthy value and returns at once, so a
    predicate that has to await goes through ``page.evaluate`` (which awaits it), polled here on the state.
    """
    return until(pg, lambda: pg.evaluate(fn, arg), timeout, fn)


def wait_dashboard(pg, timeout: float = 60_000) -> None:
    """Wait until the session socket is open and the first hello has been applied (a state wait: generous, since
    a shared machine running software WebGL can be slow)."""
    pg.wait_for_selector("#conn[data-level='ok']", timeout=timeout)
    pg.wait_for_selector("#metrics table", timeout=timeout)
    pg.wait_for_selector("#params .param", state="attached", timeout=timeout)


@pytest.fixture
def dashboard(page, live_server):
    """The dashboard opened on a fresh session with the default preset, socket connected."""
    page.goto(live_server + "/")
    wait_dashboard(page)
    return page


# The scene iframe has loaded session ``sid``'s 3D viewer (a wait_for_function predicate, arg = sid).
VIEWER_SHOWS = (
    "(sid) => document.getElementById('scene').dataset.sid === sid && document.getElementById('scene-msg').hidden"
)


def sid_of(page) -> str:
    """The session id in a dashboard page's URL (/s/<id>)."""
    m = re.search(r"/s/([\w.-]+)", page.url)
    assert m, page.url
    return m.group(1)
