"""/api/tune/jobs: a spec without a window scores the preset's window; the job and its result record it."""

from __future__ import annotations

import time

from omr_core.tuning import load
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
