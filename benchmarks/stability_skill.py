"""How well the one-step margin ρ (method.md §10) predicts divergence: a grid of runs over H, Γr, dt and F scale.

Each run is one SOFNN-SMC lane on eq. (28) (preset ``fig8_figure_eight``) or eq. (30)
(``fig12_large_figure_eight``), to the horizon 8π or until it diverges. Printed:

- of the runs that diverge, the share whose ρ exceeded 1 at a check before the divergence, and the median
  warning time (divergence time minus the first such check);
- of the runs that do not diverge, the share whose ρ stayed ≤ 1 at every check;
- the same two shares for the other indicators the engine records (ρ_fast > 0.95, "warn"), and per group.

Runs go in parallel threads (the kernel releases the GIL). Usage::

    python benchmarks/stability_skill.py [--threads 2] [--margin-rate 10] [--quick]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from omr_core import Simulation, get_preset
from omr_core.config import RunConfig, stability_ratios
from omr_core.margin import WARN

PRESETS = {"(28)": "fig8_figure_eight", "(30)": "fig12_large_figure_eight"}
GRID = {
    "H": (20.0, 60.0, 90.0, 99.0, 110.0),
    "Gamma_r": (2e-4, 2e-5, 7e-6),
    "dt": (1e-4, 2e-4),
    "scale": (0.5, 1.0, 2.0),
}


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
    first_above: float | None
    first_warn: float | None
    max_rho: float
    ratios_ok: bool
    margin_share: float  # wall time in margin checks / wall time in the kernel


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
    """Run one grid point to its horizon (or divergence) and summarise its margin checks."""
    eq, H, Gamma_r, dt, scale = point
    cfg = config(eq, H, Gamma_r, dt, scale, margin_rate)
    sim = Simulation(cfg)
    sim.run_to_end()
    lane = sim.lanes[0]
    m = sim.margins(0)
    diverged = lane.status == "diverged"
    t_div = lane.kernel_steps * sim.dt if diverged else None
    warn = np.flatnonzero((m["rho_fast"] > WARN) | (m["rho"] > 1.0))
    r = stability_ratios(cfg.scenario, cfg.lanes[0])
    summary = sim.margin_summary(0)
    return Outcome(
        eq,
        H,
        Gamma_r,
        dt,
        scale,
        diverged,
        t_div,
        summary["first_above_1"],
        float(m["t"][warn[0]]) if warn.size else None,
        summary["max"] if summary["max"] is not None else float("inf"),
        r["inner"] < r["inner_limit"] and r["adaptation"] < r["adaptation_limit"],
        lane.margin_seconds / max(lane.kernel_seconds, 1e-12),
    )


def share(xs: list[bool]) -> str:
    """A share as 'k/n (p %)'."""
    return f"{sum(xs)}/{len(xs)} ({100 * sum(xs) / max(len(xs), 1):.0f} %)" if xs else "0/0"


def report(outcomes: list[Outcome], label: str) -> None:
    """Print the skill of ρ > 1 and of the warning level over ``outcomes``."""
    div = [o for o in outcomes if o.diverged]
    stable = [o for o in outcomes if not o.diverged]
    caught = [o.first_above is not None and o.first_above < o.t_div for o in div]
    warned = [o.first_warn is not None and o.first_warn < o.t_div for o in div]
    lead = [o.t_div - o.first_above for o, c in zip(div, caught, strict=True) if c]
    lead_w = [o.t_div - o.first_warn for o, c in zip(div, warned, strict=True) if c]
    quiet = [o.first_above is None for o in stable]
    quiet_w = [o.first_warn is None for o in stable]
    med = f"{statistics.median(lead):.3g} s" if lead else "-"
    med_w = f"{statistics.median(lead_w):.3g} s" if lead_w else "-"
    print(f"{label}: {len(outcomes)} runs, {len(div)} diverge, {len(stable)} do not")
    print(f"  ρ > 1 before divergence        {share(caught):>16}   median warning {med}")
    print(f"  ρ ≤ 1 throughout (stable runs) {share(quiet):>16}")
    print(f"  warn (ρ_fast > {WARN} or ρ > 1) before divergence {share(warned)}   median warning {med_w}")
    print(f"  no warn throughout (stable runs)  {share(quiet_w)}")


def main() -> None:
    """Run the grid and print the skill."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--margin-rate", type=float, default=None, help="checks per simulated second (default: config)")
    ap.add_argument("--quick", action="store_true", help="a 2-point smoke run")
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
    print(f"grid: {len(points)} runs, margin checks at {rate:g} Hz, {args.threads} threads, {wall:.0f} s wall")
    report(outcomes, "all")
    report([o for o in outcomes if o.ratios_ok], "both explicit-Euler ratios below their limits")
    for eq in PRESETS:
        report([o for o in outcomes if o.eq == eq], f"eq. {eq}")
    missed = [o for o in outcomes if o.diverged and not (o.first_above is not None and o.first_above < o.t_div)]
    false = [o for o in outcomes if not o.diverged and o.first_above is not None]
    for name, rows in (("diverged without ρ > 1 first", missed), ("ρ > 1 but did not diverge", false)):
        print(f"{name}: {len(rows)}")
        for o in rows:
            print(
                f"  eq. {o.eq} H={o.H:g} Γr={o.Gamma_r:g} dt={o.dt:g} scale={o.scale:g}: t_div={o.t_div}, "
                f"first ρ>1 {o.first_above}, max ρ {o.max_rho:.4g}"
            )
    print(f"margin checks' wall time / kernel wall time: median {statistics.median(o.margin_share for o in outcomes):.3f}")


if __name__ == "__main__":
    main()
