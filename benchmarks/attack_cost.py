"""Attacks against one session cannot stall another: a healthy session's frame gaps during each attack.

Starts ``omr-dashboard`` in a subprocess on a free loopback port (``--root``: the checkout whose server runs),
opens a **healthy** session and a **victim** session (preset ``fig8_figure_eight``, playing at 1x), each read
by a dashboard client in a process of its own (decoding every frame, as a page does) and the healthy one
watched by a fake viser browser too. Then, for ``--seconds`` each, one attack at a time:

- ``none``: nothing (the reference, measured the same way);
- ``kick flood``: an editor's viewer of the victim sends about ``--kicks`` drag ends per second (each a
  start, an update and an end: a real kick) through ``/viser-ws``; reported: the kicks that landed and the
  errors the victim's page received per second;
- ``viewer bombs``: viewers of the victim send, as fast as they are answered, a message nested 10 000 deep
  (``b"\\x91" * 10000 + b"\\xc0"``), then a drag end viser cannot read (``start_position: "abc"``); reported:
  the close codes, and whether the victim's other viewer stayed connected;
- ``many-key import``: ``POST /api/runs/import`` of a valid export whose ``samples`` holds ``--keys`` tiny
  keys, again and again; reported: the answers and how long each took;
- ``huge recording``: a session of four lanes with ``record_rate`` 1e4, ``sample_cap`` 2^20 and a 3600 s
  horizon, run to its end; reported: whether it was refused before any work (and how), else the server's
  RSS growth (the attack is stopped early once the server grows by ``--max-growth`` MiB);
- ``export flood``: a session of eight lanes on the Fig. 8 preset, run to its end, then its MCAP and JSON
  exports downloaded again and again (a watcher may do this); reported: the run's time, the downloads and
  their answers (a second MCAP conversion at once is refused with 409).

The machine's own floor is measured first, with no server running (``load_server.floor``: a bare 30 Hz
sleep loop and the gaps an ideal zero-work server would see during machine-wide freezes). Bar (issue 19):
the healthy session's frame gap p99 ≤ 100 ms during every attack. A bound another branch builds (the
import's and the recording's, "holdcore") may be missing here: the figures are then what this server does.

Also printed per attack: the server's CPU and this script's own (the attacker's, which shares the machine).

    python benchmarks/attack_cost.py [--seconds 10] [--kicks 1000] [--keys 1500000] [--root PATH]
        [--attacks none,kick flood,...]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from pathlib import Path

import httpx
import msgspec
import websockets
from _harness import (
    ROOT,
    VISER_PROTOCOL,
    ClientSpec,
    DashboardClients,
    ServerProcess,
    ViserClients,
    camera_message,
    percentile,
)
from load_server import floor

BAR_GAP = 100.0  # ms


def drag_messages(k: int, phase_end: dict | None = None) -> list[bytes]:
    """A left-button drag on lane 0's chassis, ``k`` mm long (its end replaced by ``phase_end`` if given)."""
    start, end = (0.0, 0.0, 0.05), (0.05 + 0.001 * (k % 50), 0.0, 0.05)
    out = []
    for phase in ("start", "update", "end"):
        msg = {
            "type": "SceneNodeDragMessage",
            "phase": phase,
            "name": "/lane0/robot/chassis",
            "instance_index": None,
            "start_position": start,
            "start_screen_pos": (0.5, 0.5),
            "end_position": start if phase == "start" else end,
            "end_screen_pos": (0.6, 0.5),
            "button": "left",
            "modifier": None,
            "owner": "",
        }
        if phase == "end" and phase_end:
            msg.update(phase_end)
        out.append(msgspec.msgpack.encode(msg))
    return out


async def viewer(base: str, sid: str) -> websockets.ClientConnection:
    ws = await websockets.connect(
        f"{base}/viser-ws/{sid}", subprotocols=[VISER_PROTOCOL], max_size=None, compression=None
    )
    await ws.send(camera_message())
    return ws


async def drain(ws: websockets.ClientConnection, stop: asyncio.Event) -> None:
    """Read a viewer's batches (a real browser does) until ``stop`` or its close."""
    try:
        while not stop.is_set():
            try:
                await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
    except websockets.ConnectionClosed:
        pass


def count(closes: dict[str, int], closed: websockets.ConnectionClosed) -> None:
    """Count a close by its code and reason."""
    key = f"{closed.rcvd.code} {closed.rcvd.reason}" if closed.rcvd else "no close frame"
    closes[key] = closes.get(key, 0) + 1


async def attack_none(ctx: dict, seconds: float) -> str:
    await asyncio.sleep(seconds)
    return ""


async def attack_kicks(ctx: dict, seconds: float) -> str:
    """About ``ctx['kicks']`` drag ends per second from one editor's viewer of the victim."""
    base, sid, http = ctx["ws_base"], ctx["victim"], ctx["http"]
    before = len((await http.get(f"/api/sessions/{sid}/export.json")).json()["disturbances"])
    sent, closes, t0 = 0, {}, time.perf_counter()
    while time.perf_counter() < t0 + seconds:  # a closed viewer reconnects at once, as an attacker would
        try:
            ws = await viewer(base, sid)
        except websockets.ConnectionClosed as closed:  # refused at once (benched): try again soon
            count(closes, closed)
            await asyncio.sleep(0.02)
            continue
        stop = asyncio.Event()
        reader = asyncio.create_task(drain(ws, stop))
        try:
            while (now := time.perf_counter()) < t0 + seconds:
                due = int((now - t0) * ctx["kicks"])
                while sent < due:
                    for m in drag_messages(sent):
                        await ws.send(m)
                    sent += 1
                await asyncio.sleep(0.005)
        except websockets.ConnectionClosed as closed:
            count(closes, closed)
        finally:
            stop.set()
            await ws.close()
            await reader
    took = time.perf_counter() - t0  # longer than the window: a throttled socket is read to its close frame
    landed = len((await http.get(f"/api/sessions/{sid}/export.json")).json()["disturbances"]) - before
    return (
        f"{sent / seconds:.0f} drag ends/s sent for {seconds:g} s; {landed} kicks landed in {took:.1f} s "
        f"({landed / took:.1f}/s); closes {closes}"
    )


async def attack_bombs(ctx: dict, seconds: float) -> str:
    """Recursion bombs (each closes its viewer) and unreadable drags, while another viewer of the victim reads."""
    base, sid = ctx["ws_base"], ctx["victim"]
    stop = asyncio.Event()
    bystander = await viewer(base, sid)
    reader = asyncio.create_task(drain(bystander, stop))
    bad = drag_messages(0, {"start_position": "abc"})[2]
    codes: dict[str, int] = {}
    t0 = time.perf_counter()
    while time.perf_counter() < t0 + seconds:
        try:
            ws = await viewer(base, sid)
            for _ in range(20):
                await ws.send(bad)
            await ws.send(b"\x91" * 10_000 + b"\xc0")
            while True:
                await asyncio.wait_for(ws.recv(), 5)
        except websockets.ConnectionClosed as closed:
            count(codes, closed)
            await asyncio.sleep(0.02)
        except TimeoutError:
            codes["not closed after 5 s"] = codes.get("not closed after 5 s", 0) + 1
            await ws.close()
    stop.set()
    alive = not reader.done()
    await bystander.close()
    await reader
    return f"closes: {codes}; the victim's other viewer {'stayed' if alive else 'was closed'}"


async def attack_import(ctx: dict, seconds: float) -> str:
    """The many-key import, repeated until the window ends."""
    http, sid = ctx["http"], ctx["victim"]
    record = (await http.get(f"/api/sessions/{sid}/export.json")).json()
    record["samples"] = {f"k{i}": 0 for i in range(ctx["keys"])}
    body = json.dumps(record).encode()
    answers: list[str] = []
    t0 = time.perf_counter()
    while time.perf_counter() < t0 + seconds:
        t = time.perf_counter()
        r = await http.post("/api/runs/import", content=body, headers={"Content-Type": "application/json"})
        answers.append(f"{r.status_code} {r.json().get('code', '')} in {time.perf_counter() - t:.1f} s")
        if r.status_code == 201:
            await http.delete(f"/api/sessions/{r.json()['session']['id']}")
    return f"{len(body) / 2**20:.0f} MiB, {ctx['keys']} keys: " + "; ".join(answers[:4])


async def attack_recording(ctx: dict, seconds: float) -> str:
    """Four lanes recording at 1e4 Hz into a 2^20 cap over 3600 s, run to the end (stopped at the RSS guard)."""
    http, server = ctx["http"], ctx["server"]
    config = (await http.get("/api/presets/fig8_figure_eight")).json()["config"]
    config["scenario"].update(horizon=3600.0, record_rate=1e4, sample_cap=2**20)
    config["lanes"] = [dict(config["lanes"][j % len(config["lanes"])], name=f"L{j}") for j in range(4)]
    r = await http.post("/api/sessions", json={"config": config})
    if r.status_code != 201:
        await asyncio.sleep(seconds)
        body = r.json()
        return f"refused before any work: {r.status_code} {body.get('code')} ({body.get('message')})"
    sid, rss0 = r.json()["id"], server.rss_mb()
    await http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
    t0, grown = time.perf_counter(), 0.0
    while time.perf_counter() < t0 + seconds:
        await asyncio.sleep(0.2)
        grown = server.rss_mb() - rss0
        if grown > ctx["max_growth"]:
            break
    ran = time.perf_counter() - t0
    await http.delete(f"/api/sessions/{sid}")
    return f"accepted: the server grew by {grown:.0f} MiB in {ran:.1f} s (then deleted)"


async def attack_exports(ctx: dict, seconds: float) -> str:
    """Eight lanes of the Fig. 8 run, exported as MCAP and JSON again and again."""
    http = ctx["http"]
    config = (await http.get("/api/presets/fig8_figure_eight")).json()["config"]
    config["lanes"] = [dict(config["lanes"][j % len(config["lanes"])], name=f"L{j}") for j in range(8)]
    r = await http.post("/api/sessions", json={"config": config})
    if r.status_code != 201:
        await asyncio.sleep(seconds)
        return f"refused: {r.status_code} {r.json().get('code')}"
    sid, t0 = r.json()["id"], time.perf_counter()
    await http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
    while (await http.get(f"/api/sessions/{sid}")).json()["status"] != "finished":
        await asyncio.sleep(0.2)
    ran = time.perf_counter() - t0
    answers: Counter[str] = Counter()
    mib = 0.0

    async def download(kind: str) -> None:
        nonlocal mib
        while time.perf_counter() < t0 + seconds:
            r = await http.get(f"/api/sessions/{sid}/export.{kind}")
            answers[f"{kind} {r.status_code}"] += 1
            mib += len(r.content) / 2**20

    await asyncio.gather(download("mcap"), download("mcap"), download("json"))
    await http.delete(f"/api/sessions/{sid}")
    return f"run to its end in {ran:.1f} s, then {dict(answers)} ({mib:.0f} MiB)"


ATTACKS: list[tuple[str, Callable[[dict, float], Awaitable[str]]]] = [
    ("none", attack_none),
    ("kick flood", attack_kicks),
    ("viewer bombs", attack_bombs),
    ("many-key import", attack_import),
    ("huge recording", attack_recording),
    ("export flood", attack_exports),
]


def gaps_in(times: list[float], t0: float, t1: float) -> list[float]:
    """Frame gaps [ms] that end inside the window [t0, t1] (perf_counter is one clock for every process)."""
    inside = [t for t in times if t0 <= t <= t1]
    return [(b - a) * 1e3 for a, b in zip(inside, inside[1:], strict=False)]


async def run(args: argparse.Namespace) -> None:
    floor_p99, ideal_p99, frozen = floor()
    server = ServerProcess(args.root)
    try:
        server.wait_ready()
        async with httpx.AsyncClient(base_url=server.base, timeout=300) as http:
            config = (await http.get("/api/presets/fig8_figure_eight")).json()["config"]
            config["scenario"]["horizon"] = 3600.0
            sids = []
            for _ in range(2):
                r = await http.post("/api/sessions", json={"config": config})
                sids.append(r.raise_for_status().json()["id"])
            healthy, victim = sids
            pages = DashboardClients(
                server.ws_base, [ClientSpec(healthy, None, 1.0, "h"), ClientSpec(victim, None, 1.0, "v")], procs=2
            )
            viewers = ViserClients(server.ws_base, [healthy])
            pages.wait_connected()
            viewers.wait_connected()
            for sid in sids:
                await http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
            await asyncio.sleep(3.0)  # warm-up
            pages.reset()
            ctx = {"http": http, "ws_base": server.ws_base, "victim": victim, "server": server, **vars(args)}
            windows = []
            for name, attack in [(n, a) for n, a in ATTACKS if n in args.attacks]:
                t0, cpu0, own0 = time.perf_counter(), server.cpu_seconds(), time.process_time()
                note = await attack(ctx, args.seconds)
                t1 = time.perf_counter()
                cpu = (100 * (server.cpu_seconds() - cpu0) / (t1 - t0), 100 * (time.process_time() - own0) / (t1 - t0))
                windows.append((name, t0, t1, cpu, note))
                await asyncio.sleep(2.0)  # settle before the next one
            stats, _ = pages.stop()
            viewers.stop()
    finally:
        server.stop()
    print(f"\nroot {args.root}; each attack {args.seconds:g} s; bar: healthy session's frame gap p99 ≤ {BAR_GAP:g} ms")
    print(
        f"floor (no server): bare 30 Hz loop gap p99 {floor_p99:.1f} ms; ideal server {ideal_p99:.1f} ms; "
        f"frozen {frozen:.1f} %"
    )
    print(
        f"{'attack':<16} {'healthy p99':>12} {'healthy max':>12} {'victim p99':>11} {'server CPU':>11} "
        f"{'attacker CPU':>13}  bar   what happened"
    )
    for name, t0, t1, (cpu, own), note in windows:
        h, v = gaps_in(stats[0].frame_times, t0, t1), gaps_in(stats[1].frame_times, t0, t1)
        w0, w1 = t0 - time.perf_counter() + time.time(), t1 - time.perf_counter() + time.time()
        emitted = gaps_in(stats[0].emit, w0, w1)  # the server's own stamps: a slow server, not a slow client
        ok = "ok" if percentile(h, 99) <= BAR_GAP else "MISS"
        print(
            f"{name:<16} {percentile(h, 99):>9.1f} ms {max(h, default=float('nan')):>9.1f} ms "
            f"{percentile(v, 99):>8.1f} ms {cpu:>9.0f} % {own:>11.0f} %  {ok:<5} {note}; "
            f"the server emitted the healthy frames with gap p99 {percentile(emitted, 99):.0f} ms"
        )
    print(
        f"errors received over the whole run: victim's page {len(stats[1].errors)}, healthy page {len(stats[0].errors)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each attack")
    ap.add_argument("--kicks", type=float, default=1000.0, help="drag ends per second of the kick flood")
    ap.add_argument("--keys", type=int, default=1_500_000, help="keys of the many-key import's samples")
    ap.add_argument("--max-growth", type=float, default=1500.0, help="stop the huge recording past this RSS [MiB]")
    ap.add_argument("--root", type=Path, default=ROOT, help="checkout whose server runs")
    names = [name for name, _ in ATTACKS]
    ap.add_argument("--attacks", default=",".join(names), help=f"comma-separated, of: {', '.join(names)}")
    args = ap.parse_args()
    args.attacks = args.attacks.split(",")
    if unknown := set(args.attacks) - set(names):
        ap.error(f"unknown attacks {sorted(unknown)}; choose from {names}")
    asyncio.run(run(args))


if __name__ == "__main__":
    main()
