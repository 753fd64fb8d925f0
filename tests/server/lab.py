"""A lab for tests: ``omr-dashboard --workers N`` in a subprocess with the real HAProxy (docs/deploy.md §3)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from server.workers import haproxy_binary

from .conftest import free_port

ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 180  # bounds on start-up (kernels load in each worker) and on noticing a death, not sleeps


def until(what, predicate, timeout: float = WAIT_S):
    deadline = time.monotonic() + timeout
    while not (value := predicate()):
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)
    return value


def children_of(pid: int) -> list[int]:
    """Direct children of ``pid`` (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(stat[1]) == pid and stat[0] not in "ZX":
                out.append(int(entry.name))
    return out


def worker_pid(lab: subprocess.Popen, tag: str) -> int:
    """The worker process of ``tag`` (its environment holds OMR_NODE=tag)."""
    for pid in children_of(lab.pid):
        try:
            environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"OMR_NODE={tag}".encode() in environ:
            return pid
    raise AssertionError(f"no worker {tag} among {children_of(lab.pid)}")


def start_lab(folder: Path, workers: int = 2, *args: str, sigint_ignored: bool = False) -> tuple[str, subprocess.Popen]:
    """``omr-dashboard --workers N [args]`` in a subprocess on a free port; its address once it is ready.

    ``sigint_ignored`` starts it with SIGINT ignored, as a non-interactive shell starts a background job.
    """
    if haproxy_binary() is None:
        pytest.skip("the haproxy binary is not installed (apt-get install haproxy; scripts/test.sh tries to)")
    port = free_port()
    command = [sys.executable, "-m", "server.main", "--workers", str(workers), "--port", str(port)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with (folder / "lab.log").open("wb") as log:
        proc = subprocess.Popen(
            [*command, "--data-dir", str(folder / "data"), *args],
            cwd=ROOT,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            preexec_fn=(lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint_ignored else None,  # noqa: PLW1509
        )
    base = f"http://127.0.0.1:{port}"

    def ready() -> bool:
        assert proc.poll() is None, (folder / "lab.log").read_text()
        try:
            return httpx.get(f"{base}/api/health", timeout=5).json()["status"] == "ready"
        except (httpx.HTTPError, ValueError):
            return False

    try:
        until("the lab to start", ready)
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    return base, proc


def stop_lab(proc: subprocess.Popen, folder: Path) -> int:
    """Ctrl-C the lab started in ``folder`` and its exit code, waiting at most ``WAIT_S`` (the lab tests' bound,
    not a sleep: quiet, a lab stops in 1.5-2.3 s). A lab still running then is killed, and the test fails with its
    log (a lab that ignored Ctrl-C once outlived its test by an hour)."""
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        log = (folder / "lab.log").read_text(errors="replace")[-3000:]
        raise AssertionError(f"the lab did not exit within {WAIT_S} s of Ctrl-C; its log ends:\n{log}") from None


def all_exited(pids: list[int]) -> bool:
    return not any(Path(f"/proc/{p}").exists() for p in pids)
