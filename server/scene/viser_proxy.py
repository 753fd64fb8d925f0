"""The 3D viewer on the dashboard's origin: viser's bundled page and a websocket proxy to its server.

``GET /viewer/{sid}/`` serves the ``index.html`` shipped in the installed viser wheel (self-contained,
works offline), with one shim ahead of it (:data:`ACTIVE_POINTERDOWN`). ``WS /viser-ws/{sid}`` connects a
viewer to the session's viser server on 127.0.0.1 (its port is never exposed), echoing the ``viser-v…``
subprotocol.

Roles: the viewer socket carries the dashboard socket's credential (``?token=``, :func:`server.api.deps.role_of`;
a missing or wrong one is closed with 4401 and the reason). A watcher's viewer passes only what a passive
viewer needs (``PASSIVE``: its camera); its interaction messages (a drag, a click, a GUI update) are dropped,
so a watch link cannot kick the robot, and the batches it receives declare no node draggable or clickable
(:func:`passive_frame`), so its page offers no drag that would do nothing. An editor's interaction messages
reach viser on the connection the viewer is on (its own, or the shared relay's once attached). Messages that
would open a public share tunnel (``ShareUrlRequest``) are dropped for everyone.

Fan-out: viser serialises every message batch once per connection, so forty viewers cost forty times one.
The proxy therefore keeps one shared upstream connection per viser server (a :class:`Relay`) and sends its
batches, byte for byte, to every viewer that has caught up with it. A viewer joins on a connection of its
own, which replays the scene's state; once two consecutive batches on it equal two consecutive batches the
relay received (same messages, ignoring viser's timestamp), the viewer has exactly the relay's state: it is
handed the relay's later batches and its own connection is closed. A viewer that cannot keep up with the
relay (``RELAY_QUEUE`` batches waiting) is disconnected; viser's page reconnects and replays the state.

Cameras: viser counts a connection as a client after its first camera message, and the server aims each
client's camera on that client's own connection. The relay is counted in with the first camera of any viewer
(attached or not); a viewer handed over is sent the relay's camera (the last camera message of each kind the
relay received), since its own aim may not have arrived. Every attached viewer then shows the relay's camera:
an attached viewer's camera goes nowhere, except an editor's whose canvas changed shape (``RESHAPE``, at most
``RESHAPES_PER_S``), which goes to the relay so the server re-frames the shared view for that shape.

Hostile viewers (issue 19): a viewer message is bounded before it is decoded. One larger than
``MAX_VIEWER_BYTES`` closes the viewer with 1009, one nested deeper than ``MAX_VIEWER_DEPTH`` (checked by
:func:`depth_within` without decoding) with 1007, each with the reason. A viewer's messages are read at most
``VIEWER_BYTES_PER_S`` (a token bucket, :class:`Bucket`; a camera message is about 270 bytes, one per frame at
most): beyond it the next one is read once the bucket has refilled, and meanwhile uvicorn does not read its
socket (it reads ahead only what one receive brought), so a flood costs the event loop no more than that
rate and TCP slows its sender. Closing it would not do: uvicorn keeps reading a closed socket, parsing every
frame, until the peer answers the close or ten seconds pass. Every message is then checked as viser itself
reads it (:func:`viser_reads`): one viser cannot read would close viser's connection (the shared relay's, and
with it every viewer of the session), so it is dropped, and logged once per viewer with the count of those
that followed. Of a drag, only its end reaches viser, and only if it kicks (moved from its grab point) and
the viewer has not kicked ``KICKS_PER_S`` times per second already (a token bucket): a start or an update
would cost viser's loop for nothing, and a drag viser never saw start is one it cannot end by itself (at
the last pointer position, when a viewer leaves mid-drag) with a kick nobody made. A viewer closed for what
it sent benches its address: no new viewer of that session from it for ``BENCH_S`` seconds (each new viewer
costs a replay of the scene; a sender that reconnected at once would pay it again and again).
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import logging
import math
import pathlib
import time
from collections import deque
from functools import cache, lru_cache

import msgspec
import viser.infra._messages as viser_messages
import websockets
import zstandard
from fastapi import APIRouter, Response, WebSocket, WebSocketDisconnect, WebSocketException, status
from fastapi.responses import RedirectResponse

from ..api.deps import ManagerDep, SessionDep, SettingsDep, role_of
from ..api.errors import ApiError, declared
from ..api.ws import UNAUTHORIZED
from .scene import RESHAPE

router = APIRouter(tags=["viewer"])
# Viewer → viser messages that are dropped: a share URL would tunnel the scene to the internet.
BLOCKED = frozenset({"ShareUrlRequest", "ShareUrlDisconnect"})
# What a watcher's viewer may send: its camera (viser counts a client after its first one).
CAMERA = "ViewerCameraMessage"
PASSIVE = frozenset({CAMERA})
DRAG = "SceneNodeDragMessage"
# Viser → viewer messages that set a viewer's camera (position, look-at, up, fov, near, far, orbit limits).
_SET_CAMERA = b"SetCamera"
RESHAPES_PER_S, RESHAPE_BURST = 2.0, 4  # an editor's canvas-shape changes passed to the relay per second, burst
# Viser → viewer messages that make a node draggable or clickable: emptied for a watcher (see passive_frame).
BINDINGS = frozenset({"SetSceneNodeDragBindingsMessage", "SetSceneNodeClickBindingsMessage"})
_BINDINGS_MARKS = tuple(msgspec.msgpack.encode(name) for name in BINDINGS)
RELAY_RECENT = 32  # batches of the relay kept to find where a joining viewer meets it
RELAY_QUEUE = 64  # batches waiting for one viewer before it is disconnected (about 3 s at 20 Hz)
JOIN_TRIES = 200  # batches a viewer compares with the relay's before it stays on its own connection (~10 s)
_REPLAY_DONE = msgspec.msgpack.encode("ReplayDoneMessage")  # viser's marker after a connection's replay
_TIMESTAMP = msgspec.msgpack.encode("timestampSec") + b"\xcb"  # the map key, then a float64


MAX_VIEWER_BYTES = 16384  # largest viewer message (a camera or drag message is about 300 bytes)
MAX_VIEWER_DEPTH = 32  # deepest nesting of a viewer message (viser's need 3)
VIEWER_BYTES_PER_S = 65536  # a viewer's message bytes per second (its camera at 60 Hz: about 16 kB/s)
KICKS_PER_S, KICK_BURST = 4.0, 8  # a viewer's sustained kicks per second, and its burst
TOO_BIG, TOO_DEEP = 1009, 1007  # close codes: message too big, invalid payload
BENCH_S = 5.0  # after a viewer is closed so, its address may not open another viewer of that scene for this long
BENCH_MAX = 4096  # most addresses kept on the bench at once (expired ones are dropped first)
log = logging.getLogger(__name__)

# msgpack lead bytes (the spec's "formats"): bytes that follow a fixed-size one; (length width, ext type byte)
# of a sized one (str, bin, ext); (count width, items per count) of an array or a map
_FIXED = {0xC0: 0, 0xC2: 0, 0xC3: 0, 0xCA: 4, 0xCB: 8, 0xCC: 1, 0xCD: 2, 0xCE: 4, 0xCF: 8, 0xD0: 1, 0xD1: 2}
_FIXED |= {0xD2: 4, 0xD3: 8, 0xD4: 2, 0xD5: 3, 0xD6: 5, 0xD7: 9, 0xD8: 17}
_SIZED = {0xC4: (1, 0), 0xC5: (2, 0), 0xC6: (4, 0), 0xC7: (1, 1), 0xC8: (2, 1), 0xC9: (4, 1)}
_SIZED |= {0xD9: (1, 0), 0xDA: (2, 0), 0xDB: (4, 0)}
_COUNTED = {0xDC: (2, 1), 0xDD: (4, 1), 0xDE: (2, 2), 0xDF: (4, 2)}
_CONTAINERS = bytes([*range(0x80, 0xA0), *_COUNTED])  # lead bytes of maps and arrays


def depth_within(data: bytes, limit: int) -> bool:
    """Whether the msgpack value ``data`` nests at most ``limit`` maps and arrays deep, read without decoding.

    A value with at most ``limit`` container lead bytes (counted in C) cannot nest deeper; otherwise its
    tokens are walked once, keeping per open container the items still to read. Malformed input is left to
    the decoder (True), except that it never nests deeper than ``limit`` here.
    """
    if len(data) - len(data.translate(None, _CONTAINERS)) <= limit:
        return True
    pending, i, n = [1], 0, len(data)  # items still to read at each open level (the top value first)
    while pending and i < n:
        pending[-1] -= 1
        b, items, container = data[i], 0, False
        i += 1
        if 0x80 <= b <= 0x9F:
            items, container = (2 if b < 0x90 else 1) * (b & 0x0F), True
        elif 0xA0 <= b <= 0xBF:
            i += b & 0x1F
        elif b in _FIXED:
            i += _FIXED[b]
        elif b in _SIZED:
            width, ext = _SIZED[b]
            i += width + ext + int.from_bytes(data[i : i + width], "big")
        elif b in _COUNTED:
            width, per = _COUNTED[b]
            items, container = per * int.from_bytes(data[i : i + width], "big"), True
            i += width
        if container and len(pending) > limit:
            return False
        if items:
            pending.append(items)
        else:
            while pending and pending[-1] == 0:
                pending.pop()
    return True


def upstream_message(data: bytes | str | None) -> dict | None:
    """A viewer message as a map with a string ``type``, or None if it is not a well-formed msgpack one.

    Call it on a message of at most ``MAX_VIEWER_BYTES`` that :func:`depth_within` passed (the decoder
    recurses once per level).
    """
    if not isinstance(data, bytes):
        return None
    try:
        msg = msgspec.msgpack.decode(data)
    except msgspec.DecodeError:
        return None
    return msg if isinstance(msg, dict) and isinstance(msg.get("type"), str) else None


def viser_reads(data: bytes) -> str | None:
    """None if viser can read the viewer message ``data`` (as its server does, ``Message.deserialize``), else why.

    Viser closes a connection on a message it cannot read; on the shared relay that closes every viewer.
    """
    try:
        viser_messages.Message.deserialize(data)
    except Exception as exc:  # noqa: BLE001 - whatever viser would raise on it
        return f"{type(exc).__name__}: {str(exc)[:120]}"
    return None


class Bucket:
    """A token bucket: ``rate`` tokens per second, at most ``burst`` saved (it starts full)."""

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self.tokens, self._at = float(burst), time.monotonic()

    def take(self, n: float = 1.0) -> bool:
        """Spend ``n`` tokens if there are that many."""
        self._refill()
        if self.tokens < n:
            return False
        self.tokens -= n
        return True

    async def spend(self, n: float) -> None:
        """Spend ``n`` tokens (at most ``burst``), first waiting until there are that many."""
        self._refill()
        n = min(n, self.burst)
        if self.tokens < n:
            await asyncio.sleep((n - self.tokens) / self.rate)
            self._refill()
        self.tokens -= n

    def _refill(self) -> None:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self._at) * self.rate)
        self._at = now


def is_kick(msg: dict) -> bool:
    """Whether a decoded drag message ends a drag away from its grab point (what kicks the robot)."""
    return msg.get("phase") == "end" and msg.get("end_position") != msg.get("start_position")


def permitted(msg: dict | None, role: str) -> bool:
    """Whether a decoded viewer message (:func:`upstream_message`) of a ``role`` viewer may reach viser."""
    if msg is None or msg["type"] in BLOCKED:
        return False
    return role == "control" or msg["type"] in PASSIVE


def allowed_upstream(data: bytes | str | None, role: str = "control") -> bool:
    """Whether a message from a viewer of ``role`` may reach viser (malformed ones are dropped too)."""
    return permitted(upstream_message(data), role)


def batch_frame(messages: list[dict]) -> bytes:
    """A viser batch holding ``messages`` (decoded, as viser sends them) and no binary buffers."""
    batch = {"messages": messages, "timestampSec": time.perf_counter(), "binaryBufferLengths": []}
    inner = msgspec.msgpack.encode(batch)
    packed = zstandard.ZstdCompressor(level=1).compress(inner)
    return len(inner).to_bytes(8, "little") + len(packed).to_bytes(8, "little") + packed


def camera_messages(frame: bytes) -> list[dict]:
    """The messages of a viser batch that set the camera, in order (none: one decompression, no decoding)."""
    _, inner = _inner(frame)
    if _SET_CAMERA not in inner:
        return []
    batch = msgspec.msgpack.decode(inner)
    return [
        m for m in batch.get("messages", ()) if isinstance(m, dict) and str(m.get("type", "")).startswith("SetCamera")
    ]


@lru_cache(maxsize=RELAY_RECENT)  # one decompression per batch: camera, key and watcher's copy all read it
def _inner(frame: bytes) -> tuple[int, bytes]:
    """A batch's compressed size and its msgpack map, decompressed (the layout: :func:`batch_key`).

    Cached, as :func:`passive_frame` is: the relay reads each batch's cameras (:func:`camera_messages`), a
    watcher's copy and, when a viewer joins, its key, and a joining viewer's own batches are shown and keyed.
    """
    n_in, n_c = int.from_bytes(frame[0:8], "little"), int.from_bytes(frame[8:16], "little")
    return n_c, zstandard.ZstdDecompressor().decompress(frame[16 : 16 + n_c], max_output_size=n_in)


def batch_key(frame: bytes) -> tuple[bytes, bool]:
    """What a viser batch says, without its timestamp, and whether it ends a connection's replay.

    A batch is ``[8 B inner size][8 B compressed size][zstd(msgpack{messages, timestampSec,
    binaryBufferLengths})][padding + binary buffers]`` (viser 1.1); two batches with the same key carry the
    same messages. The timestamp (the last ``timestampSec`` float64 of the map) is blanked rather than the
    batch decoded, so a key costs one decompression and one hash. Returns a 16-byte digest.
    """
    n_c, raw = _inner(frame)
    inner = bytearray(raw)
    at = inner.rfind(_TIMESTAMP)
    if at >= 0:
        inner[at + len(_TIMESTAMP) : at + len(_TIMESTAMP) + 8] = bytes(8)
    h = hashlib.blake2b(inner, digest_size=16)
    h.update(frame[16 + n_c :])
    return h.digest(), _REPLAY_DONE in inner


@lru_cache(maxsize=RELAY_RECENT)  # one rewrite per relayed batch, however many watchers get it
def passive_frame(frame: bytes) -> bytes:
    """A viser batch as a watcher's viewer receives it: every drag and click binding emptied.

    A batch holding no binding message is returned as it is (the same object); one that does is decoded,
    its bindings set to none, re-encoded and recompressed, and the binary buffers that follow it moved by a
    multiple of 8 bytes, so they keep the 8-byte alignment viser gives them (see :func:`batch_key`).
    """
    n_c, inner = _inner(frame)
    if not any(mark in inner for mark in _BINDINGS_MARKS):
        return frame
    batch = msgspec.msgpack.decode(inner)
    for msg in batch.get("messages", ()):
        if isinstance(msg, dict) and msg.get("type") in BINDINGS:
            msg["bindings"] = []
    out = msgspec.msgpack.encode(batch)
    packed = zstandard.ZstdCompressor(level=1).compress(out)
    tail = frame[16 + n_c :]
    buffers = tail[(-(16 + n_c)) % 8 :] if tail else b""  # the aligned buffers, without their first padding
    pad = bytes((-(16 + len(packed))) % 8) if buffers else b""
    return len(out).to_bytes(8, "little") + len(packed).to_bytes(8, "little") + packed + pad + buffers


class Refused(Exception):
    """A viewer message that closes its viewer: the close code and the reason."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code, self.reason = code, reason


class Viewer:
    """One viewer socket: frames from the relay wait in a bounded queue drained by its own task."""

    def __init__(self, ws: WebSocket, role: str = "control") -> None:
        self.ws = ws
        self.role = role
        self.queue: deque[bytes] = deque()
        self.wakeup = asyncio.Event()
        self.attached = False
        self.closed = False
        self.keys: deque[bytes] = deque(maxlen=2)  # keys of its own connection's last two batches after the replay
        self.budget = Bucket(VIEWER_BYTES_PER_S, VIEWER_BYTES_PER_S)  # message bytes
        self.kicks = Bucket(KICKS_PER_S, KICK_BURST)
        self.reshapes = Bucket(RESHAPES_PER_S, RESHAPE_BURST)
        self.aspect: float | None = None  # its canvas's width / height, from its last camera message
        self.reframe = False  # its last camera message re-frames the shared view (see screen)
        self.dropped: dict[str, int] = {}  # why → how many of its messages were dropped (logged once each)

    def screen(self, data: bytes | str | None, relay_registered: bool = True) -> tuple[dict, bytes] | None:
        """A message of this viewer, decoded and as it goes to viser, if it may reach viser; None to drop it.

        A camera of an attached viewer reaches viser only to count the relay in (``relay_registered`` false)
        or when its editor's canvas changed shape (:meth:`reshaped`; then ``reframe`` is set).

        Raises :class:`Refused` (the viewer is closed) for a message too large or nested too deep to decode.
        """
        size = len(data or b"")
        if size > MAX_VIEWER_BYTES:
            raise Refused(TOO_BIG, f"a viewer message may hold at most {MAX_VIEWER_BYTES} bytes (got {size})")
        if isinstance(data, bytes) and not depth_within(data, MAX_VIEWER_DEPTH):
            raise Refused(TOO_DEEP, f"a viewer message may nest at most {MAX_VIEWER_DEPTH} levels deep")
        decoded = upstream_message(data)
        if not permitted(decoded, self.role):
            return None
        if decoded["type"] == DRAG and not is_kick(decoded):  # viser needs only the end that kicks
            return None
        if decoded["type"] == CAMERA:
            self.reframe = self.reshaped(decoded)
            if self.attached and relay_registered and not self.reframe:
                return decoded, data  # goes nowhere (see _proxy): not worth checking as viser would
        why = viser_reads(data)
        if why is not None:
            return self._drop(f"viser cannot read it ({why})")
        if decoded["type"] == DRAG and not self.kicks.take():
            return self._drop(f"over {KICKS_PER_S:g} kicks per second")
        return decoded, data

    def reshaped(self, camera: dict) -> bool:
        """Whether an editor's canvas changed shape (by more than ``RESHAPE``) since its last camera message.

        Then its camera goes to the relay, so the server re-frames the shared view for the new shape (a fit is
        sized for one aspect), at most ``RESHAPES_PER_S``. A watcher's shape never moves the shared view.
        """
        try:
            aspect = float(camera["image_width"]) / float(camera["image_height"])
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            return False
        if self.role != "control" or not math.isfinite(aspect) or aspect <= 0.0:
            return False
        if self.aspect is not None and abs(aspect / self.aspect - 1.0) <= RESHAPE:
            return False
        if not self.reshapes.take():
            return False
        self.aspect = aspect
        return True

    def _drop(self, why: str) -> None:
        """Count a dropped message; the first of each reason is logged."""
        if why not in self.dropped:
            log.warning("viewer message dropped: %s", why)
        self.dropped[why] = self.dropped.get(why, 0) + 1

    def log_dropped(self) -> None:
        """Log how many messages were dropped after the first of each reason (when the viewer leaves)."""
        for why, n in self.dropped.items():
            if n > 1:
                log.warning("viewer left; %d more of its messages were dropped: %s", n - 1, why)

    def shown(self, frame: bytes) -> bytes:
        """The batch as this viewer receives it (a watcher's: :func:`passive_frame`)."""
        return frame if self.role == "control" else passive_frame(frame)

    def put(self, frame: bytes) -> None:
        """Queue a relay batch; a viewer this far behind is closed (its page reconnects)."""
        if self.closed:
            return
        if len(self.queue) >= RELAY_QUEUE:
            self.closed = True
            self.queue.clear()
            asyncio.ensure_future(_close(self.ws, 1013, "viewer too slow; reconnect"))
        else:
            self.queue.append(self.shown(frame))
        self.wakeup.set()

    async def sender(self) -> None:
        """Send queued batches until the viewer closes."""
        while not self.closed:
            await self.wakeup.wait()
            self.wakeup.clear()
            while self.queue and not self.closed:
                await self.ws.send_bytes(self.queue.popleft())


class Relay:
    """One upstream connection to a viser server whose batches go to every attached viewer.

    Parameters
    ----------
    port : int
        The viser server's port on 127.0.0.1.
    protocol : str
        The ``viser-v…`` subprotocol.
    """

    def __init__(self, port: int, protocol: str) -> None:
        self.port, self.protocol = port, protocol
        self.up: websockets.ClientConnection | None = None
        self.viewers: set[Viewer] = set()
        self.joining: set[Viewer] = set()  # viewers still on their own connection, matched on every batch
        self.users = 0
        self.recent: deque[list] = deque(maxlen=RELAY_RECENT)  # [batch, key or None] after the relay's replay
        self.registered = False
        self.camera: dict[str, dict] = {}  # the last camera message of each kind relayed (what its viewers see)
        self.task: asyncio.Task | None = None

    async def start(self) -> None:
        """Connect upstream and start relaying (on failure viewers keep their own connections)."""
        with contextlib.suppress(OSError, websockets.InvalidHandshake, TimeoutError):
            self.up = await _connect(self.port, self.protocol)
            self.task = asyncio.create_task(self._read())

    def register(self, camera: bytes) -> bool:
        """Count the relay as a viser client with a viewer's first camera; whether this one was sent for that.

        Viser counts a connection as a client after its first camera message, and scenes update only then.
        """
        if self.up is None or self.registered:
            return False
        self.registered = True
        asyncio.ensure_future(_send(self.up, camera))
        return True

    async def _read(self) -> None:
        assert self.up is not None
        replayed = False
        with contextlib.suppress(websockets.ConnectionClosed):
            async for frame in self.up:
                if not isinstance(frame, bytes):
                    continue
                for msg in camera_messages(frame):
                    if not msg.get("initial"):  # initial ones are part of every viewer's replay
                        self.camera[msg["type"]] = msg
                if replayed:
                    self.recent.append([frame, None])  # keyed only when a viewer joins (see attach)
                    for viewer in list(self.viewers):
                        viewer.put(frame)
                    for viewer in list(self.joining):  # its own batches may have arrived first
                        self.attach(viewer)
                else:
                    replayed = batch_key(frame)[1]
        for viewer in list(self.viewers):  # viser stopped: the viewers' pages reconnect or see it gone
            viewer.closed = True
            viewer.wakeup.set()
            asyncio.ensure_future(_close(viewer.ws, 1001, "scene closed"))

    def attach(self, viewer: Viewer) -> bool:
        """Hand ``viewer`` over if its last two batches equal two consecutive relayed ones; queue what followed.

        It then gets the relay's camera too: the server sets each viser client's camera on its own connection,
        and a viewer handed over before its own one was set (or before it sent the camera that makes viser count
        it) would otherwise keep its first view until the relay's camera next moves.

        Tried when the viewer's own connection or the relay receives a batch, whichever comes second.
        """
        if viewer.attached or len(viewer.keys) < 2 or viewer.closed:
            return False
        if self.task is None or self.task.done():
            return False
        for entry in self.recent:
            if entry[1] is None:
                entry[1] = batch_key(entry[0])[0]
        keys = [key for _, key in self.recent]
        previous, key = viewer.keys
        if keys.count(key) != 1:
            return False
        p = keys.index(key)
        if p == 0 or keys[p - 1] != previous:
            return False
        for frame, _ in list(self.recent)[p + 1 :]:
            viewer.put(frame)
        if self.camera:  # the view sent to the relay, which its own connection may not have delivered yet
            viewer.put(batch_frame(list(self.camera.values())))
        viewer.attached = True
        self.joining.discard(viewer)
        self.viewers.add(viewer)
        return True

    async def release(self) -> None:
        """One user fewer; the last one closes the upstream connection."""
        self.users -= 1
        if self.users <= 0:
            _relays.pop(self.port, None)
            if self.task is not None:
                self.task.cancel()
            if self.up is not None:
                await self.up.close()


_relays: dict[int, Relay] = {}


async def _relay(port: int, protocol: str) -> Relay:
    relay = _relays.get(port)
    if relay is None or relay.protocol != protocol:
        relay = _relays[port] = Relay(port, protocol)
        await relay.start()
    relay.users += 1
    return relay


async def _send(up: websockets.ClientConnection, data: bytes) -> None:
    with contextlib.suppress(websockets.ConnectionClosed):
        await up.send(data)


async def _connect(port: int, protocol: str) -> websockets.ClientConnection:
    return await websockets.connect(
        f"ws://127.0.0.1:{port}", subprotocols=[protocol], max_size=None, compression=None, open_timeout=5
    )


# Viser's client calls preventDefault() on a draggable node's pointerdown (to keep the press from selecting
# text or emulating mouse events), but react-three-fiber listens to pointerdown passively, so the call does
# nothing and Chromium logs "Unable to preventDefault inside passive event listener" on every drag. Run before
# viser's app, this makes pointerdown listeners active (no cost: only touch and wheel listeners hold up scrolling).
ACTIVE_POINTERDOWN = (
    "<script>(() => { const add = EventTarget.prototype.addEventListener;"
    " EventTarget.prototype.addEventListener = function (type, listener, options) {"
    " if (type === 'pointerdown' && options && options.passive === true) options = { ...options, passive: false };"
    " return add.call(this, type, listener, options); }; })();</script>"
)


# The three.js inside viser's client build (viser 1.1.1) warns on every page that THREE.Clock is deprecated (three.js
# now has THREE.Timer): react-three-fiber's store, bundled in that build, makes a Clock. Nothing served from here
# can change the bundle, so, run before viser's app, this drops that one message; every other warning passes.
QUIET_CLOCK = (
    "<script>(() => { const warn = console.warn;"
    " console.warn = function (...args) {"
    " if (String(args[0]).startsWith('THREE.Clock: This module has been deprecated')) return;"
    " return warn.apply(this, args); }; })();</script>"
)


@cache
def viewer_html() -> bytes:
    """Viser's bundled client page, with :data:`ACTIVE_POINTERDOWN` and :data:`QUIET_CLOCK` first in its head."""
    import viser

    page = (pathlib.Path(viser.__file__).parent / "client" / "build" / "index.html").read_text("utf-8")
    head = page.index("<head>") + len("<head>")
    return (page[:head] + ACTIVE_POINTERDOWN + QUIET_CLOCK + page[head:]).encode("utf-8")


NO_SCENE = "this server runs without the 3D scene (omr-dashboard --no-scene): its sessions have charts only"


@router.get("/viewer/{sid}", include_in_schema=False)
def viewer_redirect(sid: str, session: SessionDep) -> RedirectResponse:
    """Add the trailing slash."""
    return RedirectResponse(f"/viewer/{sid}/")


@router.get("/viewer/{sid}/", summary="viser client page of a session", responses=declared(404))
def viewer(sid: str, session: SessionDep) -> Response:
    """Viser's page; open it with ``?websocket=ws://HOST/viser-ws/{sid}`` (404 on a server without the scene)."""
    if session.viser_port is None:
        raise ApiError("not_found", NO_SCENE, "sid")
    return Response(viewer_html(), media_type="text/html", headers={"Cache-Control": "no-cache"})


@router.websocket("/viser-ws/{sid}")
async def viser_socket(ws: WebSocket, sid: str, manager: ManagerDep, settings: SettingsDep) -> None:
    """Connect a viewer to the session's viser server: its own connection first, then the shared relay.

    A missing or wrong token (server with ``--token``) is accepted and at once closed with 4401 and the
    reason, as on ``/ws/{sid}``.
    """
    session = manager.sessions.get(sid)
    port = session.viser_port if session is not None else None
    if port is None:
        raise WebSocketException(code=status.WS_1008_POLICY_VIOLATION, reason="not_found")
    protos = [p for p in ws.scope.get("subprotocols", []) if p.startswith("viser-v")]
    if not protos:
        raise WebSocketException(code=status.WS_1002_PROTOCOL_ERROR, reason="viser subprotocol required")
    try:
        role = role_of(ws, settings)
    except ApiError as err:
        await ws.accept(subprotocol=protos[0])
        await ws.close(code=UNAUTHORIZED, reason=err.message)
        return
    host = ws.client.host if ws.client else ""
    refused = benched(sid, host) or manager.admit(sid, "viser")
    if refused:
        await ws.accept(subprotocol=protos[0])
        await ws.close(code=status.WS_1008_POLICY_VIOLATION, reason=refused)
        return
    try:
        await _proxy(ws, port, protos[0], role, (sid, host))
    finally:
        manager.release(sid, "viser")


_bench: dict[tuple[str, str], float] = {}  # (session, client host) → when its viewers may connect again


def bench(sid: str, host: str) -> None:
    """Refuse new viewers of session ``sid`` from ``host`` for ``BENCH_S`` s (one of its viewers was closed)."""
    now = time.monotonic()
    for key in [k for k, until in _bench.items() if until <= now]:
        del _bench[key]
    if len(_bench) < BENCH_MAX:
        _bench[(sid, host)] = now + BENCH_S


def benched(sid: str, host: str) -> str | None:
    """Why a new viewer of session ``sid`` from ``host`` is refused (None: it is not)."""
    left = _bench.get((sid, host), 0.0) - time.monotonic()
    if left <= 0:
        return None
    return f"a viewer from this address was closed for what it sent; retry in {math.ceil(left)} s"


async def _proxy(ws: WebSocket, port: int, proto: str, role: str, whence: tuple[str, str]) -> None:
    """The viewer's own connection to viser on ``port`` first, then the shared relay.

    ``whence`` is (session, client host), benched (:func:`bench`) when the viewer is closed for what it sent.
    """
    try:
        up = await _connect(port, proto)
    except (OSError, websockets.InvalidHandshake, TimeoutError):
        raise WebSocketException(code=status.WS_1011_INTERNAL_ERROR, reason="viewer unavailable") from None
    await ws.accept(subprotocol=proto)
    relay = await _relay(port, proto)
    viewer = Viewer(ws, role)

    async def own() -> None:
        """The viewer's own connection until it meets the relay (then it is closed)."""
        replayed, tries = False, 0
        async for m in up:
            if viewer.attached:
                break
            if not isinstance(m, bytes):
                await ws.send_text(m)
                continue
            await ws.send_bytes(viewer.shown(m))
            if viewer.attached:  # the relay caught it up while this batch was being sent
                break
            if tries >= JOIN_TRIES:  # never met the relay (a loaded machine windows differently): stay here
                relay.joining.discard(viewer)
                continue
            key, done = batch_key(m)
            if replayed:
                tries += 1
                viewer.keys.append(key)
                relay.joining.add(viewer)
                if relay.attach(viewer):
                    break
            replayed = replayed or done
        else:
            viewer.closed = True  # viser went away before the hand-over: so does the viewer
            await _close(ws, 1001, "scene closed")
            return
        await up.close()

    async def upstream() -> None:
        with contextlib.suppress(WebSocketDisconnect):
            while not viewer.closed:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                data = msg.get("bytes") if msg.get("bytes") is not None else msg.get("text")
                await viewer.budget.spend(len(data or b""))  # a flood waits here, its socket unread meanwhile
                try:
                    screened = viewer.screen(data, relay.registered)
                except Refused as refused:
                    bench(*whence)  # its reconnects would cost a scene replay each
                    await _close(ws, refused.code, refused.reason)
                    return
                if screened is None:
                    continue
                decoded, data = screened
                if decoded["type"] == CAMERA:
                    if relay.register(data) and viewer.attached:  # the first camera of any viewer counts the relay
                        continue
                    if viewer.attached and not viewer.reframe:
                        continue  # the camera is the page's own: viser needs none of it now
                target = relay.up if viewer.attached else up
                if target is not None:
                    await _send(target, data)

    tasks = [asyncio.create_task(own()), asyncio.create_task(upstream()), asyncio.create_task(viewer.sender())]
    try:
        await tasks[1]  # the viewer leaves (or is closed as too slow / the scene stopped)
    finally:
        viewer.closed = True
        viewer.log_dropped()
        relay.viewers.discard(viewer)
        relay.joining.discard(viewer)
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        await up.close()
        await relay.release()
        await _close(ws, 1000, "")


async def _close(ws: WebSocket, code: int, reason: str) -> None:
    with contextlib.suppress(Exception):
        await ws.close(code=code, reason=reason)
