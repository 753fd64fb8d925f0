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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LiveServer:
    """uvicorn in a thread, serving ``create_app(settings)``."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.port = free_port()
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
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def start(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 60
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("server did not start")
            time.sleep(0.02)
        with httpx.Client(base_url=self.base) as c:
            while c.get("/api/health").json()["status"] != "ready":
                if time.monotonic() > deadline:
                    raise RuntimeError("kernels did not warm")
                time.sleep(0.05)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=15)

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
