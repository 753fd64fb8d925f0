"""The whole life of a session over REST and a real websocket against a live uvicorn."""

from __future__ import annotations

import time
from importlib import metadata

from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session, preset_config


def test_health_presets_schema(http):
    """Health says ready and the installed package's version; presets and the annotated schema are served."""
    h = http.get("/api/health").json()
    assert h["status"] == "ready" and h["kernels_warm"] is True
    assert h["version"] == metadata.version("omr-tuner") == http.get("/openapi.json").json()["info"]["version"]
    presets = http.get("/api/presets").json()
    assert {p["name"] for p in presets} >= {"fig8_figure_eight", "fig15_line_preview"}
    windows = {p["name"]: p["metrics_window"] for p in presets}
    assert windows["fig8_figure_eight"]["t0"] == 3.0 and "transient" in windows["fig8_figure_eight"]["label"]
    assert windows["fig15_line_preview"] is None  # the preview figures are about the start itself
    s = http.get("/api/schema").json()
    params = {(p["scope"], p["path"]): p for p in s["schema"]["x-parameters"]}
    assert params[("lane", "k1")]["live"] is True and params[("scenario", "dt")]["live"] is False
    assert "k1" in s["live"]["lane"] and "dt" in s["resetting"]["scenario"]
    paths = http.get("/openapi.json").json()["paths"]
    for path in (
        "/api/sessions",
        "/api/sessions/{sid}/params",
        "/api/sessions/{sid}/transport",
        "/api/sessions/{sid}/lanes",
        "/api/sessions/{sid}/export.json",
        "/api/runs/import",
        "/api/runs",
        "/api/runs/{run_id}/load",
        "/api/presets",
        "/api/schema",
        "/api/health",
        "/viewer/{sid}/",
    ):
        assert path in paths, path


def test_create_play_set_export_import(live, http):
    """Create, play, change a gain mid-run (event + frame), export, import with matching digest."""
    sess = new_session(http, horizon=3.0)
    sid = sess["id"]
    assert len(sid) >= 22 and sess["status"] == "ready" and sess["viewer"] == f"/viewer/{sid}/"
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        hello = ws.recv()
        assert hello["type"] == "hello" and hello["role"] == "control"
        assert "t" in hello["columns"] and "L1.omega4" in hello["columns"] and "L0.FR4" in hello["columns"]
        ws.send(type="speed", speed=4.0, cid="sp")
        ws.send(type="play", cid="go")
        ws.until(of_type("event", cid="go"))
        first = ws.until(lambda m: m["type"] == "frame" and m["samples"]["t"])
        assert set(first["samples"]) == set(hello["columns"])
        lane = first["lanes"][0]
        assert {"metrics", "access", "stability", "n_rules", "status"} <= set(lane)
        assert len(lane["access"]) == 4 and "inner" in lane["stability"]
        time.sleep(0.3)
        ws.send(type="set", cid="k1", scope="lane", lane=1, path="k1", value=6.0)
        ev = ws.until(of_type("event", cid="k1"))
        assert ev["kind"] == "set" and ev["old"] == 3.0 and ev["new"] == 6.0 and ev["step"] > 0
        fr = ws.until(lambda m: m["type"] == "frame" and m["applied"])
        assert fr["applied"] == [{"id": ev["id"], "cid": "k1"}]
        assert fr["samples"]["t"][0] >= ev["t"] - 0.01
        # frames are contiguous: no sample repeated or skipped
        frames = [m for m in ws.log if m["type"] == "frame"]
        ts = [t for f in frames for t in f["samples"]["t"]]
        dts = [b - a for a, b in zip(ts, ts[1:], strict=False)]
        assert dts and max(dts) < 0.0051 and min(dts) > 0.0049
        fin = ws.until(of_type("event", kind="status", status="finished", lane=None), timeout=15)
        assert fin["reason"] == "the horizon is reached"
        lane_ends = [m for m in ws.log if m["type"] == "event" and m["kind"] == "status" and m["lane"] is not None]
        assert {m["lane"] for m in lane_ends} == {0, 1}
    info = http.get(f"/api/sessions/{sid}").json()
    assert info["status"] == "finished" and info["step"] == info["total_steps"]
    record = http.get(f"/api/sessions/{sid}/export.json")
    assert record.status_code == 200 and record.json()["events"][0]["path"] == "k1"
    csv = http.get(f"/api/sessions/{sid}/export.csv")
    assert csv.text.splitlines()[0].startswith("t,L0.X,L0.Y")
    imp = http.post("/api/runs/import", content=record.content, headers={"content-type": "application/json"})
    assert imp.status_code == 201, imp.text
    body = imp.json()
    assert body["replay"]["matches"] is True and body["replay"]["digest"] == record.json()["digest"]
    assert body["session"]["replay"]["matches"] is True and body["session"]["status"] == "ready"
    # the imported session replays the recorded event at its step when played
    sid2 = body["session"]["id"]
    r = http.post(f"/api/sessions/{sid2}/transport", json={"command": "run_to_end"})
    assert r.status_code == 200
    for _ in range(100):
        if http.get(f"/api/sessions/{sid2}").json()["status"] == "finished":
            break
        time.sleep(0.05)
    again = http.get(f"/api/sessions/{sid2}/export.json").json()
    assert again["digest"] == record.json()["digest"] and again["events"][0]["step"] == ev["step"]
    assert http.delete(f"/api/sessions/{sid}").status_code == 204
    assert http.delete(f"/api/sessions/{sid2}").status_code == 204
    assert http.get(f"/api/sessions/{sid}").status_code == 404


def test_rest_patch_and_transport(http):
    """PATCH /params applies a live change; step, seek and reset work over REST."""
    sid = new_session(http, horizon=2.0)["id"]
    r = http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 500})
    assert r.status_code == 200 and r.json()["step"] == 500 and r.json()["status"] == "paused"
    ev = http.patch(
        f"/api/sessions/{sid}/params", json={"scope": "scenario", "path": "trajectory.amp_y", "value": 0.3}
    ).json()
    assert ev["step"] == 500 and ev["new"] == 0.3 and ev["resets"] is False
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 1500})
    digest_a = http.get(f"/api/sessions/{sid}/export.json").json()["digest"]
    r = http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 0.02})
    assert r.json()["step"] == 200
    r = http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 0.2})
    assert r.json()["step"] == 2000
    assert http.get(f"/api/sessions/{sid}/export.json").json()["digest"] == digest_a  # re-simulated exactly
    ev = http.patch(f"/api/sessions/{sid}/params", json={"scope": "scenario", "path": "dt", "value": 2e-4}).json()
    assert ev["resets"] is True
    s = http.get(f"/api/sessions/{sid}").json()
    assert s["step"] == 0 and s["config"]["scenario"]["dt"] == 2e-4 and s["status"] == "ready"
    r = http.post(f"/api/sessions/{sid}/transport", json={"command": "reset"})
    assert r.json()["step"] == 0
    assert http.post(f"/api/sessions/{sid}/view", json={"error_gain": 500}).json()["error_gain"] == 500
    http.delete(f"/api/sessions/{sid}")


def test_lanes_add_clone_rename_hide_remove(http):
    """Lanes can be added, cloned, renamed, hidden and removed."""
    sid = new_session(http, horizon=1.0)["id"]
    s = http.post(f"/api/sessions/{sid}/lanes", json={"config": {"controller": "smc", "k1": 5}}).json()
    assert len(s["lanes"]) == 3 and s["config"]["lanes"][2]["k1"] == 5
    s = http.post(f"/api/sessions/{sid}/lanes", json={"clone": 2, "name": "twin"}).json()
    assert s["lanes"][3]["name"] == "twin" and s["config"]["lanes"][3]["k1"] == 5
    assert len({lane["colour"] for lane in s["lanes"]}) == 4
    s = http.patch(f"/api/sessions/{sid}/lanes/3", json={"name": "twin 2", "hidden": True}).json()
    assert s["lanes"][3]["name"] == "twin 2" and s["lanes"][3]["hidden"] is True
    s = http.delete(f"/api/sessions/{sid}/lanes/0").json()
    assert [lane["name"] for lane in s["lanes"]][-1] == "twin 2" and len(s["lanes"]) == 3
    assert s["lanes"][2]["hidden"] is True
    http.delete(f"/api/sessions/{sid}")


def test_run_library(live, http, tmp_path_factory):
    """Save, list, load (replays with matching digest), delete; the library survives a restart."""
    sid = new_session(http, horizon=0.5)["id"]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 3000})
    saved = http.post("/api/runs", json={"session": sid, "name": "my run"})
    assert saved.status_code == 201
    run = saved.json()
    assert run["name"] == "my run" and run["steps"] == 3000 and run["id"].startswith("r_")
    assert [r["id"] for r in http.get("/api/runs").json()] == [run["id"]]
    assert http.get(f"/api/runs/{run['id']}").json()["digest"] == run["digest"]
    loaded = http.post(f"/api/runs/{run['id']}/load")
    assert loaded.status_code == 201 and loaded.json()["replay"]["matches"] is True
    # a second server on the same data directory sees the saved run
    from server.config import Settings
    from tests.server.conftest import LiveServer

    other = LiveServer(Settings(data_dir=live.settings.data_dir)).start()
    try:
        with other.client() as c:
            assert [r["id"] for r in c.get("/api/runs").json()] == [run["id"]]
    finally:
        other.stop()
    assert http.delete(f"/api/runs/{run['id']}").status_code == 204
    assert http.get("/api/runs").json() == []
    assert http.get(f"/api/runs/{run['id']}").status_code == 404
    for s in (sid, loaded.json()["session"]["id"]):
        http.delete(f"/api/sessions/{s}")


def test_pages_and_vendor(live, http):
    """The page is served at / and /s/{sid} (no-cache); uPlot under /vendor/uplot/."""
    sid = new_session(http, config=preset_config(http, horizon=1.0))["id"]
    for path in ("/", f"/s/{sid}"):
        r = http.get(path)
        if (live.settings.web_dir / "index.html").is_file():
            assert r.status_code == 200 and r.headers["cache-control"] == "no-cache"
            assert "text/html" in r.headers["content-type"]
    if (live.settings.web_dir / "node_modules/uplot/dist/uPlot.esm.js").is_file():
        assert http.get("/vendor/uplot/uPlot.esm.js").status_code == 200
    r = http.get(f"/viewer/{sid}/")
    assert r.status_code == 200 and b"<html" in r.content[:2000].lower()
    assert http.get("/viewer/nope/").status_code == 404
    http.delete(f"/api/sessions/{sid}")


def test_commands_are_a_table(live, http):
    """The worker runs the commands of one table: every ``_cmd_*`` method is in it, anything else is refused."""
    import inspect

    from server.sessions.session import COMMANDS, Session

    methods = {name for name, _ in inspect.getmembers(Session, inspect.isfunction) if name.startswith("_cmd_")}
    assert {f"_cmd_{name}" for name in COMMANDS} == methods
    assert all(COMMANDS[name] is getattr(Session, f"_cmd_{name}") for name in COMMANDS)
    sid = new_session(http, horizon=1.0)["id"]
    session = live.manager.sessions[sid]
    for bad in ("nope", "_run", "stop", "__init__"):
        err = session.submit(bad).exception(timeout=10)
        assert err.code == "invalid_message" and "set" in err.allowed.choices, bad
    assert session.submit("export").result(timeout=30)["format"] == "omr-run"
    http.delete(f"/api/sessions/{sid}")
