"""Websocket clients of one session: bounded send queues, slow-client ``resync`` (docs/protocol.md §5.3).

The hub lives on the event loop. The session's worker thread posts already serialised messages to it
through the loop's :class:`Outbox`, shared by every session on the loop (one wake-up of the loop for
everything any of them posted until the loop runs it); each
client has one sender task draining a deque of at most ``maxlen`` items. When a client's deque overflows
it is cleared and the client is flagged; everything for it is then dropped until its socket drains, when it
asks the session for one ``resync`` (built in the worker, so it is ordered with the frames that follow it).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import time
import weakref
from collections import deque
from collections.abc import Callable
from typing import Any

from fastapi import WebSocket

_ids = itertools.count(1)


class Outbox:
    """Calls posted from a worker thread, run on the event loop in the order posted.

    ``loop.call_soon_threadsafe`` wakes the loop's thread (a system call and a thread switch, made while
    holding the GIL) for every message; the outbox wakes it once per batch: a post finding a run already
    scheduled only appends. Safe for one or more posting threads: the sessions on one loop share its outbox
    (:meth:`of`), so a wake-up carries what all of them posted meanwhile, each session's calls in its order.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = weakref.ref(loop)  # weak: the loop's entry in ``_outboxes`` (a weak key) must not keep it alive
        self._calls: deque[tuple[Callable[..., Any], tuple[Any, ...]]] = deque()
        self._scheduled = False

    @classmethod
    def of(cls, loop: asyncio.AbstractEventLoop) -> Outbox:
        """The outbox of ``loop``, made at its first use (two made at once by a race only cost a wake-up more)."""
        outbox = _outboxes.get(loop)
        if outbox is None:
            outbox = _outboxes[loop] = cls(loop)
        return outbox

    def post(self, fn: Callable[..., Any], *args: Any) -> None:
        """Queue ``fn(*args)`` for the loop (dropped if the loop is closed: the server is shutting down)."""
        self._calls.append((fn, args))  # appended before the flag is read: a run that clears it will see it
        if not self._scheduled:
            self._scheduled = True
            loop = self._loop()
            try:
                if loop is None:
                    raise RuntimeError("the event loop is gone")
                loop.call_soon_threadsafe(self._run)
            except RuntimeError:
                self._calls.clear()

    def _run(self) -> None:
        self._scheduled = False
        while self._calls:
            fn, args = self._calls.popleft()
            try:
                fn(*args)
            except Exception as exc:  # noqa: BLE001 - one failing call must not hold back the others
                loop = self._loop()
                if loop is not None:
                    loop.call_exception_handler({"message": f"outbox call {fn!r} failed", "exception": exc})


_outboxes: weakref.WeakKeyDictionary[asyncio.AbstractEventLoop, Outbox] = weakref.WeakKeyDictionary()


class Client:
    """One websocket client of a session."""

    def __init__(self, ws: WebSocket | None, role: str, maxlen: int) -> None:
        self.id = next(_ids)
        self.ws = ws
        self.role = role
        self.maxlen = maxlen
        self.queue: deque[str] = deque()
        self.wakeup = asyncio.Event()
        self.needs_resync = False
        self.resync_requested = False
        self.stuck_since: float | None = None
        self.decimation = 1
        self.window = 30.0
        self.max_points = 3000
        self.sent = 0
        self.dropped = 0
        self.closed = False
        self.task: asyncio.Task | None = None

    def put(self, text: str) -> None:
        """Queue a message; overflow clears the queue and flags a resync."""
        if self.closed or self.needs_resync:
            self.dropped += 1
            return
        if len(self.queue) >= self.maxlen:
            self.dropped += len(self.queue) + 1
            self.queue.clear()
            self.needs_resync = True
            self.stuck_since = time.monotonic()
        else:
            self.queue.append(text)
        self.wakeup.set()

    def put_front(self, text: str) -> None:
        """Deliver a resync: clears the flag, queues it first."""
        self.needs_resync = False
        self.resync_requested = False
        self.stuck_since = None
        self.queue.appendleft(text)
        self.wakeup.set()


class Hub:
    """The clients of one session and the fan-out of its messages.

    Parameters
    ----------
    request_resync : callable
        ``request_resync(client)`` asks the session's worker to build and deliver a resync.
    client_timeout : float
        A client flagged for resync for this long without draining is disconnected [s].
    """

    def __init__(self, request_resync: Callable[[Client], None], client_timeout: float = 60.0) -> None:
        self.clients: dict[int, Client] = {}
        self._request_resync = request_resync
        self._timeout = client_timeout
        self.decimations: frozenset[int] = frozenset({1})

    # --- called on the loop (directly, or posted from the worker) ---------------------------------------

    def add(self, client: Client, hello: str) -> None:
        """Register a client and queue its ``hello``."""
        if client.closed:
            return
        self.clients[client.id] = client
        client.put(hello)
        self._update_decimations()

    def remove(self, client: Client) -> None:
        """Forget a client."""
        client.closed = True
        client.wakeup.set()
        self.clients.pop(client.id, None)
        self._update_decimations()

    def set_decimation(self, client: Client, decimation: int) -> None:
        """Change one client's decimation."""
        client.decimation = decimation
        self._update_decimations()

    def _update_decimations(self) -> None:
        self.decimations = frozenset({1} | {c.decimation for c in self.clients.values()})

    def broadcast(self, text: str | dict[int, str]) -> None:
        """Queue a message for every client (a dict maps decimation → text, for frames)."""
        now = time.monotonic()
        for client in list(self.clients.values()):
            if isinstance(text, dict):
                client.put(text.get(client.decimation) or text[1])
            else:
                client.put(text)
            if client.stuck_since is not None and now - client.stuck_since > self._timeout:
                self._drop(client)

    def to_role(self, role: str, text: str) -> None:
        """Queue a message for the clients of one role (``control``: the editors)."""
        for client in list(self.clients.values()):
            if client.role == role:
                client.put(text)

    def event(self, text_all: str, origin: int | None, text_origin: str | None) -> None:
        """Queue an event; the client that asked gets the copy with its ``cid``."""
        for client in list(self.clients.values()):
            client.put(text_origin if client.id == origin and text_origin else text_all)

    def deliver(self, client_id: int, text: str, resync: bool = False) -> None:
        """Queue a message for one client (``resync=True``: it is that client's resync)."""
        client = self.clients.get(client_id)
        if client is None:
            return
        if resync:
            client.put_front(text)
        else:
            client.put(text)

    def _drop(self, client: Client) -> None:
        self.remove(client)
        if client.task is not None:
            client.task.cancel()
        if client.ws is not None:
            asyncio.ensure_future(_close(client.ws, 1008, "client too slow"))

    async def close_all(self, code: int = 1001, reason: str = "session closed") -> None:
        """Close every client (session deleted or server shutting down); a stuck client is not awaited."""
        clients = list(self.clients.values())
        for client in clients:
            self.remove(client)
            if client.task is not None:
                client.task.cancel()
        closes = [asyncio.wait_for(_close(c.ws, code, reason), 1.0) for c in clients if c.ws is not None]
        if closes:
            await asyncio.gather(*closes, return_exceptions=True)

    # --- the per-client sender task ------------------------------------------------------------------

    async def sender(self, client: Client) -> None:
        """Drain a client's queue into its socket until it closes."""
        ws = client.ws
        assert ws is not None
        while not client.closed:
            await client.wakeup.wait()
            client.wakeup.clear()
            while client.queue and not client.closed:
                await ws.send_text(client.queue.popleft())
                client.sent += 1
            if client.needs_resync and not client.resync_requested and not client.closed:
                client.resync_requested = True
                self._request_resync(client)


async def _close(ws: WebSocket, code: int, reason: str) -> None:
    with contextlib.suppress(Exception):
        await ws.close(code=code, reason=reason)


def stats(hub: Hub) -> dict[str, Any]:
    """Per-client counters (for tests and benchmarks)."""
    return {
        c.id: {"sent": c.sent, "dropped": c.dropped, "queued": len(c.queue), "resync": c.needs_resync}
        for c in hub.clients.values()
    }
