"""Test helpers: a websocket client that collects protocol messages."""

from __future__ import annotations

import json
import time
from typing import Any

from websockets.sync.client import connect

VISER = "viser-v1.1.1"  # the viewer websocket's subprotocol


class WsClient:
    """A synchronous protocol client with a message log."""

    def __init__(self, url: str, **kw: Any) -> None:
        self.ws = connect(url, max_size=None, open_timeout=10, **kw)
        self.log: list[dict[str, Any]] = []

    def send(self, **msg: Any) -> None:
        msg.setdefault("v", 1)
        self.ws.send(json.dumps(msg))

    def send_raw(self, text: str) -> None:
        self.ws.send(text)

    def recv(self, timeout: float = 10.0) -> dict[str, Any]:
        msg = json.loads(self.ws.recv(timeout=timeout))
        self.log.append(msg)
        return msg

    def until(self, pred, timeout: float = 10.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no matching message; last types {[m['type'] for m in self.log[-10:]]}")
            msg = self.recv(timeout=left)
            if pred(msg):
                return msg

    def close(self) -> None:
        self.ws.close()

    def __enter__(self) -> WsClient:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def of_type(msg_type: str, **fields: Any):
    return lambda m: m["type"] == msg_type and all(m.get(k) == v for k, v in fields.items())


def reach(base: str, sid: str) -> None:
    """Session ``sid`` answers at ``base`` (a proxy in front of its server): page, REST, dashboard websocket
    (a ``hello`` of this session) and viewer page and websocket (viser's scene of this session)."""
    import httpx

    from .viser_wire import camera_message, collect

    with httpx.Client(base_url=base, timeout=30) as c:
        page = c.get(f"/s/{sid}")
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        assert c.get(f"/api/sessions/{sid}").json()["id"] == sid
        assert c.get(f"/api/sessions/{sid}/dynamics").status_code == 200
        assert c.get(f"/viewer/{sid}/").status_code == 200
    ws_base = base.replace("http", "ws", 1)
    with WsClient(f"{ws_base}/ws/{sid}") as ws:
        assert ws.until(of_type("hello"))["session"]["id"] == sid
    with connect(f"{ws_base}/viser-ws/{sid}", subprotocols=[VISER], max_size=None, origin=base) as viser:
        assert viser.subprotocol == VISER
        viser.send(camera_message())
        assert "/lane0/robot" in {m.get("name") for m in collect(viser, 1.0)}
