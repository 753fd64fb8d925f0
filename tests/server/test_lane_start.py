"""An added lane's "changed" baseline is the server's (its configuration when added), and the library counts a
slider drag as one change (issue 10)."""

from __future__ import annotations

from server.api.library import summarise

from .util import new_session


def test_the_library_counts_a_drag_once():
    """A run's summary counts its changes as the page shows them: a drag's values and its final value are one."""
    drag = [{"step": k, "scope": "1", "path": "k1", "old": 3, "new": 4, "drag": True} for k in range(3)]
    events = [*drag, {"step": 9, "scope": "1", "path": "k1", "old": 4, "new": 5}, {"step": 9, "kind": "restart"}]
    assert summarise({"events": events}, "id", "run", 1)["events"] == 2
    assert summarise({"events": ["hostile", 3]}, "id", "run", 1)["events"] == 2  # a file is data: nothing breaks


def test_added_and_cloned_lanes_carry_their_start(http):
    """SessionPublic lanes[j].start: null for the session's first lanes, an added or cloned lane's config when
    added (later changes do not move it), renumbered with the lanes on a removal."""
    sid = new_session(http, horizon=1.0)["id"]
    http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 1, "path": "k1", "value": 4})
    http.post(f"/api/sessions/{sid}/lanes", json={"clone": 1, "name": "clone"})
    http.post(f"/api/sessions/{sid}/lanes", json={"config": {"name": "new", "controller": "smc", "k2": 5}})
    http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 2, "path": "k1", "value": 6})
    lanes = http.get(f"/api/sessions/{sid}").json()["lanes"]
    assert [lane["start"] is None for lane in lanes] == [True, True, False, False]
    assert (lanes[2]["start"]["name"], lanes[2]["start"]["k1"]) == ("clone", 4)  # not 6: the start stays
    assert (lanes[3]["start"]["controller"], lanes[3]["start"]["k2"]) == ("smc", 5)
    http.delete(f"/api/sessions/{sid}/lanes/2")
    lanes = http.get(f"/api/sessions/{sid}").json()["lanes"]
    assert [lane["start"] and lane["start"]["name"] for lane in lanes] == [None, None, "new"]
    assert http.delete(f"/api/sessions/{sid}").status_code == 204
