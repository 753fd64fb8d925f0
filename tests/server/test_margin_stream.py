"""The stability margin and ratios as the server streams them (docs/protocol.md, frame lanes[j].margin)."""

from __future__ import annotations

import math

import pytest

from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session


def test_frames_carry_every_margin_check_once_and_the_ratios(http, live):
    """hello has the ratios; the checks in hello plus frames are the engine's, none repeated or skipped."""
    sid = new_session(http, horizon=1.5)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        hello = ws.recv()
        ratios = hello["stability"]
        assert abs(ratios[0]["inner"] - 0.4) < 1e-12 and abs(ratios[1]["adaptation"] - 0.025) < 1e-12
        assert hello["margins"][1]["level"] is None and hello["margins"][1]["t"] == []
        ws.send(type="speed", speed=4.0)
        ws.send(type="play", cid="go")
        ws.until(of_type("event", kind="status", status="finished", lane=None), timeout=20)
        frames = [m for m in ws.log if m["type"] == "frame"]
        sim = live.manager.sessions[sid].sim
        for j in range(2):
            got = [t for f in frames for t in f["lanes"][j]["margin"]["t"]]
            assert got == sim.margins(j)["t"].tolist()
            last = frames[-1]["lanes"][j]["margin"]
            assert last["level"] == "ok" and last["first_above_1"] is None and 0.5 < last["max"] < 1.0
            assert last["first_alarm"] is None and last["rate_limit"] == 300.0
            assert last["alarm"] == pytest.approx(math.exp(300.0 * sim.dt))
            bars = [b for f in frames for b in f["lanes"][j]["margin"]["rho_bar"]]
            assert bars == pytest.approx(sim.margins(j)["rho_bar"].tolist(), rel=1e-6)
            assert set(last["term"]) <= {"outer loop", "inner gain", "F slope", "F̂ slope", "adaptation"}


def test_a_change_while_paused_sends_the_new_ratios(http, live):
    """A live change before play reaches the page at once as a frame with the server's ratios."""
    sid = new_session(http, horizon=1.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        ws.send(type="set", cid="h", scope="lane", lane=0, path="H", value=99.0)
        ws.until(of_type("event", cid="h"))
        fr = ws.until(lambda m: m["type"] == "frame" and m["applied"])
        inner = [fr["lanes"][j]["stability"]["inner"] for j in (0, 1)]
        assert abs(inner[0] - 1.98) < 1e-12 and abs(inner[1] - 0.4) < 1e-12
