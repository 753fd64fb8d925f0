"""/api/tune/jobs: a spec without a window scores the preset's window; the job and its result record it."""

from __future__ import annotations

import time

from omr_core.tuning import load
from server.api.routes.tune import _importance
from tests.server.util import preset_config

SWEEP = {"kind": "sweep", "lane": 1, "axes": [{"name": "lane.k1", "low": 2.0, "high": 2.0, "steps": 1}]}


def _finished(http, job_id: str, timeout: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout
    while (job := http.get(f"/api/tune/jobs/{job_id}").json())["status"] == "running":
        assert time.monotonic() < deadline, job
        time.sleep(0.05)
    return job


def test_a_job_without_a_window_takes_the_presets_and_records_it(http):
    r = http.post("/api/tune/jobs", json={"spec": SWEEP, "config": preset_config(http, horizon=4.0)})
    assert r.status_code == 201, r.text
    assert r.json()["spec"]["window"] == {"t0": 3.0, "t1": None, "band": 1e-3}
    job = _finished(http, r.json()["id"])
    assert job["status"] == "complete"
    result = load(http.get(f"/api/tune/jobs/{job['id']}/result.json").content)
    assert result.spec.window.t0 == 3.0
    given = {**SWEEP, "window": {"t0": 0.5, "t1": 2.0}}
    r = http.post("/api/tune/jobs", json={"spec": given, "config": preset_config(http, horizon=4.0)})
    assert r.status_code == 201 and r.json()["spec"]["window"] == {"t0": 0.5, "t1": 2.0, "band": 1e-3}
    _finished(http, r.json()["id"])


def test_a_window_past_the_horizon_is_refused_with_what_is_allowed(http):
    late = {**SWEEP, "window": {"t0": 3.0}}
    r = http.post("/api/tune/jobs", json={"spec": late, "config": preset_config(http, horizon=2.0)})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["field"] == "spec.window" and "t0 < 2 s" in str(body["allowed"])


def test_importance_of_a_finished_sweep_and_what_it_refuses(http):
    """A 4 × 3 sweep of k1 × k2: every varied parameter gets a fraction, summing to 1; an unknown metric or a
    one-point job is refused with what is allowed."""
    axes = [
        {"name": "lane.k1", "low": 2.0, "high": 6.0, "steps": 4},
        {"name": "lane.k2", "low": 1, "high": 4, "steps": 3},
    ]
    r = http.post("/api/tune/jobs", json={"spec": {**SWEEP, "axes": axes}, "config": preset_config(http, horizon=0.5)})
    job = _finished(http, r.json()["id"])
    out = http.get(f"/api/tune/jobs/{job['id']}/importance", params={"metric": "rms_e_p"}).json()
    assert out["trials"] == 12 and out["lane"] == "SOFNN-SMC" and set(out["importances"]) == {"lane.k1", "lane.k2"}
    assert abs(sum(out["importances"].values()) - 1) < 1e-9
    hits = _importance.cache_info().hits
    again = http.get(f"/api/tune/jobs/{job['id']}/importance", params={"metric": "rms_e_p"}).json()
    assert again == out and _importance.cache_info().hits == hits + 1, "the same rows are not scored twice"
    bad = http.get(f"/api/tune/jobs/{job['id']}/importance", params={"metric": "nope"})
    assert bad.status_code == 422 and "rms_e_p" in bad.json()["allowed"]["choices"]
    one = _finished(
        http, http.post("/api/tune/jobs", json={"spec": SWEEP, "config": preset_config(http, horizon=0.5)}).json()["id"]
    )
    refused = http.get(f"/api/tune/jobs/{one['id']}/importance")
    assert refused.status_code == 422 and "at least 10" in str(refused.json()["allowed"])
