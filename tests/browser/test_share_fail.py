"""A share link that fails to open starts no session (issue 19): reloading it cannot fill the server's sessions.

The page says at its top, as text, what failed and what to do, and leaves the transport without a session.
"""

from __future__ import annotations

import base64
import json

from .conftest import get_json


def _share(obj: dict) -> str:
    return base64.urlsafe_b64encode(json.dumps(obj).encode()).decode().rstrip("=")


# Each refused somewhere else: by the page's decoder, the preset look-up (404) and the config check (422).
BAD = [
    ("%%%", "base64url"),
    ("A" * 9000, "8192"),
    (_share({"v": 1, "p": "no_such_preset", "s": {}, "l": [{}]}), "no_such_preset"),
    (_share({"v": 1, "p": None, "s": {"dt": 5}, "l": [{}]}), "dt"),
    (_share({"v": 1, "p": None, "s": {"<b id=x>bold</b>": 1}, "l": [{}]}), "<b id=x>bold</b>"),
]
SHOWN = "() => !document.getElementById('page-msg').hidden"


def test_a_bad_share_link_loaded_again_and_again_starts_no_session(page, live_server):
    """Three rounds of five bad links: the server's session count never grows, the page says why in text."""
    before = len(get_json(f"{live_server}/api/sessions"))
    for _ in range(3):
        for code, needle in BAD:
            page.goto(f"{live_server}/?share={code}")
            page.wait_for_function(SHOWN)
            text = page.text_content("#page-msg-text")
            assert "This share link cannot be opened" in text and needle in text, text
            assert "No session was started" in text and f"{live_server}/" in text, text
            assert page.locator("#page-msg-text *").count() == 0  # the server's words stayed text
            assert page.text_content("#status") == "no session"
            assert page.is_hidden("#page-msg-retry")  # trying the same link again cannot help
            assert len(get_json(f"{live_server}/api/sessions")) <= before, code
    errors = [e for e in page.omr_log.console_errors if "Failed to load resource" not in e]
    assert errors == []  # the refused requests (404, 422) are the browser's only console lines
