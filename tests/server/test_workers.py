"""``omr-dashboard --workers N``: sessions in worker processes behind HAProxy, routed by the id's tag
(docs/deploy.md §3); a killed worker's sessions answer 410 ``gone`` and a replacement serves new ones."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from types import SimpleNamespace

import httpx
import pytest

from server.workers import Lab

from .helpers import WsClient, of_type, reach
from .lab import all_exited, children_of, start_lab, stop_lab, until, worker_pid


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lab")
    # started as a script's background job starts it, with SIGINT ignored: Ctrl-C must still stop it (it did not,
    # and the lab outlived its test by an hour when the browser tests ran in the background)
    base, proc = start_lab(folder, sigint_ignored=True)
    children = children_of(proc.pid)
    try:
        yield base, proc
    finally:
        code = stop_lab(proc, folder)
    assert code == 0 and all_exited(children)  # Ctrl-C stops the workers and HAProxy, and exits 0


def _new(base: str, headers: dict[str, str] | None = None) -> str:
    return httpx.post(f"{base}/api/sessions", json={}, headers=headers, timeout=30).raise_for_status().json()["id"]


def _on_workers(
    base: str, count: int, avoid: frozenset[str] = frozenset(), headers: dict[str, str] | None = None
) -> dict[str, str]:
    """New sessions until ``count`` workers (tags outside ``avoid``) hold one: tag → a session id."""
    by_tag: dict[str, str] = {}

    def enough() -> bool:
        sid = _new(base, headers)
        if sid.split(".")[0] not in avoid:
            by_tag.setdefault(sid.split(".")[0], sid)
        return len(by_tag) >= count

    until(f"sessions on {count} workers", enough)
    return by_tag


def test_sessions_are_placed_on_both_workers_and_reached_there(lab):
    base, proc = lab
    for tag, sid in _on_workers(base, 2).items():
        assert tag.startswith("w") and tag[1:].isdigit()
        worker_pid(proc, tag)  # a process of its own
        reach(base, sid)


def test_the_library_lessons_and_a_sessions_tune_job_work_through_the_lab(lab):
    """As the page calls them (a call about a session names it in ?session=): on either worker, unchanged."""
    base, _ = lab
    sweep = {"kind": "sweep", "lane": 1, "axes": [{"name": "lane.k1", "low": 2.0, "high": 6.0, "steps": 2}]}
    with httpx.Client(base_url=base, timeout=30) as c:
        assert c.get("/api/lessons").json()["lessons"]
        for sid in _on_workers(base, 2).values():
            asking = {"session": sid}
            saved = c.post("/api/runs", params=asking, json={"session": sid, "name": f"from {sid[:3]}"})
            assert saved.status_code == 201, saved.text
            assert saved.json()["id"] in {r["id"] for r in c.get("/api/runs").json()}  # one library for all
            job = c.post("/api/tune/jobs", params=asking, json={"spec": sweep, "session": sid})
            assert job.status_code == 201, job.text
            path = f"/api/tune/jobs/{job.json()['id']}"
            assert c.get(path, params=asking).json()["session"] == sid  # on the worker of its session
            assert c.post(f"{path}/cancel", params=asking).status_code == 200


def test_a_killed_workers_sessions_answer_gone_and_a_replacement_serves(lab):
    base, proc = lab
    tag, sid = next(iter(_on_workers(base, 1).items()))
    os.kill(worker_pid(proc, tag), signal.SIGKILL)
    seen = []

    def gone() -> httpx.Response | None:
        r = httpx.get(f"{base}/api/sessions/{sid}", timeout=10)
        seen.append("live" if r.status_code == 200 else r.json()["code"])
        return r if r.status_code == 410 else None

    answer = until("its sessions to answer 410", gone).json()
    assert set(seen) <= {"live", "unavailable", "gone"}  # HAProxy's answers (502/503) until the reload: never 404
    assert (
        answer["code"] == "gone" and f"worker {tag} " in answer["message"] and "open a new session" in answer["message"]
    )
    assert httpx.get(f"{base}/s/{sid}", timeout=10).status_code == 410
    fresh = _on_workers(base, 2, avoid=frozenset({tag}))  # the survivor and the replacement
    assert len(fresh) == 2 and tag not in fresh
    for new_tag, new_sid in fresh.items():
        worker_pid(proc, new_tag)
        reach(base, new_sid)


def test_one_token_pair_serves_every_worker(tmp_path):
    """With --token, every worker has the same control and watch tokens: a watch link works on any worker."""
    base, proc = start_lab(tmp_path, 2, "--token", "teach")
    try:
        teacher = {"Authorization": "Bearer teach"}
        assert httpx.post(f"{base}/api/sessions", json={}, timeout=30).status_code == 401
        links = set()
        for sid in _on_workers(base, 2, headers=teacher).values():
            link = httpx.get(f"{base}/api/sessions/{sid}/watch-link", headers=teacher, timeout=30).json()
            links.add(link["path"].split("token=")[1])
            with WsClient(f"{base.replace('http', 'ws', 1)}{link['path'].replace('/s/', '/ws/')}") as ws:
                assert ws.until(of_type("hello"))["role"] == "watch"
        assert len(links) == 1  # one watch token for the whole lab
    finally:
        stop_lab(proc, tmp_path)


def test_a_killed_command_takes_its_workers_and_haproxy_with_it(tmp_path):
    """SIGKILL to ``omr-dashboard --workers 2`` (no clean-up runs): every child exits on its own."""
    _, proc = start_lab(tmp_path)
    family = children_of(proc.pid)
    family += [g for c in family for g in children_of(c)]  # HAProxy's worker, the workers' file processes
    assert len(family) >= 3
    proc.kill()
    proc.wait()
    until("every child to exit", lambda: all_exited(family), timeout=30)


def test_haproxy_exiting_stops_the_command_and_says_so(tmp_path):
    """HAProxy gone (killed here): nothing serves the port, so the command stops its workers and exits non-zero."""
    _, proc = start_lab(tmp_path)
    family = children_of(proc.pid)
    (master,) = [p for p in family if Path(f"/proc/{p}/comm").read_text().strip() == "haproxy"]
    os.kill(master, signal.SIGKILL)
    assert proc.wait(timeout=60) != 0
    assert "HAProxy exited (-9); the workers were stopped" in (tmp_path / "lab.log").read_text()
    until("every worker to exit", lambda: all_exited(family), timeout=30)


class _Recorded:
    """Stands for :class:`server.workers.Lab`: records what it was started with."""

    seen: list[tuple] = []

    def __init__(self, settings, workers: int, binary: str) -> None:
        self.seen.append((settings, workers, binary))

    def run(self) -> None:
        pass


@pytest.fixture
def cli(monkeypatch):
    """``server.main`` with uvicorn and the lab recorded, 3 cores and HAProxy at /x/haproxy."""
    import uvicorn

    import server.main as m

    ran: dict = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: ran.update(kw, app=app))
    monkeypatch.setattr(m, "Lab", _Recorded)
    monkeypatch.setattr(m.os, "sched_getaffinity", lambda _: {0, 1, 2})
    monkeypatch.setattr(m, "haproxy_binary", lambda: "/x/haproxy")
    _Recorded.seen.clear()
    return m, ran


def test_the_default_is_a_worker_per_core(cli, capsys):
    m, ran = cli
    m.main(["--port", "8126"])
    (settings, workers, binary), *_ = _Recorded.seen
    assert workers == 3 and binary == "/x/haproxy" and settings.port == 8126 and not ran
    assert "3 session worker processes behind HAProxy" in capsys.readouterr().out


def test_workers_1_is_the_single_process_server(cli):
    m, ran = cli
    m.main(["--workers", "1", "--port", "8127"])
    assert not _Recorded.seen and ran["port"] == 8127 and ran["app"].state.settings.node is None


def test_without_haproxy_the_default_is_one_process_and_says_so(cli, monkeypatch, capsys):
    m, ran = cli
    monkeypatch.setattr(m, "haproxy_binary", lambda: None)
    m.main(["--port", "8128"])
    assert not _Recorded.seen and ran["port"] == 8128
    assert "HAProxy is not installed" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        m.main(["--workers", "2"])  # asked for explicitly: refused, saying what is missing
    assert "--workers 2 needs HAProxy" in capsys.readouterr().err


def test_a_node_too_long_for_its_workers_tags_is_refused(cli, capsys):
    m, _ = cli
    with pytest.raises(SystemExit):
        m.main(["--node", "abcdefghi"])  # 9 + "w0": its workers' tags would pass 12 characters
    assert "at most 8 characters" in capsys.readouterr().err
    m.main(["--node", "abcdefgh"])
    assert _Recorded.seen[-1][0].node == "abcdefgh"


def test_no_scene_reaches_the_settings_and_every_worker(cli, monkeypatch):
    """``--no-scene`` turns the 3D scene off in the command's settings, and a worker's environment carries it
    (``OMR_SCENE``), whatever the command's own environment says."""
    m, ran = cli
    monkeypatch.setenv("OMR_SCENE", "true")  # the command's own environment: the flag wins, for every worker
    m.main(["--no-scene", "--port", "8130"])
    settings = _Recorded.seen[-1][0]
    assert settings.scene is False
    assert Lab._env(SimpleNamespace(settings=settings), "w0", 1234)["OMR_SCENE"] == "false"
    monkeypatch.delenv("OMR_SCENE")
    m.main(["--workers", "1", "--port", "8131"])
    assert ran["app"].state.settings.scene is True
    assert Lab._env(SimpleNamespace(settings=ran["app"].state.settings), "w0", 1234)["OMR_SCENE"] == "true"
