"""/api/tune: start, follow, cancel and download tuning jobs; open a point as a lane; open a result again."""

from __future__ import annotations

import time

from omr_core.tuning import load
from tests.server.util import new_session, preset_config


def _sweep(steps: int = 3) -> dict:
    return {"kind": "sweep", "lane": 1, "axes": [{"name": "lane.k1", "low": 2.0, "high": 6.0, "steps": steps}]}


def _wait(http, job_id: str, timeout: float = 120.0) -> dict:
    """Poll the job until it is no longer running."""
    deadline = time.monotonic() + timeout
    while True:
        job = http.get(f"/api/tune/jobs/{job_id}").json()
        if job["status"] != "running" or time.monotonic() > deadline:
            return job
        time.sleep(0.05)


def _start(http, spec: dict, horizon: float = 0.2) -> dict:
    r = http.post("/api/tune/jobs", json={"spec": spec, "config": preset_config(http, horizon=horizon)})
    assert r.status_code == 201, r.text
    return r.json()


def test_sweep_job_runs_and_its_result_downloads(http, live):
    """A sweep job finishes, its rows arrive incrementally, and result.json is the file in the data directory."""
    job = _start(http, _sweep())
    assert _wait(http, job["id"])["status"] == "complete"
    rows = http.get(f"/api/tune/jobs/{job['id']}/rows").json()["rows"]
    assert sorted(r["params"]["lane.k1"] for r in rows) == [2.0, 4.0, 6.0]
    assert http.get(f"/api/tune/jobs/{job['id']}/rows", params={"since": 2}).json()["rows"] == rows[2:]
    body = http.get(f"/api/tune/jobs/{job['id']}/result.json").content
    on_disk = live.settings.data_dir / "tune" / f"{job['id']}.json"
    assert load(body) == load(on_disk.read_bytes())
    assert http.get(f"/api/tune/jobs/{job['id']}/result.csv").text.count("\n") == 4
    again = http.post("/api/tune/results", content=body, headers={"content-type": "application/json"})
    assert again.status_code == 201 and again.json()["status"] == "complete"
    assert http.get(f"/api/tune/jobs/{again.json()['id']}/rows").json()["rows"] == load(body).model_dump()["rows"]


def test_a_point_opens_as_a_lane_of_a_live_session(http):
    """Opening a sweep row adds a lane with the row's parameters to the session."""
    job = _start(http, _sweep(2))
    _wait(http, job["id"])
    session = new_session(http, horizon=1.0)
    r = http.post(f"/api/tune/jobs/{job['id']}/rows/1/open", json={"session": session["id"]})
    assert r.status_code == 200, r.text
    lanes = r.json()["config"]["lanes"]
    assert len(lanes) == 3 and lanes[2]["k1"] == 6.0 and lanes[2]["name"] == "SOFNN-SMC #1"
    assert lanes[2]["colour"] not in {lanes[0]["colour"], lanes[1]["colour"]}
    http.delete(f"/api/sessions/{session['id']}")


def test_cancel_stops_a_job(http):
    """Cancel stops a running job after the points in flight: status cancelled, fewer rows than points."""
    job = _start(http, _sweep(40), horizon=2.0)
    assert http.post(f"/api/tune/jobs/{job['id']}/cancel").status_code == 200
    done = _wait(http, job["id"])
    assert done["status"] == "cancelled" and done["done"] < 40


def test_study_and_robustness_jobs(http):
    """A short study and a robustness run finish; a robustness row cannot become a lane."""
    study = {"kind": "study", "lane": 1, "params": [{"name": "lane.k1", "low": 1.0, "high": 9.0}], "n_trials": 3}
    job = _start(http, study)
    finished = _wait(http, job["id"])
    assert finished["status"] == "complete" and finished["summary"]["best"]["trial"] in (0, 1, 2)
    robust = {"kind": "robust", "samples": 2, "draws": [{"name": "scenario.robot.m", "a": 9.0, "b": 11.0}]}
    job = _start(http, robust)
    assert set(_wait(http, job["id"])["summary"]) == {"SMC", "SOFNN-SMC"}
    session = new_session(http, horizon=1.0)
    r = http.post(f"/api/tune/jobs/{job['id']}/rows/0/open", json={"session": session["id"]})
    assert r.status_code == 409 and r.json()["code"] == "wrong_state"
    http.delete(f"/api/sessions/{session['id']}")


def test_bad_jobs_are_refused_before_any_work(http):
    """Out-of-bounds axes, too many steps, unknown jobs and bad files get the error shape."""
    bad = _sweep()
    bad["axes"][0]["high"] = 5000.0
    r = http.post("/api/tune/jobs", json={"spec": bad})
    assert r.status_code == 422 and "bounds" in r.json()["message"]
    huge = {"kind": "sweep", "axes": [{"name": "lane.k1", "low": 1.0, "high": 9.0, "steps": 1000}]}
    r = http.post("/api/tune/jobs", json={"spec": huge, "config": preset_config(http, horizon=3600.0)})
    assert r.status_code == 409 and r.json()["code"] == "limit" and "steps" in r.json()["message"]
    assert http.get("/api/tune/jobs/nope").status_code == 404
    r = http.post("/api/tune/results", content=b'{"format": "omr-run"}', headers={"content-type": "application/json"})
    assert r.status_code == 422 and set(r.json()) == {"code", "field", "message", "allowed"}


def test_options_name_what_a_job_may_use(http):
    """/api/tune/options lists the metrics, the tunable parameters with bounds, and the default draws."""
    o = http.get("/api/tune/options").json()
    assert "peak_tau" in o["metrics"] and set(o["default_metrics"]) <= set(o["metrics"])
    k1 = next(p for p in o["parameters"] if p["name"] == "lane.k1")
    assert (k1["minimum"], k1["maximum"], k1["unit"]) == (0.0, 1000.0, "1/s")
    assert {d["name"] for d in o["default_draws"]} >= {"scenario.robot.m", "scenario.initial_pose.X"}


def test_robustness_noise_sigma_is_chosen_bounded_and_recorded(http):
    """The options carry the Noise model's σ bounds; a robustness job's chosen σ reaches its result file (and
    each sample's factor and seed its row); σ beyond the model's bound is refused before any work."""
    sigma = http.get("/api/tune/options").json()["noise_sigma"]["properties"]
    bounds = {k: (sigma[k]["minimum"], sigma[k]["maximum"], sigma[k]["x-unit"]) for k in ("pose", "heading", "omega")}
    assert bounds == {
        "pose": (0.0, 0.5, "m"),
        "heading": (0.0, 1.0, "rad"),
        "omega": (0.0, 100.0, "rad/s"),
    }
    chosen = {"pose": 0.003, "heading": 0.0, "omega": 0.2}
    spec = {"kind": "robust", "samples": 2, "seed": 5, "noise": {"sigma": chosen, "low": 0.5, "high": 2.0}}
    job = _start(http, spec)
    assert _wait(http, job["id"])["status"] == "complete"
    result = load(http.get(f"/api/tune/jobs/{job['id']}/result.json").content)
    assert result.spec.noise.sigma.model_dump(include=set(chosen)) == chosen
    factors = {r.params["noise.factor"] for r in result.rows}
    assert len(factors) == 2 and all(0.5 <= f <= 2.0 for f in factors)
    too_big = {**spec, "noise": {**spec["noise"], "sigma": {**chosen, "pose": 0.9}}}
    r = http.post("/api/tune/jobs", json={"spec": too_big, "config": preset_config(http, horizon=0.2)})
    assert r.status_code == 422 and r.json()["allowed"] is not None and "pose" in r.json()["field"]
