"""Issue 19 item 14: a server killed with SIGKILL leaves no process behind (tune workers, resource tracker)."""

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
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")


def _stat(pid: int) -> tuple[str, int] | None:
    """State letter and parent pid of a process (None once it is gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()
    return fields[0], int(fields[1])


def _children(pid: int) -> list[int]:
    return [
        int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit() and (_stat(int(p.name)) or ("", 0))[1] == pid
    ]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")  # a zombie has exited and waits to be reaped


def _wait(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.1)


def test_tune_workers_exit_when_the_server_is_killed(tmp_path):
    """Start a server with a running sweep in worker processes, SIGKILL it: every child exits on its own."""
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMR_SCENE": "false"}
    children: list[int] = []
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
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        base = f"http://127.0.0.1:{port}"

        def ready() -> bool:
            assert proc.poll() is None, "the server exited"
            try:
                return httpx.get(f"{base}/api/health", timeout=1).json()["status"] == "ready"
            except httpx.HTTPError:
                return False

        _wait(ready, 120, "the server did not start")
        config = httpx.get(f"{base}/api/presets/fig8_figure_eight", timeout=10).json()["config"]
        config["scenario"]["horizon"] = 20.0
        spec = {"kind": "sweep", "axes": [{"name": "lane.k1", "low": 1.0, "high": 9.0, "steps": 40}]}
        r = httpx.post(f"{base}/api/tune/jobs", json={"spec": spec, "config": config}, timeout=10)
        assert r.status_code == 201, r.text
        job = r.json()["id"]

        def working() -> bool:
            return httpx.get(f"{base}/api/tune/jobs/{job}", timeout=5).json()["done"] >= 1

        _wait(working, 180, "the job's worker did not finish a point")
        children += _children(proc.pid)
        kinds = {pid: _cmdline(pid) for pid in children}
        assert any("spawn_main" in c for c in kinds.values()), kinds  # a worker process
        assert any("resource_tracker" in c for c in kinds.values()), kinds
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        _wait(lambda: not any(_alive(pid) for pid in children), 30, f"children still alive: {kinds}")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in children:  # on failure: leave no process of this test behind
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
