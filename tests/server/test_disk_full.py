"""Issue 19 item 13: a full disk on POST /api/runs answers 507 disk_full with a plain sentence; nothing is lost."""

from __future__ import annotations

import errno
import os

import pytest

from server.api import library
from tests.server.conftest import make_server
from tests.server.util import new_session


class _FullDisk:
    """``os`` as library.py sees it, on a disk with ``room`` bytes left: a write beyond them raises ENOSPC."""

    def __init__(self, room: int) -> None:
        self.room = room

    def __getattr__(self, name: str):
        return getattr(os, name)

    def fdopen(self, fd: int, mode: str):
        disk, real = self, os.fdopen(fd, mode)

        class File:
            def __enter__(self):
                return self

            def __exit__(self, *exc) -> None:
                real.close()

            def write(self, data: bytes) -> None:
                n = min(len(data), disk.room)
                real.write(data[:n])
                disk.room -= n
                if n < len(data):
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

            def flush(self) -> None:
                real.flush()

            def fileno(self) -> int:
                return real.fileno()

        return File()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    live = make_server(tmp_path_factory, scene=False)
    yield live
    live.stop()


@pytest.mark.parametrize("room", [1000, "run only"])
def test_a_full_disk_is_a_plain_507_and_nothing_is_lost(server, monkeypatch, room):
    """The run file (room 1000 B) or its summary (room for the run only) hits ENOSPC: 507, no file left behind."""
    with server.client() as http:
        sid = new_session(http, horizon=0.5)["id"]
        first = http.post("/api/runs", json={"session": sid, "name": "before"})
        assert first.status_code == 201, first.text
        folder = server.settings.data_dir / "runs"
        before = sorted(p.name for p in folder.iterdir())
        size = first.json()["bytes"]
        monkeypatch.setattr(library, "os", _FullDisk(1000 if room == 1000 else size + 10))
        r = http.post("/api/runs", json={"session": sid, "name": "on a full disk"})
        assert r.status_code == 507 and r.json()["code"] == "disk_full", r.text
        assert "disk is full" in r.json()["message"] and "not saved" in r.json()["message"]
        assert sorted(p.name for p in folder.iterdir()) == before  # no temporary file, no run without summary
        assert [s["name"] for s in http.get("/api/runs").json()] == ["before"]
        monkeypatch.undo()
        again = http.post("/api/runs", json={"session": sid, "name": "after"})  # the session was not lost
        assert again.status_code == 201, again.text
        for s in http.get("/api/runs").json():
            http.delete(f"/api/runs/{s['id']}")
        http.delete(f"/api/sessions/{sid}")


def test_a_tune_result_the_disk_cannot_hold_stays_downloadable(server, monkeypatch):
    """A finished job whose result file hits ENOSPC is complete, says why in ``error``, and downloads."""
    import time

    from server.api import tune
    from tests.server.util import preset_config

    def full(*_):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(tune, "save", full)
    with server.client() as http:
        spec = {"kind": "sweep", "lane": 1, "axes": [{"name": "lane.k1", "low": 2.0, "high": 6.0, "steps": 2}]}
        job = http.post("/api/tune/jobs", json={"spec": spec, "config": preset_config(http, horizon=0.1)}).json()
        deadline = time.monotonic() + 120
        while (state := http.get(f"/api/tune/jobs/{job['id']}").json())["status"] == "running":
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert state["status"] == "complete" and "could not be written" in state["error"], state
        assert http.get(f"/api/tune/jobs/{job['id']}/result.json").status_code == 200
