"""The session's 3D scene: nodes and poses after a run, and viser's messages through the proxy and its relay."""

from __future__ import annotations

import asyncio
import itertools
import socket
import threading
import time

import numpy as np
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from server.scene import viser_proxy
from server.scene.scene import yaw_wxyz
from tests.server.util import new_session, preset_config
from tests.server.viser_wire import PROTOCOL, camera_message, collect, decode, encode_batch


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

    from server.scene.viser_proxy import allowed_upstream
    from tests.server.viser_wire import camera_message

    assert allowed_upstream(camera_message())
    assert not allowed_upstream(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
    assert not allowed_upstream(b"\xc1garbage") and not allowed_upstream("text")


class _Viewer(threading.Thread):
    """A fake browser on the proxied viser socket that keeps every raw batch it receives."""

    def __init__(self, url: str, origin: str, camera: bool = True) -> None:
        super().__init__(daemon=True)
        self.ws = connect(url, subprotocols=[PROTOCOL], max_size=None, origin=origin)
        if camera:
            self.ws.send(camera_message())
        self.frames: list[bytes] = []
        self.stop = threading.Event()
        self.start()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                frame = self.ws.recv(timeout=0.1)
            except TimeoutError:
                continue
            except ConnectionClosed:
                return
            if isinstance(frame, bytes):
                self.frames.append(frame)

    def close(self) -> list[dict]:
        self.stop.set()
        self.join()
        self.ws.close()
        return [m for f in self.frames for m in decode(f)]


def _wait(pred, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def _receiving(viewers: list[_Viewer], quiet: float = 0.3) -> bool:
    """Whether any viewer received a batch within ``quiet`` seconds."""
    n = [len(v.frames) for v in viewers]
    time.sleep(quiet)
    return [len(v.frames) for v in viewers] != n


def test_viewers_share_one_upstream_and_keep_the_whole_scene(live, http):
    """Viewers of one session (one of them joining late) end on the proxy's one upstream connection to viser,
    receive the same bytes from it, and each one's scene (replay + relayed batches) equals viser's state."""
    sid = new_session(http, horizon=30.0)["id"]
    session = live.manager.sessions[sid]
    url, origin = f"{live.ws_base}/viser-ws/{sid}", f"http://127.0.0.1:{live.port}"
    viewers = [_Viewer(url, origin), _Viewer(url, origin)]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
    relay = viser_proxy._relays[session.viser_port]
    _wait(lambda: len(relay.viewers) == 2)
    viewers.append(_Viewer(url, origin))  # a late joiner: its own replay first, then the relay
    _wait(lambda: len(relay.viewers) == 3)
    _wait(lambda: len(session.feed.scene.server.get_clients()) == 1)  # viser serialises for the relay alone
    # the late joiner is on the relay once it holds a batch the first viewer got too (after its own replay)
    _wait(lambda: bool(set(viewers[2].frames) & set(viewers[0].frames)))
    http.post(f"/api/sessions/{sid}/transport", json={"command": "pause"})
    # the same bytes, relayed: every viewer ends on the relay's last batch (a state wait: a viewer may still be
    # reading the batch the others already have when the stream goes quiet)
    _wait(lambda: not _receiving(viewers) and len({v.frames[-1] for v in viewers}) == 1)
    scene = session.feed.scene.server.scene
    for v in viewers:
        msgs = v.close()
        names = {m.get("name") for m in msgs}
        assert {"/grid", "/reference", "/lane1/robot/wheel4/stripe", "/lane0/trail"} <= names
        for j in range(2):
            pos = [m["position"] for m in msgs if m["type"] == "SetPositionMessage" and m["name"] == f"/lane{j}/robot"]
            assert np.allclose(pos[-1], scene.get_handle_by_name(f"/lane{j}/robot").position)
    _wait(lambda: session.viser_port not in viser_proxy._relays)  # the last viewer gone: the relay closes
    http.delete(f"/api/sessions/{sid}")


def test_a_viewer_that_falls_behind_the_relay_is_closed():
    """Relayed batches wait in a bounded queue; one too many closes the viewer (its page reconnects)."""
    closed: list[int] = []

    class FakeWs:
        async def close(self, code: int, reason: str) -> None:
            closed.append(code)

    async def main() -> viser_proxy.Viewer:
        viewer = viser_proxy.Viewer(FakeWs())
        for _ in range(viser_proxy.RELAY_QUEUE + 1):
            viewer.put(b"batch")
        await asyncio.sleep(0)
        return viewer

    viewer = asyncio.run(main())
    assert viewer.closed and not viewer.queue and closed == [1013]


def test_batch_key_ignores_the_timestamp_only():
    """Batches with the same messages have one key whatever their timestamps; any other change alters it."""
    pose = [{"type": "SetPositionMessage", "name": "/lane0/robot", "position": (1.0, 2.0, 0.05)}]
    key, done = viser_proxy.batch_key(encode_batch(pose, 12.5))
    assert not done and viser_proxy.batch_key(encode_batch(pose, 99.25)) == (key, False)
    moved = [{**pose[0], "position": (1.0, 2.000001, 0.05)}]
    assert viser_proxy.batch_key(encode_batch(moved, 12.5))[0] != key
    assert viser_proxy.batch_key(encode_batch(pose, 12.5, [b"\x00" * 8]))[0] != key
    assert viser_proxy.batch_key(encode_batch([*pose, {"type": "ReplayDoneMessage"}], 1.0))[1]


def test_camera_views_reach_viewers_through_the_relay(live, http):
    """POST /view sets the camera of every viewer, also of those already handed to the shared relay; the
    display options come back in ViewPublic; out-of-range options are refused with what is allowed."""
    sid = new_session(http, config=preset_config(http, "fig15_line_preview", horizon=10.0))["id"]
    session = live.manager.sessions[sid]
    url, origin = f"{live.ws_base}/viser-ws/{sid}", f"http://127.0.0.1:{live.port}"
    viewers = [_Viewer(url, origin), _Viewer(url, origin)]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
    relay = viser_proxy._relays[session.viser_port]
    _wait(lambda: len(relay.viewers) == 2)
    http.post(f"/api/sessions/{sid}/transport", json={"command": "pause"})
    seen = [len(v.frames) for v in viewers]
    r = http.post(f"/api/sessions/{sid}/view", json={"camera": "top", "robot": "outline", "robot_scale": 0.25})
    assert r.status_code == 200
    body = r.json()
    assert body["camera"] == "top" and body["robot"] == "outline" and body["robot_scale_shown"] == 0.25
    box = session.feed.scene.view_box("top")

    def top_view(v: _Viewer, k: int) -> bool:
        msgs = [m for f in v.frames[k:] for m in decode(f)]
        looks = [m["look_at"] for m in msgs if m["type"] == "SetCameraLookAtMessage"]
        pos = [m["position"] for m in msgs if m["type"] == "SetCameraPositionMessage"]
        return bool(looks and pos) and np.allclose(looks[-1][:2], box.mean(axis=0)) and pos[-1][2] > 1.0

    _wait(lambda: all(top_view(v, k) for v, k in zip(viewers, seen, strict=True)))
    get = session.feed.scene.server.scene.get_handle_by_name
    assert get("/lane0/robot/outline").visible is True
    assert np.allclose(get("/lane0/robot/wheel1/tyre").radius, 0.25 * 0.05)
    bad = http.post(f"/api/sessions/{sid}/view", json={"robot_scale": 5})
    assert bad.status_code == 422
    assert bad.json()["field"] == "robot_scale" and "'auto' or from 0.02 to 2" in bad.json()["message"]
    assert http.post(f"/api/sessions/{sid}/view", json={"camera": "sideways"}).status_code == 422
    for v in viewers:
        v.close()
    http.delete(f"/api/sessions/{sid}")


def _aims(v: _Viewer) -> list[dict]:
    """The camera look-at points the server set on this viewer (not the initial camera of viser's replay)."""
    return [
        m["look_at"]
        for f in list(v.frames)
        for m in decode(f)
        if m["type"] == "SetCameraLookAtMessage" and not m.get("initial")
    ]


def _poke(http, sid: str, hidden: bool, gap: float = 0.2) -> None:
    """One scene change that moves no camera (lane 1 hidden, or shown again), so batches flow while paused.

    One change per call and ``gap`` seconds after it: a change then makes a batch of its own on every connection,
    so a joining viewer's batches match the relay's (a flood of changes is windowed differently by each
    connection, and after ``JOIN_TRIES`` unmatched batches the viewer stays on its own connection).
    """
    http.patch(f"/api/sessions/{sid}/lanes/1", json={"hidden": hidden})
    time.sleep(gap)


def test_a_viewer_handed_over_before_its_aim_gets_the_shared_view(live, http):
    """A viewer handed to the relay before the server aimed its own connection (here it sends no camera, so
    viser never counts it and never aims it) is sent the relay's camera: the follow view set before it came."""
    sid = new_session(http, horizon=30.0)["id"]
    session = live.manager.sessions[sid]
    url, origin = f"{live.ws_base}/viser-ws/{sid}", f"http://127.0.0.1:{live.port}"
    first = _Viewer(url, origin)
    relay = viser_proxy._relays[session.viser_port]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 3000})
    assert http.post(f"/api/sessions/{sid}/view", json={"camera": "follow", "follow_lane": 0}).status_code == 200
    robot = session.feed.scene.server.scene.get_handle_by_name("/lane0/robot").position
    _wait(lambda: any(np.allclose(a[:2], robot[:2], atol=1e-6) for a in _aims(first)))
    late = _Viewer(url, origin, camera=False)
    toggles = itertools.cycle((True, False))
    _wait(lambda: len(relay.viewers) == 2 or _poke(http, sid, next(toggles)))
    _wait(lambda: any(np.allclose(a[:2], robot[:2], atol=1e-6) for a in _aims(late)))
    for v in (first, late):
        v.close()
    http.delete(f"/api/sessions/{sid}")


def test_an_editors_reshaped_canvas_reframes_the_shared_view(live, http):
    """An editor's viewer on the relay whose canvas changes shape (a narrowed window) re-frames the shared view
    for the new shape (its camera goes to the relay)."""
    sid = new_session(http, horizon=30.0)["id"]
    session = live.manager.sessions[sid]
    url, origin = f"{live.ws_base}/viser-ws/{sid}", f"http://127.0.0.1:{live.port}"
    viewer = _Viewer(url, origin)
    relay = viser_proxy._relays[session.viser_port]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
    _wait(lambda: len(relay.viewers) == 1)
    http.post(f"/api/sessions/{sid}/transport", json={"command": "pause"})
    scene = session.feed.scene

    def aimed_for(width: int, height: int) -> bool:
        pos, _ = scene.framed("fit", width / height, 1.0)
        return any(np.allclose(p, pos, atol=1e-6) for p in _positions(viewer))

    assert not aimed_for(480, 960)
    viewer.ws.send(camera_message(width=480, height=960))
    _wait(lambda: aimed_for(480, 960))
    viewer.close()
    http.delete(f"/api/sessions/{sid}")


def _positions(v: _Viewer) -> list[list[float]]:
    """The camera positions the server set on this viewer (not the initial camera of viser's replay)."""
    msgs = [m for f in list(v.frames) for m in decode(f)]
    return [m["position"] for m in msgs if m["type"] == "SetCameraPositionMessage" and not m.get("initial")]


def test_only_an_editors_changed_shape_reframes_and_at_a_bounded_rate():
    """Viewer.reshaped: an editor's first camera and each change of aspect beyond RESHAPE (at most the burst
    at once); never a watcher's, nor a malformed size."""

    def cam(w: float, h: float) -> dict:
        return {"type": "ViewerCameraMessage", "image_width": w, "image_height": h}

    editor, watcher = viser_proxy.Viewer(None), viser_proxy.Viewer(None, "watch")
    assert editor.reshaped(cam(640, 480)) and not editor.reshaped(cam(641, 480))  # 0.16 % < RESHAPE
    assert not watcher.reshaped(cam(640, 480)) and not watcher.reshaped(cam(300, 900))
    assert not editor.reshaped(cam(640, 0)) and not editor.reshaped(cam("x", 480)) and not editor.reshaped({})
    changes = [editor.reshaped(cam(300 + 100 * k, 480)) for k in range(20)]
    assert 1 <= sum(changes) <= viser_proxy.RESHAPE_BURST
