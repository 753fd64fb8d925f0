"""How well the stability margin (method.md §10) predicts divergence: a grid of runs over H, Γr, dt and F scale.

Each run is one SOFNN-SMC lane on eq. (28) (preset ``fig8_figure_eight``) or eq. (30)
(``fig12_large_figure_eight``), to the horizon 8π or until it diverges (the engine's definition: τ or F not
finite, |ω| ≥ 1e5 rad/s or |X|, |Y| ≥ 1e4 m). The indicators are read from the checks the engine recorded while
the lane ran (``Simulation.margins``); the page's alarm is ``omr_core.margin.alarms``. Printed:

- of the runs that diverge, the share warned at a check before the divergence, and the median warning time
  (divergence time minus the first alarm); also the share warned before ‖s‖ first exceeded 100 rad/s in the
  recorded samples (a stricter reference: the engine's bound is reached seconds after the blow-up);
- of the runs that do not diverge, the share with no alarm at any check (and of those still tracking);
- the alarm's growth-rate limit fitted on one trajectory's runs and scored on the other's;
- with ``--list``, every miss and false alarm, and what each falsely alarmed lane does when run 3 horizons.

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
    """One run (of the grid or the held-out set) and what the margin showed."""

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
    label: str = ""  # what the held-out draw was (its family and parameters)
    every: int = 0  # steps between the regular checks (the others follow a rule birth)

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
    return run_config(config(eq, H, Gamma_r, dt, scale, margin_rate), eq, "")


def run_config(cfg: RunConfig, eq: str, label: str) -> Outcome:
    """Run lane 0 of a configuration to its horizon (or divergence) and keep its margin checks."""
    sim = Simulation(cfg)
    sim.run_to_end()
    lane = sim.lanes[0]
    m = sim.margins(0)
    diverged = lane.status == "diverged"
    sc, lc = cfg.scenario, cfg.lanes[0]
    T = sc.horizon
    r = sim.stability(0)
    cols = sim.samples()
    n = len(cols["t"]) if not diverged else int(np.searchsorted(cols["t"], lane.kernel_steps * sim.dt))
    s_norm = np.sqrt(sum(cols[f"L0.s{i}"][:n] ** 2 for i in range(1, 5)))
    return Outcome(
        eq,
        lc.H[0],
        lc.Gamma_r,
        sc.dt,
        sc.uncertainty.scale,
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
        label,
        sim.margin_every,
    )


# --- the held-out set: drawn at random (seeded), by another procedure than the grid the limits were set on -------

HELD_OUT_FAMILIES = (
    "outer gains at coarse dt",
    "plant changes",
    "readings B and C",
    "other trajectories and dt",
    "kicks and noise near the defaults",
)
HELD_PRESETS = ("fig15_line_preview", "fig16_circle_preview", "fig12_large_figure_eight", "fig8_figure_eight")


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def held_out_config(family: str, rng: np.random.Generator, margin_rate: float) -> tuple[RunConfig, str, str]:
    """One random run of a held-out family: (configuration, preset label, what was drawn).

    Families: the outer gains k up to 1000 at dt 5e-4..2.5e-3 (H kept below its explicit-Euler limit); a
    friction, mass or inertia step of the plant mid-run; readings B and C with their own slopes; the line and
    circle presets at dt up to 1e-3 with F-scale steps and ramps; moderate settings near the defaults with a kick
    or sensor noise (the lanes a class runs, most of which should stay quiet). Every draw uses the lane the preset races
    (SOFNN-SMC, or SMC for a quarter of the draws) and the preset's own horizon.
    """
    name = (
        HELD_PRESETS[rng.integers(len(HELD_PRESETS))]
        if family != "other trajectories and dt"
        else (HELD_PRESETS[rng.integers(2)])
    )
    cfg = get_preset(name)
    want = "smc" if rng.uniform() < 0.25 else "sofnn_smc"
    lane = next((ln for ln in cfg.lanes if ln.controller == want), cfg.lanes[-1])
    sc = cfg.scenario
    unc = sc.uncertainty
    Iw = sc.robot.Iw
    upd: dict = {}
    dist: list[dict] = []
    if family == "outer gains at coarse dt":
        dt = _log_uniform(rng, 5e-4, 2.5e-3)
        k = _log_uniform(rng, 20.0, 1000.0)
        h = rng.uniform(0.2, 1.6) * Iw / dt
        upd = {"k1": k, "k2": k, "k3": k, "H": [h] * 4}
        unc = unc.model_copy(update={"scale": float(rng.choice([0.0, 0.3, 1.0]))})
        what = f"k={k:.3g} H={h:.3g}"
    elif family == "plant changes":
        dt = _log_uniform(rng, 1e-4, 5e-4)
        h = rng.uniform(10.0, 80.0)
        upd = {"H": [h] * 4}
        at = float(rng.uniform(1.0, 6.0))
        kind = rng.choice(["friction", "mass", "inertia"])
        if kind == "friction":
            change = {"kind": "friction", "mu": _log_uniform(rng, 0.3, 10.0), "ramp": float(rng.choice([0.0, 1.0]))}
        elif kind == "mass":
            change = {"kind": "mass", "m": _log_uniform(rng, 2.0, 60.0)}
        else:
            change = {"kind": "inertia", "Iz": _log_uniform(rng, 0.05, 3.0)}
        dist = [{"at": at, "disturbance": change}]
        what = f"H={h:.3g} {kind} {', '.join(f'{k}={v:.3g}' for k, v in change.items() if k != 'kind')} at {at:.2f} s"
    elif family == "readings B and C":
        dt = _log_uniform(rng, 5e-5, 2e-4)
        h = rng.uniform(10.0, 90.0)
        gr = _log_uniform(rng, 5e-6, 1e-3)
        upd = {"H": [h] * 4, "Gamma_r": gr}
        unc = unc.model_copy(update={"reading": str(rng.choice(["B", "C"])), "scale": rng.uniform(0.3, 2.0)})
        what = f"reading {unc.reading} scale={unc.scale:.2f} H={h:.3g} Γr={gr:.2g}"
    elif family == "kicks and noise near the defaults":
        dt = _log_uniform(rng, 5e-5, 2e-4)
        h = rng.uniform(10.0, 60.0)
        upd = {"H": [h] * 4, "Gamma_r": _log_uniform(rng, 5e-5, 1e-3), "k1": rng.uniform(1.0, 10.0)}
        upd["k2"] = upd["k1"]
        unc = unc.model_copy(update={"scale": rng.uniform(0.5, 1.5)})
        at = float(rng.uniform(1.0, 8.0))
        if rng.uniform() < 0.5:
            change = {"kind": "kick", "impulse": rng.uniform(1.0, 30.0), "direction": rng.uniform(-180.0, 180.0)}
        else:
            change = {"kind": "noise", "pose": rng.uniform(0.0, 0.003), "omega": rng.uniform(0.0, 0.3), "seed": 7}
        dist = [{"at": at, "disturbance": change}]
        what = (
            f"H={h:.3g} Γr={upd['Gamma_r']:.2g} k={upd['k1']:.2g} scale={unc.scale:.2f} {change['kind']} at {at:.2f} s"
        )
    else:
        dt = _log_uniform(rng, 1e-4, 1e-3)
        h = rng.uniform(0.1, 1.8) * Iw / dt
        upd = {"H": [h] * 4, "Gamma_r": _log_uniform(rng, 2e-5, 2e-3)}
        at = float(rng.uniform(0.5, 6.0))
        change = {"kind": "scale", "factor": rng.uniform(1.0, 6.0), "ramp": float(rng.choice([0.0, 2.0]))}
        dist = [{"at": at, "disturbance": change}]
        what = f"H={h:.3g} Γr={upd['Gamma_r']:.2g} F×{change['factor']:.2f} at {at:.2f} s (ramp {change['ramp']:g})"
    lane = lane.model_copy(update=upd)
    sc = sc.model_copy(update={"dt": dt, "uncertainty": unc, "margin_rate": margin_rate})
    data = {**cfg.model_dump(), "scenario": sc.model_dump(), "lanes": [lane.model_dump()], "disturbances": dist}
    return RunConfig.model_validate(data), name, f"{family}: {lane.controller} dt={dt:.2g} {what}"


def held_out(n_per_family: int, seed: int, margin_rate: float) -> list[tuple[RunConfig, str, str]]:
    """``n_per_family`` random draws of every held-out family (``held_out_config``), seeded."""
    rng = np.random.default_rng(seed)
    return [held_out_config(f, rng, margin_rate) for f in HELD_OUT_FAMILIES for _ in range(n_per_family)]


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
    """The page's alarm at each check (``omr_core.margin.alarms``; the regular checks are those at 1 + m·every)."""
    steps = np.round(o.t / o.dt).astype(np.int64)
    return mg.alarms(o.rho_bar, o.dt, (steps - 1) % max(o.every, 1) == 0)


INDICATORS = {
    "page alarm (margin.alarm_at)": page_alarm,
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


def bars(outcomes: list[Outcome], label: str) -> None:
    """The issue's bars for the page's alarm: divergences warned before they happen (and how many only at the first
    check, i.e. from the settings alone), the median lead time, and false alarms on healthy lanes."""
    warned, first_check, lead, false, lost = [], [], [], [], []
    for o in outcomes:
        first = _first(o, page_alarm(o))
        if o.diverged:
            hit = first is not None and first < o.t_div
            warned.append(hit)
            if hit:
                lead.append(o.t_div - first)
                first_check.append(first <= 1.5 * (o.t[0] if o.t.size else 0.0))
        elif o.wild:
            lost.append(first is not None)
        else:
            false.append(first is not None)
    med = f"{statistics.median(lead):.3g} s" if lead else "-"
    print(
        f"  {label}: warned {share(warned)} of divergences (median lead {med}; "
        f"{sum(first_check)} of the warned at the first check), false alarms on healthy lanes {share(false)}, "
        f"alarms on bounded lanes that lost tracking {share(lost)}"
    )


def run_held_out(n: int, seed: int, rate: float, threads: int, listing: bool) -> None:
    """Run and score the held-out set."""
    draws = held_out(n, seed, rate)
    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        outcomes = list(pool.map(lambda d: run_config(*d), draws))
    wall = time.perf_counter() - t0
    div = sum(o.diverged for o in outcomes)
    print(
        f"\nheld-out set: {len(outcomes)} random runs (seed {seed}, {n} per family: {', '.join(HELD_OUT_FAMILIES)}), "
        f"{div} diverge; margin checks at {rate:g} Hz, {wall:.0f} s wall"
    )
    bars(outcomes, "all held-out runs")
    for fam in HELD_OUT_FAMILIES:
        bars([o for o in outcomes if o.label.startswith(fam)], fam)
    if listing:
        for (cfg, _, _), o in zip(draws, outcomes, strict=True):
            first = _first(o, page_alarm(o))
            missed = o.diverged and not (first is not None and first < o.t_div)
            raised = not o.diverged and not o.wild and first is not None
            if missed or raised:
                print(
                    f"    {'missed' if missed else 'raised'}: {o.eq} {o.label}: t_div={o.t_div}, first alarm {first}, "
                    f"max ρ {o.rho.max() if o.rho.size else math.nan:.4g}, "
                    f"max ln ρ̄ per step {np.log(o.rho_bar).max() if o.rho_bar.size else math.nan:.3g}"
                    + (f"; {longer(cfg, o.eq)}" if raised else "")
                )


def longer(cfg: RunConfig, eq: str, factor: float = 3.0) -> str:
    """What a lane does when run ``factor`` times its horizon: diverged, or RMS of e_p over the second half."""
    sc = cfg.scenario.model_copy(update={"horizon": cfg.scenario.horizon * factor})
    o = run_config(cfg.model_copy(update={"scenario": sc}), eq, "")
    what = f"diverged at {o.t_div:.3g} s" if o.diverged else f"RMS e_p {o.rms_w * 1000:.3g} mm over its second half"
    return f"run {factor:g} horizons: {what}"


def main() -> None:
    """Run the grid and the held-out set and print the skill."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--margin-rate", type=float, default=None, help="checks per simulated second (default: config)")
    ap.add_argument("--quick", action="store_true", help="a 2-point smoke run")
    ap.add_argument("--list", action="store_true", help="list the runs the page's alarm missed or raised on")
    ap.add_argument("--set", choices=("grid", "held-out", "both"), default="both")
    ap.add_argument("--held-out-n", type=int, default=20, help="held-out runs per family")
    ap.add_argument("--seed", type=int, default=2023)
    args = ap.parse_args()
    rate = args.margin_rate if args.margin_rate is not None else get_preset(PRESETS["(28)"]).scenario.margin_rate
    points = list(itertools.product(PRESETS, *GRID.values()))
    if args.quick:
        points = [("(28)", 20.0, 2e-4, 1e-4, 1.0), ("(28)", 99.0, 2e-4, 1e-4, 1.0)]
    run_one(points[0], rate)  # compile or load the kernels first
    if args.set in ("grid", "both"):
        run_grid(points, rate, args.threads, args.list)
    if args.set in ("held-out", "both"):
        run_held_out(2 if args.quick else args.held_out_n, args.seed, rate, args.threads, args.list)


def run_grid(points: list[tuple], rate: float, threads: int, listing: bool) -> None:
    """Run and score the grid the alarm's limits were set on."""
    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        outcomes = list(pool.map(lambda p: run_one(p, rate), points))
    wall = time.perf_counter() - t0
    print(f"grid: {len(points)} runs (eqs. (28), (30) × {' × '.join(f'{k} {v}' for k, v in GRID.items())})")
    print(f"margin checks at {rate:g} Hz, {threads} threads, {wall:.0f} s wall")
    bars(outcomes, "grid")
    report(outcomes, "all runs")
    below = sum(o.ratios_ok for o in outcomes)
    print(f"runs with both explicit-Euler ratios below their limits: {below}/{len(outcomes)}")
    for eq in PRESETS:
        report([o for o in outcomes if o.eq == eq], f"eq. {eq}")
    separation(outcomes)
    cross_fit(outcomes)
    if listing:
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
