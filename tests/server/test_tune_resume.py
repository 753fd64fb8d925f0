"""A study whose journal holds interrupted (RUNNING) trials resumes from the web API (issue 19, "Also")."""

from __future__ import annotations

import time

from omr_core.tuning.specs import StudySpec
from omr_core.tuning.study import open_study
from tests.core.helpers import preset


def test_a_crashed_study_resumes_with_its_interrupted_trial_failed(http, live):
    """A journal left with a RUNNING trial (its process died): resume runs on to n_trials, that trial interrupted."""
    job_id = "crashedStudy0001"
    journal = live.settings.data_dir / "tune" / f"{job_id}.journal"
    base = preset("fig8_figure_eight", horizon=0.1)
    spec = StudySpec(lane=1, params=[{"name": "lane.k1", "low": 1.0, "high": 9.0}], n_trials=2, batch=1)
    study = open_study(journal, "study", base, spec)
    study.ask()  # RUNNING, never told: what a killed server leaves
    r = http.post(f"/api/tune/jobs/{job_id}/resume", json={"n_trials": 3})
    assert r.status_code == 201 and r.json()["id"] == job_id and r.json()["total"] == 3, r.text
    deadline = time.monotonic() + 120
    while (job := http.get(f"/api/tune/jobs/{job_id}").json())["status"] == "running":
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert job["status"] == "complete" and job["done"] == 3, job
    rows = http.get(f"/api/tune/jobs/{job_id}/result.json").json()["rows"]
    assert sorted(r["trial"] for r in rows) == [0, 1, 2]
    assert next(r for r in rows if r["trial"] == 0)["status"] == "interrupted"


def test_resume_refuses_an_unknown_journal(http):
    """No journal of that id: 404 with the error shape; a malformed id never reaches the file system."""
    for job_id in ("noSuchStudy00001", "..~..~etc", "x" * 17):
        r = http.post(f"/api/tune/jobs/{job_id}/resume", json={"n_trials": 3})
        assert r.status_code == 404 and set(r.json()) == {"code", "field", "message", "allowed"}, r.text
