"""Export downloads are named after the preset, the export time and the session; a hello carries metrics."""

from __future__ import annotations

import re
from datetime import UTC, datetime

from server.api.routes.sessions import export_name

from .util import new_session


def test_export_name_carries_preset_time_and_id():
    now = datetime(2026, 12, 15, 9, 30, 12, tzinfo=UTC)
    name = export_name("fig8_figure_eight", "sPdRCF8Sxyz", "json", now)
    assert name == "fig8_figure_eight-2026-12-15T0930-sPdRCF8S.json"
    assert export_name(None, "abc", "csv", now) == "custom-2026-12-15T0930-abc.csv"


def test_hostile_preset_names_stay_one_plain_token():
    now = datetime(2026, 1, 2, 3, 4, tzinfo=UTC)
    name = export_name('a"; filename=evil.exe\r\nX: y/../' + "z" * 90, "id", "json", now)
    assert re.fullmatch(r"[A-Za-z0-9_-]{1,40}-2026-01-02T0304-id\.json", name), name
    assert export_name('""', "id", "json", now).startswith("custom-")


def test_download_headers_name_the_preset(http):
    sid = new_session(http)["id"]
    for ext in ("json", "csv"):
        r = http.get(f"/api/sessions/{sid}/export.{ext}")
        assert r.status_code == 200
        head = r.headers["content-disposition"]
        stamp = r"\d{4}-\d\d-\d\dT\d{4}"
        want = f'attachment; filename="fig8_figure_eight-{stamp}-{re.escape(sid[:8])}\\.{ext}"'
        assert re.fullmatch(want, head), head
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_a_finished_runs_hello_carries_its_metrics(live, http):
    """Joining a finished run gives the metrics table the run's metrics (no frames will come)."""
    from .helpers import WsClient

    sid = new_session(http, horizon=0.5)["id"]
    assert http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 5000}).status_code == 200
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        hello = ws.recv()
    assert hello["type"] == "hello" and hello["status"] == "finished"
    chatter = [m["chattering"] for m in hello["metrics"]]
    assert len(chatter) == 2 and all(c > 0 for c in chatter)
    assert all(m["time_per_step_us"] > 0 for m in hello["metrics"])
    assert http.delete(f"/api/sessions/{sid}").status_code == 204
