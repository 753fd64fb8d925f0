"""The margin's alarm policy: the per-step limit on ρ̄, the page's warning, the advice texts, a lane's series.

The warning (level ``unstable``) reads ρ̄ (:func:`omr_core.jacobian.envelope_numbers`) against
:func:`step_limit` per step (:func:`alarm_at`); benchmarks/stability_skill.py measures how well it predicts a
divergence (README, "Stability margin").
"""

from __future__ import annotations

import math

import numpy as np

from .checked import check_due
from .jacobian import TERMS, UNIT_TOL

RATE_LIMIT = 300.0  # [1/s] the alarm at fine dt: ρ̄ grows a perturbation e-fold in less than 1/RATE_LIMIT
STEP_LIMIT = 0.03  # [-] the alarm at coarse dt: ln ρ̄ > 0.03 per step (3 % growth per step; stability_skill.py)
BAR_IMMEDIATE = 3.0  # [-] ρ or ρ̄ alarms at once when its ln exceeds this many times the per-step limit

ADVICE = {
    "outer loop": "the outer P gains k1-k3 are too high for dt: lower k1-k3 or dt",
    "inner gain": "H is too high for dt (dt·h/Iw near 2): lower H or dt",
    "F slope": "the uncertainty's slope ∂F/∂ω adds to H: lower the uncertainty scale, H or dt",
    "F̂ slope": "learned network too steep: lower γ = 1/Γr, i.e. raise Γr",
    "adaptation": "the coupled (s, θ) loop is too fast (dt·γ/h): raise Γr or lower dt",
    "plant change": (
        "a disturbance moved the plant (mass, friction) away from the controller's model: lower H or dt, "
        "or undo the change"
    ),
}


def growth_rate(rho_bar: float, dt: float) -> float:
    """The continuous-time growth rate ln ρ̄ / dt of a perturbation under the step [1/s] (∞ if not finite)."""
    return math.log(rho_bar) / dt if rho_bar > 0.0 and math.isfinite(rho_bar) else math.inf


def step_limit(dt: float) -> float:
    """The alarm's limit on ln ρ̄ per step for a time step dt: min(``STEP_LIMIT``, ``RATE_LIMIT`` · dt).

    A fixed rate would let a coarse step grow a lot per step before it fires (300/s at dt = 2.5e-3 is ρ̄ > 2.1);
    per step, the limit is ``STEP_LIMIT`` (3 % growth) from dt = 1e-4 on, and the rate ``RATE_LIMIT`` below it.
    """
    return min(STEP_LIMIT, RATE_LIMIT * dt)


def alarm_rho(dt: float) -> float:
    """The ρ̄ at which the alarm fires for a time step dt: exp(:func:`step_limit`)."""
    return math.exp(step_limit(dt))


def _log(rho: float) -> float:
    """The natural log of ρ, ∞ for a ρ that is not a positive finite number."""
    return math.log(rho) if rho > 0.0 and math.isfinite(rho) else math.inf


def alarm_at(rho_bar: float, before: bool, dt: float) -> bool:
    """The page's alarm at one check, from ρ̄ (:func:`envelope_numbers`) and the previous regular check.

    ln ρ̄ far over :func:`step_limit` (more than ``BAR_IMMEDIATE`` times), or ρ̄ not finite (a rule birth's
    look-ahead that escaped, or a state that is no longer finite), alarms at once. A little over it, ρ̄ is one
    phase of F's sweep, and a phase that grows mildly usually passes: it alarms when the previous regular check
    (``before``: ρ̄ over the limit there, :func:`over`) was over the limit too, i.e. when it has held for a check
    period. A birth check's state does not count as "before" (births come milliseconds apart).
    """
    return _alarm(_log(rho_bar), before, step_limit(dt))


def _alarm(log_bar: float, before: bool, limit: float) -> bool:
    """:func:`alarm_at` from ln ρ̄ (∞ if not finite) and the per-step limit."""
    return log_bar > BAR_IMMEDIATE * limit or (log_bar > limit and before)


def over(rho_bar: float, dt: float) -> bool:
    """Whether ρ̄ is over :func:`step_limit`: what a regular check passes on to the next (:func:`alarm_at`)."""
    return _log(rho_bar) > step_limit(dt)


def alarms(rho_bar: np.ndarray, dt: float, regular: np.ndarray | None = None) -> np.ndarray:
    """:func:`alarm_at` at every check of a series (booleans); ``regular`` marks the regular checks (default all)."""
    out = np.zeros(rho_bar.size, dtype=bool)
    before = False
    for i in range(rho_bar.size):
        out[i] = alarm_at(float(rho_bar[i]), before, dt)
        if regular is None or regular[i]:
            before = over(float(rho_bar[i]), dt)
    return out


class MarginSeries:
    """A lane's margin as a low-rate signal: step, ρ, ρ_fast, ρ̄ and the term of ρ̄ at every check.

    Memory is bounded by the horizon and the check rate (``config.ScenarioConfig.margin_rate``): at most
    3600 s × 50 Hz = 180,000 checks of 21 bytes.

    Parameters
    ----------
    dt : float
        Time step [s], to turn steps into times and ρ̄ into a growth rate.
    every : int
        Steps between the regular checks (``Simulation.margin_every``; 0: every check counts as regular). The
        others follow a rule birth (:func:`alarm_at` passes only a regular check's state on).
    """

    COLUMNS = ("_step", "_rho", "_fast", "_bar", "_term")

    def __init__(self, dt: float, every: int = 0) -> None:
        self.dt = dt
        self.every = every
        self._limit = step_limit(dt)
        self.n = 0
        self._step = np.empty(64, dtype=np.int64)
        self._rho = np.empty(64, dtype=np.float32)
        self._fast = np.empty(64, dtype=np.float32)
        self._bar = np.empty(64, dtype=np.float32)
        self._term = np.empty(64, dtype=np.int8)
        self.max_rho = -math.inf
        self.max_step = -1
        self.max_term = ""
        self.first_above_step = -1
        self.max_bar = -math.inf
        self.first_alarm_step = -1
        self.alarm_term = ""
        self.alarm_escape = False  # the first alarm was a rule birth's look-ahead escaping (ρ̄ = ∞, ρ finite)
        self._before = False  # the previous regular check's ρ̄ was over the limit
        self._level = "ok"

    def append(self, step: int, rho: float, rho_fast: float, rho_bar: float, term: int) -> None:
        """Record one check at ``step``: ρ, ρ_fast, ρ̄ and the index in ``TERMS`` of the term of ρ̄."""
        if self.n == self._step.size:
            for name in self.COLUMNS:
                a = getattr(self, name)
                setattr(self, name, np.concatenate([a, np.empty_like(a)]))
        i = self.n
        self._step[i], self._rho[i], self._fast[i], self._bar[i], self._term[i] = step, rho, rho_fast, rho_bar, term
        self.n += 1
        if not rho <= self.max_rho:
            self.max_rho, self.max_step, self.max_term = rho, step, TERMS[term]
        if not rho_bar <= self.max_bar:
            self.max_bar = rho_bar
        if self.first_above_step < 0 and not rho <= 1.0 + UNIT_TOL:
            self.first_above_step = step
        log_bar = _log(rho_bar)
        alarm = _alarm(log_bar, self._before, self._limit)
        if self.every <= 0 or check_due(step, self.every):  # a regular check, not a birth's
            self._before = log_bar > self._limit
        if self.first_alarm_step < 0 and alarm:
            self.first_alarm_step, self.alarm_term = step, TERMS[term]
            self.alarm_escape = math.isinf(rho_bar) and math.isfinite(rho)
        self._level = "unstable" if alarm else ("warn" if rho_bar > 1.0 + UNIT_TOL else "ok")

    @property
    def level(self) -> str | None:
        """The level of the latest check, None before the first.

        ``unstable`` where :func:`alarm_at` alarms, ``warn`` where ρ̄ > 1, else ``ok``.
        """
        return self._level if self.n else None

    @property
    def first_above(self) -> float | None:
        """Time ρ first exceeded 1 [s], or None."""
        return None if self.first_above_step < 0 else self.first_above_step * self.dt

    @property
    def first_alarm(self) -> float | None:
        """Time of the first alarm (:func:`alarm_at`) [s], or None."""
        return None if self.first_alarm_step < 0 else self.first_alarm_step * self.dt

    def since(self, start: int) -> dict[str, list]:
        """The checks from index ``start`` on, as JSON-ready columns (those of :meth:`arrays`, term names)."""
        cols = self.arrays(start)
        return {k: (v.tolist() if k != "term" else [TERMS[i] for i in v]) for k, v in cols.items()}

    def arrays(self, start: int = 0) -> dict[str, np.ndarray]:
        """The checks from index ``start`` on: ``t`` [s], ``rho``, ``rho_fast``, ``rho_bar``, ``term`` (index)."""
        sl = slice(start, self.n)
        return {
            "t": self._step[sl] * self.dt,
            "rho": self._rho[sl].astype(np.float64),
            "rho_fast": self._fast[sl].astype(np.float64),
            "rho_bar": self._bar[sl].astype(np.float64),
            "term": self._term[sl].astype(np.int64),
        }

    def summary(self) -> dict[str, float | str | None]:
        """The run so far: the largest ρ, its time and term, the first ρ > 1 and the alarm.

        Keys ``max``, ``max_t`` [s], ``max_term``, ``first_above_1`` [s] (None if ρ never exceeded 1), ``max_rate``
        (largest ln ρ̄ / dt [1/s]), ``first_alarm`` [s] and ``alarm_term`` (None if the alarm never fired).
        """
        if self.n == 0:
            return dict.fromkeys(("max", "max_t", "max_term", "first_above_1", "max_rate", "first_alarm", "alarm_term"))
        rate = growth_rate(self.max_bar, self.dt)
        return {
            "max": self.max_rho if math.isfinite(self.max_rho) else None,
            "max_t": self.max_step * self.dt,
            "max_term": self.max_term,
            "first_above_1": self.first_above,
            "max_rate": rate if math.isfinite(rate) else None,
            "first_alarm": self.first_alarm,
            "alarm_term": self.alarm_term or None,
        }
