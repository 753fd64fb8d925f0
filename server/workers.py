"""``omr-dashboard --workers N``: sessions in N worker processes behind HAProxy (docs/deploy.md §3).

One Python process runs the simulation threads of its sessions under one GIL, so it uses about one core.
With ``--workers N`` the command starts N servers on free loopback ports, each ``--workers 1 --node TAG``
(worker k: ``w{k}``, or ``{node}w{k}`` with ``--node``), and HAProxy in front on ``--host:--port`` with the
configuration of :mod:`server.haproxy`: every request naming a session goes to the worker of its id's tag,
creation to the worker with the fewest open connections, the rest to the first worker. HAProxy forwards in
C; the workers share the run library directory as hosts do.

This process supervises: a worker that exits is noticed within :data:`POLL_S`, its tag is retired (HAProxy is
reloaded with a rule that answers its sessions 410 ``gone``, saying what happened and what to do) and a
replacement with the next tag starts. Until the reload, HAProxy's own health check answers them 503
``unavailable``. Ctrl-C (or SIGTERM) stops HAProxy and the workers; they also stop if this process is killed.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from . import haproxy
from .config import Settings

POLL_S = 0.2  # how often the workers are looked at
START_S = 120.0  # a worker's port must open within this (a cold numba cache compiles for about a minute)
MAX_GONE = 64  # retired tags kept in the HAProxy configuration (older ones answer 404 not_found)
MAX_RESTARTS = 8  # replacements within RESTART_WINDOW_S at most; beyond, the command gives up
RESTART_WINDOW_S = 60.0
PR_SET_PDEATHSIG = 1
MAX_NODE_WITH_WORKERS = 8  # --node, so that {node}w{k} stays a tag (12 characters) up to worker 999


def haproxy_binary() -> str | None:
    """The ``haproxy`` executable (PATH, then /usr/sbin), or None."""
    return shutil.which("haproxy", path=os.pathsep.join([os.environ.get("PATH", ""), "/usr/sbin", "/sbin"]))


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """The child gets SIGTERM when this process dies, even by SIGKILL (Linux prctl)."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@dataclass
class Worker:
    """One worker process: its tag, loopback port and process."""

    tag: str
    port: int
    proc: subprocess.Popen
    started: float = field(default_factory=time.monotonic)


class Lab:
    """The worker processes and HAProxy in front of them.

    Parameters
    ----------
    settings : Settings
        The command's settings; ``host`` and ``port`` are HAProxy's, the rest is passed to every worker.
    workers : int
        How many worker processes.
    binary : str
        The HAProxy executable.
    """

    def __init__(self, settings: Settings, workers: int, binary: str) -> None:
        self.settings, self.binary = settings, binary
        self.prefix = settings.node or ""
        self.next_index = 0
        self.workers: list[Worker] = []
        self.gone: dict[str, str] = {}
        self.restarts: list[float] = []
        self.folder = Path(tempfile.mkdtemp(prefix="omr-lab-"))
        self.config_path = self.folder / "haproxy.cfg"
        self.proxy: subprocess.Popen | None = None
        self.stopping = False
        for _ in range(workers):
            self.workers.append(self._spawn())

    # --- processes -------------------------------------------------------------------------------------

    def _env(self, tag: str, port: int) -> dict[str, str]:
        """A worker's settings, in its environment (the tokens stay out of the process list)."""
        s = self.settings
        names = list(s.allowed_hosts)
        if haproxy.bind_host(s.host) is not None:
            names.append(s.host)  # the name clients use reaches the worker in the Host header
        env = {**os.environ, "OMR_HOST": "127.0.0.1", "OMR_PORT": str(port), "OMR_NODE": tag}
        env |= {"OMR_DATA_DIR": str(Path(s.data_dir).resolve()), "OMR_ALLOWED_HOSTS": ",".join(names)}
        env["OMR_SCENE"] = "true" if s.scene else "false"
        for name in ("OMR_TOKEN", "OMR_WATCH_TOKEN"):
            env.pop(name, None)
        if s.token:
            env |= {"OMR_TOKEN": s.token, "OMR_WATCH_TOKEN": s.watch_token or ""}
        return env

    def _spawn(self) -> Worker:
        tag = f"{self.prefix}w{self.next_index}"
        Settings(node=tag)  # a --node too long for its worker tags is refused here, with pydantic's message
        self.next_index += 1
        port = _free_port()
        command = [sys.executable, "-m", "server.main", "--workers", "1"]
        # stdout (its banner, with its loopback port) is not the command's; its warnings and errors are (stderr)
        proc = subprocess.Popen(  # noqa: PLW1509
            command, env=self._env(tag, port), stdout=subprocess.DEVNULL, preexec_fn=_die_with_parent
        )
        return Worker(tag, port, proc)

    def _write_config(self) -> None:
        servers = [(w.tag, f"127.0.0.1:{w.port}") for w in self.workers]
        bind = f"{haproxy.bind_host(self.settings.host) or ''}:{self.settings.port}"
        text = haproxy.config(servers, bind, self.gone)
        tmp = self.config_path.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(self.config_path)

    def start(self) -> None:
        """Wait for every worker's port, then start HAProxy on the command's address."""
        deadline = time.monotonic() + START_S
        while not all(_listening(w.port) for w in self.workers):
            dead = [w.tag for w in self.workers if w.proc.poll() is not None]
            if dead or time.monotonic() > deadline:
                raise RuntimeError(f"worker {dead or 'start'} failed: see the messages above")
            time.sleep(POLL_S)
        self._write_config()
        command = [self.binary, "-W", "-db", "-q", "-f", str(self.config_path)]
        self.proxy = subprocess.Popen(command, preexec_fn=_die_with_parent)  # noqa: PLW1509

    def check(self) -> list[str]:
        """Replace every worker that has exited; the tags retired (HAProxy reloaded when there are any)."""
        dead = [w for w in self.workers if w.proc.poll() is not None]
        if not dead:
            return []
        now = time.monotonic()
        self.restarts = [t for t in self.restarts if now - t < RESTART_WINDOW_S] + [now] * len(dead)
        if len(self.restarts) > MAX_RESTARTS:
            raise RuntimeError(f"{len(self.restarts)} workers exited within {RESTART_WINDOW_S:.0f} s: giving up")
        when = datetime.now(UTC).strftime("%H:%M:%S UTC")
        for w in dead:
            self.gone[w.tag] = (
                f"worker {w.tag} that held this session stopped at {when} (exit code {w.proc.returncode}) and its "
                "sessions are lost; open a new session at /"
            )
            self.workers[self.workers.index(w)] = fresh = self._spawn()
            print(f"omr-dashboard: worker {w.tag} exited ({w.proc.returncode}); {fresh.tag} replaces it", flush=True)
        while len(self.gone) > MAX_GONE:
            self.gone.pop(next(iter(self.gone)))
        deadline = time.monotonic() + START_S
        while not all(_listening(w.port) for w in self.workers) and time.monotonic() < deadline:
            time.sleep(POLL_S)
        self._write_config()
        if self.proxy is not None:
            self.proxy.send_signal(signal.SIGUSR2)  # master-worker reload: open connections stay
        return [w.tag for w in dead]

    def run(self) -> None:
        """Start, then supervise until SIGINT or SIGTERM (or HAProxy exits); stop everything."""
        signal.signal(signal.SIGTERM, lambda *_: self._stop_soon())
        # Ctrl-C stops the lab even if it was started with SIGINT ignored, as a non-interactive shell starts a
        # background job (`omr-dashboard --workers 2 &` in a script): Python then leaves SIGINT ignored, and the
        # command would outlive every Ctrl-C (uvicorn, in each worker, sets its own handler too).
        signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            self.start()
            while not self.stopping and self.proxy.poll() is None:
                self.check()
                time.sleep(POLL_S)
        except KeyboardInterrupt:
            self.stopping = True
        finally:
            self.stop()
        if not self.stopping:  # the loop ended because HAProxy exited on its own: nothing serves the port
            raise SystemExit(f"omr-dashboard: HAProxy exited ({self.proxy.returncode}); the workers were stopped")

    def _stop_soon(self) -> None:
        self.stopping = True

    def stop(self) -> None:
        """Stop HAProxy and every worker (SIGINT: uvicorn's graceful stop), killing what lingers past 15 s."""
        procs = [w.proc for w in self.workers] + ([self.proxy] if self.proxy else [])
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT if p is not self.proxy else signal.SIGTERM)
        deadline = time.monotonic() + 15
        for p in procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        shutil.rmtree(self.folder, ignore_errors=True)
