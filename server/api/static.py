"""The static files the page loads, and nothing else: an allow-list derived from the page itself.

``web/`` also holds ``package.json``, ``node_modules`` and the JS tests; serving the folder as it is would hand
them to anyone. :func:`page_urls` starts from the URLs ``index.html`` (and the ``/docs`` page) name in ``src``
and ``href`` and follows every ``import`` of every JavaScript module they reach, to the file it names;
:class:`PageFiles` answers 404 for any other path, as for a missing file. The list is made when the app is
built: a module added to the page's imports is served after a restart.
"""

from __future__ import annotations

import posixpath
import re
from collections.abc import Iterable
from pathlib import Path

from starlette.exceptions import HTTPException
from starlette.responses import Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

VENDOR = {"uplot": "uplot/dist", "swagger-ui": "swagger-ui-dist"}  # /vendor/{name}/ → web/node_modules/{folder}/
_REF = re.compile(r"""\b(?:src|href)\s*=\s*["'](/[^"'#?]*)""")
_IMPORT = re.compile(r"""(?:\bfrom|\bimport)\s*\(?\s*["']([^"']+\.js)["']""")


def url_file(web: Path, url: str) -> Path:
    """The file a URL path of the page names (the ``/vendor/`` mounts map into ``web/node_modules``)."""
    parts = url.lstrip("/").split("/")
    if parts[0] == "vendor" and len(parts) > 2 and parts[1] in VENDOR:
        return web / "node_modules" / VENDOR[parts[1]] / "/".join(parts[2:])
    return web / "/".join(parts)


def page_urls(web: Path, pages: Iterable[str]) -> frozenset[str]:
    """Every URL path the HTML ``pages`` load from this origin.

    Their ``src`` and ``href`` and, transitively, the modules their JavaScript imports (``"/…"`` from the
    root, ``"./…"`` and ``"../…"`` from the importing module).
    """
    todo = [url for html in pages for url in _REF.findall(html)]
    seen: set[str] = set()
    while todo:
        url = posixpath.normpath(todo.pop())
        if url in seen or not url.startswith("/"):
            continue
        seen.add(url)
        file = url_file(web, url)
        if url.endswith(".js") and file.is_file():
            for spec in _IMPORT.findall(file.read_text("utf-8", "replace")):
                todo.append(spec if spec.startswith("/") else posixpath.join(posixpath.dirname(url), spec))
    return frozenset(seen)


class PageFiles(StaticFiles):
    """Static files of one mount, only those in ``allowed`` (paths below the mount), with ``no-cache``.

    Parameters
    ----------
    directory : Path
        The folder the mount serves.
    allowed : iterable of str
        The paths below the mount that may be served (e.g. ``js/main.js``); any other answers 404.
    """

    def __init__(self, directory: Path, allowed: Iterable[str]) -> None:
        super().__init__(directory=directory, check_dir=False)
        self.allowed = frozenset(allowed)

    async def get_response(self, path: str, scope: Scope) -> Response:  # noqa: D102
        if posixpath.normpath(path) not in self.allowed:
            raise HTTPException(404, "not a file of the page")
        response = await super().get_response(path, scope)
        response.headers["Cache-Control"] = "no-cache"  # development: edits show on reload
        return response


def mounts(web: Path, pages: Iterable[str]) -> list[tuple[str, PageFiles]]:
    """The page's static mounts, ``/vendor/{name}`` first, then ``/``, each with its part of :func:`page_urls`."""
    urls = page_urls(web, pages)
    out = []
    for name, folder in VENDOR.items():
        prefix = f"/vendor/{name}/"
        out.append(
            (
                prefix[:-1],
                PageFiles(web / "node_modules" / folder, (u[len(prefix) :] for u in urls if u.startswith(prefix))),
            )
        )
    out.append(("/", PageFiles(web, (u[1:] for u in urls if not u.startswith("/vendor/")))))
    return out
