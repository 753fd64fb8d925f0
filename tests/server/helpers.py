"""Test helpers: a websocket client that collects protocol messages."""

from __future__ import annotations

import json
import time
from typing import Any

from websockets.sync.client import connect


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
