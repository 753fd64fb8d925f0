"""The page's own subscribe is never refused (issue 19 item 9): the history's cost (rows × columns) is bounded
by ``max_history_values``, so a larger ask is granted as the most this session's columns allow."""

from __future__ import annotations

from tests.server.helpers import WsClient, of_type
from tests.server.util import preset_config

PAGE_ROWS = 6000  # what web/js/main.js asks for on every connect


def test_the_pages_subscribe_on_an_eight_lane_session_is_granted_not_refused(live, http):
    config = preset_config(http, horizon=5.0)
    config["lanes"] = [dict(config["lanes"][j % len(config["lanes"])], name=f"L{j}") for j in range(8)]
    sid = http.post("/api/sessions", json={"config": config}).raise_for_status().json()["id"]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 200}).raise_for_status()
    with WsClient(f"{live.ws_base}/ws/{sid}") as c:
        columns = len(c.until(of_type("hello"))["columns"])
        most = live.settings.max_history_values // columns
        assert most < PAGE_ROWS  # the case of the issue: eight lanes have more columns than 6000 rows allow
        c.send(type="subscribe", decimation=1, window=30, max_points=PAGE_ROWS, cid="page")
        ack = c.until(of_type("event", cid="page"))
        assert ack["kind"] == "subscribe" and ack["max_points"] == most
        c.send(type="subscribe", max_points=100, cid="few")
        assert c.until(of_type("event", cid="few"))["max_points"] == 100  # within the bound: as asked
        assert not [m for m in c.log if m["type"] == "error"]
    http.delete(f"/api/sessions/{sid}")
