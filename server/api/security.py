"""Security headers on every HTTP response: Content-Security-Policy, nosniff, Referrer-Policy.

Three policies, each allowing only what its part needs (docs/protocol.md §3):

- the page, the API and static files (:data:`PAGE_CSP`): scripts, styles, frames and connections from this
  origin only (``'self'`` covers ``ws://`` of the same host), no inline script, no plugins, no framing by
  other origins;
- the viewer ``/viewer/{sid}/`` (:func:`viewer_csp`): viser's self-contained page is an inline loader that
  decompresses its app with a WebAssembly zstd decoder and inserts it as an inline module script. Both
  scripts are pinned by SHA-256 (computed from the installed wheel); ``'wasm-unsafe-eval'`` lets the decoder
  compile and ``'unsafe-eval'`` lets viser's Emscripten (embind) bindings of its splat sorter build their
  glue functions with ``Function(...)`` at start-up (without it the viewer throws an EvalError); its
  CSS-in-JS styles need ``style-src 'unsafe-inline'``; it fetches its WebAssembly and environment map from
  ``data:`` URLs and runs workers from ``blob:``. ``connect-src`` keeps its websocket on this origin, so a
  crafted ``?websocket=`` cannot point the viewer at another server. The viewer shows no client-supplied
  text (the scene is built by the server from lane indices and colours);
- ``/docs`` (:func:`docs_csp`): Swagger UI's one inline start-up script, pinned by hash; Swagger UI sets
  inline styles and draws its icons from ``data:`` URLs.
"""

from __future__ import annotations

import base64
import hashlib
import re
from functools import cache

from starlette.types import ASGIApp, Message, Receive, Scope, Send

COMMON = "object-src 'none'; base-uri 'none'; frame-ancestors 'self'; form-action 'self'"
PAGE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; " + COMMON
)
HEADERS = {"x-content-type-options": "nosniff", "referrer-policy": "no-referrer"}
_SCRIPT = re.compile(r"<script\b([^>]*)>(.*?)</script>", re.S | re.I)
_B88 = "!#$%()*+,-./0123456789:;=?@ABCDEFGHIJKLMNOPQRSTUVWXYZ[\\]^_abcdefghijklmnopqrstuvwxyz{|}~"


def sha256_source(text: str) -> str:
    """The CSP hash source of an inline script's text (``'sha256-…'``)."""
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode()).digest()).decode() + "'"


def inline_scripts(html: str) -> list[tuple[str, str]]:
    """``(attributes, text)`` of every inline ``<script>`` (those without ``src``) of a page."""
    return [(a, t) for a, t in _SCRIPT.findall(html) if not re.search(r"\bsrc\s*=", a)]


def _base88(s: str) -> bytes:
    """Decode viser's base-88 payload (5 characters → 4 bytes, big-endian; a tail of r → r-1 bytes)."""
    lut = {c: i for i, c in enumerate(_B88)}
    out = bytearray()
    full = len(s) - len(s) % 5
    for i in range(0, full, 5):
        v = 0
        for c in s[i : i + 5]:
            v = v * 88 + lut[c]
        out += v.to_bytes(4, "big")
    if len(s) % 5:
        v = 0
        for c in s[full:]:
            v = v * 88 + lut[c]
        out += v.to_bytes(len(s) % 5 - 1, "big")
    return bytes(out)


def viser_app_script(attrs: str) -> str | None:
    """The module script viser's loader inserts, decoded from its ``data-p``/``data-ss``/``data-cs``."""
    import zstandard  # a dependency of viser

    p, ss, cs = (re.search(rf'data-{k}="([^"]*)"', attrs) for k in ("p", "ss", "cs"))
    if not (p and ss and cs):
        return None
    size = int(ss.group(1)) + int(cs.group(1))
    raw = zstandard.ZstdDecompressor().decompress(_base88(p.group(1)), max_output_size=size)
    return raw[int(ss.group(1)) : size].decode("utf-8", "replace")


@cache
def viewer_csp() -> str:
    """The viewer's policy: viser's loader and the app it inserts, pinned by hash."""
    from ..scene.viser_proxy import viewer_html

    hashes = []
    for attrs, text in inline_scripts(viewer_html().decode()):
        hashes.append(sha256_source(text))
        app = viser_app_script(attrs)
        if app is not None:
            hashes.append(sha256_source(app))
    return (
        f"default-src 'self'; script-src {' '.join(hashes)} 'wasm-unsafe-eval' 'unsafe-eval'; "
        "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
        "connect-src 'self' data: blob:; worker-src 'self' blob:; " + COMMON
    )


@cache
def docs_csp() -> str:
    """Swagger UI's policy: its start-up script pinned by hash, inline styles, ``data:`` icons."""
    from .routes.pages import api_docs

    hashes = " ".join(sha256_source(t) for _, t in inline_scripts(bytes(api_docs().body).decode()))
    return (
        f"default-src 'self'; script-src 'self' {hashes}; style-src 'self' 'unsafe-inline'; "
        "img-src 'self' data:; connect-src 'self'; " + COMMON
    )


def policy_for(path: str) -> str:
    """The Content-Security-Policy of a request path."""
    if path.startswith("/viewer/"):
        return viewer_csp()
    if path == "/docs":
        return docs_csp()
    return PAGE_CSP


class SecurityHeaders:
    """ASGI middleware adding the CSP of the path, ``nosniff`` and ``Referrer-Policy`` to HTTP responses."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:  # noqa: D102
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        extra = [(b"content-security-policy", policy_for(scope["path"]).encode())]
        extra += [(k.encode(), v.encode()) for k, v in HEADERS.items()]

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                names = {k.lower() for k, _ in message.get("headers", [])}
                message["headers"] = [*message.get("headers", []), *(h for h in extra if h[0] not in names)]
            await send(message)

        await self.app(scope, receive, send_with_headers)
