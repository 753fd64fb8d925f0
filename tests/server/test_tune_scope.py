"""Tuning jobs belong to the session that started them; the teacher sees them all (issue 19, protocol.md §4.4).

The server here has no token, as on a LAN: the test's own client (loopback) is the teacher, and a client whose
request uvicorn reads as coming from the LAN (``X-Forwarded-For``, which it takes from 127.0.0.1 only) is a
student. With ``--token`` the control link is the teacher's.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from types import SimpleNamespace

import httpx
import pytest

from server.config import Settings
from tests.server.conftest import make_server
from tests.server.util import new_session, preset_config

STUDY = {"kind": "study", "lane": 1, "params": [{"name": "lane.k1", "low": 1.0, "high": 9.0}], "n_trials": 1000}
UNKNOWN = "noSuchJob0000001"  # a well-formed id of no job
SWEEP = {"kind": "sweep", "lane": 1, "axes": [{"name": "lane.k1", "low": 2.0, "high": 6.0, "steps": 2}]}


@pytest.fixture
def students(live) -> Iterator[tuple[httpx.Client, httpx.Client]]:
    """Two LAN clients of the no-token server."""
    with (
        live.client(headers={"X-Forwarded-For": "192.168.1.21"}) as a,
        live.client(headers={"X-Forwarded-For": "192.168.1.22"}) as b,
    ):
        yield a, b


def _settle(http: httpx.Client, job_id: str, timeout: float = 120.0) -> dict:
    """Wait (as the teacher) until the job no longer runs."""
    deadline = time.monotonic() + timeout
    while (job := http.get(f"/api/tune/jobs/{job_id}").json())["status"] == "running":
        assert time.monotonic() < deadline, job
        time.sleep(0.05)
    return job


def _start(http: httpx.Client, session: str, spec: dict) -> dict:
    r = http.post("/api/tune/jobs", json={"spec": spec, "session": session})
    assert r.status_code == 201, r.text
    return r.json()


def test_another_session_cannot_list_read_cancel_resume_or_open_a_job(live, http, students):
    """Student B, naming its own session or none, gets for A's study the 404 of an unknown id."""
    a, b = students
    sa, sb = new_session(a, horizon=20.0)["id"], new_session(b, horizon=0.2)["id"]
    job = _start(a, sa, STUDY)
    assert job["session"] == sa
    path = "/api/tune/jobs/{}"
    for asking in ({"session": sb}, {}):
        for method, url, body, params in (
            ("GET", path, None, asking),
            ("GET", f"{path}/rows", None, asking),
            ("GET", f"{path}/result.json", None, asking),
            ("GET", f"{path}/result.csv", None, asking),
            ("GET", f"{path}/importance", None, asking),
            ("POST", f"{path}/cancel", None, asking),
            ("POST", f"{path}/resume", {"n_trials": 3}, asking),
            ("POST", f"{path}/rows/0/open", {"session": sb}, {}),
        ):
            r = b.request(method, url.format(job["id"]), params=params, json=body)
            unknown = b.request(method, url.format(UNKNOWN), params=params, json=body)
            said = r.json() | {"message": r.json()["message"].replace(job["id"], UNKNOWN)}
            assert (r.status_code, said) == (404, unknown.json()), (method, url, asking, r.text)
    path = path.format(job["id"])
    assert [j["id"] for j in b.get("/api/tune/jobs", params={"session": sb}).json()] == []
    r = b.get("/api/tune/jobs")
    assert r.status_code == 403 and r.json()["field"] == "session", r.text
    assert not live.app.state.tune.jobs[job["id"]].cancel.is_set()
    assert a.get(path, params={"session": sa}).json()["status"] == "running"  # its own session reads it
    r = a.post(f"{path}/resume", params={"session": sa}, json={"n_trials": 3})
    assert r.status_code == 409 and r.json()["code"] == "wrong_state", r.text  # reached: it runs
    assert [j["id"] for j in a.get("/api/tune/jobs", params={"session": sa}).json()] == [job["id"]]
    assert a.post(f"{path}/cancel", params={"session": sa}).status_code == 200
    assert _settle(http, job["id"])["status"] == "cancelled"
    r = a.post(f"{path}/resume", params={"session": sa}, json={"n_trials": 2})
    assert r.status_code == 201 and r.json()["session"] == sa, r.text  # resumed, still A's
    _settle(http, job["id"])
    for sid in (sa, sb):
        http.delete(f"/api/sessions/{sid}")


def test_the_teacher_sees_lists_and_opens_every_sessions_job(live, http, students):
    """The loopback client lists every job without naming a session and opens A's point into B's session."""
    a, b = students
    sa, sb = new_session(a, horizon=0.2)["id"], new_session(b, horizon=0.2)["id"]
    ja, jb = _start(a, sa, SWEEP), _start(b, sb, SWEEP)
    listed = {j["id"]: j["session"] for j in http.get("/api/tune/jobs").json()}
    assert listed[ja["id"]] == sa and listed[jb["id"]] == sb
    assert [j["id"] for j in http.get("/api/tune/jobs", params={"session": sa}).json()] == [ja["id"]]
    assert _settle(http, ja["id"])["status"] == "complete"
    r = http.post(f"/api/tune/jobs/{ja['id']}/rows/1/open", json={"session": sb})
    assert r.status_code == 200 and r.json()["config"]["lanes"][-1]["k1"] == 6.0, r.text
    _settle(http, jb["id"])
    assert http.get(f"/api/tune/jobs/{jb['id']}/result.json").status_code == 200
    for sid in (sa, sb):
        http.delete(f"/api/sessions/{sid}")


def test_a_student_acts_only_for_a_session(live, http, students):
    """Without a session a student may not start a job on a preset or open a result file: those are the
    teacher's; a result file opened for B's session is B's (A cannot read it), a gone session is a 404."""
    a, b = students
    sa, sb = new_session(a, horizon=0.2)["id"], new_session(b, horizon=0.2)["id"]
    r = a.post("/api/tune/jobs", json={"spec": SWEEP, "config": preset_config(a, horizon=0.2)})
    assert r.status_code == 403 and r.json()["field"] == "session", r.text
    teachers = http.post("/api/tune/jobs", json={"spec": SWEEP, "config": preset_config(http, horizon=0.2)})
    assert teachers.status_code == 201 and teachers.json()["session"] is None, teachers.text
    assert a.get(f"/api/tune/jobs/{teachers.json()['id']}", params={"session": sa}).status_code == 404
    _settle(http, teachers.json()["id"])
    body = http.get(f"/api/tune/jobs/{teachers.json()['id']}/result.json").content
    headers = {"content-type": "application/json"}
    r = b.post("/api/tune/results", content=body, headers=headers)
    assert r.status_code == 403 and r.json()["field"] == "session", r.text
    opened = b.post("/api/tune/results", params={"session": sb}, content=body, headers=headers)
    assert opened.status_code == 201 and opened.json()["session"] == sb, opened.text
    assert a.get(f"/api/tune/jobs/{opened.json()['id']}", params={"session": sa}).status_code == 404
    assert b.get(f"/api/tune/jobs/{opened.json()['id']}", params={"session": sb}).status_code == 200
    http.delete(f"/api/sessions/{sb}")
    r = b.get("/api/tune/jobs", params={"session": sb})
    assert r.status_code == 404 and r.json()["field"] == "sid", r.text  # a gone session asks for nothing
    http.delete(f"/api/sessions/{sa}")


def test_deleting_a_session_cancels_its_running_jobs(live, http, students):
    """A long sweep of A's session stops once the session is deleted; B's job runs on."""
    a, b = students
    sa, sb = new_session(a, horizon=20.0)["id"], new_session(b, horizon=20.0)["id"]
    long = {**SWEEP, "axes": [{**SWEEP["axes"][0], "steps": 200}]}
    ja, jb = _start(a, sa, long), _start(b, sb, long)
    assert a.delete(f"/api/sessions/{sa}").status_code == 204
    assert live.app.state.tune.jobs[ja["id"]].cancel.is_set()
    assert not live.app.state.tune.jobs[jb["id"]].cancel.is_set()
    assert b.post(f"/api/tune/jobs/{jb['id']}/cancel", params={"session": sb}).status_code == 200
    done = _settle(http, ja["id"])
    assert done["status"] == "cancelled" and done["done"] < 200, done
    _settle(http, jb["id"])
    http.delete(f"/api/sessions/{sb}")


@pytest.fixture(scope="module")
def token_live(tmp_path_factory):
    srv = make_server(tmp_path_factory, token="control-secret", watch_token="watch-secret")
    yield srv
    srv.stop()


def test_on_a_token_server_the_control_link_is_the_teacher(token_live):
    """With ``--token`` the control token's holder, wherever it connects from, lists every job."""
    auth = {"Authorization": "Bearer control-secret"}
    with token_live.client(headers={**auth, "X-Forwarded-For": "192.168.1.30"}) as teacher:
        sid = new_session(teacher, horizon=0.2)["id"]
        job = _start(teacher, sid, SWEEP)
        assert [j["id"] for j in teacher.get("/api/tune/jobs").json()] == [job["id"]]
        assert teacher.get(f"/api/tune/jobs/{job['id']}").status_code == 200
        teacher.post(f"/api/tune/jobs/{job['id']}/cancel")
        _settle(teacher, job["id"])
        teacher.delete(f"/api/sessions/{sid}")


@pytest.mark.parametrize(
    ("host", "teacher"),
    [
        ("127.0.0.1", True),
        ("127.3.2.1", True),
        ("::1", True),
        ("::ffff:127.0.0.1", True),
        ("192.168.1.5", False),
        ("::ffff:192.168.1.5", False),
        ("fe80::1", False),
        ("testclient", False),
        ("", False),
    ],
)
def test_without_a_token_the_teacher_is_the_servers_own_machine(host, teacher):
    """The loopback rule of :func:`is_teacher`, IPv4-mapped addresses of a dual-stack socket included."""
    from server.api.deps import is_teacher  # here: the module's other tests run against a server without it

    conn = SimpleNamespace(client=SimpleNamespace(host=host) if host else None)
    assert is_teacher(conn, Settings()) is teacher
