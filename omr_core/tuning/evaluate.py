"""One point of a sweep, a study or a Monte Carlo sample: simulate a config to its horizon and score it.

The metrics are those of :mod:`omr_core.metrics` over a window, flattened to numbers: RMS/IAE/ISE/ITAE and
maximum of e_x, e_y, e_θ [rad] and e_p [m], effort, chattering, the peak torque (at the recorded samples),
the largest rule count and firing count of the four wheels. A lane that diverged has no metrics (``None``
each, JSON ``null``): its numbers up to the divergence say nothing about the gains.

Symbols
-------
==============  ===========  ============  ======
code            paper        unit          shape
==============  ===========  ============  ======
rms_e_p         RMS e_p      m             scalar
effort          Σ∫τ_i² dt    N²·m²·s       scalar
chattering      Σ TV(τ_i)    N·m           scalar
peak_tau        max |τ_i|    N·m           scalar
rules_max       max R_i      rules         scalar
==============  ===========  ============  ======
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..config import ConfigError, RunConfig
from ..engine import Simulation
from ..metrics import ERRORS

_KINDS = ("rms", "iae", "ise", "itae", "max")
_WINDOW_METRICS = (*(f"{kind}_{e}" for kind in _KINDS for e in ERRORS), "effort", "chattering")
METRICS: tuple[str, ...] = (*_WINDOW_METRICS, "peak_tau", "rules_max", "firing_peak")
DEFAULT_METRICS = ["rms_e_p", "max_e_p", "itae_e_p", "effort", "chattering", "peak_tau", "rules_max"]
Status = Literal["finished", "rule capacity reached", "diverged", "invalid", "interrupted"]


class Window(BaseModel):
    """The metrics window [t0, t1] in simulated seconds; t1 = None means the horizon."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    t0: float = Field(0.0, ge=0.0, le=3600.0, description="Window start [s].")
    t1: float | None = Field(None, gt=0.0, le=3600.0, description="Window end [s]; None: the horizon.")

    @model_validator(mode="after")
    def _ordered(self) -> Window:
        if self.t1 is not None and self.t1 <= self.t0:
            raise ConfigError("window", f"t1={self.t1:g} s must be after t0={self.t0:g} s", "t0 < t1")
        return self


def check_metrics(names: list[str]) -> list[str]:
    """Refuse unknown metric names; returns them unchanged.

    Parameters
    ----------
    names : list of str
        Metric names.

    Returns
    -------
    list of str
        The same names.

    Raises
    ------
    ConfigError
        Naming the first unknown metric and the known ones.
    """
    for name in names:
        if name not in METRICS:
            raise ConfigError("metrics", f"unknown metric {name!r}", ", ".join(METRICS))
    return names


class Outcome(BaseModel):
    """What one lane of one simulated point gave: status, reason and the chosen metrics."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    lane: str = Field(description="Lane name.")
    status: Status
    reason: str = ""
    metrics: dict[str, float | None]


def lane_metrics(sim: Simulation, lane: int, window: Window) -> dict[str, float]:
    """Every metric of :data:`METRICS` for one lane over the window.

    Parameters
    ----------
    sim : Simulation
        A simulation that has run (to its horizon, typically).
    lane : int
        Lane index.
    window : Window
        The window.

    Returns
    -------
    dict
        ``{name: value}`` for all of :data:`METRICS`.
    """
    m = sim.metrics(lane, window.t0, window.t1)
    out = {name: float(m[name]) for name in _WINDOW_METRICS}
    out["peak_tau"] = sim.peak_torque(lane, m["t0"], m["t1"])
    out["rules_max"] = float(max(m["rules"]))
    out["firing_peak"] = float(max(m["firing_peak"]))
    return out


def evaluate(config: RunConfig, window: Window, metrics: list[str]) -> list[Outcome]:
    """Simulate a configuration to its horizon and score every lane.

    Parameters
    ----------
    config : RunConfig
        The point's configuration.
    window : Window
        Metrics window.
    metrics : list of str
        Names from :data:`METRICS` to keep.

    Returns
    -------
    list of Outcome
        One per lane, in lane order; a diverged lane has ``None`` metrics and the engine's reason.
    """
    sim = Simulation(config, digest=False)  # a point's rows carry no digest: hashing would cost ~10 % of its CPU
    sim.run_to_end()
    out = []
    for j, lane in enumerate(sim.lanes):
        if lane.status == "diverged":
            values: dict[str, float | None] = dict.fromkeys(metrics)
        else:
            every = lane_metrics(sim, j, window)
            values = {name: every[name] for name in metrics}
        out.append(Outcome(lane=lane.config.name, status=lane.status, reason=lane.reason, metrics=values))
    return out


def invalid(config: RunConfig, error: ConfigError, metrics: list[str]) -> list[Outcome]:
    """The outcome of a point whose parameters the configuration refuses (nothing simulated).

    Parameters
    ----------
    config : RunConfig
        The base configuration (gives the lane names).
    error : ConfigError
        Why the point is refused.
    metrics : list of str
        Metric names (all ``None``).

    Returns
    -------
    list of Outcome
        One per lane, status ``invalid``.
    """
    return [
        Outcome(lane=lane.name, status="invalid", reason=str(error), metrics=dict.fromkeys(metrics))
        for lane in config.lanes
    ]
