"""The run record (design.md §3): JSON export, CSV of the samples, validated import, and replay.

A record holds everything needed to re-simulate a run bit for bit (the initial configuration, the timed
events, the number of steps) and what it showed (decimated samples, plans, final rule bases, metrics), plus
the SHA-256 digest of the full-rate (q, ω) of every lane. Replay re-simulates and compares digests; a mismatch
is a result ("does not reproduce") with its likely cause, not an import error.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import platform
import sys
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Literal

import numba
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .config import RunConfig
from .engine import SIGNAL_NAMES, Simulation
from .margin import TERMS

FORMAT = "omr-run"
VERSION = 1
EXPORT_MAX_ROWS = 16384  # samples in a file at most; longer records are thinned uniformly (the digest is full rate)
MAX_BYTES = 256 * 1024 * 1024  # the import limit: above export_size_bound() for any valid configuration
_BYTES_PER_NUMBER = 25  # the longest float64 repr (24 characters) and its separator


class RunError(ValueError):
    """A run file that cannot be imported, with what is wrong and what is allowed."""

    def __init__(self, field: str, message: str, allowed: str | None = None) -> None:
        super().__init__(f"{field}: {message}" + (f" (allowed: {allowed})" if allowed else ""))
        self.field, self.message, self.allowed = field, message, allowed


class EventRecord(BaseModel):
    """One applied change (step index, scope, parameter path, old and new value)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    step: int = Field(ge=0)
    scope: str
    path: str
    old: Any
    new: Any


class MarginRecord(BaseModel):
    """A lane's one-step margin checks (method.md §10): times, ρ, ρ_fast, the critical term; and its summary."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    t: list[float] = Field(default_factory=list, description="check times [s]")
    rho: list[float | None] = Field(default_factory=list, description="spectral radius ρ (null: not finite)")
    rho_fast: list[float | None] = Field(default_factory=list, description="largest |λ| of the fast modes")
    term: list[Literal[TERMS]] = Field(default_factory=list, description="the critical eigenvalue's term")
    max: float | None = Field(None, description="largest ρ over the run (null: none, or not finite)")
    max_t: float | None = Field(None, description="when it was reached [s]")
    max_term: Literal[TERMS] | None = None
    first_above_1: float | None = Field(None, description="first check with ρ > 1 [s] (null: never)")


class LaneRecord(BaseModel):
    """What one lane showed: status, plans, final rule bases, metrics and its stability margin."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    name: str
    controller: str
    status: str
    reason: str
    plans: list[dict[str, Any]]
    rule_bases: list[dict[str, list[float]]]
    metrics: dict[str, Any]
    margin: MarginRecord = Field(default_factory=MarginRecord)


class RunRecord(BaseModel):
    """The run file, format ``omr-run`` version 1."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    format: Literal["omr-run"]
    version: Literal[1]
    software: dict[str, str]
    config: RunConfig
    events: list[EventRecord]
    steps: int = Field(ge=0)
    inputs_digest: str
    lanes: list[LaneRecord]
    samples: dict[str, list[float]]
    digest: str = Field(pattern="^[0-9a-f]{64}$")


@dataclass(frozen=True)
class ReplayResult:
    """The outcome of a replay: whether the digest matched and, if not, the likely cause."""

    matches: bool
    digest: str
    expected: str
    reason: str
    simulation: Simulation


def software_versions() -> dict[str, str]:
    """Versions of everything that can change the numbers."""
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
    }


def inputs_digest(config: RunConfig, events: list[dict[str, Any]], steps: int) -> str:
    """SHA-256 of what determines a run (configuration, events, steps), to tell edits from drift."""
    text = json.dumps([config.model_dump(mode="json"), events, steps], sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def export_size_bound(n_lanes: int, rule_capacity: int, n_events: int = 10_000) -> int:
    """An upper bound of an exported file's size [bytes]: samples, rules, margin checks, events and slack.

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
    rules = n_lanes * 4 * rule_capacity * 5 * _BYTES_PER_NUMBER
    margin = n_lanes * EXPORT_MAX_ROWS * 4 * _BYTES_PER_NUMBER  # t, rho, rho_fast, term (a term name < 25 bytes)
    return samples + rules + margin + 1000 * n_events + 1_000_000


def _export_samples(sim: Simulation) -> dict[str, list[float]]:
    """The retained samples, thinned uniformly to at most EXPORT_MAX_ROWS rows (the last row kept)."""
    cols = sim.samples()
    n = len(cols["t"])
    if n <= EXPORT_MAX_ROWS:
        return {k: v.tolist() for k, v in cols.items()}
    keep = np.unique(np.linspace(0, n - 1, EXPORT_MAX_ROWS).round().astype(int))
    return {k: v[keep].tolist() for k, v in cols.items()}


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
        "term": [TERMS[i] for i in m["term"][keep]],
        **sim.margin_summary(lane),
    }


def export_run(sim: Simulation) -> dict[str, Any]:
    """The run record of a simulation as a JSON-ready dict (no NaN or Infinity anywhere)."""
    events = [e.to_dict() for e in sim.events]
    lanes = [
        {
            "name": lane.config.name,
            "controller": lane.config.controller,
            "status": lane.status,
            "reason": lane.reason,
            "plans": [p.to_dict() for p in lane.plans],
            "rule_bases": sim.rule_bases(j),
            "metrics": sim.metrics(j),
            "margin": _export_margin(sim, j),
        }
        for j, lane in enumerate(sim.lanes)
    ]
    return {
        "format": FORMAT,
        "version": VERSION,
        "software": software_versions(),
        "config": sim.initial_config.model_dump(mode="json"),
        "events": events,
        "steps": sim.step_index,
        "inputs_digest": inputs_digest(sim.initial_config, events, sim.step_index),
        "lanes": lanes,
        "samples": _export_samples(sim),
        "digest": sim.digest(),
    }


def dumps(record: dict[str, Any]) -> str:
    """Serialise a record, refusing NaN and Infinity."""
    return json.dumps(record, allow_nan=False, separators=(",", ":"))


def samples_csv(sim: Simulation) -> str:
    """The decimated samples as CSV: a header of column names, one row per sample."""
    cols = sim.samples()
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols.keys())
    writer.writerows(np.column_stack(list(cols.values())).tolist())
    return buf.getvalue()


def _refuse_constant(name: str) -> float:
    raise RunError("file", f"non-finite number {name} in the JSON", "finite numbers only")


def load_run(text: str | bytes, max_bytes: int = MAX_BYTES) -> RunRecord:
    """Parse and validate a run file.

    Parameters
    ----------
    text : str or bytes
        The file's content.
    max_bytes : int
        Size limit [bytes].

    Returns
    -------
    RunRecord
        The validated record.

    Raises
    ------
    RunError
        Oversized, not JSON, non-finite numbers, wrong format or version, missing or malformed fields.
    """
    size = len(text.encode() if isinstance(text, str) else text)
    if size > max_bytes:
        raise RunError("file", f"the file has {size} bytes", f"at most {max_bytes} bytes")
    try:
        doc = json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        raise RunError("file", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    return validate_run(doc)


def validate_run(doc: Any) -> RunRecord:
    """Validate an already parsed run document (see :func:`load_run`)."""
    if not isinstance(doc, dict):
        raise RunError("file", "the top level must be a JSON object")
    if doc.get("format") != FORMAT:
        raise RunError("format", f"got {doc.get('format')!r}", f"'{FORMAT}'")
    if doc.get("version") != VERSION:
        raise RunError("version", f"got {doc.get('version')!r}: this tool reads version {VERSION}", str(VERSION))
    try:
        return RunRecord.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"]) or "file"
        raise RunError(where, err["msg"]) from None


def replay(record: RunRecord) -> ReplayResult:
    """Re-simulate a record from its configuration and events, and compare digests."""
    sim = Simulation(record.config)
    for event in record.events:
        sim.advance(event.step - sim.step_index)
        sim.set("scenario" if event.scope == "scenario" else int(event.scope), event.path, event.new)
    sim.advance(record.steps - sim.step_index)
    digest = sim.digest()
    if digest == record.digest:
        return ReplayResult(True, digest, record.digest, "reproduces bit for bit", sim)
    return ReplayResult(False, digest, record.digest, _likely_cause(record), sim)


def _likely_cause(record: RunRecord) -> str:
    """Why a replay's digest differs."""
    events = [e.model_dump() for e in record.events]
    if inputs_digest(record.config, events, record.steps) != record.inputs_digest:
        return "does not reproduce: the configuration or events were edited after export"
    here = software_versions()
    changed = [f"{k} {record.software.get(k)} → {v}" for k, v in here.items() if record.software.get(k) != v]
    if changed:
        return "does not reproduce: recorded with other versions or platform (" + "; ".join(changed) + ")"
    return "does not reproduce: same inputs and versions, so the digest or samples were edited after export"
