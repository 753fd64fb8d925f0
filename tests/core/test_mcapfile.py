"""The MCAP export (omr_core.mcapfile): every channel read back with the mcap reader equals the run's samples."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader

from omr_core.disturbances import Kick
from omr_core.engine import SIGNAL_NAMES, Simulation
from omr_core.mcapfile import CHANNELS, CURVE_POINTS, POSES, check_record, log_time, mcap_bytes, write_mcap
from omr_core.preview import bezier_point
from omr_core.runs import EXPORT_MAX_ROWS, RunError, RunRecord, dumps, export_run, load_run

from .helpers import preset


@pytest.fixture(scope="module")
def exported() -> dict:
    """A preview run (lane 0 re-plans at its start and after a κ change) with a kick: plans, events, disturbances."""
    cfg = preset("fig15_line_preview", horizon=1.5)
    sim = Simulation(cfg)
    sim.advance(5000)
    sim.set("0", "kappa", 0.5)
    sim.disturb(Kick(impulse=5.0, direction=45.0))
    sim.run_to_end()
    return export_run(sim)


@pytest.fixture(scope="module")
def record(exported) -> RunRecord:
    return load_run(dumps(exported))


def _read(data: bytes):
    reader = make_reader(io.BytesIO(data))
    by_topic: dict[str, list] = {}
    for schema, channel, message in reader.iter_messages():
        by_topic.setdefault(channel.topic, []).append((schema, channel, message))
    return reader, by_topic


@pytest.fixture(scope="module")
def read_back(record):
    buf = io.BytesIO()
    write_mcap(record, buf)
    return _read(buf.getvalue())


def test_the_channels_carry_every_signal_once():
    """Each signal of the run file is in exactly one channel (poses or JSON), under its own name."""
    carried = [s for signals in POSES.values() for s in signals]
    carried += [s for _, signals, _ in CHANNELS.values() for s in signals]
    assert sorted(carried) == sorted(SIGNAL_NAMES)


def test_every_json_channel_equals_the_samples_bit_for_bit(record, read_back):
    """Every message of every JSON channel: its t and every signal exactly the run's sample; log_time t in ns."""
    _, topics = read_back
    t = record.samples["t"]
    assert len(t) > 100
    for j in range(len(record.lanes)):
        for topic, (name, signals, _) in CHANNELS.items():
            messages = topics[f"/lane{j}/{topic}"]
            assert len(messages) == len(t)
            assert {(s.name, s.encoding, c.message_encoding) for s, c, _ in messages} == {(name, "jsonschema", "json")}
            schema = json.loads(messages[0][0].data)
            assert schema["title"] == name and set(schema["properties"]) == {"t", *signals}
            logged = np.array([m.log_time for _, _, m in messages])
            assert (logged == np.rint(t * 1e9)).all() and all(m.publish_time == m.log_time for _, _, m in messages)
            rows = [json.loads(m.data) for _, _, m in messages]
            assert np.array_equal([r["t"] for r in rows], t)
            for s in signals:
                assert np.array_equal([r[s] for r in rows], record.samples[f"L{j}.{s}"]), (topic, s)


def test_poses_are_the_samples_in_foxglove_form(record, read_back):
    """Pose, Pd and P_ref: x, y exact, θ from the quaternion to float precision, the timestamp the log time."""
    _, topics = read_back
    for j in range(len(record.lanes)):
        for topic, (x, y, th) in POSES.items():
            messages = topics[f"/lane{j}/{topic}"]
            assert {s.name for s, _, _ in messages} == {"foxglove.PoseInFrame"}
            assert len(messages) == len(record.samples["t"])
            poses = [json.loads(m.data) for _, _, m in messages]
            for (_, _, m), p in zip(messages, poses, strict=True):
                assert p["timestamp"]["sec"] * 10**9 + p["timestamp"]["nsec"] == m.log_time
                assert p["frame_id"] == "world"
            pos = np.array([[p["pose"]["position"][k] for k in "xyz"] for p in poses])
            assert np.array_equal(pos[:, 0], record.samples[f"L{j}.{x}"])
            assert np.array_equal(pos[:, 1], record.samples[f"L{j}.{y}"]) and not pos[:, 2].any()
            q = np.array([[p["pose"]["orientation"][k] for k in "xyzw"] for p in poses])
            assert not q[:, :2].any()
            theta = record.samples[f"L{j}.{th}"]
            wrapped = np.angle(np.exp(1j * (2 * np.arctan2(q[:, 2], q[:, 3]) - theta)))
            assert np.abs(wrapped).max() <= 8 * np.finfo(float).eps * max(1.0, np.abs(theta).max())


def test_replans_are_scene_updates_of_their_bezier(record, read_back):
    """Each plan: one SceneUpdate at t_now, living tf, whose line strip is eq. (17) through its control points."""
    _, topics = read_back
    plans = record.lanes[0].plans
    assert len(plans) == 2 and not record.lanes[1].plans
    assert "/lane1/plan" not in topics
    messages = topics["/lane0/plan"]
    assert [m.log_time for _, _, m in messages] == [round(p["t_start"] * 1e9) for p in plans]
    for (schema, _, m), plan in zip(messages, plans, strict=True):
        assert schema.name == "foxglove.SceneUpdate"
        (entity,) = json.loads(m.data)["entities"]
        assert entity["lifetime"]["sec"] * 10**9 + entity["lifetime"]["nsec"] == round(plan["tf"] * 1e9)
        (line,) = entity["lines"]
        points = np.array([[p["x"], p["y"]] for p in line["points"]])
        control = np.array([plan["p0"], plan["p_vir"], plan["p_ety"]])
        assert np.array_equal(points, bezier_point(control, np.linspace(0.0, 1.0, CURVE_POINTS)))
        assert np.array_equal(points[[0, -1]], control[[0, 2]])


def test_metadata_holds_the_config_events_and_digest(record, read_back):
    """Metadata ``run`` (digests, steps), ``lane{j}``; attachments config.json and events.json as the run file's."""
    reader, _ = read_back
    meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["run"]["digest"] == record.digest and meta["run"]["inputs_digest"] == record.inputs_digest
    assert int(meta["run"]["steps"]) == record.steps and float(meta["run"]["dt"]) == record.config.scenario.dt
    assert meta["software"] == record.software
    assert meta["lane0"]["name"] == record.lanes[0].name and meta["lane1"]["status"] == record.lanes[1].status
    files = {a.name: json.loads(a.data) for a in reader.iter_attachments()}
    assert files["config.json"] == record.config.model_dump(mode="json")
    assert files["events.json"]["events"] == [e.to_dict() for e in record.events] and record.events
    assert files["events.json"]["disturbances"] == [d.model_dump(mode="json") for d in record.disturbances]
    assert record.disturbances


def test_an_export_dict_gives_the_same_file_as_its_loaded_record(exported, record):
    """The server's path (the simulation's export dict) and the CLI's (the file loaded) write the same bytes."""
    buf = io.BytesIO()
    write_mcap(record, buf)
    assert mcap_bytes(exported) == buf.getvalue()


def _with_samples(record: RunRecord, rows: int, value: float = 0.0) -> RunRecord:
    samples = {k: np.full(rows, value) for k in record.samples}
    samples["t"] = np.arange(rows) * 1e-3
    return record.model_copy(update={"samples": samples})


def test_more_rows_than_the_configuration_records_are_refused(record):
    """The cost model bounds the rows: a file claiming more than its configuration records is refused first."""
    most = len(record.samples["t"])  # a full run records every row its configuration allows
    check_record(_with_samples(record, most))
    with pytest.raises(RunError) as err:
        check_record(_with_samples(record, most + 1))
    assert err.value.field == "samples" and err.value.allowed.max == most
    long = record.model_copy(update={"config": preset("fig15_line_preview", horizon=3600.0, record_rate=1000.0)})
    with pytest.raises(RunError) as err:
        check_record(_with_samples(long, EXPORT_MAX_ROWS + 1))
    assert err.value.allowed.max == EXPORT_MAX_ROWS


def test_a_missing_or_non_finite_column_is_refused(record):
    rows = len(record.samples["t"])
    with pytest.raises(RunError) as err:
        check_record(_with_samples(record, rows, math.inf))
    assert err.value.kind == "not_finite" and err.value.field == "samples.L0.X"
    samples = dict(record.samples)
    del samples["L1.FR4"]
    with pytest.raises(RunError, match="samples.L1.FR4"):
        check_record(record.model_copy(update={"samples": samples}))


@pytest.mark.parametrize(
    ("plans", "field"),
    [
        ([{"t_start": "0"}], "lanes[0].plans.t_start"),
        ("many", "lanes[0].plans"),
        ([{"p0": [0.0, 1e400]}], "lanes[0].plans.p0.1"),
    ],
)
def test_hostile_plans_are_refused_with_the_field(record, plans, field):
    """A plan must be a preview plan (strict types, finite) and a lane holds one per event plus the first at most."""
    good = record.lanes[0].plans[0]
    if plans == "many":
        plans = [good] * (len(record.events) + 2)
    else:
        plans = [{**good, **plans[0]}]
    lanes = [record.lanes[0].model_copy(update={"plans": plans}), record.lanes[1]]
    with pytest.raises(RunError) as err:
        check_record(record.model_copy(update={"lanes": lanes}))
    assert err.value.field == field


@given(st.floats(0.0, 1e6, allow_nan=False))
def test_log_time_is_the_simulated_time_in_ns(t):
    ns = int(log_time(np.array([t]))[0])
    assert ns == round(t * 1e9) and abs(ns - t * 1e9) <= 0.5 + 1e-6 * t
