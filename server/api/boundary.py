"""The HTTP and websocket boundary: Host allowlist, Origin and JSON bodies, checked before any route runs.

:class:`Boundary` is a pure ASGI middleware, so it covers every route, the static mounts and both
websockets (``/ws/{sid}``, ``/viser-ws/{sid}``) alike (docs/protocol.md §2):

- **Host** (DNS rebinding): the ``Host`` header must name an allowed host (:func:`allowed_hosts`; the port
  is ignored: a rebinding page reaches the real port under a foreign name). Otherwise 421 ``host_not_allowed``.
- **Origin**: when present it must be the origin the request is addressed to (``http(s)://{Host}``), so it
  names an allowed host too. Otherwise 403 ``forbidden``.
- **Bodies**: a request with a body must say ``Content-Type: application/json`` (415 ``unsupported_media_type``:
  a cross-site form or ``no-cors`` fetch cannot send that type without a CORS preflight). JSON bodies are
  read up to ``max_message_bytes`` (413) and their nesting depth is bounded (400 ``too_deep``) before any
  parser sees them. Paths in ``streamed`` (the run import) get the type check only; their route bounds the
  body itself.

Refused websocket handshakes get the same JSON error as an HTTP answer (the ASGI websocket denial response;
a server without that extension closes with 1008 and the message as reason).
"""

from __future__ import annotations

from collections.abc import Iterable
from email.message import Message
from urllib.parse import urlsplit

from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from .errors import ApiError, check_depth

LOOPBACK = ("localhost", "127.0.0.1", "[::1]")
WILDCARDS = ("0.0.0.0", "[::]", "")  # bind addresses that name no host a client would type
BODY_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def host_name(value: str) -> str | None:
    """The host part of a ``Host`` header or allowlist entry, lower case, without port or final dot.

    ``"LocalHost.:8000"`` → ``"localhost"``, ``"[::1]:8000"`` and ``"::1"`` → ``"[::1]"``; None if malformed.
    """
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        name, rest = value[: end + 1], value[end + 1 :]
        if end < 0 or (rest and not (rest[0] == ":" and rest[1:].isdigit())):
            return None
        return name
    if value.count(":") > 1:  # a bare IPv6 address (allowlist entries, Settings.host)
        return f"[{value}]"
    name, _, port = value.partition(":")
    if (port and not port.isdigit()) or any(c in name for c in "/@?#\\ "):
        return None
    return name.rstrip(".") or None


def allowed_hosts(host: str, extra: Iterable[str]) -> frozenset[str]:
    """Loopback names, the bound address ``host`` (unless a wildcard) and the ``extra`` names."""
    names = {*LOOPBACK, *(host_name(h) for h in extra)}
    bound = host_name(host)
    if bound not in WILDCARDS:
        names.add(bound)
    return frozenset(n for n in names if n)


def _headers(scope: Scope) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}


def host_error(host: str | None, allowed: frozenset[str]) -> ApiError | None:
    """421 ``host_not_allowed`` unless ``host`` names an allowed host (``"*"`` in the list allows any)."""
    if "*" in allowed or (host is not None and host_name(host) in allowed):
        return None
    shown = sorted(allowed)
    return ApiError(
        "host_not_allowed",
        f"Host {host!r} is not served here (allowed: {', '.join(shown)}, any port); "
        "start omr-dashboard with --allowed-host NAME to serve another name",
        "host",
        {"choices": shown},
    )


def origin_error(origin: str | None, host: str) -> ApiError | None:
    """403 ``forbidden`` unless the Origin is absent or is ``http(s)://{Host}`` (the page's own origin)."""
    if origin is None:
        return None
    parts = urlsplit(origin)
    if parts.scheme in ("http", "https") and parts.netloc.lower() == host.lower():
        return None
    return ApiError(
        "forbidden",
        f"Origin {origin!r} is not this server's origin: only pages served from http://{host} may call it",
        "origin",
        {"choices": [f"http://{host}", f"https://{host}"]},
    )


def media_type_error(content_type: str | None) -> ApiError | None:
    """415 ``unsupported_media_type`` unless the body is declared ``application/json`` (or ``+json``)."""
    message = Message()
    message["content-type"] = content_type or ""
    kind = message.get_content_type()
    if content_type and (kind == "application/json" or (kind.startswith("application/") and kind.endswith("+json"))):
        return None
    return ApiError(
        "unsupported_media_type",
        f"a request body must be JSON sent with 'Content-Type: application/json' (got {content_type or 'none'!r})",
        "content-type",
        {"choices": ["application/json"]},
    )


def has_body(headers: dict[str, str]) -> bool:
    """Whether the request announces a body (a non-zero Content-Length, or a Transfer-Encoding)."""
    length = headers.get("content-length", "0").strip()
    return "transfer-encoding" in headers or length != "0"


class Boundary:
    """ASGI middleware checking Host, Origin and request bodies (module docstring)."""

    def __init__(self, app: ASGIApp, allowed: frozenset[str], max_body: int, streamed: Iterable[str] = ()) -> None:
        self.app = app
        self.allowed = allowed
        self.max_body = max_body
        self.streamed = frozenset(streamed)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:  # noqa: D102
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = _headers(scope)
        host = headers.get("host")
        err = host_error(host, self.allowed) or origin_error(headers.get("origin"), host or "")
        if err is None and scope["type"] == "http" and scope["method"] in BODY_METHODS and has_body(headers):
            err = media_type_error(headers.get("content-type"))
            if err is None and scope["path"] not in self.streamed:
                body, err = await self._read(receive)
                receive = _replay(body, receive)
        if err is not None:
            await _refuse(scope, receive, send, err)
            return
        await self.app(scope, receive, send)

    async def _read(self, receive: Receive) -> tuple[bytes, ApiError | None]:
        """The whole body, or the error for one above ``max_body`` bytes or nested too deep."""
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                break
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body:
                return b"", ApiError(
                    "too_large", f"the body exceeds {self.max_body} bytes", "body", {"max_bytes": self.max_body}
                )
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        try:
            check_depth(body, "body")
        except ApiError as exc:
            return body, exc
        return body, None


def _replay(body: bytes, receive: Receive) -> Receive:
    """A ``receive`` that hands the app the already read body, then defers to the server's."""
    sent = False

    async def replay() -> dict:
        nonlocal sent
        if sent:
            return await receive()
        sent = True
        return {"type": "http.request", "body": body, "more_body": False}

    return replay


async def _refuse(scope: Scope, receive: Receive, send: Send, err: ApiError) -> None:
    """Answer ``err`` (HTTP) or refuse the websocket handshake with it."""
    response = JSONResponse(err.to_dict(), status_code=err.status)
    if scope["type"] == "http":
        await response(scope, receive, send)
        return
    await receive()  # websocket.connect
    if "websocket.http.response" in scope.get("extensions", {}):
        await response(scope, receive, send)  # Response prefixes its messages with "websocket."
    else:
        await send({"type": "websocket.close", "code": 1008, "reason": err.message[:120]})
