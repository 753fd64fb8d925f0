"""Sweeps: a grid over one or two parameters of one lane, every point a full simulation.

A point the configuration refuses (say Mt1 above Mt) is a row of status ``invalid`` with the reason; a point
that diverges is a row of status ``diverged`` with no metrics. Rows come back in grid order whatever order
the workers finish in.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

from ..config import ConfigError, RunConfig
from .evaluate import Outcome, invalid
from .results import Row, TuneResult, rows_of
from .runner import Runner, ThreadRunner, Work
from .space import grid
from .specs import RobustSpec, Spec, StudySpec, SweepSpec

OnRows = Callable[[int, int, list[Row]], None]  # (points done, points in all, the rows just finished)
FixedSpec = TypeVar("FixedSpec", SweepSpec, RobustSpec)  # jobs whose points are known before they run
AnySpec = TypeVar("AnySpec", SweepSpec, StudySpec, RobustSpec)  # any job


def run_points(
    base: RunConfig,
    spec: Spec,
    points: list[dict[str, float]],
    runner: Runner | None = None,
    on_rows: OnRows | None = None,
    cancel: threading.Event | None = None,
) -> list[list[Row] | None]:
    """Simulate points of a job; refused points become ``invalid`` rows without simulating.

    Parameters
    ----------
    base : RunConfig
        Base configuration.
    spec : SweepSpec, StudySpec or RobustSpec
        Gives the points' configurations, the window and the metrics.
    points : list of dict
        Parameters per point.
    runner : Runner, optional
        Where the points run; default :class:`~omr_core.tuning.runner.ThreadRunner` on every core.
    on_rows : callable, optional
        ``on_rows(done, total, rows)`` after each point (progress).
    cancel : threading.Event, optional
        Set to stop; points not started stay ``None``.

    Returns
    -------
    list
        Per point, its rows (one per lane of the point), or None when cancelled before it ran.
    """
    metrics = spec.recorded_metrics()
    lanes = spec.point_config(base, {})
    out: list[list[Row] | None] = [None] * len(points)
    configs, where = [], []
    done = 0

    def finish(i: int, outcomes: list[Outcome]) -> None:
        nonlocal done
        out[i] = rows_of(i, points[i], outcomes)
        done += 1
        if on_rows:
            on_rows(done, len(points), out[i])

    for i, params in enumerate(points):
        try:
            configs.append(spec.point_config(base, params))
            where.append(i)
        except ConfigError as exc:
            finish(i, invalid(lanes, exc, metrics))
    (runner or ThreadRunner()).run(Work(configs, spec.window, metrics), lambda k, o: finish(where[k], o), cancel)
    return out


def job_result(
    base: RunConfig,
    spec: AnySpec,
    rows: list[Row],
    complete: bool,
    summarize: Callable[[list[Row], AnySpec], dict[str, Any]],
) -> TuneResult:
    """The result of a job (a sweep, a study, a robustness study) from the rows of its points that ran.

    Parameters
    ----------
    base : RunConfig
        Base configuration.
    spec : SweepSpec, StudySpec or RobustSpec
        The job.
    rows : list of Row
        The rows, in point order.
    complete : bool
        Whether every point ran (status ``complete``, else ``cancelled``).
    summarize : callable
        ``summarize(rows, spec)``, the result's summary.

    Returns
    -------
    TuneResult
    """
    status = "complete" if complete else "cancelled"
    return TuneResult(base=base, spec=spec, rows=rows, status=status, summary=summarize(rows, spec))


def run_fixed(
    base: RunConfig,
    spec: FixedSpec,
    points: list[dict[str, float]],
    summarize: Callable[[list[Row], FixedSpec], dict[str, Any]],
    runner: Runner | None = None,
    on_rows: OnRows | None = None,
    cancel: threading.Event | None = None,
) -> TuneResult:
    """Run a job whose points are known up front (a sweep's grid, a robustness study's samples).

    Parameters
    ----------
    base, spec, points : RunConfig, SweepSpec or RobustSpec, list of dict
        As for :func:`run_points`.
    summarize : callable
        ``summarize(rows, spec)``, the result's summary.
    runner, on_rows, cancel : Runner, callable, threading.Event, optional
        As for :func:`run_points`.

    Returns
    -------
    TuneResult
        The rows of the points that ran, in point order; status ``complete`` when every point ran, else
        ``cancelled`` (:func:`job_result`).
    """
    per_point = run_points(base, spec, points, runner, on_rows, cancel)
    return job_result(base, spec, [r for rs in per_point if rs for r in rs], all(per_point), summarize)


def run_sweep(
    base: RunConfig,
    spec: SweepSpec,
    runner: Runner | None = None,
    on_rows: OnRows | None = None,
    cancel: threading.Event | None = None,
) -> TuneResult:
    """Run a sweep.

    Parameters
    ----------
    base : RunConfig
        The scenario and its lanes; ``spec.lane`` is swept.
    spec : SweepSpec
        The grid, window and metrics.
    runner, on_rows, cancel : Runner, callable, threading.Event, optional
        As for :func:`run_points`: where the points run, progress after each point, and a stop (the result then
        holds the points that ran, status ``cancelled``).

    Returns
    -------
    TuneResult
        One row per point, in grid order.
    """
    return run_fixed(base, spec, grid(spec.axes), sweep_summary, runner, on_rows, cancel)


def sweep_summary(rows: list[Row], spec: SweepSpec) -> dict[str, object]:
    """Counts by status and, per metric, the row index of the best (smallest) value among finite ones."""
    counts: dict[str, int] = {}
    for r in rows:
        counts[r.status] = counts.get(r.status, 0) + 1
    best = {}
    for m in spec.metrics:
        scored = [(r.metrics[m], r.index) for r in rows if r.metrics.get(m) is not None]
        best[m] = min(scored)[1] if scored else None
    return {"counts": counts, "best_index": best, "shape": [a.steps for a in spec.axes]}
