"""Break on event (docs/protocol.md §5.4): the session pauses at the exact step, says why, replays the same."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from omr_core.config import RunConfig
from omr_core.engine import Simulation
from tests.server.conftest import make_server

from .helpers import WsClient, of_type
from .util import preset_config

DT = 1e-4


def per_step(http, name: str = "fig8_figure_eight", horizon: float = 0.3) -> dict:
    """A short config recording every step, so an unpaused local run gives the per-step rule-count history."""
    return preset_config(http, name, horizon=horizon, record_rate=1 / DT, sample_cap=8192)


def unpaused(config: dict) -> Simulation:
    sim = Simulation(RunConfig.model_validate(config))
    sim.run_to_end()
    return sim


def birth_steps(sim: Simulation) -> list[int]:
    """Steps at which some wheel's R_i grew (the unpaused run's recorded rule counts, one sample per step)."""
    cols = sim.samples()
    counts = np.stack([cols[f"L{j}.R{i}"] for j in range(len(sim.lanes)) for i in range(1, 5)], axis=1)
    grew = np.any(np.diff(np.vstack([np.zeros(counts.shape[1]), counts]), axis=0) > 0, axis=1)
    return np.flatnonzero(grew).tolist()


def session(http, config: dict) -> str:
    r = http.post("/api/sessions", json={"config": config})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def wait_paused(http, sid: str, timeout: float = 30.0) -> dict:
    deadline = time.monotonic() + timeout
    while (s := http.get(f"/api/sessions/{sid}").json())["status"] == "running":
        assert time.monotonic() < deadline, "the session did not pause"
        time.sleep(0.02)
    return s


def test_step_and_play_pause_at_each_birth_with_algorithm_1_numbers(live, http):
    """Armed: 'step' and the paced 'play' both stop right after each step where the unpaused run's R_i grew; the
    break event carries x1 (the recorded ω_i), M_max < Mt recomputed from eq. (10), and R_tab1; disarmed, the
    run ends with the unpaused run's digest (a break is not a run event)."""
    config = per_step(http)
    plain = unpaused(config)
    expected = birth_steps(plain)
    cols = plain.samples()
    sid = session(http, config)
    off = dict.fromkeys(("rule_birth", "divergence", "replan"), False)
    assert http.get(f"/api/sessions/{sid}").json()["breaks"] == off
    r = http.post(f"/api/sessions/{sid}/breaks", json={"rule_birth": True})
    assert r.json() == {"rule_birth": True, "divergence": False, "replan": False}
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        assert ws.recv()["session"]["breaks"]["rule_birth"] is True
        for k, step in enumerate(expected[:6]):
            if k < 3:
                s = http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 20_000}).json()
            else:
                http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
                s = wait_paused(http, sid)
            assert s["step"] == step + 1 and s["status"] == "paused"
            ev = ws.until(of_type("event", kind="break"))
            assert ev["on"] == "rule_birth" and ev["event_step"] == step and ev["step"] == step + 1
            assert s["paused_on"]["id"] == ev["id"]
            for b in ev["births"]:
                j, i = b["lane"], b["wheel"]
                x = float(cols[f"L{j}.omega{i}"][step])
                assert b["x"] == x and b["step"] == step
                lane = config["lanes"][j]
                mus = [
                    math.exp(-(((x - c) / w) ** 2))
                    for c, w in zip(*(b["before"][k] for k in ("centre", "width")), strict=True)
                ]
                assert b["criterion"]["m_max"] == pytest.approx(max(mus, default=0.0), rel=1e-12, abs=0.0)
                assert b["criterion"]["m_max"] < lane["Mt"] == b["criterion"]["Mt"]
                assert b["new"]["centre"] == x + lane["rule_offset"] and b["new"]["width"] == lane["rule_width"]
                mu_after = {
                    rid: math.exp(-(((x - c) / w) ** 2))
                    for rid, c, w in zip(*(b["after"][k] for k in ("id", "centre", "width")), strict=True)
                }
                assert sorted(b["access"]["id"]) == sorted(rid for rid, mu in mu_after.items() if mu > lane["Mt1"])
        http.post(f"/api/sessions/{sid}/breaks", json={"rule_birth": False})
        http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
        deadline = time.monotonic() + 60
        while http.get(f"/api/sessions/{sid}").json()["status"] != "finished":
            assert time.monotonic() < deadline
            time.sleep(0.05)
    record = http.get(f"/api/sessions/{sid}/export.json").json()
    assert record["digest"] == plain.digest()
    assert record["events"] == []  # the breaks and pauses left nothing in the run
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_divergence_break_stops_every_lane_at_the_failing_step(live, http):
    """Lane 1 made unstable (dt·h/Iw = 3): the run pauses right after the step it diverged in, the other lane in
    lockstep there, and the divergence time is the unpaused run's."""
    config = preset_config(http, horizon=0.5)
    config["lanes"][1]["H"] = [150.0] * 4
    plain = unpaused(config)
    t_div = plain.lanes[1].diverged_at
    sid = session(http, config)
    http.post(f"/api/sessions/{sid}/breaks", json={"divergence": True})
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
        s = wait_paused(http, sid)
        ev = ws.until(of_type("event", kind="break"))
    assert ev["on"] == "divergence" and ev["lanes"] == [1] and ev["diverged"][0]["diverged_at"] == t_div
    assert s["step"] == round(t_div / DT) + 1 == ev["event_step"] + 1
    assert [lane["status"] for lane in s["lanes"]] == ["paused", "diverged"] and s["run_to_end"] is False
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_replan_break_pauses_the_running_session_when_a_change_re_plans(live, http):
    """A preview lane re-planned by a live change pauses a running session; a non-preview change does not.

    (From 0.05 s on the preset's lane lags its reference, so a new κ re-plans it; at a few steps it may not.)
    """
    config = preset_config(http, "fig15_line_preview", horizon=10.0)
    sid = session(http, config)
    lane = next(j for j, x in enumerate(config["lanes"]) if x["preview"])
    http.post(f"/api/sessions/{sid}/breaks", json={"replan": True})
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 500})
        http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
        http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": lane, "path": "k1", "value": 4.0})
        assert http.get(f"/api/sessions/{sid}").json()["status"] == "running"
        ev = http.patch(
            f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": lane, "path": "kappa", "value": 0.5}
        ).json()
        brk = ws.until(of_type("event", kind="break"))
        s = http.get(f"/api/sessions/{sid}").json()
    assert brk["on"] == "replan" and brk["lanes"] == [lane] and brk["step"] == ev["step"] == s["step"]
    assert brk["plans"][0]["t_start"] == pytest.approx(ev["step"] * config["scenario"]["dt"])
    assert s["status"] == "paused" and s["paused_on"]["id"] == brk["id"]
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_replan_break_without_lag_says_why_there_is_no_plan(live, http):
    """Issue 23: κ changed at t = 5 s on Fig. 15 (past the start curve, the robot on its path) re-plans without a
    start lag: the break still fires, with the lane under ``kept`` (λ ≤ ε_lag at τ_now) and no plan."""
    config = preset_config(http, "fig15_line_preview", horizon=10.0)
    sid = session(http, config)
    http.post(f"/api/sessions/{sid}/breaks", json={"replan": True})
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 50_000})
    assert wait_paused(http, sid)["step"] == 50_000
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        hello = ws.recv()
        (first,) = hello["plans"][0]
        http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 0, "path": "kappa", "value": 4.0})
        brk = ws.until(of_type("event", kind="break"))
    assert brk["on"] == "replan" and brk["lanes"] == [0] and brk["plans"] == []
    (kept,) = brk["kept"]
    assert kept["lane"] == 0 and kept["lag"] <= kept["eps_lag"] == 0.0
    assert kept["phase"] == pytest.approx(5.0 + first["shift"], abs=1e-9)  # Pd(t + shift): the plan's curve is over
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_watchers_see_the_breaks_but_cannot_set_them(tmp_path_factory):
    """--token: a watch link gets the armed breaks in hello and every 'breaks' event; its own is refused."""
    srv = make_server(tmp_path_factory, token="s3cret", watch_token="look-only", scene=False)
    try:
        with srv.client(headers={"Authorization": "Bearer s3cret"}) as teacher:
            sid = teacher.post("/api/sessions", json={}).json()["id"]
            with (
                WsClient(f"{srv.ws_base}/ws/{sid}?token=look-only") as watch,
                WsClient(f"{srv.ws_base}/ws/{sid}?token=s3cret") as ctl,
            ):
                assert watch.recv()["session"]["breaks"]["divergence"] is False
                ctl.recv()
                ctl.send(type="breaks", divergence=True, cid="b1")
                assert ctl.until(of_type("event", kind="breaks"))["cid"] == "b1"
                seen = watch.until(of_type("event", kind="breaks"))
                assert seen["divergence"] is True and seen["cid"] is None
                watch.send(type="breaks", divergence=False)
                assert watch.until(of_type("error"))["code"] == "forbidden"
                ctl.send(type="breaks", divergence="yes")
                assert ctl.until(of_type("error"))["field"] == "divergence"
            with srv.client(headers={"Authorization": "Bearer look-only"}) as watcher:
                r = watcher.post(f"/api/sessions/{sid}/breaks", json={"divergence": False})
                assert r.status_code == 403 and r.json()["code"] == "forbidden"
                assert watcher.get(f"/api/sessions/{sid}").json()["breaks"]["divergence"] is True
    finally:
        srv.stop()
