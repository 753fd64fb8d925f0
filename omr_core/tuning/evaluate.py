"""One point of a sweep, a study or a Monte Carlo sample: simulate a config to its horizon and score it.

The metrics are the catalogue's (:data:`omr_core.metrics.CATALOGUE`) over a window, flattened to numbers, each
under its ``objective`` name: RMS/IAE/ISE/ITAE and maximum of e_x, e_y, e_θ [rad] and e_p [m], effort,
chattering, the error to the original reference, the peak torque (at the recorded samples), the largest rule
count and firing count of the four wheels (a per-wheel metric scores its largest wheel); and the signal
requirements of a tuner (at the recorded samples): the overshoot of e_x, e_y, e_θ
(:func:`~omr_core.metrics.overshoot`) and the settling time of e_p into the window's band
(:func:`~omr_core.metrics.settling_time`); max |e_p| after t0 is ``max_e_p``. A lane that diverged has no
metrics (``None`` each, JSON ``null``): its numbers up to the divergence say nothing about the gains.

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
overshoot_e_x   OS of e_x    1             scalar
settling_e_p    T_s of e_p   s             scalar
==============  ===========  ============  ======
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .. import _kernel as K
from .. import metrics as catalogue
from ..config import ConfigError, RunConfig
from ..engine import Simulation
from ..metrics import lane_columns, overshoot, settling_time


def objectives() -> dict[str, str]:
    """The tuner's metric names → the catalogue's (:data:`omr_core.metrics.CATALOGUE`), in catalogue order."""
    return {m.objective: m.name for m in catalogue.CATALOGUE if m.objective}


_OVERSHOOT = {"overshoot_e_x": K.C_EX, "overshoot_e_y": K.C_EY, "overshoot_e_theta": K.C_ETH}
_REQUIREMENTS = {**dict.fromkeys(_OVERSHOOT, "1"), "settling_e_p": "s"}  # the tuner's signal requirements: units


def tuner_metrics() -> tuple[str, ...]:
    """Every metric a job can score: the catalogue's objectives, then the signal requirements."""
    return (*objectives(), *_REQUIREMENTS)


METRICS: tuple[str, ...] = tuner_metrics()
METRIC_UNITS: dict[str, str] = {
    **{m.objective: m.unit for m in catalogue.CATALOGUE if m.objective},
    **_REQUIREMENTS,
}  # the unit of each metric, for the page's axes, table heads and the colour bar
DEFAULT_METRICS = ["rms_e_p", "max_e_p", "itae_e_p", "effort", "chattering", "peak_tau", "rules_max"]
Status = Literal["finished", "rule capacity reached", "diverged", "invalid", "interrupted"]


class Window(BaseModel):
    """The metrics window [t0, t1] in simulated seconds; t1 = None means the horizon."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    t0: float = Field(0.0, ge=0.0, le=3600.0, description="Window start [s].")
    t1: float | None = Field(None, gt=0.0, le=3600.0, description="Window end [s]; None: the horizon.")
    band: float = Field(1e-3, gt=0.0, le=10.0, description="Band of the settling time settling_e_p: |e_p| ≤ band [m].")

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
        if name not in (known := tuner_metrics()):
            raise ConfigError("metrics", f"unknown metric {name!r}", ", ".join(known))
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
    out = {name: float(max(v) if isinstance(v := m[key], list) else v) for name, key in objectives().items()}
    times, cols = lane_columns(sim.recorder.rows, lane)
    for name, col in _OVERSHOOT.items():
        out[name] = overshoot(times, cols[:, col], m["t0"], m["t1"])
    e_p = np.hypot(cols[:, K.C_EX], cols[:, K.C_EY])
    out["settling_e_p"] = settling_time(times, e_p, window.band, m["t0"], m["t1"])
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
