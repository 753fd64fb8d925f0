"""A run file is parsed in a process of its own, so its parse never holds the server's GIL (issue 19: a many-key
import stalled the live sessions' frames, benchmarks/attack_cost.py); a parser that dies is replaced."""

from __future__ import annotations

import os
import pickle
import signal

from omr_core import runs
from server.sessions.manager import PARSER_DIED
from tests.server.util import new_session


def _many_keys(http, sid: str) -> bytes:
    record = http.get(f"/api/sessions/{sid}/export.json").json()
    record["samples"] = {f"k{i}": 0 for i in range(2000)}
    return runs.dumps(record).encode()


def _import(http, body: bytes):
    return http.post("/api/runs/import", content=body, headers={"content-type": "application/json"})


def test_the_parse_runs_in_a_child_process_that_is_replaced_when_it_dies(live, http):
    """The refusal comes from the parser process (not the server's); killed, it costs one import a plain 422
    and the next import gets a new parser."""
    sid = new_session(http, horizon=0.2)["id"]
    body = _many_keys(http, sid)
    r = _import(http, body)
    assert r.status_code == 422 and r.json()["field"] == "samples.k0", r.text
    (pid,) = live.manager._parser._processes
    assert pid != os.getpid()
    os.kill(pid, signal.SIGKILL)
    r = _import(http, body)
    assert r.status_code == 422 and r.json() == {
        "code": "invalid_run",
        "field": "body",
        "message": PARSER_DIED,
        "allowed": {"max_bytes": live.settings.max_upload_bytes},
    }, r.text
    r = _import(http, body)
    assert r.status_code == 422 and r.json()["field"] == "samples.k0", r.text
    assert set(live.manager._parser._processes) - {pid}
    http.delete(f"/api/sessions/{sid}")


def test_a_run_error_crosses_processes_with_its_fields():
    """RunError pickles with field, message, allowed and kind (the parser process raises it to the server)."""
    exc = runs.RunError("samples.k0", "not a signal column", {"max_bytes": 3}, kind="too_large")
    back = pickle.loads(pickle.dumps(exc))  # noqa: S301 (our own object)
    assert (back.field, back.message, back.allowed, back.kind, str(back)) == (
        exc.field,
        exc.message,
        exc.allowed,
        exc.kind,
        str(exc),
    )
