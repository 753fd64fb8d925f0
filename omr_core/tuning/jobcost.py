"""What a tuning job costs, from its base and every axis, search range or draw, before any point runs.

The model of :mod:`omr_core.cost`, applied to the job's worst point: each of the scenario's ``horizon``,
``dt``, ``record_rate`` and ``sample_cap`` takes its worst value over what the job may give it (a sweep
axis's values, a study range's bound, a robustness draw's drawn samples, otherwise the base's value):
the longest horizon, the smallest step, the highest rate and the largest cap. A job then costs

- **lane-steps**: points × lanes per point × the worst point's steps (a sweep point or a study trial is one
  lane; a robustness sample runs every compared lane);
- **memory**: the points in flight (``min(workers, points)``) × the worst point's recorded bytes.

Both are bounds: no point of the job can cost more.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..config import RunConfig
from ..cost import Budget, Cost, Scale, check_scale
from ..errors import Allowed, ConfigError
from .robust import draw_samples
from .specs import RobustSpec, Spec, StudySpec, SweepSpec

_WORST = {"horizon": max, "dt": min, "record_rate": max, "sample_cap": max}  # the dearer direction of each


@dataclass(frozen=True)
class JobCost:
    """A job's points, the scale and cost of its worst point, its lane-steps and its memory in flight."""

    points: int
    point: Scale
    point_cost: Cost
    lane_steps: int
    peak_bytes: int


def points_of(spec: Spec) -> int:
    """Sweep grid points, study trials or robustness samples."""
    if isinstance(spec, SweepSpec):
        n = 1
        for a in spec.axes:
            n *= a.steps
        return n
    return spec.n_trials if isinstance(spec, StudySpec) else spec.samples


def _values(base: RunConfig, spec: Spec) -> dict[str, list[float]]:
    """Every value the job may give each scenario parameter it varies, keyed by scenario path."""
    out: dict[str, list[float]] = {}
    if isinstance(spec, SweepSpec):
        for axis in spec.axes:
            out[axis.name] = [float(v) for v in axis.values()]
    elif isinstance(spec, StudySpec):
        for r in spec.params:
            out[r.name] = [r.low, r.high]
    else:
        samples = draw_samples(base, spec)
        for d in spec.draws:
            out[d.name] = [s[d.name] for s in samples]
    return {name.removeprefix("scenario."): v for name, v in out.items() if name.startswith("scenario.")}


def worst_scale(base: RunConfig, spec: Spec) -> Scale:
    """The scale of the job's dearest possible point (module docstring)."""
    lanes = len(spec.lane_config(base).lanes) if isinstance(spec, RobustSpec) else 1
    scale = Scale.of(base, lanes)
    for path, values in _values(base, spec).items():
        if path in _WORST:
            worst = _WORST[path]([getattr(scale, path), *values])
            scale = replace(scale, **{path: int(round(worst)) if path == "sample_cap" else float(worst)})
    return scale


def check_job(base: RunConfig, spec: Spec, budget: Budget, workers: int, in_flight_bytes: int = 0) -> JobCost:
    """The cost of a job; refuse it above the budget, before any work.

    Parameters
    ----------
    base : RunConfig
        The base configuration.
    spec : SweepSpec, StudySpec or RobustSpec
        The job.
    budget : Budget
        The limits: a point as a session (:func:`omr_core.cost.check_scale`), ``job_steps`` lane-steps per job,
        ``job_bytes`` for the points in flight of every running job together.
    workers : int
        Points the job runs at once.
    in_flight_bytes : int, optional
        Memory of the points in flight of the jobs already running.

    Returns
    -------
    JobCost
        Points, worst point, lane-steps and memory in flight.

    Raises
    ------
    ConfigError
        Code ``limit``: a point above a session's budget (field ``spec.scenario.<name>``), too many lane-steps or
        too much memory (field ``spec``), with what is allowed.
    """
    points = points_of(spec)
    scale = worst_scale(base, spec)
    point = check_scale(scale, budget, "spec.scenario.", "one point of a job")
    steps = points * point.lane_steps
    if steps > budget.job_steps:
        raise ConfigError(
            "spec",
            f"the job would simulate up to {steps:.3g} lane-steps ({points} points × {scale.lanes} lane(s) × "
            f"{point.steps} steps at horizon {scale.horizon:g} s, dt {scale.dt:g} s); this server allows "
            f"{budget.job_steps:.3g} per job (fewer points or a shorter horizon)",
            Allowed(max_steps=int(budget.job_steps)),
            "limit",
        )
    peak = min(workers, points) * point.recorded_bytes
    room = budget.job_bytes - in_flight_bytes
    if peak > room:
        raise ConfigError(
            "spec",
            f"the job's {min(workers, points)} point(s) in flight would record {peak / 2**20:.4g} MiB; "
            f"{room / 2**20:.4g} MiB of the {budget.job_bytes / 2**20:.4g} MiB for tuning jobs is free"
            + (" (other jobs are running)" if in_flight_bytes else ""),
            Allowed(max_bytes=max(0, room)),
            "limit",
        )
    return JobCost(points, scale, point, steps, peak)
