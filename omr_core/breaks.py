r"""Break on event: find the exact step of the next rule birth or divergence, and explain a rule birth.

A viewing aid, not a run event (docs/protocol.md §5.4): the run stops at a step boundary, and continuing from
there gives the same run bit for bit. The kernel is not changed and costs the same when no break is armed: the
engine looks ahead on copies of the lanes (:meth:`~omr_core.engine.Simulation.dry_run`), reads where the event
happens (a rule's creation step ``born``, a lane's divergence step), and the run is then advanced exactly to the
end of that step.

A rule birth is explained with the numbers of Algorithm 1 (method.md §5) at the step it happened:

- the input x1 = ω_i of that step;
- the membership functions (10) before the birth (every rule but the new one) and after it (with the new rule
  c_new = x1 + offset, σ_new = width);
- the growth criterion of step 3, M_max = max_k μ_k(x1) < Mt (M_max := 0 when N = 0), over the rules before;
- the accessed rules R_tab1 = {k : μ_k(x1) > Mt1} of step 4 (the engine's own access list of that step) and
  the local search window x1 ± W, W = σ_max·√ln(1/Mt1).

References
----------
.. [1] P. Qin, T. Zhao, Y. Zhang, Entropy 25(2):248 (2023), eqs. (9)-(11), Alg. 1; method.md §5.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _kernel as K
from .engine import CHUNK, Simulation
from .fuzzy import access_window

KINDS = ("rule_birth", "divergence", "replan")


@dataclass(frozen=True)
class Birth:
    """A rule born in one lane's network for one wheel: where, and the input that triggered it."""

    lane: int
    wheel: int  # 0..3
    step: int  # the step whose Algorithm 1 grew the rule
    x: float  # x1 = ω_i at that step [rad/s]
    rule_id: int


@dataclass(frozen=True)
class Stop:
    """The first event ahead: the run should advance ``to_step - step_index`` steps, then pause.

    ``step`` is the step the event happened in (a birth's step, a divergence's failing step); the run stops
    after it, at ``to_step = step + 1``.
    """

    step: int
    kind: str
    births: tuple[Birth, ...] = ()
    diverged: tuple[int, ...] = ()

    @property
    def to_step(self) -> int:
        """The step index at which the run pauses."""
        return self.step + 1


def next_stop(sim: Simulation, n: int, births: bool, divergence: bool) -> Stop | None:
    """The first rule birth or divergence within the next ``n`` steps (at most ``engine.CHUNK``), or None.

    Parameters
    ----------
    sim : Simulation
        The run; it is not changed.
    n : int
        Steps to look ahead.
    births, divergence : bool
        Which events to look for.

    Returns
    -------
    Stop or None
        The earliest step with an event (every lane's events of that step), or None if there is none.
    """
    if not (births or divergence) or n <= 0:
        return None
    k0 = sim.step_index
    shadows, qw = sim.dry_run(n)
    found: dict[int, tuple[list[Birth], list[int]]] = {}
    for j, (lane, ahead) in enumerate(zip(sim.lanes, shadows, strict=True)):
        if births:
            for i in range(4):
                first = int(lane.rules["n_rules"][i])  # the id of the first rule born ahead
                if int(ahead.rules["n_rules"][i]) > first:
                    pos = int(np.flatnonzero(ahead.rules["rule_id"][i, : ahead.rules["n_rules"][i]] == first)[0])
                    b = int(ahead.rules["born"][i, pos])
                    x = float(lane.state[3 + i] if b == k0 else qw[b - k0 - 1, j, 3 + i])  # ω_i before step b
                    found.setdefault(b, ([], []))[0].append(Birth(j, i, b, x, first))
        if divergence and lane.status != "diverged" and ahead.status == "diverged":
            d = int(round(ahead.diverged_at / sim.dt))  # the failing step (the state stays before it)
            found.setdefault(d, ([], []))[1].append(j)
    if not found:
        return None
    step = min(found)
    born, diverged = found[step]
    return Stop(step, "rule_birth" if born else "divergence", tuple(born), tuple(diverged))


def advance_to_event(sim: Simulation, n: int, births: bool, divergence: bool, window: int = 1024) -> Stop | None:
    """Advance up to ``n`` steps, or fewer: to the end of the step of the first rule birth or divergence.

    The look-ahead window starts at ``window`` steps and doubles while nothing happens (up to ``engine.CHUNK``),
    so right after a pause, when births come in quick succession, the run does not look a whole chunk ahead
    every time; the work stays within a few times the steps actually run.

    Parameters
    ----------
    sim : Simulation
        The run, advanced in place.
    n : int
        Steps to advance at most (clipped to the horizon).
    births, divergence : bool
        Which events stop the run.
    window : int
        The first look-ahead [steps].

    Returns
    -------
    Stop or None
        The event the run stopped after (it is then at ``stop.to_step``), or None if it ran all ``n`` steps.
    """
    end = min(sim.step_index + max(0, int(n)), sim.total_steps)
    while sim.step_index < end:
        m = min(window, CHUNK, end - sim.step_index, sim.steps_to_disturbance)  # the look-ahead stops there
        stop = next_stop(sim, m, births, divergence)
        if stop is not None:
            sim.advance(stop.to_step - sim.step_index)
            return stop
        sim.advance(m)
        window *= 2
    return None


def _mu(x: float, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Gaussian memberships μ_k(x) = exp(−((x − c_k)/σ_k)²), eq. (10)."""
    return np.exp(-(((x - centres) / widths) ** 2))


def birth_report(sim: Simulation, birth: Birth) -> dict[str, Any]:
    """The numbers of Algorithm 1 at a rule birth, read when the run has stopped right after its step.

    Parameters
    ----------
    sim : Simulation
        The run, paused at ``birth.step + 1`` (so the access list is that of the birth's step).
    birth : Birth
        From :func:`next_stop`.

    Returns
    -------
    dict
        Plain JSON: ``lane``, ``wheel`` (1..4), ``step``, ``t``, ``x``; ``new`` (id, centre, width, μ at x);
        ``before`` and ``after`` (id, centre, width: the membership functions, sorted by centre); ``criterion``
        (M_max over the rules before, the id of the best-matching rule, Mt, and whether M_max < Mt);
        ``access`` (Mt1, the window's σ_max, half-width W and bounds, the rules within it, the accessed rules'
        ids with their μ and normalised ζ, eq. (11)).
    """
    if sim.step_index != birth.step + 1:
        raise ValueError(f"the run is at step {sim.step_index}; a birth at step {birth.step} is read at step + 1")
    lane = sim.lanes[birth.lane]
    r, i, x = lane.rules, birth.wheel, birth.x
    n = int(r["n_rules"][i])
    ids, centres, widths = r["rule_id"][i, :n], r["centres"][i, :n], r["widths"][i, :n]
    pos = int(np.flatnonzero(ids == birth.rule_id)[0])
    old = np.arange(n) != pos
    mu_old = _mu(x, centres[old], widths[old])
    best = int(np.argmax(mu_old)) if mu_old.size else -1
    m_max = float(mu_old[best]) if mu_old.size else 0.0  # Alg. 1, step 2: M_max := 0 when N = 0
    mt, mt1 = float(lane.lp[K.LP_MT]), float(lane.lp[K.LP_MT1])
    sigma_max = float(widths.max())
    half = float(access_window(sigma_max, mt1))
    inside = np.abs(centres - x) <= half
    acc = r["acc_idx"][i, : r["acc_n"][i]]

    def rules(mask: np.ndarray) -> dict[str, list]:
        return {"id": ids[mask].tolist(), "centre": centres[mask].tolist(), "width": widths[mask].tolist()}

    return {
        "lane": birth.lane,
        "wheel": i + 1,
        "step": birth.step,
        "t": birth.step * sim.dt,
        "x": x,
        "new": {
            "id": birth.rule_id,
            "centre": float(centres[pos]),
            "width": float(widths[pos]),
            "mu": float(_mu(x, centres[pos], widths[pos])),
        },
        "before": rules(old),
        "after": rules(np.ones(n, dtype=bool)),
        "criterion": {
            "m_max": m_max,
            "best_id": int(ids[old][best]) if best >= 0 else None,
            "Mt": mt,
            "grows": m_max < mt,
        },
        "access": {
            "Mt1": mt1,
            "sigma_max": sigma_max,
            "half_width": half,
            "lo": x - half,
            "hi": x + half,
            "in_window": ids[inside].tolist(),
            "id": ids[acc].tolist(),
            "mu": _mu(x, centres[acc], widths[acc]).tolist(),
            "zeta": r["acc_zeta"][i, : r["acc_n"][i]].tolist(),
        },
    }


def divergence_report(sim: Simulation, lane: int) -> dict[str, Any]:
    """A diverged lane at a divergence break: its index, the time of its last finite step and the reason."""
    ln = sim.lanes[lane]
    return {"lane": lane, "diverged_at": ln.diverged_at, "reason": ln.reason}
