"""Session ids ``[TAG.]TOKEN`` (docs/protocol.md §1): ``TAG`` names the process or host that holds the session.

``TOKEN`` is ``secrets.token_urlsafe(16)`` (22 URL-safe characters, unguessable). A server started with
``--node TAG`` (or each worker of ``--workers N``, docs/deploy.md) puts ``TAG.`` in front, so a proxy routes a
session's page, REST, websocket and viewer traffic by the id alone; ``.`` is not a token character, so the
tag is the part before the first dot.
"""

from __future__ import annotations

import re
import secrets

from ..api.errors import ApiError

TAG = r"[a-z0-9]{1,12}"
TOKEN = r"[A-Za-z0-9_-]{22}"
SID = re.compile(rf"(?:{TAG}\.)?{TOKEN}")
MAX_LENGTH = 12 + 1 + 22
RULE = "[TAG.]TOKEN: TAG 1-12 of a-z 0-9, TOKEN 22 of A-Z a-z 0-9 _ -"


def new_id(tag: str | None) -> str:
    """A fresh session id, ``TAG.TOKEN`` with a tag, else ``TOKEN``."""
    token = secrets.token_urlsafe(16)
    return f"{tag}.{token}" if tag else token


def tag_of(sid: str) -> str | None:
    """The tag of a well-formed id (None: an id without one)."""
    return sid.partition(".")[0] if "." in sid else None


def check(sid: str) -> None:
    """Refuse (404 ``not_found``, the rule in ``allowed.text``) an id no server makes (too long, odd characters)."""
    if len(sid) > MAX_LENGTH or SID.fullmatch(sid) is None:
        shown = sid[:MAX_LENGTH] + ("…" if len(sid) > MAX_LENGTH else "")
        raise ApiError("not_found", f"{shown!r} is not a session id", "sid", {"text": RULE, "max_bytes": MAX_LENGTH})
