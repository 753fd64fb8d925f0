r"""Live disturbances (issue 13): a kick, plant steps and ramps, sensor noise, each an event with its step.

A disturbance changes the *plant* of some lanes at a step; the controller's nominal model (M, Dω of eq. (13),
the gains) does not change. The engine (:class:`~omr_core.engine.Simulation`, through :class:`Disturbed`)
applies it between two steps, records it with its step and target lanes, and a replay applies it again at the
same step, so a run that used disturbances replays bit for bit. docs/internals.md §3.2 has the equations.

- ``kick``: a body impulse p (world frame, size and direction) and a yaw impulse L_z, applied as the jump in
  wheel speed the plant's dynamics give it, Δω = M_p⁻¹ J⁺ᵀ (R(θ)ᵀ p, L_z) (eq. (3)-(4) integrated over an
  impulse); the body velocity jumps by Δv = (p_b / (m + 4 Iw/R²), L_z / (Iz + 4 Iw L²/R²)).
- ``mass`` / ``inertia``: the plant's m or Iz; its M (eq. (3)), hence M_p⁻¹ of eq. (4), and the mass of the
  gyroscopic term change.
- ``scale`` / ``friction``: a factor on the scenario's uncertainty scale (F of eq. (29)), or the plant's
  viscous friction μ (Dω of eq. (4) only), as a step or a ramp (a staircase updated every
  :data:`RAMP_PERIOD`).
- ``noise``: Gaussian sensor noise on the measured pose and wheel speeds, a pure function of (seed, step,
  channel) (:func:`noise_block`), so chunking and replay do not change it.

Symbols
-------
==============  =============  ==========  ======
code            paper          unit        shape
==============  =============  ==========  ======
impulse         |p|            N·s         scalar
direction       ∠p (world)     deg         scalar
yaw_impulse     L_z            N·m·s       scalar
M_inv           M_p⁻¹          1/(kg·m²)   (4, 4)
J_plus          J⁺, eq. (2)    m, m/L      (3, 4)
sigma           σ per channel  m, rad,     (7,)
                               rad/s
==============  =============  ==========  ======
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from . import _kernel as K
from .dynamics import inertia_matrix
from .errors import ConfigError

RAMP_PERIOD = 0.01  # a ramp's staircase updates the plant every 10 ms [s]
MAX_SCHEDULED = 64  # disturbances in a configuration's schedule at most
MAX_DISTURBANCES = 1000  # disturbances applied in one run at most (its file holds them all)
MAX_SEED = 2**32 - 1  # a seed is exact as a JavaScript number
N_CHANNELS = 7  # measured X, Y, θ, ω1..ω4
# Plant bounds, the same as RobotConfig.m, .Iz, .mu and UncertaintyConfig.scale (tests/core/test_disturbances.py)
MASS_MAX, INERTIA_MAX, MU_MAX, SCALE_MAX = 1000.0, 100.0, 10.0, 10.0
RAMP_MAX = 3600.0  # the longest horizon [s]


def _f(default: Any, title: str, description: str, unit: str, **bounds: float) -> Any:
    return Field(default, title=title, description=description, json_schema_extra={"x-unit": unit}, **bounds)


class _Kind(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class Kick(_Kind):
    """A body impulse p (world frame) and a yaw impulse, as an instantaneous jump in wheel speed."""

    kind: Literal["kick"] = "kick"
    impulse: float = _f(2.0, "impulse |p|", "Size of the body impulse |p|.", "N·s", ge=0.0, le=100.0)
    direction: float = _f(
        90.0, "direction", "Direction of p in the world frame, from +X towards +Y.", "deg", ge=-360.0, le=360.0
    )
    yaw_impulse: float = _f(
        0.0, "yaw impulse L_z", "Yaw impulse L_z about the body centre.", "N·m·s", ge=-10.0, le=10.0
    )


class MassStep(_Kind):
    """The plant's mass after the step (a payload added or removed); the controller keeps its nominal M."""

    kind: Literal["mass"] = "mass"
    m: float = _f(20.0, "plant mass m", "Plant mass after the step.", "kg", gt=0.0, le=MASS_MAX)


class InertiaStep(_Kind):
    """The plant's yaw inertia after the step; the controller keeps its nominal M."""

    kind: Literal["inertia"] = "inertia"
    Iz: float = _f(0.6, "plant yaw inertia Iz", "Plant yaw inertia after the step.", "kg·m²", gt=0.0, le=INERTIA_MAX)


class ScaleChange(_Kind):
    """A factor on the scenario's uncertainty scale (F of eq. (29)), as a step (ramp 0) or a ramp."""

    kind: Literal["scale"] = "scale"
    factor: float = _f(
        2.0, "factor on the scale", "Factor on the scenario's uncertainty scale (1: none).", "-", ge=0.0, le=SCALE_MAX
    )
    ramp: float = _f(0.0, "ramp", "Duration of the ramp from the current factor (0: a step).", "s", ge=0.0, le=RAMP_MAX)


class FrictionChange(_Kind):
    """The plant's viscous friction μ (Dω of eq. (4) only), as a step (ramp 0) or a ramp."""

    kind: Literal["friction"] = "friction"
    mu: float = _f(
        0.5,
        "plant friction μ",
        "Plant viscous friction of every wheel after the change.",
        "N·m·s/rad",
        ge=0.0,
        le=MU_MAX,
    )
    ramp: float = _f(0.0, "ramp", "Duration of the ramp from the current μ (0: a step).", "s", ge=0.0, le=RAMP_MAX)


class Noise(_Kind):
    """Gaussian sensor noise on the measured pose and wheel speeds, with a seed (all σ zero: noise off)."""

    kind: Literal["noise"] = "noise"
    pose: float = _f(0.001, "σ of X, Y", "σ of the measured X and Y.", "m", ge=0.0, le=0.5)
    heading: float = _f(0.002, "σ of θ", "σ of the measured θ.", "rad", ge=0.0, le=1.0)
    omega: float = _f(0.05, "σ of ω_i", "σ of each measured wheel speed.", "rad/s", ge=0.0, le=100.0)
    seed: int = _f(
        0, "seed", "Seed: the same seed gives the same noise at the same steps, in every lane.", "-", ge=0, le=MAX_SEED
    )

    def sigma(self) -> np.ndarray:
        """σ per channel (X, Y, θ, ω1..ω4)."""
        return np.array([self.pose, self.pose, self.heading] + [self.omega] * 4)


Disturbance = Annotated[
    Kick | MassStep | InertiaStep | ScaleChange | FrictionChange | Noise, Field(discriminator="kind")
]
KINDS = ("kick", "mass", "inertia", "scale", "friction", "noise")
Lanes = Annotated[list[Annotated[int, Field(ge=0, le=7)]], Field(min_length=1, max_length=8)]


class ScheduledDisturbance(BaseModel):
    """A disturbance of a configuration's schedule (a preset's 'a kick at 10 s'): when, which lanes, what."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)
    at: float = _f(
        0.0, "at", "Time of the disturbance (applied before the step round(at/dt)).", "s", ge=0.0, le=RAMP_MAX
    )
    lanes: Lanes | None = Field(None, description="Target lanes (null: all lanes).")
    disturbance: Disturbance


@dataclass(frozen=True)
class Applied:
    """One applied disturbance: before which step, to which lanes, what, and whether the schedule held it."""

    step: int
    lanes: tuple[int, ...]
    disturbance: Any
    scheduled: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (the run file's ``disturbances`` entries)."""
        return {
            "step": self.step,
            "lanes": list(self.lanes),
            "disturbance": self.disturbance.model_dump(),
            "scheduled": self.scheduled,
        }


@dataclass
class Ramp:
    """A staircase from v0 to v1 over n steps, updated every ``period`` steps from step k0."""

    k0: int
    n: int
    period: int
    v0: float
    v1: float

    def value(self, k: int) -> float:
        """The value at step k ≥ k0: v0 + (v1 − v0)·min(1, ⌊(k − k0)/p⌋·p/n) (v1 exactly at the end)."""
        done = (k - self.k0) // self.period * self.period
        return self.v1 if done >= self.n else self.v0 + (self.v1 - self.v0) * done / self.n

    def next_update(self, k: int) -> int | None:
        """The first update step after k (None once the ramp has ended)."""
        if (k - self.k0) >= self.n:
            return None
        return self.k0 + ((k - self.k0) // self.period + 1) * self.period


@dataclass
class Plant:
    """A lane's plant where it differs from the scenario: m, Iz, μ, the uncertainty factor, sensor noise."""

    m: float
    Iz: float
    mu: float
    factor: float = 1.0
    ramps: dict[str, Ramp] = field(default_factory=dict)  # "factor" or "mu" → its ramp
    sigma: np.ndarray | None = None  # noise σ per channel, None: exact measurements
    seed: int = 0


# --- the equations ------------------------------------------------------------------------------------


def kick_delta(M_inv: np.ndarray, J_plus: np.ndarray, theta: float, kick: Kick) -> np.ndarray:
    r"""Jump in wheel speed of a body impulse, eqs. (3)-(4) integrated over the impulse.

    .. math:: \Delta\omega = M_p^{-1} J^{+\top} \begin{pmatrix} R(\theta)^\top p \\ L_z \end{pmatrix},\quad
              p = |p| (\cos\phi, \sin\phi)

    With M = J⁺ᵀ G J⁺ + Iw I₄ this gives Δv = J⁺Δω = (p_b / (m + 4 Iw/R²), L_z / (Iz + 4 Iw L²/R²)): the
    brief's Δv = p/m is the limit Iw → 0.

    Parameters
    ----------
    M_inv : ndarray, shape (4, 4)
        Inverse of the plant's M [1/(kg·m²)].
    J_plus : ndarray, shape (3, 4)
        Forward kinematic matrix of eq. (2).
    theta : float
        Heading θ at the kick [rad].
    kick : Kick
        Impulse size [N·s], direction φ [deg, world frame] and yaw impulse [N·m·s].

    Returns
    -------
    ndarray, shape (4,)
        Δω [rad/s].
    """
    phi = math.radians(kick.direction)
    px, py = kick.impulse * math.cos(phi), kick.impulse * math.sin(phi)
    c, s = math.cos(theta), math.sin(theta)
    p_body = np.array([c * px + s * py, -s * px + c * py, kick.yaw_impulse])  # R(θ)ᵀ p, L_z
    return M_inv @ (J_plus.T @ p_body)


def plant_inverse_inertia(R: float, lx: float, ly: float, m: float, Iz: float, Iw: float) -> np.ndarray:
    """M_p⁻¹ of eq. (4) for the plant's m and Iz (eq. (3)).

    Parameters
    ----------
    R, lx, ly, m, Iz, Iw : float
        As in :func:`~omr_core.dynamics.inertia_matrix` [m, m, m, kg, kg·m², kg·m²].

    Returns
    -------
    ndarray, shape (4, 4)
        M_p⁻¹ [1/(kg·m²)].
    """
    return np.linalg.inv(inertia_matrix(R, lx, ly, m, Iz, Iw))


@njit(cache=True, nogil=True)
def _splitmix(z: np.uint64) -> np.uint64:
    """The splitmix64 finaliser (Steele, Lea, Flood 2014)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True)
def _uniform(seed: np.uint64, n: np.uint64) -> float:
    """Value n of the splitmix64 stream of ``seed``, as a float in [0, 1): mix(seed + (n + 1)·γ) / 2⁶⁴."""
    h = _splitmix(seed + (n + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15))
    return float(h >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, nogil=True)
def noise_block(seed: int, k0: int, sigma: np.ndarray, out: np.ndarray) -> None:
    r"""Sensor noise of the steps k0 .. k0 + len(out) − 1, a pure function of (seed, step, channel).

    .. math:: \nu_{k,c} = \sigma_c \sqrt{-2 \ln(1 - u_1)} \cos(2\pi u_2),\quad
              u_b = U(\mathrm{seed}, 16k + 2c + b)

    (Box–Muller over the splitmix64 stream U), so a chunk boundary, a lane or a replay never changes it.

    Parameters
    ----------
    seed : int
        The noise seed (0 .. 2³² − 1).
    k0 : int
        Step of the first row.
    sigma : ndarray, shape (7,)
        σ of X, Y [m], θ [rad], ω1..ω4 [rad/s].
    out : ndarray, shape (n, 7)
        Receives the noise added to the measured X, Y, θ, ω1..ω4.

    Returns
    -------
    None
    """
    key = np.uint64(seed)
    for j in range(out.shape[0]):
        base = np.uint64(k0 + j) * np.uint64(16)
        for c in range(N_CHANNELS):
            u1 = _uniform(key, base + np.uint64(2 * c))
            u2 = _uniform(key, base + np.uint64(2 * c + 1))
            out[j, c] = sigma[c] * math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


# --- the engine side ------------------------------------------------------------------------------------


class Disturbed:
    """Disturbances of a :class:`~omr_core.engine.Simulation` (a mixin: the engine calls the ``_dist_*`` hooks).

    ``disturb`` applies one now; ``schedule`` queues one for a later step (a configuration's schedule, a
    replay, a seek); ``disturbances`` is the log of those applied, in order.
    """

    def _dist_init(self) -> None:
        """Give each lane its plant and queue the configuration's schedule."""
        self.disturbances: list[Applied] = []
        self._pending: list[tuple[int, int, tuple[int, ...] | None, Any, bool]] = []
        self._noise_rows = np.empty((0, N_CHANNELS))
        self._no_noise = np.empty((0, N_CHANNELS))
        r = self.config.scenario.robot
        for lane in self.lanes:
            lane.plant = Plant(r.m, r.Iz, r.mu)
            lane.scen = self.scen.copy()
            lane.M_inv = self.M_inv.copy()
        self._dist_next = self.total_steps + 1  # the next step at which something is due
        self._seq = 0
        for d in self.config.disturbances:
            self.schedule(int(round(d.at / self.dt)), d.disturbance, d.lanes, scheduled=True)

    def disturb(self, disturbance: Any, lanes: list[int] | None = None) -> Applied:
        """Apply a disturbance before the current step and record it.

        Parameters
        ----------
        disturbance : Kick, MassStep, InertiaStep, ScaleChange, FrictionChange or Noise
            What to apply (a validated model).
        lanes : list of int, optional
            Target lanes (default: all). A diverged lane keeps its frozen state.

        Returns
        -------
        Applied
            The record (step, lanes, disturbance).

        Raises
        ------
        ConfigError
            A lane that does not exist, or more than :data:`MAX_DISTURBANCES` in the run.
        """
        targets = tuple(range(len(self.lanes))) if lanes is None else tuple(lanes)
        bad = [j for j in targets if not 0 <= j < len(self.lanes)]
        if bad or len(set(targets)) != len(targets) or not targets:
            why = f"no lane {bad[0]}" if bad else "each lane at most once" if targets else "no lane given"
            raise ConfigError("lanes", why, f"lanes 0..{len(self.lanes) - 1}, each once (or all)")
        if len(self.disturbances) >= MAX_DISTURBANCES:
            raise ConfigError("disturbance", f"at most {MAX_DISTURBANCES} disturbances in one run", "reset first")
        return self._dist_apply(self.step_index, targets, disturbance, False)

    def schedule(self, step: int, disturbance: Any, lanes: list[int] | None = None, scheduled: bool = False) -> None:
        """Queue a disturbance for a later step (one at or before the current step applies at once).

        Parameters
        ----------
        step : int
            Before which step it applies.
        disturbance : Kick, MassStep, InertiaStep, ScaleChange, FrictionChange or Noise
            What to apply.
        lanes : list of int, optional
            Target lanes (default: all).
        scheduled : bool
            From the configuration's schedule (recorded so; a replay leaves those to the schedule).

        Returns
        -------
        None
        """
        targets = None if lanes is None else tuple(lanes)
        self._seq += 1
        self._pending.append((int(step), self._seq, targets, disturbance, scheduled))
        self._pending.sort(key=lambda p: (p[0], p[1]))
        self._dist_due()  # one at or before the current step applies now

    def _dist_apply(self, step: int, targets: tuple[int, ...], d: Any, scheduled: bool) -> Applied:
        for j in targets:
            self._dist_lane(self.lanes[j], step, d)
        applied = Applied(step, targets, d, scheduled)
        self.disturbances.append(applied)
        self._dist_due()  # a new ramp's first update
        return applied

    def _dist_lane(self, lane: Any, step: int, d: Any) -> None:
        p, r = lane.plant, self.config.scenario.robot
        if d.kind == "kick":
            if lane.status != "diverged":
                lane.state[3:7] += kick_delta(lane.M_inv, self.J_plus, float(lane.state[2]), d)
        elif d.kind in ("mass", "inertia"):
            p.m, p.Iz = (d.m, p.Iz) if d.kind == "mass" else (p.m, d.Iz)
            lane.M_inv[:] = plant_inverse_inertia(r.R, r.lx, r.ly, p.m, p.Iz, r.Iw)
        elif d.kind in ("scale", "friction"):
            name, target, ramp = ("factor", d.factor, d.ramp) if d.kind == "scale" else ("mu", d.mu, d.ramp)
            n = int(round(ramp / self.dt))
            if n <= 0:
                p.ramps.pop(name, None)
                setattr(p, name, target)
            else:
                period = max(1, int(round(RAMP_PERIOD / self.dt)))
                p.ramps[name] = Ramp(step, n, period, getattr(p, name), target)
        else:  # noise
            p.sigma = d.sigma() if d.sigma().any() else None
            p.seed = d.seed
        self._dist_plant(lane)

    def _dist_plant(self, lane: Any) -> None:
        """Write a lane's plant into its kernel scalars: scale × factor, m (gyroscopic term), μ."""
        p = lane.plant
        lane.scen[:] = self.scen
        lane.scen[K.SC_SCALE] = self.scen[K.SC_SCALE] * p.factor
        lane.scen[K.SC_MASS] = p.m
        lane.scen[K.SC_MU : K.SC_MU + 4] = p.mu

    def _dist_refresh(self) -> None:
        """The scenario's scalars changed (a live ``set``): rebuild every lane's plant scalars."""
        for lane in self.lanes:
            self._dist_plant(lane)

    def _dist_due(self) -> None:
        """Apply what is due at the current step; set the next step at which something is due.

        Called at every step where something is due (and after each change to the queue), so that between
        two calls of the engine nothing due at the current step waits: a record exported at step k holds what
        was applied before step k, and a replay to step k applies the same.
        """
        k = self.step_index
        while self._pending and self._pending[0][0] <= k:
            _, _, lanes, d, scheduled = self._pending.pop(0)
            targets = tuple(range(len(self.lanes))) if lanes is None else lanes
            for j in targets:
                self._dist_lane(self.lanes[j], k, d)
            self.disturbances.append(Applied(k, targets, d, scheduled))
        nxt = self._pending[0][0] if self._pending else self.total_steps + 1
        for lane in self.lanes:
            p = lane.plant
            if not p.ramps:
                continue
            for name, ramp in list(p.ramps.items()):
                setattr(p, name, ramp.value(k))
                up = ramp.next_update(k)
                if up is None:
                    del p.ramps[name]
                else:
                    nxt = min(nxt, up)
            self._dist_plant(lane)
        self._dist_next = nxt

    def _dist_noise(self, lane: Any, k0: int, n: int) -> np.ndarray:
        """The noise rows of steps k0 .. k0 + n − 1 for a lane (an empty array: exact measurements)."""
        p = lane.plant
        if p.sigma is None:
            return self._no_noise
        if self._noise_rows.shape[0] < n:
            self._noise_rows = np.empty((n, N_CHANNELS))
        rows = self._noise_rows[:n]
        noise_block(p.seed, k0, p.sigma, rows)
        return rows
