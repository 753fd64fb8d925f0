"""A server without the 3D scene (``omr-dashboard --no-scene``): its sessions say so and have no viewer."""

from __future__ import annotations

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from server.scene.viser_proxy import NO_SCENE
from tests.server.conftest import make_server
from tests.server.helpers import WsClient, of_type
from tests.server.viser_wire import PROTOCOL


@pytest.fixture(scope="module")
def bare(tmp_path_factory):
    server = make_server(tmp_path_factory, scene=False)
    yield server
    server.stop()


def test_a_session_without_the_scene_has_no_viewer_and_says_why(bare):
    """The session's ``viewer`` and ``viser_ws`` are null, its viewer page answers 404 with the reason, and its
    viser socket is refused; the session itself (REST and its dashboard socket) works as on any server."""
    with bare.client() as http:
        r = http.post("/api/sessions", json={"preset": "fig8_figure_eight"})
        assert r.status_code == 201, r.text
        session = r.json()
        sid = session["id"]
        assert session["viewer"] is None and session["viser_ws"] is None
        assert http.get(f"/api/sessions/{sid}").json()["viewer"] is None
        r = http.get(f"/viewer/{sid}/")
        assert r.status_code == 404 and r.json() == {
            "code": "not_found",
            "field": "sid",
            "message": NO_SCENE,
            "allowed": None,
        }, r.text
        with pytest.raises(InvalidStatus):
            connect(f"{bare.ws_base}/viser-ws/{sid}", subprotocols=[PROTOCOL], open_timeout=20)
        assert http.post(f"/api/sessions/{sid}/transport", json={"command": "play"}).status_code == 200
        with WsClient(f"{bare.ws_base}/ws/{sid}") as ws:
            assert ws.until(of_type("hello"))["session"]["viewer"] is None
            assert ws.until(lambda m: m["type"] == "frame" and m["t"] > 0)
