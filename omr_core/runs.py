"""The run record (design.md §3): JSON export, CSV of the samples, validated import, and replay.

A record holds everything needed to re-simulate a run bit for bit (the initial configuration, the timed
events, the number of steps) and what it showed (decimated samples, plans, final rule bases, metrics), plus
the SHA-256 digest of the full-rate (q, ω) of every lane. Replay re-simulates and compares the digest and every
recorded section with the re-simulation; a mismatch is a result ("does not reproduce", naming the sections that
differ and the likely cause), not an import error. The format is versioned: a file of an earlier version is
migrated step by step (:data:`MIGRATIONS`, docs/internals.md "The run file's versions") before it is validated,
and replay compares what both the file and this version define (a metric only one side has is named, not a
difference). Import bounds its cost before doing the work: the file's
and each section's size, the nesting depth, the number of events, and (in :func:`replay`) a budget of
lane-steps.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import platform
import re
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

import msgspec
import numba
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic_core import to_jsonable_python

from ._kernel import N_COL
from .config import MAX_LANES, ConfigError, LaneConfig, RunConfig, is_live
from .disturbances import MAX_DISTURBANCES, Disturbance, Lanes
from .engine import RESTART, SIGNAL_NAMES, Simulation
from .errors import Allowed, as_allowed, field_path
from .margin import TERMS
from .metrics import MACHINE

FORMAT = "omr-run"
VERSION = 2  # the version this tool writes; it reads every version of MIGRATIONS too
EXPORT_MAX_ROWS = 16384  # samples in a file at most; longer records are thinned uniformly (the digest is full rate)
MAX_BYTES = 256 * 1024 * 1024  # the import limit: above export_size_bound() for any valid configuration
MAX_EVENTS = 10_000  # events in a run at most (a session refuses more changes; see server.sessions.changes)
MAX_DEPTH = 32  # nesting levels of a run file at most (an export has 5)
REPLAY_CHUNK = 100_000  # steps between two checks of a replay's cancel flag
TIMING_METRICS = MACHINE  # metrics that measure the machine, not the run (not compared)
_BYTES_PER_NUMBER = 25  # the longest float64 repr (24 characters) and its separator
_PLAN_BYTES = 512  # one preview plan: 13 numbers and their keys
_EVENT_BYTES = 1000  # one event, at most
_LANE_INDEX = re.compile(r"^(0|[1-9][0-9]?)$")  # an event's lane scope: "0" to "99", no sign, no leading 0
_RULE_CAPACITY = max(m.le for m in LaneConfig.model_fields["rule_capacity"].metadata if hasattr(m, "le"))


class RunError(ValueError):
    """A run file that cannot be imported, with what is wrong and what is allowed (``kind``: the error code)."""

    def __init__(
        self, field: str, message: str, allowed: Allowed | dict[str, Any] | str | None = None, kind: str = "invalid_run"
    ) -> None:
        self.field, self.message, self.allowed, self.kind = field, message, as_allowed(allowed), kind
        super().__init__(f"{field}: {message}" + (f" (allowed: {self.allowed})" if self.allowed else ""))

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        """Pickled with its fields (a run file is parsed in another process: server.sessions.manager)."""
        return RunError, (self.field, self.message, self.allowed, self.kind)


class ReplayCancelled(Exception):
    """A replay stopped by its cancel flag (its client went away)."""


class EventRecord(BaseModel):
    """One applied change (step index, scope, parameter path, old and new value), as :class:`engine.Event`."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)  # "steps": true is no count
    step: int = Field(ge=0)
    scope: str
    path: str
    old: Any
    new: Any
    drag: bool = Field(False, description="an intermediate value of a slider drag (files before it lack the key)")
    kind: Literal["set", "restart"] = Field("set", description="a parameter change, or a lane restart (path '')")

    def to_dict(self) -> dict[str, Any]:
        """As :meth:`engine.Event.to_dict` writes it (``drag`` and ``kind`` only when not their defaults)."""
        return self.model_dump(exclude_defaults=True)


class DisturbanceRecord(BaseModel):
    """One applied disturbance: before which step, the target lanes, what, and whether the schedule held it."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)
    step: int = Field(ge=0)
    lanes: Lanes
    disturbance: Disturbance
    scheduled: bool = False


class MarginRecord(BaseModel):
    """A lane's stability-margin checks (method.md §10): times, ρ, ρ_fast, ρ̄, the term of ρ̄; and its summary."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    t: list[float] = Field(default_factory=list, description="check times [s]")
    rho: list[float | None] = Field(default_factory=list, description="spectral radius ρ (null: not finite)")
    rho_fast: list[float | None] = Field(default_factory=list, description="largest |λ| of the fast modes")
    rho_bar: list[float | None] = Field(default_factory=list, description="envelope ρ̄ over F's phase (the alarm's)")
    term: list[Literal[TERMS]] = Field(default_factory=list, description="the term of ρ̄'s eigenvalue")
    max: float | None = Field(None, description="largest ρ over the run (null: none, or not finite)")
    max_t: float | None = Field(None, description="when it was reached [s]")
    max_term: Literal[TERMS] | None = None
    first_above_1: float | None = Field(None, description="first check with ρ > 1 [s] (null: never)")
    max_rate: float | None = Field(None, description="largest growth rate ln ρ̄ / dt [1/s]")
    first_alarm: float | None = Field(None, description="first check with ln ρ̄ / dt above the limit [s] (null: never)")
    alarm_term: Literal[TERMS] | None = None


class LaneRecord(BaseModel):
    """What one lane showed: status, plans, final rule bases, metrics and its stability margin."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)  # "steps": true is no count
    name: str
    controller: str
    status: str
    reason: str
    plans: list[dict[str, Any]]
    rule_bases: list[dict[str, list[float]]]
    metrics: dict[str, Any]
    margin: MarginRecord = Field(default_factory=MarginRecord)


class RunRecord(BaseModel):
    """The run file, format ``omr-run`` version 2 (an earlier version is migrated first, :func:`migrate`)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)  # "steps": true is no count
    format: Literal["omr-run"]
    version: Literal[2]
    software: dict[str, str]
    config: RunConfig
    events: list[EventRecord] = Field(max_length=MAX_EVENTS)
    disturbances: list[DisturbanceRecord] = Field(default_factory=list, max_length=MAX_DISTURBANCES)
    steps: int = Field(ge=0)
    inputs_digest: str
    lanes: list[LaneRecord]
    samples: dict[str, Any]  # float64 arrays, one per column (load_run decodes them column by column)
    digest: str = Field(pattern="^[0-9a-f]{64}$")


@dataclass(frozen=True)
class ReplayResult:
    """The outcome of a replay: whether every section matched, the verdict, and the match of each section.

    ``unchecked``: what only one side defines, e.g. ``{"not recorded": [...], "no longer computed": [...]}``.
    """

    matches: bool
    digest: str
    expected: str
    reason: str
    sections: dict[str, bool]
    simulation: Simulation
    unchecked: dict[str, list[str]] = field(default_factory=dict)


def software_versions() -> dict[str, str]:
    """Versions of everything that can change the numbers, and the CPU class (:func:`cpu_class`)."""
    try:
        package = metadata.version("omr-tuner")
    except metadata.PackageNotFoundError:
        package = "unknown"
    return {
        "omr_tuner": package,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_class(),
    }


SIMD_CLASS = ("AVX512F", "AVX2", "FMA3", "ASIMD")  # numpy's dispatch features that tell machine classes apart


@cache
def cpu_class() -> str:
    """The CPU's model name and the SIMD features numpy dispatches on, e.g. ``AMD EPYC; AVX2 FMA3``.

    The same inputs and versions can give other last bits on another class of CPU (the golden fingerprints of
    ``tests/core/test_kernel_golden.py`` differ between the machine that recorded them and an AMD EPYC with
    AVX2 and no AVX-512), so a replay's verdict needs it to tell a machine from an edit.
    """
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy 1.26
        from numpy.core._multiarray_umath import __cpu_features__ as features

    name = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    return f"{name}; {' '.join(f for f in SIMD_CLASS if features.get(f))}"


def canonical(value: Any) -> Any:
    """``value`` as JSON with every model field that equals its default left out (a union's tag kept).

    The canonical form of the inputs digest (format version 2): a field added later with a default leaves
    the form of every older input unchanged. A tag (a field whose only value is one literal, e.g. a
    disturbance's ``kind``) is always kept, so two members of a union never share a form.
    """
    if isinstance(value, BaseModel):
        out = {}
        for name, info in type(value).model_fields.items():
            v = getattr(value, name)
            tag = get_origin(info.annotation) is Literal and len(get_args(info.annotation)) == 1
            if tag or info.is_required() or v != info.get_default(call_default_factory=True):
                out[name] = canonical(v)
        return out
    if isinstance(value, list | tuple):
        return [canonical(v) for v in value]
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in value.items()}
    return to_jsonable_python(value)


def inputs_digest(
    config: RunConfig, events: list[EventRecord], steps: int, disturbances: list[DisturbanceRecord]
) -> str:
    """SHA-256 of what determines a run (configuration, events, steps, disturbances), to tell edits from drift.

    Format version 2: the JSON (sorted keys) of ``[config, events, steps, disturbances]`` in their
    :func:`canonical` form, every field at its default left out. So a parameter added with a default (or an
    event or disturbance field) leaves the digest of every older input unchanged; changing an existing
    default is a format version step (docs/internals.md "The run file's versions").
    """
    inputs = [canonical(config), canonical(events), steps, canonical(disturbances)]
    text = json.dumps(inputs, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _inputs_digest_v1(doc: dict[str, Any]) -> str:
    """A version 1 file's inputs digest, from its sections as written.

    Version 1 hashed the configuration (its disturbances only when there were some), the events, the steps,
    and the disturbances when there were some.
    """
    config = dict(doc["config"])
    if not config.get("disturbances"):
        config.pop("disturbances", None)
    inputs = [config, doc["events"], doc["steps"]] + ([doc["disturbances"]] if doc.get("disturbances") else [])
    return hashlib.sha256(json.dumps(inputs, sort_keys=True, allow_nan=False).encode()).hexdigest()


def _from_v1(doc: dict[str, Any]) -> dict[str, Any]:
    """Version 1 → 2: the same sections; only the inputs digest's definition changed (all fields → canonical).

    A digest that holds under version 1's definition is rewritten in version 2's; one that does not is kept as
    it is, so the edit is still found at replay. A file that does not validate is left for validation to name.
    """
    out = {**doc, "version": 2}
    try:
        holds = _inputs_digest_v1(doc) == doc.get("inputs_digest")
        if holds:
            record = RunRecord.model_validate({**out, "samples": {}})
            out["inputs_digest"] = inputs_digest(record.config, record.events, record.steps, record.disturbances)
    except (ValidationError, TypeError, KeyError, AttributeError, ValueError):
        pass
    return out


MIGRATIONS: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {1: _from_v1}  # version → its step to the next


def migrate(doc: dict[str, Any]) -> dict[str, Any]:
    """A parsed run file (but its samples) brought to :data:`VERSION`, one step of :data:`MIGRATIONS` at a time."""
    while doc.get("version") in MIGRATIONS:
        doc = MIGRATIONS[doc["version"]](doc)
    return doc


def export_size_bound(n_lanes: int, rule_capacity: int, n_events: int = MAX_EVENTS) -> int:
    """An upper bound of an exported file's size [bytes]: samples, rule bases, margin checks, plans, events and slack.

    Parameters
    ----------
    n_lanes : int
        Lanes in the session.
    rule_capacity : int
        Rules per wheel at most.
    n_events : int
        Applied changes (each under 1 kB).

    Returns
    -------
    int
        Bytes.
    """
    samples = EXPORT_MAX_ROWS * (1 + len(SIGNAL_NAMES) * n_lanes) * _BYTES_PER_NUMBER
    disturbances = _EVENT_BYTES * MAX_DISTURBANCES
    return samples + _lanes_bound(n_lanes, rule_capacity, n_events) + _EVENT_BYTES * n_events + disturbances + 1_000_000


def _lanes_bound(n_lanes: int, rule_capacity: int, n_events: int) -> int:
    """Bytes of the ``lanes`` section at most: rule bases, margin checks, one plan per event and the first, metrics."""
    rules = 4 * rule_capacity * 5 * _BYTES_PER_NUMBER
    margin = EXPORT_MAX_ROWS * 5 * _BYTES_PER_NUMBER  # t, rho, rho_fast, rho_bar, term (a term name < 25 bytes)
    return n_lanes * (rules + margin + (n_events + 1) * _PLAN_BYTES + 10_000)


SECTION_BYTES = {  # the largest raw section load_run decodes (the samples are decoded column by column)
    "events": _EVENT_BYTES * MAX_EVENTS,
    "disturbances": _EVENT_BYTES * MAX_DISTURBANCES,
    "lanes": _lanes_bound(MAX_LANES, _RULE_CAPACITY, MAX_EVENTS),
    "samples": MAX_BYTES,
    "default": 1_000_000,
}


def _thinned_samples(sim: Simulation) -> dict[str, np.ndarray]:
    """The retained samples, thinned uniformly to at most EXPORT_MAX_ROWS rows (the last row kept)."""
    cols = sim.samples()
    n = len(cols["t"])
    if n <= EXPORT_MAX_ROWS:
        return cols
    keep = np.unique(np.linspace(0, n - 1, EXPORT_MAX_ROWS).round().astype(int))
    return {k: v[keep] for k, v in cols.items()}


def _export_margin(sim: Simulation, lane: int) -> dict[str, Any]:
    """A lane's margin checks (thinned uniformly to at most EXPORT_MAX_ROWS) and summary; non-finite as null."""
    m = sim.margins(lane)
    n = len(m["t"])
    keep = np.unique(np.linspace(0, n - 1, EXPORT_MAX_ROWS).round().astype(int)) if n > EXPORT_MAX_ROWS else slice(None)

    def finite(a: np.ndarray) -> list[float | None]:
        return [float(x) if np.isfinite(x) else None for x in a[keep]]

    return {
        "t": m["t"][keep].tolist(),
        "rho": finite(m["rho"]),
        "rho_fast": finite(m["rho_fast"]),
        "rho_bar": finite(m["rho_bar"]),
        "term": [TERMS[i] for i in m["term"][keep]],
        **sim.margin_summary(lane),
    }


def _lane_record(sim: Simulation, j: int) -> dict[str, Any]:
    """A lane's part of the run record (without the margin): name, controller, status, plans and results.

    Parameters
    ----------
    sim : Simulation
        The simulation.
    j : int
        Lane index.

    Returns
    -------
    dict
        ``name``, ``controller``, ``status``, ``reason``, ``plans``, ``rule_bases`` and ``metrics``, as
        :func:`export_run` writes them and :func:`compare` re-creates them.
    """
    lane = sim.lanes[j]
    return {
        "name": lane.config.name,
        "controller": lane.config.controller,
        "status": lane.status,
        "reason": lane.reason,
        "plans": [p.to_dict() for p in lane.plans],
        "rule_bases": sim.rule_bases(j),
        "metrics": sim.metrics(j),
    }


def export_run(sim: Simulation) -> dict[str, Any]:
    """The run record of a simulation as a JSON-ready dict (no NaN or Infinity anywhere)."""
    events = [e.to_dict() for e in sim.events]
    disturbances = [d.to_dict() for d in sim.disturbances]
    digest = inputs_digest(
        sim.initial_config,
        [EventRecord.model_validate(e) for e in events],
        sim.step_index,
        [DisturbanceRecord.model_validate(d) for d in disturbances],
    )
    lanes = [{**_lane_record(sim, j), "margin": _export_margin(sim, j)} for j in range(len(sim.lanes))]
    return {
        "format": FORMAT,
        "version": VERSION,
        "software": software_versions(),
        "config": sim.initial_config.model_dump(mode="json"),
        "events": events,
        "disturbances": disturbances,
        "steps": sim.step_index,
        "inputs_digest": digest,
        "lanes": lanes,
        "samples": {k: v.tolist() for k, v in _thinned_samples(sim).items()},
        "digest": sim.digest(),
    }


CHUNK = 2048
"""Numbers or rows serialised per call of the C encoder: a call holds the GIL, so a server's other threads (its
live sessions) wait at most that long (json.dumps of a whole 8-lane Fig. 8 record held it for about 1 s;
benchmarks/attack_cost.py, export flood)."""

_encode = json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode


def dumps(record: dict[str, Any]) -> str:
    """Serialise a record, refusing NaN and Infinity.

    The text is that of ``json.dumps(record, allow_nan=False, separators=(",", ":"))``, made in pieces of at most
    :data:`CHUNK` numbers (see there).
    """
    return "".join(_pieces(record))


def _pieces(obj: Any) -> Iterator[str]:
    """``obj``'s JSON text in pieces: dicts and lists of containers by member, long flat lists by slice."""
    if isinstance(obj, dict) and all(isinstance(k, str) for k in obj):
        yield "{"
        for i, (key, value) in enumerate(obj.items()):
            yield ("," if i else "") + _encode(key) + ":"
            yield from _pieces(value)
        yield "}"
    elif isinstance(obj, list) and any(isinstance(v, dict | list) for v in obj):
        yield "["
        for i, value in enumerate(obj):
            if i:
                yield ","
            yield from _pieces(value)
        yield "]"
    elif isinstance(obj, list) and len(obj) > CHUNK:
        yield "["
        for i in range(0, len(obj), CHUNK):
            yield ("," if i else "") + _encode(obj[i : i + CHUNK])[1:-1]
        yield "]"
    else:
        yield _encode(obj)


def samples_csv(sim: Simulation) -> str:
    """The decimated samples as CSV: a header of column names, one row per sample.

    Written :data:`CHUNK` rows per call of the C writer, so that a long record does not hold the GIL throughout.
    """
    cols = sim.samples()
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols.keys())
    rows = np.column_stack(list(cols.values()))
    for i in range(0, len(rows), CHUNK):
        writer.writerows(rows[i : i + CHUNK].tolist())
    return buf.getvalue()


def load_run(text: str | bytes | bytearray | memoryview, max_bytes: int = MAX_BYTES) -> RunRecord:
    """Parse and validate a run file, bounding the cost of each part before building it.

    The top level is split into raw sections without decoding them; each section's size is checked
    against its limit (:data:`SECTION_BYTES`) before it is decoded; the samples are decoded one column at
    a time straight into float64 arrays, so peak memory stays near the file's size plus its samples as
    arrays (8 bytes per number).

    Parameters
    ----------
    text : str or bytes-like
        The file's content.
    max_bytes : int
        Size limit [bytes].

    Returns
    -------
    RunRecord
        The validated record (``samples`` as float64 arrays).

    Raises
    ------
    RunError
        Oversized file or section, not JSON, nested too deep, non-finite numbers, wrong format or version,
        missing or malformed fields, events that are not live changes of this configuration.
    """
    data = text.encode() if isinstance(text, str) else text
    size = len(data)
    if size > max_bytes:
        raise RunError(
            "file",
            f"the file has {size} bytes",
            Allowed(max_bytes=max_bytes, text=f"at most {max_bytes} bytes"),
            kind="too_large",
        )
    parts = _members(data, _SECTIONS, "file")
    _check_format({name: _decode(parts[name], Any, name) for name in ("format", "version") if name in parts})
    for name, raw in parts.items():
        limit = SECTION_BYTES.get(name, SECTION_BYTES["default"])
        if len(raw) > limit:
            raise RunError(
                name,
                f"the section has {len(raw)} bytes",
                Allowed(max_bytes=limit, text=f"at most {limit} bytes"),
                kind="too_large",
            )
    head: dict[str, Any] = {}
    for name in sorted(set(parts) - {"samples"}, key=lambda n: n == "lanes"):  # lanes last: bounded by the others
        check_keys(name, parts[name], key_bound(name, head))
        head[name] = _decode(parts[name], Any, name)
    _check_depth(head)
    record = _validate_head(migrate(head))
    if "samples" not in parts:
        raise RunError("samples", "Field required")
    return record.model_copy(update={"samples": _load_samples(parts["samples"], record)})


# --- bounding the parse: no dict of a hostile file's keys is ever built, no section decoded past its keys ---------


def sample_columns(n_lanes: int) -> list[str]:
    """The sample columns of a run of ``n_lanes`` lanes: ``t`` and ``L{j}.{signal}``."""
    return ["t", *(f"L{j}.{name}" for j in range(n_lanes) for name in SIGNAL_NAMES)]


def _struct(name: str, keys: list[str]) -> type:
    """A msgspec Struct of raw members named ``keys``, refusing any other key as soon as it is read."""
    fields = [(f"f{i}", msgspec.Raw, msgspec.Raw()) for i in range(len(keys))]
    rename = {f"f{i}": key for i, key in enumerate(keys)}
    return msgspec.defstruct(name, fields, rename=rename, forbid_unknown_fields=True)


_SECTIONS = _struct("RunSections", list(RunRecord.model_fields))


@cache
def _columns_struct(n_lanes: int) -> type:
    return _struct(f"Samples{n_lanes}", sample_columns(n_lanes))


def _members(raw: Any, struct: type, field: str) -> dict[str, msgspec.Raw]:
    """The members of a JSON object as raw JSON, by key; its first unknown key is refused before the next is read.

    A ``dict`` of raw members would hold every key of a hostile file (1.5 M tiny keys: seconds with the GIL held
    and gigabytes at 256 MiB); the Struct stops at the first key it does not know.
    """
    try:
        obj = msgspec.json.decode(raw, type=struct)
    except msgspec.ValidationError as exc:  # a DecodeError too, so caught first
        unknown = re.search(r"unknown field `(.*)`", str(exc))
        if unknown is None:
            return _decode(raw, dict[str, msgspec.Raw], field)  # not an object: the usual message
        if field == "file":
            raise RunError(unknown.group(1), "unknown field", ", ".join(RunRecord.model_fields)) from None
        raise RunError(
            f"{field}.{unknown.group(1)}", "not a signal column of this configuration", "t and L{j}.{signal}"
        ) from None
    except (msgspec.DecodeError, RecursionError):
        return _decode(raw, struct, field)  # malformed or too deep: raises its RunError
    pairs = zip(struct.__struct_fields__, struct.__struct_encode_fields__, strict=True)
    return {key: v for f, key in pairs if len(v := getattr(obj, f))}


MAX_SECTION_KEYS = {  # colons a section may hold before it is decoded (each key has one; strings may add some)
    "software": 64,
    "config": 10_000,
    "events": 12 * MAX_EVENTS,
    "disturbances": 40 * MAX_DISTURBANCES,
    "default": 64,
}
LANE_KEYS, PLAN_KEYS = 1_000, 12  # a lane record's keys besides its plans (rule bases, metrics, margin); one plan's


def key_bound(name: str, head: dict[str, Any]) -> int:
    """The most colons section ``name`` may hold; ``lanes`` is bounded by the lanes and events already decoded.

    Parameters
    ----------
    name : str
        The section.
    head : dict
        The sections decoded so far (``config`` and ``events`` before ``lanes``).

    Returns
    -------
    int
        Colons at most: a lane record holds at most one plan per event plus the first.
    """
    if name != "lanes":
        return MAX_SECTION_KEYS.get(name, MAX_SECTION_KEYS["default"])
    config, events = head.get("config"), head.get("events")
    n_lanes = min(MAX_LANES, len(config.get("lanes") or [])) if isinstance(config, dict) else MAX_LANES
    n_events = min(MAX_EVENTS, len(events)) if isinstance(events, list) else MAX_EVENTS
    return max(1, n_lanes) * (LANE_KEYS + PLAN_KEYS * (n_events + 1))


def check_keys(name: str, raw: Any, bound: int) -> None:
    """Refuse a section with more colons than ``bound`` (a scan of its bytes, no decoding).

    Parameters
    ----------
    name : str
        The section (the error's field).
    raw : msgspec.Raw
        Its JSON text.
    bound : int
        Colons at most (:func:`key_bound`).

    Raises
    ------
    RunError
        ``too_large``, naming the section, with the bound.
    """
    n = bytes(raw).count(b":")
    if n > bound:
        raise RunError(
            name,
            f"the section holds {n} keys (or colons), more than a run of this configuration and events can",
            Allowed(max=bound, text=f"at most {bound} keys"),
            kind="too_large",
        )


def _decode(raw: Any, kind: Any, field: str) -> Any:
    """Decode JSON with msgspec, turning its errors into :class:`RunError` for ``field``."""
    try:
        return msgspec.json.decode(raw, type=kind)
    except RecursionError:
        raise RunError(field, "JSON nested too deep to parse", Allowed(max_depth=MAX_DEPTH)) from None
    except msgspec.ValidationError as exc:
        text = str(exc)
        if "out of range" in text:
            raise RunError(field, f"non-finite number ({text})", "finite numbers only", kind="not_finite") from None
        if field == "file":
            raise RunError("file", "the top level must be a JSON object") from None
        where = text.rsplit("- at `$", 1)
        sub = field + (where[1].rstrip("`").replace("']", "").replace("['", ".") if len(where) == 2 else "")
        raise RunError(sub, where[0].strip(" -")) from None
    except msgspec.DecodeError as exc:
        text = str(exc)
        if "invalid character" in text and _has_constant(raw):
            message = "non-finite number (NaN or Infinity) in the JSON"
            raise RunError(field, message, "finite numbers only", kind="not_finite") from None
        raise RunError(field, f"not valid JSON: {text}", kind="invalid_json") from None


def _has_constant(raw: Any) -> bool:
    """Whether JSON text holds a NaN or Infinity token (msgspec reports them as invalid characters)."""
    data = raw if isinstance(raw, bytes | bytearray) else bytes(raw)
    return b"NaN" in data or b"Infinity" in data


def _check_depth(doc: dict[str, Any]) -> None:
    """Refuse a section nested deeper than :data:`MAX_DEPTH` (checked without recursion, containers only)."""
    for section, top in doc.items():
        stack = [(top, 1)]
        while stack:
            value, depth = stack.pop()
            if not isinstance(value, dict | list):
                continue
            if depth > MAX_DEPTH:
                raise RunError(section, f"nested more than {MAX_DEPTH} levels deep", Allowed(max_depth=MAX_DEPTH))
            children = value.values() if isinstance(value, dict) else value
            stack.extend((v, depth + 1) for v in children if isinstance(v, dict | list))


def _check_format(doc: dict[str, Any]) -> None:
    """The format name and version this tool reads."""
    if doc.get("format") != FORMAT:
        raise RunError("format", f"got {doc.get('format')!r}", f"'{FORMAT}'", kind="unsupported_version")
    versions = [*MIGRATIONS, VERSION]
    if type(doc.get("version")) is not int or doc["version"] not in versions:
        raise RunError(
            "version",
            f"got {doc.get('version')!r}: this tool reads versions {', '.join(map(str, versions))}",
            Allowed(versions=versions),
            kind="unsupported_version",
        )


def _validate_head(doc: dict[str, Any]) -> RunRecord:
    """Validate a parsed run document but its samples (decoded apart, see :func:`load_run`)."""
    try:
        record = RunRecord.model_validate({**doc, "samples": {}})
    except ValidationError as exc:
        err = exc.errors()[0]
        where = field_path(err["loc"]) or "file"
        kind = "not_finite" if err["type"] == "finite_number" else "invalid_run"
        raise RunError(where, err["msg"], kind=kind) from None
    _check_structure(record)
    _check_disturbances(record)
    return record


def _check_structure(record: RunRecord) -> None:
    """Lanes match the configuration; events are ordered live changes of it, within the recorded steps."""
    n_lanes = len(record.config.lanes)
    if len(record.lanes) != n_lanes:
        raise RunError("lanes", f"{len(record.lanes)} lane records for {n_lanes} configured lanes", str(n_lanes))
    total = round(record.config.scenario.horizon / record.config.scenario.dt)
    if record.steps > total:
        raise RunError("steps", f"{record.steps} steps exceed the horizon's {total} steps", Allowed.interval(0, total))
    previous = 0
    for i, event in enumerate(record.events):
        if not previous <= event.step <= record.steps:
            raise RunError(
                f"events[{i}].step", f"step {event.step} is out of order", f"{previous} to {record.steps}, in order"
            )
        previous = event.step
        if event.scope != "scenario" and not (_LANE_INDEX.match(event.scope) and int(event.scope) < n_lanes):
            allowed = f"'scenario' or a lane index 0 to {n_lanes - 1}"
            raise RunError(f"events[{i}].scope", f"no lane {event.scope!r}", allowed)
        if event.kind == RESTART:
            if event.scope == "scenario" or (event.path, event.old, event.new) != ("", None, None):
                raise RunError(f"events[{i}]", "a restart names a lane and nothing else", "path '', old and new null")
            continue
        kind = "scenario" if event.scope == "scenario" else "lane"
        try:
            live = is_live(kind, event.path)
        except ConfigError:
            message = f"{event.path!r} is not a {kind} parameter"
            raise RunError(f"events[{i}].path", message, "the live paths of the config schema") from None
        if not live:
            raise RunError(
                f"events[{i}].path",
                f"{event.path!r} resets the session, so it cannot be an event of a run",
                "the live paths of the config schema",
            )


def _check_disturbances(record: RunRecord) -> None:
    """Disturbances are in step order, within the recorded steps, aimed at lanes of the configuration."""
    n_lanes, previous = len(record.config.lanes), 0
    for i, d in enumerate(record.disturbances):
        if not previous <= d.step <= record.steps:
            raise RunError(
                f"disturbances[{i}].step", f"step {d.step} is out of order", f"{previous} to {record.steps}, in order"
            )
        previous = d.step
        if any(j >= n_lanes for j in d.lanes) or len(set(d.lanes)) != len(d.lanes):
            raise RunError(f"disturbances[{i}].lanes", f"lanes {d.lanes}", f"lanes 0 to {n_lanes - 1}, each once")


def _load_samples(raw: msgspec.Raw, record: RunRecord) -> dict[str, np.ndarray]:
    """Decode the samples one column at a time into float64 arrays (known columns, equal lengths)."""
    known = sample_columns(len(record.config.lanes))
    columns = _members(raw, _columns_struct(len(record.config.lanes)), "samples")
    out: dict[str, np.ndarray] = {}
    for name in [k for k in known if k in columns]:
        values = np.array(_decode(columns.pop(name), list[float], f"samples.{name}"), dtype=np.float64)
        if len(values) > EXPORT_MAX_ROWS:
            raise RunError(f"samples.{name}", f"{len(values)} rows", Allowed(max=EXPORT_MAX_ROWS))
        if out and len(values) != len(next(iter(out.values()))):
            raise RunError(f"samples.{name}", f"{len(values)} rows, unlike the columns before it", "equal lengths")
        out[name] = values
    return out


def replay_cost(record: RunRecord) -> int:
    """What a replay costs: steps × lanes (lane-steps)."""
    return record.steps * len(record.config.lanes)


def replay_memory(record: RunRecord) -> int:
    """Bytes of sample buffer a replay fills: rows kept (at most ``sample_cap``) × columns × 8.

    Parameters
    ----------
    record : RunRecord
        A validated record.

    Returns
    -------
    int
        Bytes.
    """
    sc = record.config.scenario
    decim = max(1, round(1.0 / (sc.dt * sc.record_rate)))  # as Simulation records
    rows = min(sc.sample_cap + sc.sample_cap % 2, record.steps // decim + 1)
    return rows * (1 + len(record.config.lanes) * (N_COL - 1)) * 8


def replay(
    record: RunRecord,
    budget: int | None = None,
    cancel: threading.Event | None = None,
    max_memory: int | None = None,
) -> ReplayResult:
    """Re-simulate a record from its configuration and events, and compare every recorded section.

    Parameters
    ----------
    record : RunRecord
        A validated record (:func:`load_run`).
    budget : int, optional
        Most lane-steps (steps × lanes) to spend; a costlier record is refused before any step.
    cancel : threading.Event, optional
        Checked between chunks of :data:`REPLAY_CHUNK` steps; once set the replay stops.
    max_memory : int, optional
        Most bytes of sample buffer (:func:`replay_memory`); a larger record is refused before any step.

    Returns
    -------
    ReplayResult
        Per-section comparison and the verdict.

    Raises
    ------
    RunError
        Over budget or memory (kind ``limit``), or an event whose value the configuration refuses.
    ReplayCancelled
        ``cancel`` was set.
    """
    sc, cost, memory = record.config.scenario, replay_cost(record), replay_memory(record)
    if max_memory is not None and memory > max_memory:
        raise RunError(
            "config.scenario.sample_cap",
            f"replaying this run fills {memory} bytes of samples ({sc.sample_cap} rows at most, "
            f"{sc.record_rate:g} Hz, {len(record.config.lanes)} lanes)",
            Allowed(max_bytes=max_memory, text=f"at most {max_memory} bytes on this server"),
            kind="limit",
        )
    if budget is not None and cost > budget:
        raise RunError(
            "steps",
            f"replaying this run costs {cost} lane-steps ({record.steps} steps × {len(record.config.lanes)} lanes)",
            Allowed(max=budget, text=f"at most {budget} lane-steps on this server"),
            kind="limit",
        )
    sim = Simulation(record.config)
    for d in record.disturbances:
        if not d.scheduled:  # the configuration's schedule queues the others itself
            sim.schedule(d.step, d.disturbance, d.lanes)
    for i, event in enumerate(record.events):
        _advance_to(sim, event.step, cancel)
        try:
            sim.apply_event(event)
        except ConfigError as exc:
            raise RunError(f"events[{i}].new", f"{event.path}: {exc.message}", exc.allowed) from None
    _advance_to(sim, record.steps, cancel)
    differences, only = compare(record, sim), unchecked(record, sim)
    matches = not any(differences.values())
    return ReplayResult(
        matches,
        sim.digest(),
        record.digest,
        verdict(record, differences, only),
        {name: diff is None for name, diff in differences.items()},
        sim,
        only,
    )


def _advance_to(sim: Simulation, step: int, cancel: threading.Event | None) -> None:
    while sim.step_index < step and not sim.finished:
        if cancel is not None and cancel.is_set():
            raise ReplayCancelled(f"replay cancelled at step {sim.step_index} of {step}")
        sim.advance(min(REPLAY_CHUNK, step - sim.step_index))


def _plain_json(value: Any) -> Any:
    """What ``value`` becomes in a file (a JSON round trip: floats keep every bit, tuples become lists)."""
    return json.loads(json.dumps(value, allow_nan=False))


def _first_difference(name: str, got: Any, want: Any) -> str | None:
    """Where two JSON values first differ, as ``name.key[i]: file X, re-simulation Y`` (None if equal)."""
    stack = [(name, got, want)]
    while stack:
        where, a, b = stack.pop()
        if isinstance(a, dict) and isinstance(b, dict):
            if a.keys() != b.keys():
                return f"{where}: keys {sorted(a)} in the file, {sorted(b)} in the re-simulation"
            stack.extend((f"{where}.{k}", a[k], b[k]) for k in reversed(list(a)))
        elif isinstance(a, list) and isinstance(b, list):
            if len(a) != len(b):
                return f"{where}: {len(a)} entries in the file, {len(b)} in the re-simulation"
            stack.extend((f"{where}[{i}]", x, y) for i, x, y in reversed(list(zip(range(len(a)), a, b, strict=True))))
        elif a != b or isinstance(a, bool) != isinstance(b, bool):
            return f"{where}: file {a!r}, re-simulation {b!r}"
    return None


def _samples_difference(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> str | None:
    """The first sample that differs in a column both sides have, compared exactly (the file holds every bit)."""
    for name in [k for k in want if k in got]:
        expected = want[name]
        if len(got[name]) != len(expected):
            return f"{name}: {len(got[name])} rows in the file, {len(expected)} in the re-simulation"
        bad = np.flatnonzero(got[name] != expected)
        if len(bad):
            i = int(bad[0])
            a, b = float(got[name][i]), float(expected[i])
            first = f"{name} at row {i}: file {a!r}, re-simulation {b!r} ({len(bad)} rows differ"
            return f"{first}; {_largest_relative(got, want)})"
    return None


def _largest_relative(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> str:
    """The largest relative difference of any sample, |a − b| / max(|a|, |b|), and where: rounding or not."""
    worst, where = 0.0, ""
    for name, b in want.items():
        a = got.get(name)
        if a is None or len(a) != len(b):
            continue
        scale = np.maximum(np.abs(a), np.abs(b))
        rel = np.abs(a - b) / np.where(scale > 0, scale, 1.0)
        if len(rel) and (r := float(rel.max())) > worst:
            worst, where = r, f" ({name} at row {int(rel.argmax())})"
    return f"largest relative difference of any sample {worst:.2g}{where}"


def unchecked(record: RunRecord, sim: Simulation) -> dict[str, list[str]]:
    """What only one side defines, so replay cannot compare it.

    ``not recorded``: metrics and sample columns of this version that the file does not hold; ``no longer
    computed``: metrics of the file that this version does not compute.
    """
    ours = {k for j in range(len(sim.lanes)) for k in sim.metrics(j)} - set(TIMING_METRICS)
    theirs = {k for lane in record.lanes for k in lane.metrics} - set(TIMING_METRICS)
    columns = [k for k in _thinned_samples(sim) if k not in record.samples]
    out = {"not recorded": sorted(ours - theirs) + columns, "no longer computed": sorted(theirs - ours)}
    return {kind: names for kind, names in out.items() if names}


def compare(record: RunRecord, sim: Simulation) -> dict[str, str | None]:
    """Compare every recorded section with a re-simulation: section → None if equal, else the first difference.

    Sections: ``digest``, ``samples`` (exactly, as thinned for export, in the columns both sides have),
    ``metrics`` (those both sides define, but the machine's ``time_per_step_us``; see :func:`unchecked`),
    ``rule bases``, ``plans``, ``lane status`` (name, controller, status, reason) and ``events`` (step, scope,
    path, old and new value).
    """
    export = _plain_json(
        {
            "lanes": [_lane_record(sim, j) for j in range(len(sim.lanes))],
            "events": [e.to_dict() for e in sim.events],
            "disturbances": [d.to_dict() for d in sim.disturbances],
        }
    )
    lanes = [lane.model_dump() for lane in record.lanes]

    def per_lane(keys: tuple[str, ...]) -> str | None:
        for j, (got, want) in enumerate(zip(lanes, export["lanes"], strict=True)):
            diff = _first_difference(f"lane {j}", {k: got[k] for k in keys}, {k: want[k] for k in keys})
            if diff:
                return diff
        return None

    for got, want in zip(lanes, export["lanes"], strict=True):
        both = [k for k in got["metrics"] if k in want["metrics"] and k not in TIMING_METRICS]
        got["metrics"], want["metrics"] = {k: got["metrics"][k] for k in both}, {k: want["metrics"][k] for k in both}
    digest = sim.digest()
    return {
        "digest": None if digest == record.digest else f"file {record.digest[:16]}…, re-simulation {digest[:16]}…",
        "samples": _samples_difference(record.samples, _thinned_samples(sim)),
        "metrics": per_lane(("metrics",)),
        "rule bases": per_lane(("rule_bases",)),
        "plans": per_lane(("plans",)),
        "lane status": per_lane(("name", "controller", "status", "reason")),
        "events": _first_difference("events", [e.to_dict() for e in record.events], export["events"]),
        "disturbances": _first_difference(
            "disturbances", [d.model_dump() for d in record.disturbances], export["disturbances"]
        ),
    }


def _listing(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def verdict(
    record: RunRecord, differences: dict[str, str | None], unchecked: dict[str, list[str]] | None = None
) -> str:
    """The replay verdict: what was compared and matches, the first difference and its likely cause.

    What only one side defines (:func:`unchecked`) is named after the sections.
    """
    same = [name for name, diff in differences.items() if diff is None]
    differ = [name for name, diff in differences.items() if diff is not None]
    note = " (metrics without the machine's time per step)"
    aside = "".join(f"; {kind}: {', '.join(names)}" for kind, names in (unchecked or {}).items())
    if not differ:
        return f"reproduces: {_listing(same)} all match the re-simulation{note}{aside}"
    details = "; ".join(f"{name}: {differences[name]}" for name in differ)
    text = f"does not reproduce: {_listing(differ)} differ from the re-simulation ({details})"
    if same:
        text += f"; {_listing(same)} match{note if 'metrics' in same else ''}"
    return f"{text}{aside}. Likely cause: {_likely_cause(record, differences['digest'] is None)}"


def _software_changes(record: RunRecord) -> list[str]:
    """The software (versions, platform, CPU class) that differs from the file's, e.g. ``numba 0.1 → 0.68.1``."""
    here, there = software_versions(), record.software
    return [f"{k} {there.get(k, 'not recorded')} → {v}" for k, v in here.items() if there.get(k) != v]


def _likely_cause(record: RunRecord, digest_matches: bool) -> str:
    """Why a replay differs: edited inputs, other software, or (same inputs and software) edited results."""
    if inputs_digest(record.config, record.events, record.steps, record.disturbances) != record.inputs_digest:
        return "the configuration, events or disturbances were edited after export"
    changed = _software_changes(record)
    if changed:
        return "recorded with other software versions, platform or CPU class (" + "; ".join(changed) + ")"
    if digest_matches:
        return "the same inputs give the recorded digest, so the differing sections were edited after export"
    return "same inputs, versions and CPU class, yet the re-simulation differs: the digest was edited after export"
