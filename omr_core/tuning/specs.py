"""What to run: the sweep, study and robustness specifications (pydantic, the contract of files and API).

Each specification bounds its own cost (points, trials, samples) before any work, and rebuilds the
configuration of any of its points from the base configuration and the point's parameters
(:meth:`point_config`), which is how a result file re-runs a point.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..config import ConfigError, LaneIndex, RunConfig
from ..disturbances import Noise, ScheduledDisturbance
from ..scenarios import PRESETS
from .evaluate import DEFAULT_METRICS, Window, check_metrics
from .space import Axis, Scale, check_bounds, parameter, single_lane, with_values

MAX_POINTS = 10_000  # sweep points, study trials and Monte Carlo samples per job at most


def _kind_required(schema: dict) -> None:
    """A job spec's JSON schema requires its ``kind``: the tag of the API's discriminated union."""
    if "kind" in schema.get("properties", {}):
        schema["required"] = sorted({*schema.get("required", []), "kind"})


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, json_schema_extra=_kind_required)


class _OneLane(_Spec):
    """A job that varies the parameters of one lane of the base scenario (the other lanes are left out)."""

    lane: LaneIndex = Field(0, description="Index of the lane of the base configuration to tune.")
    window: Window = Field(default_factory=Window, description="Metrics window.")
    metrics: list[str] = Field(
        default_factory=lambda: list(DEFAULT_METRICS), min_length=1, max_length=32, description="Metrics kept."
    )

    @field_validator("metrics")
    @classmethod
    def _known_metrics(cls, v: list[str]) -> list[str]:
        return check_metrics(v)

    def point_config(self, base: RunConfig, params: dict[str, float]) -> RunConfig:
        """The configuration of one point: the chosen lane alone, with ``params`` applied.

        Parameters
        ----------
        base : RunConfig
            The base configuration.
        params : dict
            ``{name: value}`` of the point.

        Returns
        -------
        RunConfig
            One-lane configuration.

        Raises
        ------
        ConfigError
            When the lane does not exist or a value is refused.
        """
        return with_values(single_lane(base, self.lane), 0, params)

    def recorded_metrics(self) -> list[str]:
        """The metrics each point keeps."""
        return list(self.metrics)


class SweepSpec(_OneLane):
    """A grid over one or two parameters of one lane; every point a full simulation."""

    kind: Literal["sweep"] = "sweep"
    axes: list[Axis] = Field(min_length=1, max_length=2, description="One or two swept parameters.")

    @model_validator(mode="after")
    def _bounded(self) -> SweepSpec:
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise ConfigError("axes", f"the two axes are the same parameter {names[0]!r}", "two distinct parameters")
        n = 1
        for axis in self.axes:
            n *= axis.steps
        if n > MAX_POINTS:
            raise ConfigError("axes", f"{n} points is more than a job may hold", f"at most {MAX_POINTS} points")
        return self


class Range(_Spec):
    """A tuned parameter and its search bounds."""

    name: str = Field(description="Parameter, 'lane.<path>' or 'scenario.<path>'.")
    low: float = Field(description="Lower bound, in the parameter's unit.")
    high: float = Field(description="Upper bound, in the parameter's unit.")
    scale: Scale = Field("linear", description="log: search the logarithm (for parameters spanning decades).")

    @model_validator(mode="after")
    def _in_bounds(self) -> Range:
        check_bounds(self.name, self.low, self.high, self.scale)
        return self


class Objective(_Spec):
    """One term of the objective: a metric and its weight."""

    metric: str = Field(description="Metric name.")
    weight: float = Field(1.0, gt=0.0, le=1e12, description="Weight (weighted sum) or scale (Pareto).")

    @field_validator("metric")
    @classmethod
    def _known_metric(cls, v: str) -> str:
        return check_metrics([v])[0]


class Constraint(_Spec):
    """A feasibility bound: metric ≤ limit (e.g. peak_tau ≤ 30 N·m).

    Any name of :data:`~omr_core.tuning.evaluate.METRICS` is allowed; a new per-lane quantity (such as a
    stability margin) becomes a constraint by joining ``METRICS`` and ``lane_metrics``.
    """

    metric: str = Field(description="Metric name.")
    limit: float = Field(description="Largest allowed value, in the metric's unit.")

    @field_validator("metric")
    @classmethod
    def _known_metric(cls, v: str) -> str:
        return check_metrics([v])[0]


class StudySpec(_OneLane):
    """An Optuna study: minimise a weighted sum of metrics, or a Pareto front of them, under constraints."""

    kind: Literal["study"] = "study"
    params: list[Range] = Field(min_length=1, max_length=8, description="Tuned parameters and bounds.")
    objectives: list[Objective] = Field(
        default_factory=lambda: [Objective(metric="rms_e_p")], min_length=1, max_length=4, description="Terms."
    )
    pareto: bool = Field(False, description="False: minimise Σ weight·metric; true: a Pareto front of the terms.")
    constraints: list[Constraint] = Field(default_factory=list, max_length=4, description="metric ≤ limit.")
    sampler: Literal["tpe", "cmaes", "random"] = Field("tpe", description="Optuna sampler.")
    n_trials: int = Field(40, ge=1, le=MAX_POINTS, description="Total trials (a resumed study runs the rest).")
    batch: int = Field(4, ge=1, le=64, description="Trials asked per round and run in parallel.")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="Sampler seed.")

    @model_validator(mode="after")
    def _consistent(self) -> StudySpec:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ConfigError("params", "a parameter is listed twice", "distinct parameters")
        if self.pareto and len(self.objectives) < 2:
            raise ConfigError("objectives", "a Pareto front needs two or more objectives", "2 to 4 objectives")
        if self.sampler == "cmaes" and (self.pareto or self.constraints or len(self.params) < 2):
            raise ConfigError(
                "sampler",
                "Optuna's CMA-ES takes one objective, no constraints and two or more parameters",
                "'tpe' or 'random' for this study",
            )
        return self

    def recorded_metrics(self) -> list[str]:
        """The kept metrics plus those the objective and the constraints need."""
        extra = [o.metric for o in self.objectives] + [c.metric for c in self.constraints]
        return list(dict.fromkeys([*self.metrics, *extra]))


class Draw(_Spec):
    """One uncertain scenario parameter and its distribution."""

    name: str = Field(description="Scenario parameter, e.g. 'scenario.robot.m' or 'scenario.initial_pose.X'.")
    dist: Literal["uniform", "normal"] = Field("uniform", description="uniform(a, b) or normal(mean a, sd b).")
    a: float = Field(description="uniform: low end; normal: mean.")
    b: float = Field(description="uniform: high end; normal: standard deviation (≥ 0).")
    mode: Literal["value", "scale", "shift"] = Field(
        "value", description="value: the draw is the value; scale: it multiplies the base value; shift: it is added."
    )

    @model_validator(mode="after")
    def _valid(self) -> Draw:
        if parameter(self.name)["scope"] != "scenario":
            raise ConfigError(self.name, "robustness draws vary the scenario only", "a 'scenario.<path>' parameter")
        if self.dist == "uniform" and self.b < self.a:
            raise ConfigError(self.name, f"uniform({self.a:g}, {self.b:g}) is reversed", "a ≤ b")
        if self.dist == "normal" and self.b < 0:
            raise ConfigError(self.name, f"normal sd {self.b:g} is negative", "sd ≥ 0")
        return self


DEFAULT_DRAWS = (  # what a robustness run varies unless told otherwise
    Draw(name="scenario.uncertainty.scale", a=0.5, b=1.5),
    Draw(name="scenario.robot.m", a=0.8, b=1.2, mode="scale"),
    Draw(name="scenario.robot.Iz", a=0.8, b=1.2, mode="scale"),
    Draw(name="scenario.robot.mu", a=0.5, b=2.0, mode="scale"),
    Draw(name="scenario.initial_pose.X", dist="normal", a=0.0, b=0.05, mode="shift"),
    Draw(name="scenario.initial_pose.Y", dist="normal", a=0.0, b=0.05, mode="shift"),
)


NOISE_FACTOR, NOISE_SEED = "noise.factor", "noise.seed"  # a sample's noise parameters (not config paths)


class NoiseDraw(_Spec):
    """Sensor noise in every sample from t = 0: σ of the pose, heading and wheel speeds times a drawn factor.

    Each sample also draws its noise seed, so the samples meet different noise and a seed replays them.
    """

    sigma: Noise = Field(default_factory=Noise, description="σ of the measured X, Y, θ and ω_i (its seed unused).")
    low: float = Field(1.0, ge=0.0, le=100.0, description="Low end of the uniform factor on σ.")
    high: float = Field(1.0, ge=0.0, le=100.0, description="High end of the uniform factor on σ.")

    @model_validator(mode="after")
    def _ordered(self) -> NoiseDraw:
        if self.high < self.low:
            raise ConfigError("noise", f"factor uniform({self.low:g}, {self.high:g}) is reversed", "low ≤ high")
        return self

    def disturbance(self, factor: float, seed: int) -> ScheduledDisturbance:
        """The sample's noise as a disturbance at t = 0 on every lane (σ clipped to the Noise bounds)."""
        s = self.sigma
        limits = {name: Noise.model_fields[name].metadata for name in ("pose", "heading", "omega")}
        top = {name: next(m.le for m in meta if hasattr(m, "le")) for name, meta in limits.items()}
        sigma = {name: min(getattr(s, name) * factor, top[name]) for name in top}
        return ScheduledDisturbance(at=0.0, disturbance=Noise(**sigma, seed=seed))


class RobustSpec(_Spec):
    """Monte Carlo over the scenario for given lanes, side by side (every sample runs them in lockstep)."""

    kind: Literal["robust"] = "robust"
    lanes: list[int] | None = Field(None, max_length=8, description="Lanes of the base compared; None: all.")
    draws: list[Draw] = Field(
        default_factory=lambda: list(DEFAULT_DRAWS), min_length=1, max_length=16, description="Uncertain parameters."
    )
    samples: int = Field(100, ge=1, le=MAX_POINTS, description="Monte Carlo samples.")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="Seed of the draws.")
    window: Window = Field(default_factory=Window, description="Metrics window.")
    metrics: list[str] = Field(
        default_factory=lambda: list(DEFAULT_METRICS), min_length=1, max_length=32, description="Metrics kept."
    )
    quantiles: list[float] = Field(
        default_factory=lambda: [0.05, 0.25, 0.5, 0.75, 0.95], min_length=1, max_length=16, description="Reported."
    )
    noise: NoiseDraw | None = Field(None, description="Sensor noise, sampled per sample (None: exact sensors).")

    @field_validator("metrics")
    @classmethod
    def _known_metrics(cls, v: list[str]) -> list[str]:
        return check_metrics(v)

    @field_validator("quantiles")
    @classmethod
    def _unit_interval(cls, v: list[float]) -> list[float]:
        if any(not 0.0 <= q <= 1.0 for q in v):
            raise ConfigError("quantiles", f"quantiles {v} leave [0, 1]", "numbers in [0, 1]")
        return v

    def recorded_metrics(self) -> list[str]:
        """The metrics each sample keeps."""
        return list(self.metrics)

    def lane_config(self, base: RunConfig) -> RunConfig:
        """The base configuration with only the compared lanes."""
        if self.lanes is None:
            return base
        for j in self.lanes:
            single_lane(base, j)  # raises for a missing lane
        if len(set(self.lanes)) != len(self.lanes):
            raise ConfigError("lanes", f"lanes {self.lanes} name a lane twice", "distinct lane indices")
        return base.model_copy(update={"lanes": [base.lanes[j] for j in self.lanes]})

    def point_config(self, base: RunConfig, params: dict[str, float]) -> RunConfig:
        """The compared lanes on the drawn scenario ``params`` (already clipped); as ``_OneLane.point_config``.

        ``params`` may hold the sample's noise (``noise.factor``, ``noise.seed``): then the configuration gets
        that noise as a disturbance scheduled at t = 0 on every lane.
        """
        values = {k: v for k, v in params.items() if k not in (NOISE_FACTOR, NOISE_SEED)}
        cfg = with_values(self.lane_config(base), None, values)
        if self.noise is None or NOISE_SEED not in params:
            return cfg
        noise = self.noise.disturbance(params[NOISE_FACTOR], int(params[NOISE_SEED]))
        return cfg.model_copy(update={"disturbances": [*cfg.disturbances, noise]})


Spec = SweepSpec | StudySpec | RobustSpec


def preset_window(base: RunConfig) -> Window:
    """The default metrics window of a base configuration: its preset's, after the start transient.

    Parameters
    ----------
    base : RunConfig
        The base; ``base.preset`` names the preset it started from (or None).

    Returns
    -------
    Window
        ``[transient, horizon]`` for a preset with a start transient (``Preset.transient``, e.g. t ≥ 3 s for
        Figs. 8 and 12, the window of the page's metrics card) that ends before the horizon; else the whole
        run.
    """
    preset = PRESETS.get(base.preset or "")
    t0 = preset.transient if preset is not None else None
    return Window(t0=t0) if t0 is not None and t0 < base.scenario.horizon else Window()


def with_window(spec: Spec, base: RunConfig) -> Spec:
    """The spec with its window settled: the preset's (:func:`preset_window`) when none was given.

    Parameters
    ----------
    spec : SweepSpec, StudySpec or RobustSpec
        The job; its ``window`` counts as given when it was set explicitly (``model_fields_set``).
    base : RunConfig
        The base configuration the job runs on.

    Returns
    -------
    Spec
        The same spec, or a copy with the preset's window; the result file records it.

    Raises
    ------
    ConfigError
        When the window starts at or after the horizon (no sample would be scored).
    """
    if "window" not in spec.model_fields_set:
        spec = spec.model_copy(update={"window": preset_window(base)})
    horizon = base.scenario.horizon
    if spec.window.t0 >= horizon:
        raise ConfigError(
            "window", f"the window starts at t0={spec.window.t0:g} s, at or after the horizon", f"t0 < {horizon:g} s"
        )
    return spec
