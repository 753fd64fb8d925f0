"""A run record as an MCAP file, for Foxglove, PlotJuggler, Rerun and ROS 2 tools (issue 22).

Every message is JSON with a ``jsonschema`` schema, the encoding Foxglove reads without a plugin and
PlotJuggler parses into plottable fields. Per lane j (``/lane{j}/…``):

- ``pose``, ``desired``, ``reference``: ``foxglove.PoseInFrame`` in frame ``world`` of (X, Y, θ), Pd
  (Xd, Yd, θd) and P_ref (Xref, Yref, θref), the orientation as the quaternion (0, 0, sin θ/2, cos θ/2);
- ``plan``: ``foxglove.SceneUpdate`` at each re-plan's start t_now, its quadratic Bezier, eq. (17), as a
  line strip that lives for its duration tf;
- ``errors``, ``wheel_speeds``, ``surface``, ``torques``, ``uncertainty``, ``rules``: one object per sample
  with ``t`` [s] and the run file's signals (:data:`CHANNELS`) under the run file's names.

The time of a message (``log_time`` and ``publish_time``, and a pose's ``timestamp``) is the simulated time
t of its sample in nanoseconds, ``round(t · 1e9)``; a JSON channel's ``t`` keeps t to the bit. Metadata
records ``run`` (format, version, steps, digests, the time convention), ``software`` and ``lane{j}`` (name,
controller, status, reason); attachments ``config.json`` (the initial configuration) and ``events.json``
(the events and disturbances), as the run file writes them.

The cost is bounded before any message is written (:func:`check_record`): the samples hold at most the rows
the configuration records (:func:`omr_core.cost.cost`) and :data:`omr_core.runs.EXPORT_MAX_ROWS`, a lane at
most one plan per event plus the first: at most ``rows × lanes × 9 + plans`` messages, each of a bounded size.
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterator
from typing import IO, Any

import msgspec
import numpy as np
from mcap.writer import Writer
from pydantic import TypeAdapter, ValidationError

from .cost import Scale, cost
from .engine import SIGNAL_NAMES
from .errors import Allowed
from .preview import Plan, bezier_point
from .runs import EXPORT_MAX_ROWS, RunError, RunRecord, dumps, sample_columns

FRAME = "world"
PROFILE = ""  # no ROS profile: plain JSON channels
POSES = {"pose": ("X", "Y", "theta"), "desired": ("Xd", "Yd", "thetad"), "reference": ("Xref", "Yref", "thetaref")}
_WHEELS = range(1, 5)
CHANNELS = {  # JSON channel → (schema name, the run file's signals it carries, their unit)
    "errors": ("omr.Errors", ("EX", "EY", "Etheta", "e_x", "e_y", "e_theta"), "m, m, rad (world P_ref − P; body (15))"),
    "wheel_speeds": ("omr.WheelSpeeds", (*(f"omega_d{i}" for i in _WHEELS), *(f"omega{i}" for i in _WHEELS)), "rad/s"),
    "surface": ("omr.SlidingSurface", tuple(f"s{i}" for i in _WHEELS), "rad/s (s of step 4)"),
    "torques": ("omr.Torques", tuple(f"tau{i}" for i in _WHEELS), "N·m"),
    "uncertainty": (
        "omr.Uncertainty",
        (*(f"F{i}" for i in _WHEELS), *(f"F_hat{i}" for i in _WHEELS)),
        "N·m (29), (13)",
    ),
    "rules": ("omr.Rules", (*(f"R{i}" for i in _WHEELS), *(f"FR{i}" for i in _WHEELS)), "rules; firing strength"),
}
CURVE_POINTS = 33  # points of a plan's Bezier line strip
_PLAN = TypeAdapter(Plan)


def _time(ns: int) -> dict[str, int]:
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def log_time(t: np.ndarray) -> np.ndarray:
    """The messages' time of samples at simulated times ``t`` [s]: ``round(t · 1e9)`` [ns]."""
    return np.rint(t * 1e9).astype(np.int64)


# --- schemas: the fields this module writes, named as Foxglove's well-known schemas -----------------------------


def _obj(title: str, **props: Any) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": props}


_NUM = {"type": "number"}
_TIME = _obj("time", sec={"type": "integer", "minimum": 0}, nsec={"type": "integer", "minimum": 0})
_VEC3 = _obj("foxglove.Vector3", x=_NUM, y=_NUM, z=_NUM)
_QUAT = _obj("foxglove.Quaternion", x=_NUM, y=_NUM, z=_NUM, w=_NUM)
_POSE = _obj("foxglove.Pose", position=_VEC3, orientation=_QUAT)
_COLOR = _obj("foxglove.Color", r=_NUM, g=_NUM, b=_NUM, a=_NUM)
_LINE = _obj(
    "foxglove.LinePrimitive",
    type={"type": "integer", "description": "0 LINE_STRIP"},
    pose=_POSE,
    thickness=_NUM,
    scale_invariant={"type": "boolean"},
    points={"type": "array", "items": _obj("foxglove.Point3", x=_NUM, y=_NUM, z=_NUM)},
    color=_COLOR,
    colors={"type": "array", "items": _COLOR},
    indices={"type": "array", "items": {"type": "integer"}},
)
_ARRAY = {"type": "array", "items": {"type": "object"}}
_ENTITY = _obj(
    "foxglove.SceneEntity",
    timestamp=_TIME,
    frame_id={"type": "string"},
    id={"type": "string"},
    lifetime=_obj("duration", sec={"type": "integer"}, nsec={"type": "integer", "minimum": 0}),
    frame_locked={"type": "boolean"},
    metadata=_ARRAY,
    arrows=_ARRAY,
    cubes=_ARRAY,
    spheres=_ARRAY,
    cylinders=_ARRAY,
    lines={"type": "array", "items": _LINE},
    triangles=_ARRAY,
    texts=_ARRAY,
    models=_ARRAY,
)
SCHEMAS = {
    "foxglove.PoseInFrame": _obj("foxglove.PoseInFrame", timestamp=_TIME, frame_id={"type": "string"}, pose=_POSE),
    "foxglove.SceneUpdate": _obj(
        "foxglove.SceneUpdate", deletions=_ARRAY, entities={"type": "array", "items": _ENTITY}
    ),
    **{
        name: _obj(
            name,
            t={**_NUM, "description": "simulated time [s]"},
            **dict.fromkeys(signals, {**_NUM, "description": unit}),
        )
        for name, signals, unit in CHANNELS.values()
    },
}


# --- the bound, checked before any work --------------------------------------------------------------------------


def check_record(record: RunRecord) -> list[list[Plan]]:
    """Refuse a record whose export would cost more than its configuration allows; its plans, validated.

    Raises
    ------
    RunError
        More sample rows than the configuration records (``omr_core.cost``) or than a file holds, a sample
        column missing or not finite, more plans than events plus one, or a plan that is not one.
    """
    n = len(record.config.lanes)
    rows = len(record.samples.get("t", ()))
    most = min(EXPORT_MAX_ROWS, cost(Scale.of(record.config), 1.0).rows)
    if rows > most:
        raise RunError("samples", f"{rows} rows; this configuration records at most {most}", Allowed(max=most))
    for name in sample_columns(n):
        column = np.asarray(record.samples.get(name, ()), dtype=np.float64)
        if column.shape != (rows,):
            raise RunError(f"samples.{name}", f"{column.size} rows for {rows} times", f"{rows} rows")
        if not np.isfinite(column).all():
            raise RunError(f"samples.{name}", "a value is not finite", "finite numbers", kind="not_finite")
    return [_lane_plans(record, j) for j in range(n)]


def _lane_plans(record: RunRecord, j: int) -> list[Plan]:
    plans, most = record.lanes[j].plans, len(record.events) + 1
    if len(plans) > most:
        raise RunError(f"lanes[{j}].plans", f"{len(plans)} plans for {len(record.events)} events", Allowed(max=most))
    try:
        return [_PLAN.validate_json(msgspec.json.encode(p), strict=True) for p in plans]
    except ValidationError as exc:
        err = exc.errors()[0]
        raise RunError(f"lanes[{j}].plans.{'.'.join(map(str, err['loc']))}", err["msg"], "a preview plan") from None


# --- writing -----------------------------------------------------------------------------------------------------


_POSE_JSON = (
    '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"' + FRAME + '","pose":{"position":{"x":%r,"y":%r,"z":0.0},'
    '"orientation":{"x":0.0,"y":0.0,"z":%r,"w":%r}}}'
)  # a foxglove.PoseInFrame; %r of a finite float is its shortest repr, which JSON reads back to the same float


def _streams(record: RunRecord, ids: dict[str, int]) -> list[tuple[int, str, Iterator[tuple]]]:
    """Per sample channel: its id, its message's JSON template and the template's values, one tuple per sample."""
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in record.samples.items()}
    sec, nsec = (a.tolist() for a in np.divmod(log_time(cols["t"]), 1_000_000_000))
    out = []
    for j in range(len(record.config.lanes)):
        for topic, (x, y, th) in POSES.items():
            half = cols[f"L{j}.{th}"] / 2  # the quaternion of a rotation θ about z
            values = (sec, nsec, cols[f"L{j}.{x}"].tolist(), cols[f"L{j}.{y}"].tolist(), np.sin(half).tolist())
            out.append((ids[f"/lane{j}/{topic}"], _POSE_JSON, zip(*values, np.cos(half).tolist(), strict=True)))
        for topic, (_, signals, _) in CHANNELS.items():
            template = '{"t":%r,' + ",".join(f'"{s}":%r' for s in signals) + "}"
            values = [cols["t"].tolist(), *(cols[f"L{j}.{s}"].tolist() for s in signals)]
            out.append((ids[f"/lane{j}/{topic}"], template, zip(*values, strict=True)))
    return out


def _colour(hex_rgb: str) -> dict[str, float]:
    r, g, b = (int(hex_rgb[i : i + 2], 16) / 255 for i in (1, 3, 5))
    return {"r": r, "g": g, "b": b, "a": 1.0}


def plan_update(plan: Plan, colour: str) -> dict[str, Any]:
    """A re-plan as a scene update: its Bezier (eq. (17)) from P0 through P_vir to P_ety, shown for tf."""
    control = np.array([plan.p0, plan.p_vir, plan.p_ety])
    points = bezier_point(control, np.linspace(0.0, 1.0, CURVE_POINTS))
    line = {
        "type": 0,
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "thickness": 0.02,
        "scale_invariant": False,
        "points": [{"x": float(x), "y": float(y), "z": 0.0} for x, y in points],
        "color": _colour(colour),
        "colors": [],
        "indices": [],
    }
    empty = dict.fromkeys(("metadata", "arrows", "cubes", "spheres", "cylinders", "triangles", "texts", "models"), [])
    entity = {
        "timestamp": _time(int(log_time(np.array([plan.t_start]))[0])),
        "frame_id": FRAME,
        "id": "plan",
        "lifetime": _time(int(log_time(np.array([plan.tf]))[0])),
        "frame_locked": False,
        **empty,
        "lines": [line],
    }
    return {"deletions": [], "entities": [entity]}


def _messages(record: RunRecord, plans: list[list[Plan]], ids: dict[str, int]) -> Iterator[tuple[int, int, bytes]]:
    """(channel id, log time, data) of every message, in time order (a plan before the sample at its time)."""
    queue = sorted((int(log_time(np.array([p.t_start]))[0]), j, p) for j, lane in enumerate(plans) for p in lane)
    streams, q = _streams(record, ids), 0
    for ns in log_time(np.asarray(record.samples["t"], dtype=np.float64)).tolist():
        while q < len(queue) and queue[q][0] <= ns:
            yield _plan_message(record, ids, *queue[q])
            q += 1
        for channel, template, values in streams:
            yield channel, ns, (template % next(values)).encode()
    for item in queue[q:]:
        yield _plan_message(record, ids, *item)


def _plan_message(record: RunRecord, ids: dict[str, int], at: int, j: int, plan: Plan) -> tuple[int, int, bytes]:
    return ids[f"/lane{j}/plan"], at, msgspec.json.encode(plan_update(plan, record.config.lanes[j].colour))


def _register(writer: Writer, n_lanes: int) -> dict[str, int]:
    """Register the schemas and every lane's channels; channel id by topic."""
    schema = {name: writer.register_schema(name, "jsonschema", json.dumps(s).encode()) for name, s in SCHEMAS.items()}
    kinds = {**dict.fromkeys(POSES, "foxglove.PoseInFrame"), "plan": "foxglove.SceneUpdate"}
    kinds.update({topic: name for topic, (name, _, _) in CHANNELS.items()})
    return {
        f"/lane{j}/{topic}": writer.register_channel(f"/lane{j}/{topic}", "json", schema[name])
        for j in range(n_lanes)
        for topic, name in kinds.items()
    }


def write_mcap(record: RunRecord, out: IO[bytes]) -> None:
    """Write a run record as MCAP (module docstring), after :func:`check_record`.

    Parameters
    ----------
    record : RunRecord
        A validated run record (:func:`omr_core.runs.load_run`, or an export through ``RunRecord.model_validate``).
    out : binary file
        Where the file goes.

    Raises
    ------
    RunError
        The record's export would cost more than its configuration allows (:func:`check_record`).
    """
    plans = check_record(record)
    writer = Writer(out)
    writer.start(profile=PROFILE, library="omr-tuner")
    ids = _register(writer, len(record.config.lanes))
    for seq, (channel, ns, data) in enumerate(_messages(record, plans, ids)):
        writer.add_message(channel, log_time=ns, data=data, publish_time=ns, sequence=seq)
    writer.add_metadata("run", _run_metadata(record))
    writer.add_metadata("software", dict(record.software))
    for j, lane in enumerate(record.lanes):
        writer.add_metadata(f"lane{j}", {k: getattr(lane, k) for k in ("name", "controller", "status", "reason")})
    config = dumps(record.config.model_dump(mode="json")).encode()
    events = {
        "events": [e.to_dict() for e in record.events],
        "disturbances": [d.model_dump(mode="json") for d in record.disturbances],
    }
    for name, data in (("config.json", config), ("events.json", dumps(events).encode())):
        writer.add_attachment(create_time=0, log_time=0, name=name, media_type="application/json", data=data)
    writer.finish()


def _run_metadata(record: RunRecord) -> dict[str, str]:
    return {
        "format": record.format,
        "version": str(record.version),
        "steps": str(record.steps),
        "dt": repr(record.config.scenario.dt),
        "digest": record.digest,
        "inputs_digest": record.inputs_digest,
        "time": "log_time = publish_time = round(t * 1e9) ns, t the simulated time [s] of the sample",
        "signals": ", ".join(SIGNAL_NAMES),
    }


def mcap_bytes(export: dict[str, Any]) -> bytes:
    """The MCAP file of an export (:func:`omr_core.runs.export_run`'s dict), in memory."""
    buf = io.BytesIO()
    write_mcap(RunRecord.model_validate(export), buf)
    return buf.getvalue()
