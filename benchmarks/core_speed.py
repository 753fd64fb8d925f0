"""Core speed figures (design.md §6), as medians over several runs.

Prints: closed-loop steps/s for one SOFNN-SMC lane and one SMC lane on eq. (30) at dt = 1e-4 (bar ≥ 1e6 for
SOFNN-SMC, one core); the wall time of eq. (28) for T = 8π with two lanes, recording and digest (bar ≤ 1 s);
and at 10, 100 and 1000 rules the membership evaluations per lookup (bar ≤ FR + ⌈log₂N⌉ + 3) and the time per
lookup. Run: ``python benchmarks/core_speed.py [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from numba import njit

from omr_core.config import RunConfig
from omr_core.engine import Simulation, warm
from omr_core.fuzzy import empty_rule_bases, grow_rule, rule_arrays, sofnn_output
from omr_core.scenarios import get_preset


def one_lane(preset: str, controller: str) -> RunConfig:
    cfg = get_preset(preset)
    lane = next(lane for lane in cfg.lanes if lane.controller == controller)
    return cfg.model_copy(update={"lanes": [lane]})


def lane_steps_per_second(cfg: RunConfig) -> float:
    sim = Simulation(cfg)
    sim.run_to_end()
    return sim.lanes[0].kernel_steps / sim.lanes[0].kernel_seconds


def race_wall(cfg: RunConfig) -> float:
    t0 = time.perf_counter()
    sim = Simulation(cfg)
    sim.run_to_end()
    sim.digest()
    return time.perf_counter() - t0


@njit(cache=True, nogil=True)
def _lookups(xs, centres, widths, theta, rule_id, born, n_rules, sigma_max, acc_idx, acc_zeta, acc_n):
    evals = 0
    fired = 0
    for k in range(xs.size):
        _, n_ev, _ = sofnn_output(
            0,
            xs[k],
            0.5,
            0.1,
            0.5,
            5.0,
            k,
            centres,
            widths,
            theta,
            rule_id,
            born,
            n_rules,
            sigma_max,
            acc_idx,
            acc_zeta,
            acc_n,
        )
        evals += n_ev
        fired += acc_n[0]
    return evals, fired


def lookup_figures(n_rules: int, n_lookups: int = 200_000) -> tuple[float, float, float, float]:
    """Membership evaluations and time per lookup in a rule base of ``n_rules`` spaced 2σ√ln2 apart."""
    rb = empty_rule_bases(max(n_rules, 16))
    spacing = 5.0 * math.sqrt(math.log(2.0)) * 0.95  # adjacent rules overlap above Mt: no growth on lookups
    for j in range(n_rules):
        grow_rule(0, j * spacing - 0.5, 0.5, 5.0, 0, *rule_arrays(rb, 7))
    xs = np.random.default_rng(1).uniform(0.0, (n_rules - 1) * spacing, n_lookups)
    args = rule_arrays(rb)
    _lookups(xs[:10], *args)
    t0 = time.perf_counter()
    evals, fired = _lookups(xs, *args)
    elapsed = time.perf_counter() - t0
    assert rb["n_rules"][0] == n_rules, "lookups must not grow the rule base"
    fr = fired / n_lookups
    return evals / n_lookups, fr + math.ceil(math.log2(n_rules)) + 3, fr, elapsed / n_lookups


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    warm()
    for controller in ("sofnn_smc", "smc"):
        cfg = one_lane("fig12_large_figure_eight", controller)
        rates = [lane_steps_per_second(cfg) for _ in range(args.repeats)]
        print(
            f"eq. (30), one {controller} lane, dt = 1e-4: median {statistics.median(rates) / 1e6:.2f} M steps/s "
            f"(runs: {', '.join(f'{r / 1e6:.2f}' for r in rates)})"
        )
    walls = [race_wall(get_preset("fig8_figure_eight")) for _ in range(args.repeats)]
    print(
        f"eq. (28), T = 8π, SMC + SOFNN-SMC lanes, recording + digest: median wall {statistics.median(walls):.3f} s "
        f"(runs: {', '.join(f'{w:.3f}' for w in walls)}; bar ≤ 1 s)"
    )
    for n in (10, 100, 1000):
        per, bound, fr, seconds = lookup_figures(n)
        print(
            f"{n:5d} rules: {per:.2f} membership evaluations per lookup (mean FR {fr:.2f}; bound FR + ⌈log₂N⌉ + 3 "
            f"= {bound:.2f}), {seconds * 1e9:.0f} ns per lookup"
        )


if __name__ == "__main__":
    main()
