"""Result files of sweeps, studies and robustness runs: JSON (format ``omr-tune``) plus CSV, and re-running.

A file holds the software versions, the base configuration, the specification (the grid, the study or the
draws), one row per point (its parameters, lane, status, reason and metrics; a study's row also its trial
number and objective values) and a summary. Every row re-runs alone: :func:`rerun_row` rebuilds the
point's configuration from the base and the row's parameters and simulates it again, giving the same metrics
on the same machine and versions. No NaN or Infinity is written: a metric with no value is ``null``.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..config import ConfigError, RunConfig
from ..errors import Allowed, field_path
from ..runs import software_versions
from .evaluate import Outcome, Status, evaluate
from .space import check_bounds
from .specs import NOISE_FACTOR, NOISE_SEED, RobustSpec, StudySpec, SweepSpec

FORMAT = "omr-tune"
VERSION = 1
MAX_BYTES = 64 * 1024 * 1024  # a result file read at most (10,000 rows of 32 metrics are ~10 MB)


class Row(BaseModel):
    """One point: its parameters and what one lane gave there."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    index: int = Field(ge=0, description="Point index (grid order, trial order or sample order).")
    params: dict[str, float] = Field(description="Parameter values of the point, keyed 'scope.path'.")
    lane: str = Field(description="Lane name.")
    status: Status
    reason: str = ""
    metrics: dict[str, float | None]
    trial: int | None = Field(None, description="Optuna trial number (studies).")
    values: list[float] | None = Field(None, description="Objective values (studies; None when failed).")


def rows_of(index: int, params: dict[str, float], outcomes: list[Outcome]) -> list[Row]:
    """One row per lane outcome of a point.

    Parameters
    ----------
    index : int
        Point index.
    params : dict
        The point's parameters.
    outcomes : list of Outcome
        What :func:`~omr_core.tuning.evaluate.evaluate` gave.

    Returns
    -------
    list of Row
        In lane order.
    """
    return [Row(index=index, params=params, **o.model_dump()) for o in outcomes]


class TuneResult(BaseModel):
    """A result file, format ``omr-tune`` version 1."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    format: Literal["omr-tune"] = FORMAT
    version: Literal[1] = VERSION
    software: dict[str, str] = Field(default_factory=software_versions)
    base: RunConfig
    spec: Annotated[SweepSpec | StudySpec | RobustSpec, Field(discriminator="kind")]
    status: Literal["complete", "cancelled"] = "complete"
    rows: list[Row]
    summary: dict[str, Any] = Field(default_factory=dict)

    def metric_names(self) -> list[str]:
        """Metric columns, in the order of the first row (or of the specification)."""
        return list(self.rows[0].metrics) if self.rows else list(self.spec.metrics)

    def param_names(self) -> list[str]:
        """Parameter columns, in the order of the first row."""
        return list(self.rows[0].params) if self.rows else []


def dumps(result: TuneResult) -> str:
    """The result as JSON text (no NaN or Infinity)."""
    return json.dumps(result.model_dump(mode="json"), allow_nan=False, indent=1)


def to_csv(result: TuneResult) -> str:
    """One CSV line per row: index, trial, lane, status, parameters, metrics, objective values, reason.

    Parameters
    ----------
    result : TuneResult
        The result.

    Returns
    -------
    str
        CSV text; a metric with no value (diverged, invalid) is an empty cell.
    """
    params, metrics = result.param_names(), result.metric_names()
    n_values = max((len(r.values or []) for r in result.rows), default=0)
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    values = [f"value{k}" for k in range(n_values)]
    out.writerow(["index", "trial", "lane", "status", *params, *metrics, *values, "reason"])
    for r in result.rows:
        vals = (r.values or []) + [None] * (n_values - len(r.values or []))
        cells = [r.index, r.trial, r.lane, r.status, *(r.params.get(p) for p in params)]
        cells += [r.metrics.get(m) for m in metrics] + vals + [r.reason]
        out.writerow(["" if c is None else repr(c) if isinstance(c, float) else c for c in cells])
    return buf.getvalue()


def _atomic_write(path: Path, text: str) -> None:
    """Write a file so that a reader never sees half of it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


def save(result: TuneResult, path: str | Path) -> tuple[Path, Path]:
    """Write ``<path>`` (JSON) and the CSV beside it (same name, ``.csv``), atomically.

    Parameters
    ----------
    result : TuneResult
        The result.
    path : str or Path
        The JSON file; its ``.csv`` sibling receives :func:`to_csv`.

    Returns
    -------
    (Path, Path)
        The JSON and CSV paths.
    """
    json_path = Path(path)
    csv_path = json_path.with_suffix(".csv")
    _atomic_write(json_path, dumps(result))
    _atomic_write(csv_path, to_csv(result))
    return json_path, csv_path


def load(text: str | bytes, max_bytes: int = MAX_BYTES) -> TuneResult:
    """Parse and validate a result file.

    Parameters
    ----------
    text : str or bytes
        The JSON text.
    max_bytes : int, optional
        Refuse larger input before parsing.

    Returns
    -------
    TuneResult
        The validated result.

    Raises
    ------
    ConfigError
        Too large, not JSON, another format, or a field that fails validation (named).
    """
    if len(text) > max_bytes:
        raise ConfigError("file", f"{len(text)} bytes is more than a result file may hold", f"≤ {max_bytes} bytes")
    try:
        result = TuneResult.model_validate_json(text)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = field_path(err["loc"]) or "file"
        raise ConfigError(where, err["msg"], f"an {FORMAT} version {VERSION} file") from None
    check_rows(result)
    return result


def check_rows(result: TuneResult) -> None:
    """Refuse a result whose rows its own job could not have written: checked against the parameter table and the base.

    The job's lane(s) must exist in the base; every row names only the job's parameters (a sweep's axes, a
    study's ranges, a robustness run's draws and noise), each within its schema bounds (a study's within its
    range), and a lane the point simulates. A row's values together may still be refused by a cross-field
    rule; opening or re-running that row says so.

    Parameters
    ----------
    result : TuneResult
        A parsed result.

    Raises
    ------
    ConfigError
        Naming ``spec.<field>`` or ``rows.<i>.params.<name>`` / ``rows.<i>.lane``, with what is allowed.
    """
    spec, base = result.spec, result.base
    try:
        lanes = [lane.name for lane in spec.point_config(base, {}).lanes]
    except ConfigError as exc:
        raise ConfigError(f"spec.{exc.field}", exc.message, exc.allowed, exc.code) from None
    bounds = _job_bounds(spec)
    for i, row in enumerate(result.rows):
        for name, value in row.params.items():
            where = f"rows[{i}].params.{name}"
            if name not in bounds:
                raise ConfigError(where, "not a parameter of this job", Allowed(choices=sorted(bounds)))
            lo, hi = bounds[name]
            if lo is None or hi is None:
                try:
                    check_bounds(name, value, value, "linear")
                except ConfigError as exc:
                    raise ConfigError(where, exc.message, exc.allowed, "out_of_range") from None
            elif not lo <= value <= hi:
                raise ConfigError(
                    where, f"{value:g} is outside the job's range", Allowed.interval(lo, hi), "out_of_range"
                )
        if row.lane not in lanes:
            raise ConfigError(f"rows[{i}].lane", f"no lane {row.lane!r} in this job", Allowed(choices=lanes))


def _job_bounds(spec: SweepSpec | StudySpec | RobustSpec) -> dict[str, tuple[float | None, float | None]]:
    """The parameters a job's rows may hold: ``(low, high)`` of a study range or the noise, else ``(None, None)``."""
    if isinstance(spec, SweepSpec):
        return {a.name: (None, None) for a in spec.axes}
    if isinstance(spec, StudySpec):
        return {r.name: (r.low, r.high) for r in spec.params}
    out: dict[str, tuple[float | None, float | None]] = {d.name: (None, None) for d in spec.draws}
    if spec.noise is not None:
        out[NOISE_FACTOR] = (spec.noise.low, spec.noise.high)
        out[NOISE_SEED] = (0.0, 2.0**32 - 1)
    return out


def rerun_row(result: TuneResult, row: int) -> Row:
    """Simulate one row of a result again from the base configuration and the row's parameters.

    Parameters
    ----------
    result : TuneResult
        The result.
    row : int
        Position in ``result.rows``.

    Returns
    -------
    Row
        The fresh row (same index, trial and objective values); equal to the stored one on the same
        machine and versions.

    Raises
    ------
    ConfigError
        No such row, or the lane is no longer in the point's configuration.
    """
    if not 0 <= row < len(result.rows):
        raise ConfigError("row", f"no row {row} in a result of {len(result.rows)} rows", f"0..{len(result.rows) - 1}")
    old = result.rows[row]
    try:
        cfg = result.spec.point_config(result.base, old.params)
    except ConfigError as exc:
        return old.model_copy(update={"status": "invalid", "reason": str(exc)})
    outcomes = {o.lane: o for o in evaluate(cfg, result.spec.window, list(old.metrics))}
    if old.lane not in outcomes:
        raise ConfigError("lane", f"lane {old.lane!r} is not in the point's configuration", ", ".join(outcomes))
    return old.model_copy(update=outcomes[old.lane].model_dump(exclude={"lane"}))
