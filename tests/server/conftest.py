"""Fixtures: a live uvicorn server on a free loopback port, with its own data directory."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import httpx
import pytest
import uvicorn

from server.config import Settings
from server.main import create_app

# How long a server may take to start and warm its kernels: a bound, not a wait (the loops below poll the state).
# A fresh numba cache compiles ~40 s of CPU, and on a shared 2-core machine under load that can take minutes.
START_TIMEOUT_S = 600


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bound_socket() -> socket.socket:
    """A socket bound to a free 127.0.0.1 port and held from now on (no window for another process to take
    the port between choosing and binding it, as there is with :func:`free_port`)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    return sock


class LiveServer:
    """uvicorn in a thread, serving ``create_app(settings)``."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.socket = bound_socket()
        self.port = self.socket.getsockname()[1]
        self.base = f"http://127.0.0.1:{self.port}"
        self.ws_base = f"ws://127.0.0.1:{self.port}"
        self.app = create_app(settings)
        config = uvicorn.Config(
            self.app,
            host="127.0.0.1",
            port=self.port,
            log_level="warning",
            ws="websockets-sansio",
            ws_per_message_deflate=False,
            lifespan="on",
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.socket]}, daemon=True)

    def start(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("server did not start")
            time.sleep(0.02)
        with httpx.Client(base_url=self.base, timeout=30) as c:
            while not self._ready(c):
                if time.monotonic() > deadline:
                    raise RuntimeError("kernels did not warm")
                time.sleep(0.05)
        return self

    @staticmethod
    def _ready(c: httpx.Client) -> bool:
        """Whether /api/health says ready; a slow answer while the kernels compile (load average 35: over 5 s) is a
        "not yet", not a failure."""
        try:
            return c.get("/api/health").json()["status"] == "ready"
        except httpx.TimeoutException:
            return False

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=15)
        self.socket.close()

    @property
    def manager(self):
        return self.app.state.manager

    def client(self, **kw) -> httpx.Client:
        return httpx.Client(base_url=self.base, timeout=20, **kw)


def make_server(tmp_path_factory, **overrides) -> LiveServer:
    data = tmp_path_factory.mktemp("data")
    return LiveServer(Settings(data_dir=data, **overrides)).start()


@pytest.fixture(scope="module")
def live(tmp_path_factory) -> Iterator[LiveServer]:
    server = make_server(tmp_path_factory)
    yield server
    server.stop()


@pytest.fixture
def http(live) -> Iterator[httpx.Client]:
    with live.client() as c:
        yield c
