"""Auto-tuning with Optuna: a weighted objective or a Pareto front, under constraints, resumable.

Trials are stored in Optuna's journal file (``JournalStorage`` over ``JournalFileBackend``), so a study
stopped at any point resumes where it was: :func:`run_study` on the same file and name counts the trials
already there and runs the rest up to ``n_trials``. Each round asks ``batch`` trials, runs them in parallel
(threads or Dask) and tells them in trial order, so the same seed and batch give the same trials wherever
they run. A trial whose lane diverges, or whose parameters the configuration refuses, is told ``FAIL``
(it has no objective value); a constraint ``metric ≤ limit`` is set on the trial as ``metric − limit``
(``Trial.set_constraint``, feasible when ≤ 0), which TPE takes into account.
A trial left ``RUNNING`` by a process that died is marked failed (``interrupted``) when the study resumes,
so only one process should run a study at a time.
"""

from __future__ import annotations

import functools
import threading
from pathlib import Path
from typing import Any

from ..config import ConfigError, RunConfig
from .results import Row, TuneResult
from .runner import Runner
from .space import parameter
from .specs import StudySpec
from .sweep import OnRows, job_result, run_points

_ROW = "omr_row"
_SPEC = "omr_spec"


def _optuna() -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _sampler(spec: StudySpec) -> Any:
    """TPE (default), CMA-ES or random, seeded (TPE reads the trials' constraints)."""
    samplers = _optuna().samplers
    if spec.sampler == "cmaes":
        return samplers.CmaEsSampler(seed=spec.seed)
    if spec.sampler == "random":
        return samplers.RandomSampler(seed=spec.seed)
    return samplers.TPESampler(seed=spec.seed)


def objective_values(spec: StudySpec, metrics: dict[str, float | None]) -> list[float] | None:
    """The objective: ``[Σ w·m]``, or ``[w·m, ...]`` for a Pareto front; None when a metric is missing.

    Parameters
    ----------
    spec : StudySpec
        Gives the objective terms and the mode.
    metrics : dict
        A row's metrics.

    Returns
    -------
    list of float or None
        The values to minimise.
    """
    terms = [metrics.get(o.metric) for o in spec.objectives]
    if any(t is None for t in terms):
        return None
    scaled = [o.weight * t for o, t in zip(spec.objectives, terms, strict=True)]
    return scaled if spec.pareto else [sum(scaled)]


def violations(spec: StudySpec, metrics: dict[str, float | None]) -> list[float]:
    """Per constraint, ``metric − limit`` (feasible when every entry is ≤ 0)."""
    return [float(metrics[c.metric]) - c.limit for c in spec.constraints]


def open_study(journal: str | Path, name: str, base: RunConfig, spec: StudySpec) -> Any:
    """Create or load a study in a journal file; refuse one that holds another problem.

    Parameters
    ----------
    journal : str or Path
        The journal file (created with its folder if missing).
    name : str
        Study name inside the journal.
    base : RunConfig
        Base configuration.
    spec : StudySpec
        The study; all fields but ``n_trials`` must match a stored study of that name.

    Returns
    -------
    optuna.Study
        The study, its interrupted trials marked failed.

    Raises
    ------
    ConfigError
        When the journal's study has another base configuration or specification.
    """
    optuna = _optuna()
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    Path(journal).parent.mkdir(parents=True, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(journal)))
    directions = ["minimize"] * (len(spec.objectives) if spec.pareto else 1)
    study = optuna.create_study(
        storage=storage, sampler=_sampler(spec), study_name=name, directions=directions, load_if_exists=True
    )
    problem = {"base": base.model_dump(mode="json"), "spec": spec.model_dump(mode="json", exclude={"n_trials"})}
    stored = study.user_attrs.get(_SPEC)
    if stored is None:
        study.set_user_attr(_SPEC, problem)
    elif stored != problem:
        raise ConfigError("study", f"the journal's study {name!r} tunes another problem", "a new study name")
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    return study


def stored_problem(journal: str | Path, name: str = "study") -> tuple[RunConfig, StudySpec]:
    """The base and specification a journal's study was opened with (its ``n_trials`` is the default's).

    Parameters
    ----------
    journal : str or Path
        An existing journal file.
    name : str, optional
        Study name inside the journal.

    Returns
    -------
    (RunConfig, StudySpec)
        Validated again, as the journal stores them (plain JSON).

    Raises
    ------
    KeyError
        No such study, or one not opened by :func:`open_study`.
    pydantic.ValidationError
        A stored problem these models refuse.
    """
    optuna = _optuna()
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(journal)))
    study = optuna.load_study(study_name=name, storage=storage)
    problem = study.user_attrs[_SPEC]
    return RunConfig.model_validate(problem["base"]), StudySpec.model_validate(problem["spec"])


def _suggest(trial: Any, spec: StudySpec) -> dict[str, float]:
    out = {}
    for r in spec.params:
        log = r.scale == "log"
        if parameter(r.name)["type"] == "integer":
            out[r.name] = float(trial.suggest_int(r.name, int(r.low), int(r.high), log=log))
        else:
            out[r.name] = trial.suggest_float(r.name, r.low, r.high, log=log)
    return out


def _tell(study: Any, spec: StudySpec, trial: Any, row: Row | None) -> None:
    """Report a finished (or, for None, a cancelled) trial."""
    fail = _optuna().trial.TrialState.FAIL
    values = objective_values(spec, row.metrics) if row else None
    if row is None or values is None:
        if row is not None:
            trial.set_user_attr(_ROW, row.model_dump(mode="json"))
        study.tell(trial, state=fail)
        return
    for c, v in zip(spec.constraints, violations(spec, row.metrics), strict=True):
        trial.set_constraint(c.metric, v)
    trial.set_user_attr(_ROW, row.model_copy(update={"values": values}).model_dump(mode="json"))
    study.tell(trial, values)


def study_rows(study: Any, lane: str) -> list[Row]:
    """Rows of every finished trial, in trial order (``interrupted`` for a trial that never reported).

    Parameters
    ----------
    study : optuna.Study
        The study.
    lane : str
        Name of the tuned lane (for trials that never reported).

    Returns
    -------
    list of Row
        One per finished trial, ``index`` and ``trial`` its number.
    """
    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state.is_finished():
            data = t.user_attrs.get(_ROW)
            lost = Row(index=0, params=t.params, lane=lane, status="interrupted", metrics={})
            row = Row.model_validate(data) if data else lost
            rows.append(row.model_copy(update={"index": t.number, "trial": t.number}))
    return rows


def study_summary(rows: list[Row], spec: StudySpec) -> dict[str, Any]:
    """The best feasible trial (weighted) or the Pareto front of the feasible trials (trial numbers)."""
    ok = [r for r in rows if r.values is not None and all(v <= 0 for v in violations(spec, r.metrics))]
    summary: dict[str, Any] = {"trials": len(rows), "feasible": len(ok), "best": None}
    if spec.pareto:
        summary["pareto"] = [r.trial for r in ok if not any(_dominates(o.values, r.values) for o in ok)]
    else:
        best = min(ok, key=lambda r: r.values[0], default=None)
        if best is not None:
            summary["best"] = {"trial": best.trial, "params": best.params, "value": best.values[0]}
    return summary


def _dominates(a: list[float], b: list[float]) -> bool:
    return all(x <= y for x, y in zip(a, b, strict=True)) and any(x < y for x, y in zip(a, b, strict=True))


def _progress(
    on_rows: OnRows, spec: StudySpec, numbers: list[int], start: int, done: int, _: int, rows: list[Row]
) -> None:
    """Report a finished trial's row as the study will hold it (trial number and objective values)."""
    numbered = []
    for r in rows:
        n = numbers[r.index]
        numbered.append(r.model_copy(update={"index": n, "trial": n, "values": objective_values(spec, r.metrics)}))
    on_rows(start + done, spec.n_trials, numbered)


def run_study(
    base: RunConfig,
    spec: StudySpec,
    journal: str | Path,
    name: str = "study",
    runner: Runner | None = None,
    on_rows: OnRows | None = None,
    cancel: threading.Event | None = None,
) -> TuneResult:
    """Run (or resume) a study until it holds ``spec.n_trials`` finished trials.

    Parameters
    ----------
    base : RunConfig
        The scenario and its lanes; ``spec.lane`` is tuned.
    spec : StudySpec
        Parameters, bounds, objective, constraints, sampler, trials, batch and seed.
    journal : str or Path
        Optuna journal file holding the trials.
    name : str, optional
        Study name in the journal.
    runner, on_rows, cancel : Runner, callable, threading.Event, optional
        As for :func:`~omr_core.tuning.sweep.run_points`: where the trials run, progress after each trial, and a
        stop after the running round (its unfinished trials are told failed; status ``cancelled``).

    Returns
    -------
    TuneResult
        One row per trial, the summary holding the best trial or the Pareto front.
    """
    spec.point_config(base, {})  # refuses a missing lane before touching the journal
    study = open_study(journal, name, base, spec)
    while len(study.trials) < spec.n_trials and not (cancel and cancel.is_set()):
        start = len(study.trials)
        trials = [study.ask() for _ in range(min(spec.batch, spec.n_trials - start))]
        points = [_suggest(t, spec) for t in trials]
        numbers = [t.number for t in trials]
        progress = functools.partial(_progress, on_rows, spec, numbers, start) if on_rows else None
        per = run_points(base, spec, points, runner, progress, cancel)
        for trial, rows in zip(trials, per, strict=True):
            _tell(study, spec, trial, rows[0] if rows else None)
    rows = study_rows(study, base.lanes[spec.lane].name)
    return job_result(base, spec, rows, len(rows) >= spec.n_trials, study_summary)
