"""Shared pieces of the server benchmarks: a server subprocess, /proc readings, protocol clients."""

from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import msgspec
import viser
import viser._messages as vm
import zstandard
from websockets.asyncio.client import connect

ROOT = Path(__file__).resolve().parent.parent
VISER_PROTOCOL = f"viser-v{viser.__version__}"
CLK = os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """``omr-dashboard`` in a subprocess on a free loopback port (so its CPU and memory can be read)."""

    def __init__(self, **env: str) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.ws_base = f"ws://127.0.0.1:{self.port}"
        self.data = tempfile.mkdtemp(prefix="omr-bench-")
        full_env = {**os.environ, "PYTHONPATH": str(ROOT), **env}
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from server.main import main; main()",
                "--port",
                str(self.port),
                "--data-dir",
                self.data,
            ],
            cwd=ROOT,
            env=full_env,
            stdout=subprocess.DEVNULL,
        )

    def wait_ready(self, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.base}/api/health", timeout=1).json()["status"] == "ready":
                    return
            except (httpx.HTTPError, ValueError):
                pass
            time.sleep(0.1)
        raise RuntimeError("server did not become ready")

    def cpu_seconds(self) -> float:
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK  # utime + stime

    def rss_mb(self) -> float:
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
        return float("nan")

    def stop(self) -> None:
        self.proc.send_signal(2)  # Ctrl-C: clean shutdown
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def machine_stalls(seconds: float = 10.0, period: float = 1 / 30) -> tuple[float, float]:
    """Baseline of the machine itself: p99 and max gap [ms] of a bare loop sleeping one frame period.

    On a shared VM this loop alone sees stalls of 60-90 ms every few seconds; a server's frame gaps cannot be
    better than that.
    """
    gaps, prev, end = [], time.perf_counter(), time.perf_counter() + seconds
    while prev < end:
        time.sleep(period)
        now = time.perf_counter()
        gaps.append(now - prev)
        prev = now
    return percentile(gaps, 99) * 1e3, max(gaps) * 1e3


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(round(q / 100 * (len(s) - 1)))))
    return s[k]


def decode_viser(frame: bytes) -> list[dict]:
    n_in, n_c = int.from_bytes(frame[0:8], "little"), int.from_bytes(frame[8:16], "little")
    batch = msgspec.msgpack.decode(zstandard.ZstdDecompressor().decompress(frame[16 : 16 + n_c], max_output_size=n_in))
    return batch["messages"]


def camera_message() -> bytes:
    msg = vm.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(3.0, 3.0, 3.0),
        fov=1.0,
        near=0.01,
        far=100.0,
        image_height=480,
        image_width=640,
        look_at=(0.0, 0.0, 0.0),
        up_direction=(0.0, 0.0, 1.0),
    )
    return msgspec.msgpack.encode(msg.as_serializable_dict())


@dataclass
class SessionStats:
    """What one session's clients measured."""

    sid: str
    frame_times: list[float] = field(default_factory=list)
    frame_t: list[float] = field(default_factory=list)
    latencies: list[float] = field(default_factory=list)
    viser_messages: int = 0
    viser_poses: int = 0
    errors: list[str] = field(default_factory=list)

    def reset(self) -> None:
        """Start the measurement window (warm-up samples are forgotten)."""
        for name in ("frame_times", "frame_t", "latencies", "transit", "emit", "to_frame"):
            getattr(self, name).clear()
        self.viser_messages = self.viser_poses = 0

    sent: dict[str, float] = field(default_factory=dict)
    sent_wall: dict[str, float] = field(default_factory=dict)
    samples: int = 0
    resyncs: int = 0
    transit: list[float] = field(default_factory=list)
    to_frame: list[float] = field(default_factory=list)
    emit: list[float] = field(default_factory=list)


async def dashboard_client(
    base: str, st: SessionStats, stop: asyncio.Event, set_every: float | None, decimation: int = 1
) -> None:
    """Read frames; every ``set_every`` s send a live ``set`` and time it to the frame that applies it."""
    async with connect(f"{base}/ws/{st.sid}", max_size=None) as ws:
        hello = json.loads(await ws.recv())
        assert hello["type"] == "hello"
        if decimation > 1:
            await ws.send(json.dumps({"v": 1, "type": "subscribe", "decimation": decimation}))
        k, next_set = 0, time.perf_counter() + 1.0

        async def setter() -> None:
            nonlocal k, next_set
            while not stop.is_set() and set_every:
                await asyncio.sleep(max(0.0, next_set - time.perf_counter()))
                k += 1
                cid = f"{st.sid[:6]}-{k}"
                st.sent[cid] = time.perf_counter()
                st.sent_wall[cid] = time.time()
                await ws.send(
                    json.dumps(
                        {
                            "v": 1,
                            "type": "set",
                            "cid": cid,
                            "scope": "lane",
                            "lane": k % 2,
                            "path": "k1",
                            "value": 3.0 + (k % 5) * 0.1,
                        }
                    )
                )
                next_set += set_every

        task = asyncio.create_task(setter())
        try:
            while not stop.is_set():
                try:
                    raw = await asyncio.wait_for(ws.recv(), 0.5)
                except TimeoutError:
                    continue
                now = time.perf_counter()
                msg = json.loads(raw)
                if msg["type"] == "frame":
                    st.frame_times.append(now)
                    st.frame_t.append(msg["t"])
                    if "wall" in msg:
                        st.transit.append(time.time() - msg["wall"])
                        st.emit.append(msg["wall"])
                    st.samples += len(msg["samples"]["t"])
                    for a in msg["applied"]:
                        sent = st.sent.pop(a.get("cid"), None) if a.get("cid") else None
                        if sent is not None:
                            st.latencies.append(now - sent)
                            if "wall" in msg:
                                st.to_frame.append(msg["wall"] - st.sent_wall.pop(a.get("cid")))
                elif msg["type"] == "resync":
                    st.resyncs += 1
                elif msg["type"] == "error":
                    st.errors.append(msg["message"])
        finally:
            task.cancel()


async def viser_client(base: str, st: SessionStats, stop: asyncio.Event) -> None:
    """A fake browser on the proxied viser socket, decoding every message batch."""
    async with connect(
        f"{base}/viser-ws/{st.sid}", subprotocols=[VISER_PROTOCOL], max_size=None, compression=None
    ) as ws:
        await ws.send(camera_message())
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            if isinstance(frame, bytes):
                for m in decode_viser(frame):
                    st.viser_messages += 1
                    st.viser_poses += m.get("type") == "SetPositionMessage"
