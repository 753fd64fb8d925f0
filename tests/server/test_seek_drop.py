"""Seeking back keeps the later recorded changes scheduled, or drops them on request (issue 10)."""

from __future__ import annotations

import time

import pytest

from .util import new_session


def _recorded_then_back(http, drop_later: bool) -> tuple[str, dict]:
    sid = new_session(http, horizon=1.0)["id"]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 500})
    ev = http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 1, "path": "k1", "value": 4}).json()
    assert ev["step"] == 500
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 500})
    r = http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 0.02, "drop_later": drop_later})
    assert r.status_code == 200, r.text
    assert r.json()["step"] == 200
    http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
    deadline = time.monotonic() + 30
    while http.get(f"/api/sessions/{sid}").json()["status"] != "finished":
        assert time.monotonic() < deadline, "the run did not finish"
        time.sleep(0.05)
    return sid, http.get(f"/api/sessions/{sid}/export.json").json()


@pytest.mark.parametrize("drop_later", [False, True])
def test_seek_back_replays_or_drops_the_later_change(http, drop_later):
    sid, record = _recorded_then_back(http, drop_later)
    k1 = [e for e in record["events"] if e["path"] == "k1"]
    assert (k1 == []) if drop_later else (len(k1) == 1 and k1[0]["step"] == 500)
    final_k1 = http.get(f"/api/sessions/{sid}").json()["config"]["lanes"][1]["k1"]
    assert final_k1 == (3 if drop_later else 4)
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_drop_later_must_be_a_boolean(http):
    sid = new_session(http, horizon=1.0)["id"]
    r = http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 0.0, "drop_later": "yes please"})
    assert r.status_code == 422
    assert http.delete(f"/api/sessions/{sid}").status_code == 204
