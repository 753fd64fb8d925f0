"""How well the stability margin (method.md §10) predicts divergence: a grid of runs over H, Γr, dt and F scale.

Each run is one SOFNN-SMC lane on eq. (28) (preset ``fig8_figure_eight``) or eq. (30)
(``fig12_large_figure_eight``), to the horizon 8π or until it diverges (the engine's definition: τ or F not
finite, |ω| ≥ 1e5 rad/s or |X|, |Y| ≥ 1e4 m). The indicators are read from the checks the engine recorded while
the lane ran (``Simulation.margins``); the page's alarm is ``omr_core.margin.level`` = "unstable". Printed:

- of the runs that diverge, the share warned at a check before the divergence, and the median warning time
  (divergence time minus the first alarm); also the share warned before ‖s‖ first exceeded 100 rad/s in the
  recorded samples (a stricter reference: the engine's bound is reached seconds after the blow-up);
- of the runs that do not diverge, the share with no alarm at any check (and of those still tracking);
- the alarm's growth-rate limit fitted on one trajectory's runs and scored on the other's.

Runs go in parallel threads (the kernel releases the GIL). Usage::

    python benchmarks/stability_skill.py [--threads 2] [--margin-rate 10] [--quick]
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from omr_core import Simulation, get_preset
from omr_core import margin as mg
from omr_core.config import RunConfig
from omr_core.margin import RATE_LIMIT, UNIT_TOL

PRESETS = {"(28)": "fig8_figure_eight", "(30)": "fig12_large_figure_eight"}
GRID = {
    "H": (20.0, 60.0, 90.0, 99.0),
    "Gamma_r": (2e-4, 2e-5, 7e-6),
    "dt": (5e-5, 1e-4),
    "scale": (0.5, 1.0, 2.0),
}
WILD_RMS = 0.05  # [m] a run that does not diverge but tracks worse than this over [T/2, T] has lost tracking
BLOW_UP = 100.0  # [rad/s] ‖s‖ above this in a recorded sample: the stricter reference time of a divergence
FIT_RATES = np.geomspace(30.0, 3000.0, 41)  # [1/s] candidate growth-rate limits for the fit


@dataclass(frozen=True)
class Outcome:
    """One run of the grid and what the margin showed."""

    eq: str
    H: float
    Gamma_r: float
    dt: float
    scale: float
    diverged: bool
    t_div: float | None
    rms_w: float  # RMS of e_p over [T/2, T] [m] (nan if diverged)
    ratios_ok: bool
    t: np.ndarray  # check times [s]
    rho: np.ndarray
    rho_fast: np.ndarray
    rho_bar: np.ndarray
    s_t: np.ndarray  # recorded sample times [s] (200 Hz)
    s_norm: np.ndarray  # ‖s‖ at those samples [rad/s]

    @property
    def t_blow(self) -> float | None:
        """First recorded sample with ‖s‖ > ``BLOW_UP`` [s], None if none."""
        hit = np.flatnonzero(self.s_norm > BLOW_UP)
        return float(self.s_t[hit[0]]) if hit.size else None

    @property
    def wild(self) -> bool:
        """Bounded (not diverged) but not tracking: RMS_w(e_p) above ``WILD_RMS``."""
        return not self.diverged and not self.rms_w <= WILD_RMS


def config(eq: str, H: float, Gamma_r: float, dt: float, scale: float, margin_rate: float) -> RunConfig:
    """One SOFNN-SMC lane of the preset with the grid point's parameters."""
    cfg = get_preset(PRESETS[eq])
    lane = next(lane for lane in cfg.lanes if lane.controller == "sofnn_smc")
    lane = lane.model_copy(update={"H": [H] * 4, "Gamma_r": Gamma_r})
    sc = cfg.scenario
    unc = sc.uncertainty.model_copy(update={"scale": scale})
    sc = sc.model_copy(update={"dt": dt, "uncertainty": unc, "margin_rate": margin_rate})
    return RunConfig.model_validate({**cfg.model_dump(), "scenario": sc.model_dump(), "lanes": [lane.model_dump()]})


def run_one(point: tuple, margin_rate: float) -> Outcome:
    """Run one grid point to its horizon (or divergence) and keep its margin checks."""
    eq, H, Gamma_r, dt, scale = point
    cfg = config(eq, H, Gamma_r, dt, scale, margin_rate)
    sim = Simulation(cfg)
    sim.run_to_end()
    lane = sim.lanes[0]
    m = sim.margins(0)
    diverged = lane.status == "diverged"
    T = cfg.scenario.horizon
    r = sim.stability(0)
    cols = sim.samples()
    n = len(cols["t"]) if not diverged else int(np.searchsorted(cols["t"], lane.kernel_steps * sim.dt))
    s_norm = np.sqrt(sum(cols[f"L0.s{i}"][:n] ** 2 for i in range(1, 5)))
    return Outcome(
        eq,
        H,
        Gamma_r,
        dt,
        scale,
        diverged,
        lane.kernel_steps * sim.dt if diverged else None,
        math.nan if diverged else sim.metrics(0, T / 2, T)["rms_e_p"],
        r["inner"] < r["inner_limit"] and r["adaptation"] < r["adaptation_limit"],
        m["t"],
        m["rho"],
        m["rho_fast"],
        m["rho_bar"],
        cols["t"][:n],
        s_norm,
    )


def _first(o: Outcome, alarm: np.ndarray | tuple) -> float | None:
    """The first alarm time of an indicator: a boolean per check, or (times, alarm, ...) pairs of series."""
    pairs = [(o.t, alarm)] if isinstance(alarm, np.ndarray) else list(zip(alarm[::2], alarm[1::2], strict=True))
    hits = [float(t[np.flatnonzero(a)[0]]) for t, a in pairs if a.any()]
    return min(hits) if hits else None


def _runs(alarm: np.ndarray, n: int) -> np.ndarray:
    """True where ``alarm`` has held for the last ``n`` checks in a row."""
    out = alarm.copy()
    for k in range(1, n):
        out[k:] &= alarm[:-k]
        out[:k] = False
    return out


def s_growth(o: Outcome, rate: float, floor: float = 1.0, window: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(sample times, alarm) where ‖s‖ grew faster than ``rate`` [1/s] over the last ``window`` samples and
    exceeds ``floor`` [rad/s]: an exponential escape seen in the recorded signal itself."""
    s = np.maximum(o.s_norm, 1e-300)
    g = np.zeros_like(s)
    if s.size > window:
        dt = o.s_t[window:] - o.s_t[:-window]
        g[window:] = np.log(s[window:] / s[:-window]) / np.maximum(dt, 1e-12)
    return o.s_t, (g > rate) & (s > floor)


def growth(o: Outcome, rho: np.ndarray) -> np.ndarray:
    """ln ρ / dt per check [1/s] (∞ where ρ is not finite)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.log(rho) / o.dt
    return np.where(np.isfinite(rho), g, np.inf)


def page_alarm(o: Outcome) -> np.ndarray:
    """The page's alarm at each check: ``omr_core.margin.level`` is "unstable"."""
    return np.array([mg.level(b, o.dt) == "unstable" for b in o.rho_bar], dtype=bool)


INDICATORS = {
    f"page alarm: ln ρ̄ / dt > {RATE_LIMIT:g} /s": page_alarm,
    "ρ > 1 at a check": lambda o: o.rho > 1.0 + UNIT_TOL,
    "ρ̄ > 1 at a check": lambda o: o.rho_bar > 1.0 + UNIT_TOL,
    "ρ > 1 or ρ_fast > 0.95 (old warning)": lambda o: (o.rho > 1.0 + UNIT_TOL) | (o.rho_fast > 0.95),
    "ρ > 1 at 2 checks in a row": lambda o: _runs(o.rho > 1.0 + UNIT_TOL, 2),
    f"ln ρ / dt > {RATE_LIMIT:g} /s (no envelope)": lambda o: growth(o, o.rho) > RATE_LIMIT,
    "‖s‖ growth > 100 /s over 20 ms": lambda o: s_growth(o, 100.0),
}


def share(xs: list[bool]) -> str:
    """A share as 'k/n (p %)'."""
    return f"{sum(xs)}/{len(xs)} ({100 * sum(xs) / len(xs):.0f} %)" if xs else "0/0"


def skill(outcomes: list[Outcome], alarm: Callable[[Outcome], np.ndarray]) -> tuple[str, str, str, str, str]:
    """(caught divergences, median warning time, caught before the blow-up, quiet stable runs, quiet stable runs
    that kept tracking)."""
    caught, lead, early, quiet, quiet_tracking = [], [], [], [], []
    for o in outcomes:
        first = _first(o, alarm(o))
        if o.diverged:
            hit = first is not None and first < o.t_div
            caught.append(hit)
            blow = o.t_blow if o.t_blow is not None else o.t_div
            early.append(first is not None and first < blow)
            if hit:
                lead.append(o.t_div - first)
        else:
            quiet.append(first is None)
            if not o.wild:
                quiet_tracking.append(first is None)
    med = f"{statistics.median(lead):.3g} s" if lead else "-"
    return share(caught), med, share(early), share(quiet), share(quiet_tracking)


def report(outcomes: list[Outcome], label: str) -> None:
    """Print the skill of every indicator over ``outcomes``."""
    div = sum(o.diverged for o in outcomes)
    wild = sum(o.wild for o in outcomes)
    print(
        f"\n{label}: {len(outcomes)} runs; {div} diverge, {len(outcomes) - div} do not "
        f"({wild} of them bounded but lost tracking, RMS_w e_p > {WILD_RMS * 1000:g} mm)"
    )
    print(
        f"  {'indicator':38} {'warned before divergence':>25} {'median warning':>14} "
        f"{f'before ‖s‖ > {BLOW_UP:g}':>17} {'quiet (no divergence)':>22} {'quiet (tracking)':>17}"
    )
    for name, alarm in INDICATORS.items():
        caught, med, early, quiet, quiet_tracking = skill(outcomes, alarm)
        print(f"  {name:38} {caught:>25} {med:>14} {early:>17} {quiet:>22} {quiet_tracking:>17}")


def balanced(outcomes: list[Outcome], limit: float) -> float:
    """Mean of the warned share of divergences and the quiet share of the others, alarm ln ρ̄ / dt > limit."""
    caught, quiet = [], []
    for o in outcomes:
        first = _first(o, growth(o, o.rho_bar) > limit)
        if o.diverged:
            caught.append(first is not None and first < o.t_div)
        else:
            quiet.append(first is None)
    return (np.mean(caught) if caught else 1.0) / 2 + (np.mean(quiet) if quiet else 1.0) / 2


def fit_limit(outcomes: list[Outcome]) -> float:
    """The growth-rate limit with the best balanced skill on ``outcomes``: the geometric middle of the best ones."""
    scores = np.array([balanced(outcomes, g) for g in FIT_RATES])
    best = FIT_RATES[scores >= scores.max() - 1e-12]
    return float(np.sqrt(best[0] * best[-1]))


def separation(outcomes: list[Outcome]) -> None:
    """The largest ln ρ̄ / dt of the runs that kept tracking against the smallest of the runs that did not."""

    def top(o: Outcome) -> float:
        return float(growth(o, o.rho_bar).max()) if o.rho_bar.size else -math.inf

    calm = [top(o) for o in outcomes if not o.diverged and not o.wild]
    lost = [top(o) for o in outcomes if o.diverged or o.wild]
    print(
        f"\nlargest ln ρ̄ / dt over a run: at most {max(calm):.0f} /s on the {len(calm)} runs that kept tracking, "
        f"at least {min(lost):.0f} /s on the {len(lost)} that diverged or lost tracking (alarm {RATE_LIMIT:g} /s)"
    )


def cross_fit(outcomes: list[Outcome]) -> None:
    """Fit the alarm's limit on one trajectory's runs, score it on the other's (and the engine's limit on both)."""
    print(f"\nthe alarm's growth-rate limit fitted on one trajectory, scored on the other (engine: {RATE_LIMIT:g} /s)")
    for fit_eq, test_eq in (("(28)", "(30)"), ("(30)", "(28)")):
        fit = [o for o in outcomes if o.eq == fit_eq]
        test = [o for o in outcomes if o.eq == test_eq]
        g = fit_limit(fit)
        caught, med, early, quiet, _ = skill(test, lambda o, g=g: growth(o, o.rho_bar) > g)
        print(
            f"  fitted on eq. {fit_eq}: {g:.0f} /s; on eq. {test_eq}: warned {caught} (median {med}), "
            f"before ‖s‖ > {BLOW_UP:g}: {early}, quiet {quiet}"
        )


def main() -> None:
    """Run the grid and print the skill."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--margin-rate", type=float, default=None, help="checks per simulated second (default: config)")
    ap.add_argument("--quick", action="store_true", help="a 2-point smoke run")
    ap.add_argument("--list", action="store_true", help="list the runs the page's alarm missed or raised on")
    args = ap.parse_args()
    rate = args.margin_rate if args.margin_rate is not None else get_preset(PRESETS["(28)"]).scenario.margin_rate
    points = list(itertools.product(PRESETS, *GRID.values()))
    if args.quick:
        points = [("(28)", 20.0, 2e-4, 1e-4, 1.0), ("(28)", 99.0, 2e-4, 1e-4, 1.0)]
    t0 = time.perf_counter()
    run_one(points[0], rate)  # compile or load the kernels first
    with ThreadPoolExecutor(args.threads) as pool:
        outcomes = list(pool.map(lambda p: run_one(p, rate), points))
    wall = time.perf_counter() - t0
    print(f"grid: {len(points)} runs (eqs. (28), (30) × {' × '.join(f'{k} {v}' for k, v in GRID.items())})")
    print(f"margin checks at {rate:g} Hz, {args.threads} threads, {wall:.0f} s wall")
    report(outcomes, "all runs")
    below = sum(o.ratios_ok for o in outcomes)
    print(f"runs with both explicit-Euler ratios below their limits: {below}/{len(outcomes)}")
    for eq in PRESETS:
        report([o for o in outcomes if o.eq == eq], f"eq. {eq}")
    separation(outcomes)
    cross_fit(outcomes)
    if args.list:
        alarm = next(iter(INDICATORS.values()))
        for o in outcomes:
            first = _first(o, alarm(o))
            missed = o.diverged and not (first is not None and first < o.t_div)
            false = not o.diverged and first is not None
            if missed or false:
                print(
                    f"  {'missed' if missed else 'raised'}: eq. {o.eq} H={o.H:g} Γr={o.Gamma_r:g} dt={o.dt:g} "
                    f"scale={o.scale:g}: t_div={o.t_div}, ‖s‖ > {BLOW_UP:g} at {o.t_blow}, first alarm {first}, "
                    f"max ρ {o.rho.max():.4g}, max ln ρ̄/dt {growth(o, o.rho_bar).max():.4g} /s, "
                    f"RMS_w {o.rms_w * 1000:.3g} mm"
                )


if __name__ == "__main__":
    main()
