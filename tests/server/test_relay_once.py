"""The relay decompresses each viser batch once, however many of its readers need the batch's messages."""

from __future__ import annotations

import asyncio

import zstandard

from server.scene import viser_proxy

from .viser_wire import PROTOCOL, decode, encode_batch

CAMERA = {"type": "SetCameraPositionMessage", "position": [1.0, 2.0, 3.0], "initial": False}
BINDINGS = {"type": "SetSceneNodeDragBindingsMessage", "name": "/lane0/robot", "bindings": [["left"]]}


class Upstream:
    """Viser's side of a relay: a replay, then ``frames``."""

    def __init__(self, frames: list[bytes]) -> None:
        self.frames = [encode_batch([{"type": "ReplayDoneMessage"}], 0.0), *frames]

    async def __aiter__(self):
        for frame in self.frames:
            yield frame


def test_a_relayed_batch_is_decompressed_once(monkeypatch):
    """Each batch after the replay: its camera kept, an editor's viewer given it as it is, a watcher's without
    bindings (one decompression each, not one per reader); the replay's one is also keyed (still one)."""
    made: list[int] = []

    class Counting:
        def __getattr__(self, name: str):
            return getattr(zstandard, name)

        def ZstdDecompressor(self):  # noqa: N802 - stands in for zstandard's
            made.append(1)
            return zstandard.ZstdDecompressor()

    monkeypatch.setattr(viser_proxy, "zstandard", Counting())
    cameras = [{**CAMERA, "position": [1.0, 2.0, float(k)]} for k in range(8)]
    frames = [encode_batch([camera, BINDINGS], 1.0 + k) for k, camera in enumerate(cameras)]
    relay = viser_proxy.Relay(0, PROTOCOL)
    editor, watcher = viser_proxy.Viewer(None, "control"), viser_proxy.Viewer(None, "watch")
    relay.viewers = {editor, watcher}
    relay.up = Upstream(frames)
    asyncio.run(relay._read())
    assert len(made) == 1 + len(frames)
    assert list(editor.queue) == frames
    assert [decode(f) for f in watcher.queue] == [[camera, {**BINDINGS, "bindings": []}] for camera in cameras]
    assert relay.camera == {CAMERA["type"]: cameras[-1]}
