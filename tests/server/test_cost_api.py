"""Issue 19 items 1-2: every entry point refuses, before any work, what the cost model (omr_core.cost) refuses."""

from __future__ import annotations

from tests.server.util import new_session, preset_config


def _four_smc(http, **scenario) -> dict:
    config = preset_config(http, "fig16_entry_sweep", **scenario)
    for lane in config["lanes"]:
        lane["controller"] = "smc"
    return config


def test_a_session_above_the_memory_budget_is_refused_with_the_cap_that_fits(http, live):
    """Four SMC lanes, record_rate 1e4, sample_cap 2^20, horizon 3600: refused (409) with the largest sample_cap."""
    before = len(http.get("/api/sessions").json())
    r = http.post("/api/sessions", json={"config": _four_smc(http, horizon=3600.0, record_rate=1e4, sample_cap=2**20)})
    assert r.status_code == 409 and r.json()["code"] == "limit", r.text
    body = r.json()
    assert body["field"] == "config.scenario.sample_cap"
    assert body["allowed"]["max_bytes"] == live.settings.budget.session_bytes
    cap = int(body["allowed"]["max"])
    assert len(http.get("/api/sessions").json()) == before  # nothing was built
    ok = new_session(http, _four_smc(http, horizon=3600.0, record_rate=1e3, sample_cap=cap))  # as many rows kept
    http.delete(f"/api/sessions/{ok['id']}")


def test_a_resetting_change_above_the_budget_leaves_the_session_as_it_was(http):
    """Raising sample_cap (a resetting change) past the budget is refused; the session keeps its config."""
    s = new_session(http, _four_smc(http, horizon=3600.0, record_rate=1e3, sample_cap=16384))
    r = http.patch(f"/api/sessions/{s['id']}/params", json={"scope": "scenario", "path": "sample_cap", "value": 2**20})
    assert r.status_code == 409 and r.json()["field"] == "scenario.sample_cap", r.text
    assert "allowed" in r.json() and r.json()["allowed"]["max"] < 2**20
    assert http.get(f"/api/sessions/{s['id']}").json()["config"]["scenario"]["sample_cap"] == 16384
    http.delete(f"/api/sessions/{s['id']}")


def test_a_sweep_over_the_horizon_is_refused(http, live):
    """Issue 19 item 1: a horizon axis 3500-3600 s × k1, 100 steps each: refused for its lane-steps."""
    spec = {
        "kind": "sweep",
        "axes": [
            {"name": "scenario.horizon", "low": 3500.0, "high": 3600.0, "steps": 100},
            {"name": "lane.k1", "low": 1.0, "high": 9.0, "steps": 100},
        ],
    }
    r = http.post("/api/tune/jobs", json={"spec": spec, "config": preset_config(http, horizon=1.0)})
    assert r.status_code == 409 and r.json()["code"] == "limit", r.text
    assert r.json()["allowed"]["max_steps"] == int(live.settings.max_tune_steps)


def test_a_robust_draw_of_the_horizon_is_refused(http):
    """Issue 19 item 1: the horizon drawn at 3600 s for 10 000 samples: refused (counted per sample and lane)."""
    spec = {"kind": "robust", "samples": 10_000, "draws": [{"name": "scenario.horizon", "a": 3600.0, "b": 3600.0}]}
    r = http.post("/api/tune/jobs", json={"spec": spec, "config": preset_config(http, horizon=1.0)})
    assert r.status_code == 409 and "2 lane(s)" in r.json()["message"], r.text


def test_robust_draws_on_recording_are_refused(http):
    """Issue 19 item 1: draws on sample_cap (up to 2^20) at 10 kHz: one point above the budget, refused."""
    spec = {"kind": "robust", "samples": 50, "draws": [{"name": "scenario.sample_cap", "a": 1e6, "b": 2**20}]}
    r = http.post("/api/tune/jobs", json={"spec": spec, "config": preset_config(http, horizon=200.0, record_rate=1e4)})
    assert r.status_code == 409 and r.json()["field"] == "spec.scenario.sample_cap", r.text
