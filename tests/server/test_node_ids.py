"""Session ids carry the server's ``--node`` tag (``TAG.TOKEN``), so a proxy can route a session by its id alone."""

from __future__ import annotations

import string

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from server.api.errors import ApiError
from server.config import Settings
from server.sessions import ids

from .conftest import make_server

TAGS = st.text(string.ascii_lowercase + string.digits, min_size=1, max_size=12)


@given(TAGS)
def test_a_new_id_carries_its_tag_and_is_well_formed(tag):
    sid = ids.new_id(tag)
    assert sid.startswith(f"{tag}.") and ids.tag_of(sid) == tag
    ids.check(sid)  # raises if not well formed


def test_an_id_without_a_tag_is_as_before():
    sid = ids.new_id(None)
    assert len(sid) == 22 and "." not in sid and ids.tag_of(sid) is None
    ids.check(sid)


@given(st.text(max_size=80))
def test_check_refuses_what_no_server_makes(text):
    """Every string is either an id a server could make (the pattern) or refused with the rule."""
    well_formed = len(text) <= ids.MAX_LENGTH and ids.SID.fullmatch(text) is not None
    if well_formed:
        ids.check(text)
    else:
        with pytest.raises(ApiError) as err:
            ids.check(text)
        assert err.value.code == "not_found" and err.value.allowed.text == ids.RULE


@pytest.mark.parametrize("bad", ["A", "a.b", "a_b", "", "x" * 13, "é"])
def test_node_setting_is_checked(bad):
    with pytest.raises(ValidationError):
        Settings(node=bad)


def test_node_flag_reaches_the_settings(monkeypatch):
    import uvicorn

    import server.main as m

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(kw, app=app))
    m.main(["--workers", "1", "--port", "8125", "--node", "lab2"])
    assert seen["app"].state.settings.node == "lab2"


@pytest.fixture(scope="module")
def tagged(tmp_path_factory):
    server = make_server(tmp_path_factory, node="h7", scene=False)
    yield server
    server.stop()


def test_a_tagged_servers_sessions_carry_its_tag(tagged):
    with tagged.client() as c:
        made = c.post("/api/sessions", json={}).raise_for_status().json()
        sid = made["id"]
        assert sid.startswith("h7.") and len(sid) == 3 + 22
        assert made["ws"] == f"/ws/{sid}"
        assert c.get(f"/api/sessions/{sid}").json()["id"] == sid
        assert c.delete(f"/api/sessions/{sid}").status_code == 204


@pytest.mark.parametrize(
    "bad", ["h7." + "a" * 23, "h7.<script>aaaaaaaaaaaaaaaa", "x" * 400, "H7.aaaaaaaaaaaaaaaaaaaaaa"]
)
def test_a_malformed_id_is_refused_with_the_rule(tagged, bad):
    with tagged.client() as c:
        answer = c.get(f"/api/sessions/{bad}")
    body = answer.json()
    assert answer.status_code == 404 and body["code"] == "not_found" and body["field"] == "sid"
    assert body["allowed"]["text"] == ids.RULE and len(body["message"]) < 80
