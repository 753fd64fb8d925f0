"""Websocket stream details: reset and lane changes re-hello, seek resyncs, plans, rules, reload rejoins."""

from __future__ import annotations

from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session, preset_config


def test_resetting_set_and_reset_send_hello(live, http):
    """A resetting change says so and sends a fresh hello; reset starts a new run."""
    sid = new_session(http, horizon=2.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        ws.send(type="step", n=1000, cid="st")
        ws.until(of_type("frame"))
        ws.send(type="set", cid="m", scope="scenario", path="robot.m", value=12.0)
        ev = ws.until(of_type("event", cid="m"))
        assert ev["resets"] is True and ev["old"] == 10.0 and ev["new"] == 12.0
        hello = ws.until(of_type("hello"))
        assert hello["session"]["step"] == 0 and hello["session"]["config"]["scenario"]["robot"]["m"] == 12.0
        assert hello["events"] == [] and hello["history"]["t"] == []
        ws.send(type="step", cid="st2")
        fr = ws.until(of_type("frame"))
        assert len(fr["samples"]["t"]) == 1 and fr["step"] == 50
        ws.send(type="reset", cid="r")
        assert ws.until(of_type("event", cid="r"))["kind"] == "reset"
        assert ws.until(of_type("hello"))["session"]["step"] == 0
    http.delete(f"/api/sessions/{sid}")


def test_finished_run_refuses_play(live, http):
    """Play after the horizon is a wrong-state error naming the allowed states."""
    sid = new_session(http, horizon=0.05)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        ws.send(type="run_to_end", cid="go")
        ws.until(of_type("event", kind="status", status="finished", lane=None))
        ws.send(type="play", cid="again")
        err = ws.until(of_type("error"))
        assert err["code"] == "wrong_state" and err["cid"] == "again" and "finished" in err["message"]
        assert "paused" in err["allowed"]["states"]
    http.delete(f"/api/sessions/{sid}")


def test_seek_resyncs_and_reload_rejoins(live, http):
    """Seeking back re-simulates and resyncs; a second connection (a reload) gets the history in hello."""
    sid = new_session(http, horizon=5.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        ws.send(type="step", n=10000)
        ws.until(of_type("frame"))
        ws.send(type="seek", t=0.25, cid="sk")
        rs = ws.until(of_type("resync"))
        assert rs["reason"] == "seek" and rs["step"] == 2500 and abs(rs["history"]["t"][-1] - 0.245) < 1e-9
        ws.send(type="step", n=50)
        fr = ws.until(of_type("frame"))
        assert fr["samples"]["t"] == [0.25]  # the sample of step k is recorded when step k is computed
    with WsClient(f"{live.ws_base}/ws/{sid}") as again:
        hello = again.recv()
        assert hello["session"]["step"] == 2550 and len(hello["history"]["t"]) == 51
    http.delete(f"/api/sessions/{sid}")


def test_plans_rules_and_lane_events(live, http):
    """Preview lanes announce plans; SOFNN lanes stream rule bases; lane edits are events."""
    sid = new_session(http, config=preset_config(http, "fig15_line_preview", horizon=20.0))["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        hello = ws.recv()
        assert hello["plans"][0] and set(hello["plans"][0][0]) >= {"p0", "p_vir", "p_ety", "t_map", "tf"}
        assert hello["plans"][1] == []
        ws.send(type="speed", speed=5)
        ws.send(type="play")
        rules = ws.until(of_type("rules", lane=0, full=True))
        assert len(rules["wheels"]) == 4 and set(rules["wheels"][0]) == {"id", "centre", "width", "theta"}
        ws.until(lambda m: m["type"] == "frame" and m["t"] > 1.0)
        ws.send(type="set", cid="tr", scope="scenario", path="trajectory.centre_y", value=2.5)
        ev = ws.until(of_type("event", cid="tr"))
        plan = ws.until(of_type("plan", lane=0))["plan"]  # re-planned from where the robot is (§7.5)
        assert plan is not None and abs(plan["t_start"] - ev["t"]) < 1e-9
        ws.send(type="set", cid="off", scope="lane", lane=0, path="preview", value=False)
        assert ws.until(of_type("plan", lane=0))["plan"] is None
        ws.send(type="pause")
        http.patch(f"/api/sessions/{sid}/lanes/1", json={"hidden": True})
        ev = ws.until(of_type("event", kind="lane"))
        assert ev["action"] == "hide" and ev["hidden"] is True
        r = http.post(f"/api/sessions/{sid}/lanes", json={"clone": 1})
        assert r.status_code == 201
        ev = ws.until(of_type("event", kind="lane", action="clone"))
        assert ev["resets"] is True
        hello = ws.until(of_type("hello"))
        assert len(hello["session"]["lanes"]) == 3 and "L2.X" in hello["columns"]
    http.delete(f"/api/sessions/{sid}")


def test_reference_is_sent_as_points(live, http):
    """The page gets Pd as points (hello, and a ``reference`` message after a live trajectory change), and
    each plan with the points of Pd it refers to: it evaluates no reference formula itself."""
    import numpy as np

    from omr_core.config import RunConfig
    from omr_core.scenarios import trajectory_array
    from omr_core.trajectories import path_span, sample

    config = preset_config(http, "fig15_line_preview", horizon=20.0)
    traj = trajectory_array(RunConfig.model_validate(config).scenario.trajectory)
    sid = new_session(http, config=config)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        hello = ws.recv()
        ref = hello["reference"]
        assert ref["closed"] is False and ref["span"] == path_span(traj, 20.0)
        x, y, _, _ = sample(traj, np.linspace(0.0, ref["span"], len(ref["x"])))
        np.testing.assert_allclose(ref["x"], x, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(ref["y"], y, rtol=1e-6, atol=1e-9)
        plan = hello["plans"][0][0]
        (mx,), (my,), _, _ = sample(traj, np.array([plan["t_map"]]))
        assert plan["p_map"] == [mx, my]
        ex, ey, _, _ = sample(traj, np.array([plan["t_map"], plan["t_ety"]]))
        np.testing.assert_allclose([plan["arc"]["x"][0], plan["arc"]["x"][-1]], ex, rtol=1e-6)
        np.testing.assert_allclose([plan["arc"]["y"][0], plan["arc"]["y"][-1]], ey, rtol=1e-6)
        ws.send(type="set", cid="tr", scope="scenario", path="trajectory.centre_y", value=2.5)
        ws.until(of_type("event", cid="tr"))
        moved = ws.until(of_type("reference"))
        shift = 2.5 - config["scenario"]["trajectory"]["centre_y"]
        np.testing.assert_allclose(moved["y"], np.asarray(ref["y"]) + shift, rtol=1e-6, atol=1e-6)
    http.delete(f"/api/sessions/{sid}")
