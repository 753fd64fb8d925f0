"""What the viewer relay costs per batch it relays: CPU time and zstd decompressions.

Records ``--seconds`` of the batches a playing Fig. 8 session's viser server sends one viewer (after its
replay), then feeds them ``--repeats`` times to a :class:`server.scene.viser_proxy.Relay` (its ``_read``, as
the proxy runs it) with one editor's viewer and ``--watchers`` watchers' viewers attached (their queues are
emptied between batches: no sockets, the sending is not measured). Prints per repeat the CPU time per batch
and the decompressions per batch, then the medians. ``--batches FILE`` keeps the recorded batches in FILE
(msgpack) and replays that file when it exists, so two versions of the relay are measured on the same batches.

    python benchmarks/relay_cost.py [--seconds 10] [--watchers 1] [--repeats 5] [--batches FILE]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from pathlib import Path

import msgspec
import zstandard
from websockets.asyncio.client import connect

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from omr_core import get_preset  # noqa: E402
from server.config import Settings  # noqa: E402
from server.scene import viser_proxy  # noqa: E402
from server.scene.scene import SessionScene  # noqa: E402
from server.sessions.session import Session  # noqa: E402
from tests.server.viser_wire import PROTOCOL, camera_message  # noqa: E402


async def record(seconds: float) -> list[bytes]:
    """The batches after the replay that one viewer of a playing session receives in ``seconds``."""
    config = get_preset("fig8_figure_eight")
    session = Session(config, Settings(), asyncio.get_running_loop(), scene=SessionScene())
    frames: list[bytes] = []
    try:
        async with connect(f"ws://127.0.0.1:{session.viser_port}", subprotocols=[PROTOCOL], max_size=None) as ws:
            await ws.send(camera_message())
            while not viser_proxy.batch_key(await ws.recv())[1]:  # the replay
                pass
            await asyncio.to_thread(lambda: session.submit("transport", command="play").result(30))
            end = time.monotonic() + seconds
            while (left := end - time.monotonic()) > 0:
                try:
                    frame = await asyncio.wait_for(ws.recv(), left)
                except TimeoutError:
                    break
                if isinstance(frame, bytes):
                    frames.append(frame)
    finally:
        await asyncio.to_thread(session.stop)
    return frames


class Upstream:
    """Viser's side of the relay: the recorded batches, the viewers' queues emptied before each."""

    def __init__(self, frames: list[bytes], relay: viser_proxy.Relay) -> None:
        self.frames, self.relay = frames, relay

    async def __aiter__(self):
        for frame in self.frames:
            for viewer in self.relay.viewers:
                viewer.queue.clear()
            yield frame


class Counting:
    """``zstandard`` with its decompressions counted."""

    def __init__(self) -> None:
        self.n = 0

    def ZstdDecompressor(self) -> zstandard.ZstdDecompressor:  # noqa: N802 - stands in for zstandard's
        self.n += 1
        return zstandard.ZstdDecompressor()

    def __getattr__(self, name: str):
        return getattr(zstandard, name)


def relay_once(frames: list[bytes], watchers: int) -> tuple[float, float]:
    """CPU time [µs] and decompressions per batch of one relay relaying ``frames`` after its replay."""
    relay = viser_proxy.Relay(0, PROTOCOL)
    relay.viewers = {viser_proxy.Viewer(None, "control")} | {viser_proxy.Viewer(None, "watch") for _ in range(watchers)}
    viser_proxy.passive_frame.cache_clear()
    replay = viser_proxy.batch_frame([{"type": "ReplayDoneMessage"}])
    fresh = [bytes(bytearray(f)) for f in frames]  # objects of their own, as batches off a socket are
    relay.up = Upstream([replay, *fresh], relay)
    counting = Counting()
    viser_proxy.zstandard = counting
    try:
        c0 = time.process_time()
        asyncio.run(relay._read())
        cpu = time.process_time() - c0
    finally:
        viser_proxy.zstandard = zstandard
    return 1e6 * cpu / len(frames), counting.n / len(frames)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--watchers", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batches", type=Path, default=None, help="file of recorded batches (made if missing)")
    args = parser.parse_args(argv)
    if args.batches is not None and args.batches.exists():
        frames = msgspec.msgpack.decode(args.batches.read_bytes(), type=list[bytes])
    else:
        frames = asyncio.run(record(args.seconds))
        if args.batches is not None:
            args.batches.write_bytes(msgspec.msgpack.encode(frames))
    size = statistics.median(len(f) for f in frames)
    print(f"{len(frames)} batches recorded (median {size:.0f} bytes)")
    rows = []
    for i in range(args.repeats):
        rows.append(relay_once(frames * 10, args.watchers))
        print(f"run {i + 1}: {rows[-1][0]:.1f} µs CPU per batch, {rows[-1][1]:.2f} decompressions per batch")
    cpu, n = (statistics.median(r[k] for r in rows) for k in (0, 1))
    who = f"1 editor + {args.watchers} watcher(s)"
    print(f"{who}, median of {args.repeats}: {cpu:.1f} µs CPU per batch, {n:.2f} decompressions per batch")


if __name__ == "__main__":
    main()
