"""Tuning: sweeps, Optuna studies and Monte Carlo robustness over full simulations (issue 12).

Every job takes a base :class:`~omr_core.config.RunConfig` and a specification, runs its points on worker
threads (default) or a Dask cluster, and returns a :class:`TuneResult` that :func:`save` writes as JSON
plus CSV and :func:`rerun_row` re-runs point by point.
"""

from .evaluate import METRICS as METRICS
from .evaluate import Outcome as Outcome
from .evaluate import Window as Window
from .evaluate import evaluate as evaluate
from .results import Row as Row
from .results import TuneResult as TuneResult
from .results import dumps as dumps
from .results import load as load
from .results import rerun_row as rerun_row
from .results import save as save
from .results import to_csv as to_csv
from .robust import draw_samples as draw_samples
from .robust import run_robust as run_robust
from .runner import DaskRunner as DaskRunner
from .runner import ProcessRunner as ProcessRunner
from .runner import ThreadRunner as ThreadRunner
from .runner import make_runner as make_runner
from .space import Axis as Axis
from .space import grid as grid
from .space import with_values as with_values
from .specs import Constraint as Constraint
from .specs import Draw as Draw
from .specs import Objective as Objective
from .specs import Range as Range
from .specs import RobustSpec as RobustSpec
from .specs import StudySpec as StudySpec
from .specs import SweepSpec as SweepSpec
from .study import open_study as open_study
from .study import run_study as run_study
from .sweep import run_sweep as run_sweep

__all__ = [
    "METRICS",
    "Axis",
    "Constraint",
    "DaskRunner",
    "Draw",
    "Objective",
    "Outcome",
    "Range",
    "RobustSpec",
    "Row",
    "StudySpec",
    "SweepSpec",
    "ProcessRunner",
    "ThreadRunner",
    "TuneResult",
    "Window",
    "draw_samples",
    "dumps",
    "evaluate",
    "grid",
    "load",
    "make_runner",
    "open_study",
    "rerun_row",
    "run_robust",
    "run_study",
    "run_sweep",
    "save",
    "to_csv",
    "with_values",
]
