"""Kick by drag in the 3D view: the drag → kick map, and the viewer socket's roles (a watcher's drag does
nothing, an editor's kicks and is recorded like a panel kick)."""

from __future__ import annotations

import math
import time

import msgspec
import pytest
import viser._messages as vm
from hypothesis import given
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from server.scene import viser_proxy
from server.scene.kick import DRAG_IMPULSE, MIN_DRAG, drag_kick, impulse_bound
from tests.server.conftest import make_server
from tests.server.util import new_session
from tests.server.viser_wire import PROTOCOL, camera_message, decode_batch, encode_batch

CONTROL, WATCH = "s3cret", "look-only"
DRAG_BINDINGS = "SetSceneNodeDragBindingsMessage"
coord = st.floats(-50.0, 50.0, allow_nan=False)


@given(coord, coord, coord, coord)
def test_drag_kick_is_the_drag_on_the_ground_within_the_model_bound(x0, y0, x1, y1):
    """|p| = DRAG_IMPULSE·|Δxy| (clipped to the Kick model's maximum), ∠p = atan2(Δy, Δx); z is ignored."""
    kick = drag_kick((x0, y0, 0.3), (x1, y1, -2.0))
    length = math.hypot(x1 - x0, y1 - y0)
    if length < MIN_DRAG:
        assert kick is None
        return
    assert kick.kind == "kick" and kick.yaw_impulse == 0.0
    assert kick.impulse == pytest.approx(min(DRAG_IMPULSE * length, impulse_bound()), abs=0.006)
    assert kick.impulse <= impulse_bound() == 100.0
    want = math.degrees(math.atan2(y1 - y0, x1 - x0))
    assert abs((kick.direction - want + 180.0) % 360.0 - 180.0) <= 0.051


def test_drag_kick_examples():
    assert drag_kick((1.0, 1.0, 0.0), (1.0, 1.5, 0.0)).model_dump() == {
        "kind": "kick",
        "impulse": 5.0,
        "direction": 90.0,
        "yaw_impulse": 0.0,
    }
    assert drag_kick((0.0, 0.0, 0.0), (-30.0, 0.0, 0.0)).impulse == 100.0  # clipped
    assert drag_kick((0.0, 0.0, 0.0), (0.0, 0.0, 5.0)) is None  # straight up: no ground drag
    assert drag_kick((0.0, 0.0, 0.0), (float("nan"), 0.0, 0.0)) is None


def drag(name: str, start: tuple, end: tuple, modifier: str | None = None) -> list[bytes]:
    """The start, update and end messages of a left-button drag on scene node ``name``."""
    out = []
    for phase in ("start", "update", "end"):
        msg = vm.SceneNodeDragMessage(
            phase=phase,
            name=name,
            instance_index=None,
            start_position=start,
            start_screen_pos=(0.5, 0.5),
            end_position=start if phase == "start" else end,
            end_screen_pos=(0.6, 0.5),
            button="left",
            modifier=modifier,
        )
        out.append(msgspec.msgpack.encode(msg.as_serializable_dict()))
    return out


def wait(pred, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


@pytest.fixture(scope="module")
def token_live(tmp_path_factory):
    srv = make_server(tmp_path_factory, token=CONTROL, watch_token=WATCH)
    yield srv
    srv.stop()


def test_viewer_socket_needs_a_valid_token(token_live):
    with token_live.client(headers={"Authorization": f"Bearer {CONTROL}"}) as http:
        sid = new_session(http)["id"]
        for query in ("", "?token=nope"):
            with connect(f"{token_live.ws_base}/viser-ws/{sid}{query}", subprotocols=[PROTOCOL]) as ws:
                with pytest.raises(ConnectionClosed) as closed:
                    ws.recv(timeout=10)
            assert closed.value.rcvd.code == 4401
        http.delete(f"/api/sessions/{sid}")


def test_a_watchers_drag_does_nothing_an_editors_kicks(token_live, monkeypatch):
    """The proxy drops a watcher's drag (seen and refused there); an editor's plain drag kicks every lane,
    a Shift-drag only the dragged lane, each recorded as the ``disturb`` event a panel kick gives."""
    seen: list[tuple[str, str | None, bool]] = []
    permitted = viser_proxy.permitted

    def spy(msg, role):
        ok = permitted(msg, role)
        seen.append((role, msg and msg["type"], ok))
        return ok

    monkeypatch.setattr(viser_proxy, "permitted", spy)
    with token_live.client(headers={"Authorization": f"Bearer {CONTROL}"}) as http:
        sid = new_session(http, horizon=30.0)["id"]
        session = token_live.manager.sessions[sid]
        url = f"{token_live.ws_base}/viser-ws/{sid}?token="
        with (
            connect(url + WATCH, subprotocols=[PROTOCOL]) as watcher,
            connect(url + CONTROL, subprotocols=[PROTOCOL]) as editor,
        ):
            for ws in (watcher, editor):
                ws.send(camera_message())
            wait(lambda: len(session.feed.scene.server.get_clients()) >= 1)
            for m in drag("/lane0/robot/chassis", (0.0, 0.0, 0.05), (0.0, 2.0, 0.05)):
                watcher.send(m)
            wait(lambda: ("watch", "SceneNodeDragMessage", False) in seen and len(seen) >= 5)
            assert ("watch", "ViewerCameraMessage", True) in seen
            for m in drag("/lane1/robot/wheel2/tyre", (1.0, 1.0, 0.05), (0.7, 1.0, 0.05)):
                editor.send(m)
            wait(lambda: len(session.sim.disturbances) >= 1)
            for m in drag("/lane1/robot/chassis", (1.0, 1.0, 0.05), (1.0, 0.6, 0.05), modifier="shift"):
                editor.send(m)
            wait(lambda: len(session.sim.disturbances) >= 2)
        run = http.get(f"/api/sessions/{sid}/export.json").json()
        http.delete(f"/api/sessions/{sid}")
    assert [(d["lanes"], d["disturbance"]) for d in run["disturbances"]] == [
        ([0, 1], {"kind": "kick", "impulse": 3.0, "direction": 180.0, "yaw_impulse": 0.0}),
        ([1], {"kind": "kick", "impulse": 4.0, "direction": -90.0, "yaw_impulse": 0.0}),
    ]


def test_a_viewer_that_leaves_mid_drag_kicks_nothing(token_live, monkeypatch):
    """A drag started and left (the tab closed before the release) kicks nothing: viser never saw it start
    (the proxy passes only a drag's end that kicks), so it has no drag to end when the connection drops; the
    next editor's drag is the run's only disturbance."""
    screened = []
    screen = viser_proxy.Viewer.screen
    monkeypatch.setattr(
        viser_proxy.Viewer, "screen", lambda self, data, *a: screened.append(data) or screen(self, data, *a)
    )
    with token_live.client(headers={"Authorization": f"Bearer {CONTROL}"}) as http:
        sid = new_session(http, horizon=30.0)["id"]
        session = token_live.manager.sessions[sid]
        clients = session.feed.scene.server.get_clients
        url = f"{token_live.ws_base}/viser-ws/{sid}?token={CONTROL}"
        with connect(url, subprotocols=[PROTOCOL]) as leaver:
            leaver.send(camera_message())
            wait(lambda: len(clients()) >= 1)
            start, update, _ = drag("/lane0/robot/chassis", (0.0, 0.0, 0.05), (3.0, 0.0, 0.05))
            leaver.send(start)
            leaver.send(update)
            wait(lambda: len(screened) >= 3)  # the proxy has read the start and the update
            assert not session.feed.scene.server.scene._active_drag_handles  # and viser holds no drag
        wait(lambda: not clients())  # viser dropped the connection
        with connect(url, subprotocols=[PROTOCOL]) as editor:
            editor.send(camera_message())
            for m in drag("/lane0/robot/chassis", (0.0, 0.0, 0.05), (0.0, 0.1, 0.05)):
                editor.send(m)
            wait(lambda: len(session.sim.disturbances) >= 1)
        run = http.get(f"/api/sessions/{sid}/export.json").json()
        http.delete(f"/api/sessions/{sid}")
    assert [d["disturbance"]["impulse"] for d in run["disturbances"]] == [1.0]


def _buffers(frame: bytes) -> list[bytes]:
    """The binary buffers of a batch, read as viser's client reads them (each at the next multiple of 8)."""
    n_c = int.from_bytes(frame[8:16], "little")
    at, out = 16 + n_c, []
    for n in decode_batch(frame)["binaryBufferLengths"]:
        at += (-at) % 8
        out.append(frame[at : at + n])
        at += n
    assert at == len(frame)
    return out


@given(st.lists(st.binary(min_size=1, max_size=40), max_size=4), st.text(min_size=1, max_size=30))
def test_a_watchers_batches_declare_no_binding_and_keep_their_buffers(buffers, name):
    """passive_frame empties every drag and click binding, leaves every other message and every binary buffer
    as viser sent it (read at 8-byte alignment), and returns a batch without bindings untouched."""
    left = (vm.DragBinding(button="left", modifier=None), vm.DragBinding(button="left", modifier="shift"))
    msgs = [
        vm.SetSceneNodeDragBindingsMessage(name=name, bindings=left).as_serializable_dict(),
        vm.SetSceneNodeClickBindingsMessage(name=name, bindings=left[:1]).as_serializable_dict(),
        vm.SetPositionMessage(name=name, position=(1.0, 2.0, 0.05)).as_serializable_dict(),
    ]
    frame = encode_batch(msgs, 1.5, buffers)
    got = viser_proxy.passive_frame(frame)
    batch = decode_batch(got)
    assert [m.get("bindings") for m in batch["messages"]] == [[], [], None]
    assert batch["messages"][2] == decode_batch(frame)["messages"][2]
    assert _buffers(got) == _buffers(frame) == buffers
    plain = encode_batch(msgs[2:], 1.5, buffers)
    assert viser_proxy.passive_frame(plain) is plain


def _bindings(ws, node: str, enough, timeout: float = 20.0) -> list[list]:
    """The drag bindings ``node`` is declared with, message by message, until ``enough`` of that list is true."""
    deadline, seen = time.monotonic() + timeout, []
    while not enough(seen):
        frame = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(frame, bytes):
            msgs = decode_batch(frame)["messages"]
            seen += [list(m["bindings"]) for m in msgs if m.get("type") == DRAG_BINDINGS and m.get("name") == node]
    return seen


def test_a_watchers_viewer_is_offered_no_drag(token_live):
    """A watcher's viewer is told the robot cannot be dragged (no drag arrow on a watch link), on its own
    connection's replay and on the shared relay; an editor's is told it can, with the plain and the Shift drag."""
    node = "/lane0/robot/chassis"

    def full(seen: list[list]) -> bool:  # the editor's: the node declared with both bindings
        return bool(seen) and len(seen[-1]) == 2

    with token_live.client(headers={"Authorization": f"Bearer {CONTROL}"}) as http:
        sid = new_session(http, horizon=30.0)["id"]
        session = token_live.manager.sessions[sid]
        url = f"{token_live.ws_base}/viser-ws/{sid}?token="
        with (
            connect(url + WATCH, subprotocols=[PROTOCOL], max_size=None) as watcher,
            connect(url + CONTROL, subprotocols=[PROTOCOL], max_size=None) as editor,
        ):
            for ws in (watcher, editor):
                ws.send(camera_message())
            replay = [_bindings(editor, node, full)]
            replay.append(_bindings(watcher, node, lambda seen: len(seen) >= len(replay[0])))
            # both on the shared relay: a renamed lane rebuilds the robots and declares their bindings again
            http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
            relay = viser_proxy._relays[session.viser_port]
            wait(lambda: len(relay.viewers) == 2)
            body = {"scope": "lane", "lane": 0, "path": "name", "value": "renamed"}
            assert http.patch(f"/api/sessions/{sid}/params", json=body).status_code == 200
            relayed = [_bindings(editor, node, full)]
            relayed.append(_bindings(watcher, node, lambda seen: len(seen) >= len(relayed[0])))
        http.delete(f"/api/sessions/{sid}")
    for mine, theirs in (replay, relayed):
        assert sorted(b["modifier"] or "" for b in mine[-1]) == ["", "shift"] and {b["button"] for b in mine[-1]} == {
            "left"
        }
        assert theirs == [[]] * len(mine)
