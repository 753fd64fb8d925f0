"""Shared pieces of the server benchmarks: a server subprocess, /proc readings, protocol clients."""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import msgspec
from websockets.asyncio.client import connect

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the tests' Chromium settings and fake viser browser serve the benchmarks too
from tests.browser.chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: E402, F401 (re-exported for page_perf)
from tests.server.viser_wire import PROTOCOL as VISER_PROTOCOL  # noqa: E402
from tests.server.viser_wire import camera_message  # noqa: E402
from tests.server.viser_wire import decode as decode_viser  # noqa: E402

CLK = os.sysconf("SC_CLK_TCK")
# Frames are decoded in full, as a page does, with msgspec (2.6x faster than json.loads on a frame): forty
# clients share this process, and its own decoding time would otherwise count as the server's frame gaps.
decode_json = msgspec.json.Decoder().decode


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """``omr-dashboard`` in a subprocess on a free loopback port (so its CPU and memory can be read).

    ``root`` is the checkout whose ``server`` package runs (another one compares two versions of the server).
    """

    def __init__(self, root: Path = ROOT, **env: str) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.ws_base = f"ws://127.0.0.1:{self.port}"
        self.data = tempfile.mkdtemp(prefix="omr-bench-")
        # one process unless the caller asks for workers (OMR_WORKERS): the figures of every mode stay comparable
        full_env = {**os.environ, "PYTHONPATH": str(root), "OMR_WORKERS": "1", **env}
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
            cwd=root,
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

    def pids(self, tree: bool = False) -> list[int]:
        """The server's process, and with ``tree`` every live descendant (``--workers``: workers, HAProxy)."""
        if not tree:
            return [self.proc.pid]
        parent: dict[int, int] = {}
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                try:
                    parent[int(entry.name)] = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, ValueError):
                    continue
        found = [self.proc.pid]
        for pid in found:
            found += [c for c, p in parent.items() if p == pid]
        return found

    def cpu_seconds(self, tree: bool = False) -> float:
        return sum(self.cpu_by_part(tree).values())

    def cpu_by_part(self, tree: bool = True) -> dict[str, float]:
        """CPU seconds so far of the command, its HAProxy (the front of ``--workers``) and its other children."""
        parts = {"command": 0.0, "HAProxy": 0.0, "workers": 0.0}
        for pid in self.pids(tree):
            try:
                head, rest = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)
            except OSError:
                continue
            fields = rest.split()
            part = "command" if pid == self.proc.pid else "HAProxy" if "haproxy" in head else "workers"
            parts[part] += (int(fields[11]) + int(fields[12])) / CLK  # utime + stime
        return parts

    def rss_mb(self, tree: bool = False) -> float:
        total = 0.0
        for pid in self.pids(tree):
            try:
                lines = Path(f"/proc/{pid}/status").read_text().splitlines()
            except OSError:
                continue
            total += sum(int(line.split()[1]) / 1024 for line in lines if line.startswith("VmRSS:"))
        return total

    def stop(self) -> None:
        self.proc.send_signal(2)  # Ctrl-C: clean shutdown
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def machine_busy_seconds() -> float:
    """CPU seconds the machine's cores have been busy so far, whoever ran (/proc/stat: all but idle, iowait)."""
    user, nice, system, idle, iowait, irq, softirq, steal = map(int, Path("/proc/stat").read_text().split()[1:9])
    return (user + nice + system + irq + softirq + steal) / CLK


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


def _busy_jumps(cpu: int, seconds: float, out: Any) -> None:
    """Spin on one CPU; report every jump of the clock ≥ 5 ms as (start, end) in time.time() seconds."""
    os.sched_setaffinity(0, {cpu})
    jumps, prev = [], time.time()
    end = prev + seconds
    while prev < end:
        now = time.time()
        if now - prev >= 0.005:
            jumps.append((prev, now))
        prev = now
    out.put(jumps)


def machine_freezes(seconds: float = 10.0, period: float = 1 / 30) -> dict[str, float]:
    """Moments when every CPU stops at once (the VM itself is paused), and what they cost an ideal server.

    One spinning process per CPU records its clock jumps; their intersection is a machine-wide freeze, which
    no program on the machine can hide. ``ideal_p99``/``ideal_max`` [ms] are the frame gaps a server with
    zero work per frame, ticking at ``period``, would have seen during these freezes: a floor for the real
    server's gaps measured right after.
    """
    ctx = multiprocessing.get_context("fork")
    out = ctx.Queue()
    cpus = sorted(os.sched_getaffinity(0))
    procs = [ctx.Process(target=_busy_jumps, args=(c, seconds, out)) for c in cpus]
    for p in procs:
        p.start()
    per_cpu = [out.get() for _ in procs]
    for p in procs:
        p.join()
    freezes = per_cpu[0]
    for jumps in per_cpu[1:]:
        freezes = [(max(a, c), min(b, d)) for a, b in freezes for c, d in jumps if max(a, c) < min(b, d)]
    t0 = min(a for jumps in per_cpu for a, _ in jumps) if any(per_cpu) else time.time()
    emitted, k, i = [], 0, 0
    while k * period < seconds:  # an ideal emitter: on time, or at the end of the freeze it fell into
        due = t0 + k * period
        while i < len(freezes) and freezes[i][1] <= due:
            i += 1
        emitted.append(freezes[i][1] if i < len(freezes) and freezes[i][0] <= due else due)
        k += 1
    gaps = [b - a for a, b in zip(emitted, emitted[1:], strict=False) if b > a]
    return {
        "count": len(freezes),
        "longest_ms": max((b - a for a, b in freezes), default=0.0) * 1e3,
        "frozen_pct": 100 * sum(b - a for a, b in freezes) / seconds,
        "ideal_p99": percentile(gaps, 99) * 1e3,
        "ideal_max": max(gaps, default=0.0) * 1e3,
    }


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(round(q / 100 * (len(s) - 1)))))
    return s[k]


@dataclass
class SessionStats:
    """What one session's clients measured."""

    sid: str
    frame_times: list[float] = field(default_factory=list)
    frame_t: list[float] = field(default_factory=list)
    latencies: list[float] = field(default_factory=list)
    viser_arrivals: list[float] = field(default_factory=list)  # time.time() of every viser message received
    errors: list[str] = field(default_factory=list)

    def reset(self) -> None:
        """Start the measurement window (warm-up samples are forgotten)."""
        for name in ("frame_times", "frame_t", "latencies", "transit", "emit", "to_frame", "viser_arrivals"):
            getattr(self, name).clear()

    sent: dict[str, float] = field(default_factory=dict)
    sent_wall: dict[str, float] = field(default_factory=dict)
    samples: int = 0
    resyncs: int = 0
    hello: bool = False
    transit: list[float] = field(default_factory=list)
    to_frame: list[float] = field(default_factory=list)
    emit: list[float] = field(default_factory=list)


async def dashboard_client(
    base: str,
    st: SessionStats,
    stop: asyncio.Event,
    set_every: float | None,
    decimation: int = 1,
    first_set: float = 1.0,
    name: str = "",
    query: str = "",
) -> None:
    """Read frames; every ``set_every`` s (from ``first_set`` s on) send a live ``set`` and time it to the frame
    that applies it (``set_every=None``: a watcher that only reads). ``name`` tells this client's ``cid`` from
    those of other clients of the same session; ``query`` carries its token (``?token=…``)."""
    async with connect(f"{base}/ws/{st.sid}{query}", max_size=None) as ws:
        hello = decode_json(await ws.recv())
        assert hello["type"] == "hello"
        st.hello = True
        if decimation > 1:
            await ws.send(json.dumps({"v": 1, "type": "subscribe", "decimation": decimation}))
        k, next_set = 0, time.perf_counter() + first_set

        async def setter() -> None:
            nonlocal k, next_set
            while not stop.is_set() and set_every:
                await asyncio.sleep(max(0.0, next_set - time.perf_counter()))
                k += 1
                cid = f"{st.sid[:6]}{name}-{k}"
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
                msg = decode_json(raw)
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


async def viser_client(base: str, st: SessionStats, stop: asyncio.Event, query: str = "") -> None:
    """A fake browser on the proxied viser socket (``query``: its token), decoding every message batch."""
    async with connect(
        f"{base}/viser-ws/{st.sid}{query}", subprotocols=[VISER_PROTOCOL], max_size=None, compression=None
    ) as ws:
        await ws.send(camera_message())
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            if isinstance(frame, bytes):
                st.viser_arrivals += [time.time()] * len(decode_viser(frame))


class ViserClients:
    """Fake viser browsers, one per entry of ``sids``, in a process of their own (browsers are not the server's
    peers).

    Decoding viser's batches costs the client more than reading frames; sharing one event loop with the
    dashboard clients would delay their frame timestamps and count the harness's own delay as frame gaps.
    A session id may appear several times (a classroom: many viewers of one session).
    ``messages(i, t0, t1)`` counts what viewer ``i`` received between two ``time.time()`` instants.
    """

    def __init__(self, base: str, sids: list[str], query: str = "") -> None:
        ctx = multiprocessing.get_context("spawn")
        self._stop, self._out = ctx.Event(), ctx.Queue()
        args = (base, sids, query, self._stop, self._out)
        self.proc = ctx.Process(target=_viser_clients_main, args=args, daemon=True)
        self.proc.start()
        self.arrivals: list[list[float]] = []

    def wait_connected(self, timeout: float = 60.0) -> None:
        assert self._out.get(timeout=timeout) == "connected"

    def stop(self) -> None:
        self._stop.set()
        self.arrivals = self._out.get(timeout=30)
        self.proc.join(timeout=10)

    def messages(self, i: int, t0: float, t1: float) -> int:
        return sum(1 for t in self.arrivals[i] if t0 <= t <= t1) if i < len(self.arrivals) else 0


def _viser_clients_main(base: str, sids: list[str], query: str, stop_evt: Any, out: Any) -> None:
    async def main() -> None:
        stats = [SessionStats(sid) for sid in sids]
        stop = asyncio.Event()
        tasks = [asyncio.create_task(viser_client(base, st, stop, query)) for st in stats]
        while not all(st.viser_arrivals for st in stats):
            await asyncio.sleep(0.05)
        out.put("connected")
        while not stop_evt.is_set():
            await asyncio.sleep(0.1)
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
        out.put([st.viser_arrivals for st in stats])

    asyncio.run(main())


@dataclass(frozen=True)
class ClientSpec:
    """One dashboard client: its session, whether and when it sends sets, its cid suffix and token query."""

    sid: str
    set_every: float | None
    first_set: float
    name: str
    query: str = ""


class DashboardClients:
    """Dashboard clients spread over ``procs`` processes of their own (forty pages are forty processes).

    With all of them on one event loop, each frame's decoding for the other clients delays the next one's
    arrival stamp, and a busy machine starves that one process first. ``reset()`` starts the measurement
    window in every process; ``stop()`` returns one :class:`SessionStats` per spec, in order, and the CPU
    seconds the client processes used in the window.
    """

    def __init__(self, base: str, specs: list[ClientSpec], procs: int) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._stop, self._reset, self._out = ctx.Event(), ctx.Event(), ctx.Queue()
        parts = [list(range(k, len(specs), procs)) for k in range(procs)]
        self._parts = [p for p in parts if p]
        self.procs = [
            ctx.Process(
                target=_dashboard_main,
                args=(k, base, [specs[i] for i in p], self._stop, self._reset, self._out),
                daemon=True,  # a failed run must not wait for them
            )
            for k, p in enumerate(self._parts)
        ]
        for p in self.procs:
            p.start()
        self.n = len(specs)

    def wait_connected(self, timeout: float = 60.0) -> None:
        for _ in self.procs:
            assert self._out.get(timeout=timeout) == "connected"

    def reset(self) -> None:
        self._reset.set()

    def stop(self) -> tuple[list[SessionStats], float]:
        self._stop.set()
        stats: list[SessionStats | None] = [None] * self.n
        cpu = 0.0
        for _ in self.procs:
            k, got, used = self._out.get(timeout=60)
            cpu += used
            for i, st in zip(self._parts[k], got, strict=True):
                stats[i] = st
        for p in self.procs:
            p.join(timeout=10)
        return [st for st in stats if st is not None], cpu


def _dashboard_main(k: int, base: str, specs: list[ClientSpec], stop_evt: Any, reset_evt: Any, out: Any) -> None:
    async def main() -> tuple[list[SessionStats], float]:
        stats = [SessionStats(s.sid) for s in specs]
        stop = asyncio.Event()
        tasks = [
            asyncio.create_task(
                dashboard_client(base, st, stop, s.set_every, first_set=s.first_set, name=s.name, query=s.query)
            )
            for st, s in zip(stats, specs, strict=True)
        ]
        while not all(st.hello for st in stats) and not stop_evt.is_set():
            await asyncio.sleep(0.05)
        out.put("connected")
        while not reset_evt.is_set():
            await asyncio.sleep(0.02)
        for st in stats:
            st.reset()
        cpu0 = time.process_time()
        while not stop_evt.is_set():
            await asyncio.sleep(0.05)
        cpu = time.process_time() - cpu0
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
        return stats, cpu

    stats, cpu = asyncio.run(main())
    out.put((k, stats, cpu))
