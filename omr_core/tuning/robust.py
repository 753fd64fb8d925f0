"""Robustness: Monte Carlo over the scenario (uncertainty scale, mass, inertia, friction, start pose, ...).

All samples are drawn up front from one ``numpy.random.Generator`` (PCG64) seeded by the specification, in
the order of the draws, so a seed gives the same samples however the points are run. A drawn value outside
the parameter's schema bounds is clipped to them (a mass cannot be negative). Each sample runs the compared
lanes in lockstep on the same drawn scenario, so SMC and SOFNN-SMC meet the same plant. The summary gives,
per lane and metric, the quantiles over the samples that did not diverge, and the share that diverged.

Sensor noise (``spec.noise``) is drawn last, per sample: a factor on its σ and its own seed (``noise.factor``,
``noise.seed`` in the sample's parameters), so a seed gives the same noise; the sample's configuration then holds
it as a disturbance at t = 0 on every lane (omr_core.disturbances): the controllers see noisy pose and wheel
speeds, the metrics the true ones.
"""

from __future__ import annotations

import threading

import numpy as np

from ..config import RunConfig, get_value
from .results import Row, TuneResult
from .runner import Runner
from .space import parameter
from .specs import NOISE_FACTOR, NOISE_SEED, Draw, RobustSpec
from .sweep import OnRows, run_fixed


def _clip(draw: Draw, values: np.ndarray) -> np.ndarray:
    """Clip to the schema bounds (an exclusive bound to the nearest float inside)."""
    e = parameter(draw.name)
    lo = np.nextafter(e["minimum"], np.inf) if e["exclusive_minimum"] else e["minimum"]
    hi = np.nextafter(e["maximum"], -np.inf) if e["exclusive_maximum"] else e["maximum"]
    return np.clip(values, lo, hi)


def draw_samples(base: RunConfig, spec: RobustSpec) -> list[dict[str, float]]:
    """The Monte Carlo samples: ``{name: value}`` per sample, reproducible from ``spec.seed``.

    Parameters
    ----------
    base : RunConfig
        Gives the base values of ``scale`` and ``shift`` draws.
    spec : RobustSpec
        Draws, number of samples and seed.

    Returns
    -------
    list of dict
        One parameter set per sample.
    """
    rng = np.random.default_rng(spec.seed)
    columns = {}
    for d in spec.draws:
        raw = rng.uniform(d.a, d.b, spec.samples) if d.dist == "uniform" else rng.normal(d.a, d.b, spec.samples)
        if d.mode != "value":
            at = float(get_value(base, "scenario", None, parameter(d.name)["path"]))
            raw = raw * at if d.mode == "scale" else raw + at
        columns[d.name] = _clip(d, raw)
    if spec.noise is not None:  # after the parameter draws: adding noise leaves a seed's parameter samples as they were
        columns[NOISE_FACTOR] = rng.uniform(spec.noise.low, spec.noise.high, spec.samples)
        columns[NOISE_SEED] = rng.integers(0, 2**32, spec.samples).astype(float)
    return [{name: float(col[k]) for name, col in columns.items()} for k in range(spec.samples)]


def robust_summary(rows: list[Row], spec: RobustSpec) -> dict[str, dict]:
    """Per lane: samples, share diverged and, per metric, quantiles and mean over the non-diverged samples.

    Parameters
    ----------
    rows : list of Row
        The samples' rows.
    spec : RobustSpec
        Gives the metrics and quantiles.

    Returns
    -------
    dict
        ``{lane: {"samples", "diverged", "invalid", "share_diverged", "metrics": {name: {"mean", "q": {q: v}}}}}``.
    """
    out: dict[str, dict] = {}
    for lane in dict.fromkeys(r.lane for r in rows):
        mine = [r for r in rows if r.lane == lane]
        diverged = sum(r.status == "diverged" for r in mine)
        stats = {}
        for m in spec.metrics:
            v = np.array([r.metrics[m] for r in mine if r.metrics.get(m) is not None])
            q = np.quantile(v, spec.quantiles) if v.size else [None] * len(spec.quantiles)
            stats[m] = {
                "mean": float(v.mean()) if v.size else None,
                "q": {f"{p:g}": None if x is None else float(x) for p, x in zip(spec.quantiles, q, strict=True)},
            }
        out[lane] = {
            "samples": len(mine),
            "diverged": diverged,
            "invalid": sum(r.status == "invalid" for r in mine),
            "share_diverged": diverged / len(mine),
            "metrics": stats,
        }
    return out


def run_robust(
    base: RunConfig,
    spec: RobustSpec,
    runner: Runner | None = None,
    on_rows: OnRows | None = None,
    cancel: threading.Event | None = None,
) -> TuneResult:
    """Run a Monte Carlo robustness study.

    Parameters
    ----------
    base : RunConfig
        Scenario and lanes (the gains under test).
    spec : RobustSpec
        Compared lanes, draws, samples, seed, window, metrics and quantiles.
    runner, on_rows, cancel : Runner, callable, threading.Event, optional
        As for :func:`~omr_core.tuning.sweep.run_points`: where the samples run, progress after each sample, and
        a stop (the result then holds the samples that ran, status ``cancelled``).

    Returns
    -------
    TuneResult
        One row per sample and lane (index = sample), the summary of :func:`robust_summary`.
    """
    return run_fixed(base, spec, draw_samples(base, spec), robust_summary, runner, on_rows, cancel)
