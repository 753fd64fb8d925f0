"""Parameter importance of a job's rows with Optuna's own evaluator (optuna-dashboard's importance view).

The finished rows of one lane become completed trials of an in-memory study (each parameter a float
distribution over the values it took, log where the job searched it on a log scale), and
:func:`optuna.importance.get_param_importances` with Optuna's PED-ANOVA evaluator scores how much each
parameter matters for reaching the best 10 % of the metric (at least two rows): fractions that sum to 1.
PED-ANOVA is Optuna's own code (fANOVA, the default, needs scikit-learn, which the project does not
install) and has no seed: the same rows give the same importances. Cost is bounded by :data:`MAX_TRIALS`.
"""

from __future__ import annotations

import math
import warnings

import optuna
from optuna.distributions import FloatDistribution
from optuna.importance import PedAnovaImportanceEvaluator, get_param_importances

from ..config import ConfigError
from .results import Row

MAX_TRIALS = 2000  # rows scored at most (the first in row order): ~2.8 s at 8 parameters, mostly add_trials
MIN_TRIALS = 10  # fewer: the best 10 % would be one trial, and PED-ANOVA compares the best with the rest


def param_importances(rows: list[Row], metric: str, lane: str | None = None, log: frozenset[str] = frozenset()) -> dict:
    """How much each parameter matters for ``metric`` (lower is better), over the finished rows of one lane.

    Parameters
    ----------
    rows : list of Row
        A job's rows (any kind).
    metric : str
        The metric scored (a key of the rows' ``metrics``).
    lane : str, optional
        The lane whose rows count (default: the first row's lane).
    log : frozenset of str
        Parameters the job searched on a log scale.

    Returns
    -------
    dict
        ``{"metric", "lane", "trials", "importances": {name: fraction}}``, largest first; parameters that took a
        single value are left out (nothing to explain).

    Raises
    ------
    ConfigError
        With fewer than :data:`MIN_TRIALS` rows with a finite value, or no parameter that varies.
    """
    lane = lane if lane is not None else (rows[0].lane if rows else None)
    scored = [r for r in rows if r.lane == lane and _finite(r.metrics.get(metric))][:MAX_TRIALS]
    if len(scored) < MIN_TRIALS:
        raise ConfigError(
            "metric", f"{len(scored)} finished rows of {metric!r} for lane {lane!r}", f"at least {MIN_TRIALS}"
        )
    values = [r.metrics[metric] for r in scored]
    if min(values) == max(values):
        raise ConfigError("metric", f"{metric!r} is {values[0]:g} in every row", "a metric the parameters change")
    names = sorted({k for r in scored for k in r.params})
    spans = {n: [r.params[n] for r in scored if n in r.params] for n in names}
    varied = [n for n in names if len(spans[n]) == len(scored) and min(spans[n]) < max(spans[n])]
    if not varied:
        raise ConfigError("params", "no parameter takes two values in these rows", "a job that varies a parameter")
    dists = {n: FloatDistribution(min(spans[n]), max(spans[n]), log=n in log and min(spans[n]) > 0) for n in varied}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize")
    study.add_trials(
        optuna.trial.create_trial(params={n: r.params[n] for n in varied}, distributions=dists, value=r.metrics[metric])
        for r in scored
    )
    evaluator = PedAnovaImportanceEvaluator(target_quantile=max(0.1, 2 / len(scored)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # "importances will be equal": the best are not apart
        try:
            found = get_param_importances(study, evaluator=evaluator)
        except UserWarning as w:
            raise ConfigError("metric", f"{metric!r}: {w}", "rows whose best values stand apart") from None
    return {"metric": metric, "lane": lane, "trials": len(scored), "importances": dict(found)}


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)
