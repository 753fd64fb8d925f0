"""The session's 3D scene: nodes and poses after a run, and viser's messages through the proxy."""

from __future__ import annotations

import socket

import numpy as np
from websockets.sync.client import connect

from server.scene import yaw_wxyz
from tests.server.util import new_session, preset_config
from tests.server.viser_wire import PROTOCOL, camera_message, collect


def test_scene_matches_simulation_after_run(live, http):
    """Robot, wheel, path, plan and trail nodes exist; the robot poses equal the simulation's."""
    sid = new_session(http, config=preset_config(http, "fig15_line_preview", horizon=1.0))["id"]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 4000})
    session = live.manager.sessions[sid]
    scene = session.feed.scene.server.scene
    get = scene.get_handle_by_name
    for name in (
        "/grid",
        "/reference",
        "/lane0/robot",
        "/lane0/robot/wheel1/tyre",
        "/lane0/robot/wheel4/stripe",
        "/lane0/trail",
        "/lane0/error",
        "/lane0/plan/curve",
        "/lane0/plan/polygon",
        "/lane0/plan/mapping",
        "/lane1/robot",
    ):
        assert get(name) is not None, name
    for j, lane in enumerate(session.sim.lanes):
        X, Y, th = lane.state[:3]
        robot = get(f"/lane{j}/robot")
        assert np.allclose(robot.position[:2], (X, Y), atol=1e-9)
        assert np.allclose(robot.wxyz, yaw_wxyz(th), atol=1e-6)
    plan = session.sim.lanes[0].plans[-1]
    assert get("/lane0/plan").visible is True and get("/lane1/plan").visible is False
    assert np.allclose(get("/lane0/plan/polygon").points[0, 1, :2], plan.p_vir, atol=1e-6)
    trail = get("/lane0/trail").points
    samples = session.sim.samples()
    assert np.allclose(trail[-1, :2], (samples["L0.X"][-1], samples["L0.Y"][-1]), atol=1e-6)
    # hiding a lane hides its scene nodes
    http.patch(f"/api/sessions/{sid}/lanes/1", json={"hidden": True})
    assert get("/lane1").visible is False
    http.delete(f"/api/sessions/{sid}")


def test_proxied_viser_socket(live, http):
    """A client on /viser-ws/{sid} (dashboard origin) receives viser's scene messages."""
    sid = new_session(http, horizon=5.0)["id"]
    port = live.manager.sessions[sid].viser_port
    url = f"{live.ws_base}/viser-ws/{sid}"
    with connect(url, subprotocols=[PROTOCOL], max_size=None, origin=f"http://127.0.0.1:{live.port}") as ws:
        assert ws.subprotocol == PROTOCOL
        ws.send(camera_message())
        msgs = collect(ws, 0.6)
        http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
        msgs += collect(ws, 0.6)
    names = {m.get("name") for m in msgs}
    assert {"/lane0/robot", "/lane1/robot", "/reference", "/lane0/trail"} <= names
    assert any(m["type"] == "SetPositionMessage" and m.get("name") == "/lane0/robot" for m in msgs)
    http.delete(f"/api/sessions/{sid}")
    with socket.socket() as s:  # deleting the session stopped viser and freed its port
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # the proxied connection left a TIME_WAIT
        s.bind(("127.0.0.1", port))
        s.listen()


def test_share_requests_are_dropped():
    """The proxy never forwards a share-URL request (it would publish the scene to the internet)."""
    import msgspec

    from server.viser_proxy import allowed_upstream
    from tests.server.viser_wire import camera_message

    assert allowed_upstream(camera_message())
    assert not allowed_upstream(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
    assert not allowed_upstream(b"\xc1garbage") and not allowed_upstream("text")
