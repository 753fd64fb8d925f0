"""``omr-dashboard`` starts on the given port, serves health, and shuts down cleanly on Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.server.conftest import free_port

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_cli_serves_and_stops_on_ctrl_c(tmp_path):
    """The command binds 127.0.0.1:PORT, reports ready, and exits 0 on SIGINT with sessions open."""
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from server.main import main; main()",
            "--workers",
            "1",
            "--port",
            str(port),
            "--data-dir",
            str(tmp_path),
        ],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{base}/api/health", timeout=1).json()["status"] == "ready":
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.1)
        sid = httpx.post(f"{base}/api/sessions", json={}, timeout=10).json()["id"]
        httpx.post(f"{base}/api/sessions/{sid}/transport", json={"command": "play"}, timeout=10)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=15)
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert f"http://127.0.0.1:{port}/" in out.decode() and "viser" not in out.decode().lower()
    assert "Traceback" not in err.decode()


def test_main_parses_options(monkeypatch):
    """--host/--port/--token/--data-dir reach the settings given to uvicorn."""
    import uvicorn

    import server.main as m

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(kw, app=app))
    m.main(["--workers", "1", "--host", "127.0.0.1", "--port", "8123", "--token", "t", "--data-dir", "/tmp/x"])
    assert seen["host"] == "127.0.0.1" and seen["port"] == 8123
    settings = seen["app"].state.settings
    assert settings.token == "t" and str(settings.data_dir) == "/tmp/x"


def test_watch_token_flag_and_banner(monkeypatch, capsys):
    """--watch-token reaches the settings; without it a random one is drawn; both links are printed."""
    import uvicorn

    import server.main as m

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(kw, app=app))
    m.main(["--workers", "1", "--port", "8124", "--token", "t0", "--watch-token", "w0"])
    assert seen["app"].state.settings.watch_token == "w0"
    out = capsys.readouterr().out
    assert "control link http://127.0.0.1:8124/?token=t0" in out and "watch token w0" in out
    m.main(["--workers", "1", "--port", "8124", "--token", "t0"])
    drawn = seen["app"].state.settings.watch_token
    assert drawn and drawn != "t0" and len(drawn) >= 20
    assert f"watch token {drawn}" in capsys.readouterr().out
    m.main(["--workers", "1", "--port", "8124"])
    assert "everyone controls" in capsys.readouterr().out


def test_watch_token_settings_are_checked():
    """A watch token needs a control token and must differ from it."""
    from pydantic import ValidationError

    from server.config import Settings

    with pytest.raises(ValidationError, match="needs token"):
        Settings(watch_token="w")
    with pytest.raises(ValidationError, match="differ"):
        Settings(token="same", watch_token="same")
    assert Settings().watch_token is None
