"""Core speed figures (design.md §6), as medians over several runs.

Prints, for one SOFNN-SMC lane and one SMC lane on eq. (30) at dt = 1e-4: closed-loop steps per CPU-second of
the package's kernel (``omr_core._kernel.advance_lane``, composed from the paper modules) and of the hand-written
flat kernel of ``_reference_kernel.py``, run interleaved through the same ``Simulation`` (recording and digest
on), and their ratio (issue 12: package ≥ reference / 1.5, i.e. ≥ 2.6 M steps/s for SOFNN-SMC where the
reference ran 3.9 M). Then the SHA-256 digest's own cost per step; the wall time of eq. (28) for T = 8π with two
lanes, recording and digest (bar ≤ 1 s); one sweep point with and without recording; and at 10, 100 and 1000
rules the membership evaluations per lookup (bar ≤ FR + ⌈log₂N⌉ + 3) and the time per lookup; and the cost of
sensor noise (issue 13: noise rows generated per chunk, the controller's errors computed twice) against the same
lane without it. CPU time (of this thread) is what a shared machine disturbs least.
Run: ``python benchmarks/core_speed.py [--repeats 7]``.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import statistics
import time
from collections.abc import Callable
from unittest import mock

import numpy as np
from _reference_kernel import reference_advance_lane
from numba import njit

from omr_core import _kernel as K
from omr_core.config import RunConfig
from omr_core.disturbances import Noise, ScheduledDisturbance
from omr_core.engine import CHUNK, Simulation, warm
from omr_core.fuzzy import empty_rule_bases, grow_rule, rule_arrays, sofnn_output
from omr_core.scenarios import get_preset


def one_lane(preset: str, controller: str) -> RunConfig:
    cfg = get_preset(preset)
    lane = next(lane for lane in cfg.lanes if lane.controller == controller)
    return cfg.model_copy(update={"lanes": [lane]})


def lane_rates(cfg: RunConfig, kernel: Callable) -> tuple[float, float, float, str]:
    """One run with ``kernel`` in place of the package's.

    Returns steps per CPU-second spent in the kernel, steps per CPU-second of the whole run (recording and
    digest included), steps per wall-second in the kernel (the engine's own figure), and the run's digest.
    CPU time (this thread's) is what a shared machine disturbs least.
    """
    cpu = [0.0]

    def timed(*args):
        t0 = time.thread_time()
        out = kernel(*args)
        cpu[0] += time.thread_time() - t0
        return out

    with mock.patch.object(K, "advance_lane", timed):
        sim = Simulation(cfg)
        t0 = time.thread_time()
        sim.run_to_end()
        digest = sim.digest()
        run_cpu = time.thread_time() - t0
    steps = sim.lanes[0].kernel_steps
    return steps / cpu[0], steps / run_cpu, steps / sim.lanes[0].kernel_seconds, digest


def kernel_race(cfg: RunConfig, repeats: int) -> dict[str, list[tuple[float, float, float, str]]]:
    """Package and reference kernel on the same configuration, interleaved run by run."""
    runs: dict[str, list[tuple[float, float, float, str]]] = {"package": [], "reference": []}
    for _ in range(repeats):
        runs["package"].append(lane_rates(cfg, K.advance_lane))
        runs["reference"].append(lane_rates(cfg, reference_advance_lane))
    return runs


def digest_ns_per_step(lanes: int = 1, repeats: int = 20) -> float:
    """SHA-256 of one chunk's full-rate (q, ω) buffer, as the engine hashes it, per step [ns]."""
    qw = np.random.default_rng(0).standard_normal((CHUNK, lanes, 7))
    h = hashlib.sha256()
    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        h.update(np.ascontiguousarray(qw, dtype="<f8"))
        times.append(time.thread_time() - t0)
    return statistics.median(times) / CHUNK * 1e9


def race_wall(cfg: RunConfig, record: bool = True) -> tuple[float, float]:
    """Wall and CPU time of a whole run: build the Simulation, run it, digest and whole-run metrics of every lane."""
    t0, c0 = time.perf_counter(), time.thread_time()
    sim = Simulation(cfg, record=record)
    sim.run_to_end()
    sim.digest()
    for j in range(len(sim.lanes)):
        sim.metrics(j)
    return time.perf_counter() - t0, time.thread_time() - c0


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
    t0 = time.thread_time()
    evals, fired = _lookups(xs, *args)
    elapsed = time.thread_time() - t0
    assert rb["n_rules"][0] == n_rules, "lookups must not grow the rule base"
    fr = fired / n_lookups
    return evals / n_lookups, fr + math.ceil(math.log2(n_rules)) + 3, fr, elapsed / n_lookups


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args()
    warm()
    for controller in ("sofnn_smc", "smc"):
        cfg = one_lane("fig12_large_figure_eight", controller)
        tiny = cfg.model_copy(update={"scenario": cfg.scenario.model_copy(update={"horizon": 0.01})})
        for kernel in (K.advance_lane, reference_advance_lane):  # compile or load this layout first
            lane_rates(tiny, kernel)
        runs = kernel_race(cfg, args.repeats)
        med = {name: [statistics.median(r[c] for r in rs) for c in (0, 1, 2)] for name, rs in runs.items()}
        pairs = [ref[0] / pkg[0] for pkg, ref in zip(runs["package"], runs["reference"], strict=True)]
        same = len({r[3] for rs in runs.values() for r in rs}) == 1
        for name, rs in runs.items():
            print(
                f"eq. (30), one {controller} lane, dt = 1e-4, {name} kernel: median {med[name][0] / 1e6:.2f} M "
                f"steps per CPU-second in the kernel (runs: {', '.join(f'{r[0] / 1e6:.2f}' for r in rs)}), "
                f"{med[name][1] / 1e6:.2f} M with recording and digest; wall clock in the kernel "
                f"{med[name][2] / 1e6:.2f} M steps/s"
            )
        bar = " (bar ≤ 1.5, issue 12)" if controller == "sofnn_smc" else ""
        print(
            f"  reference / package: {med['reference'][0] / med['package'][0]:.2f} in the kernel{bar}, median of "
            f"the run-by-run ratios {statistics.median(pairs):.2f}; {med['reference'][1] / med['package'][1]:.2f} "
            f"with recording and digest; same digest in every run: {'yes' if same else 'NO'}"
        )
    print(f"SHA-256 digest of the full-rate (q, ω): {digest_ns_per_step():.0f} ns per step and lane")
    walls = [race_wall(get_preset("fig8_figure_eight")) for _ in range(args.repeats)]
    wall, cpu = (statistics.median(w[c] for w in walls) for c in (0, 1))
    print(
        f"eq. (28), T = 8π, SMC + SOFNN-SMC lanes, recording + digest: median wall {wall:.3f} s (runs: "
        f"{', '.join(f'{w[0]:.3f}' for w in walls)}; bar ≤ 1 s), CPU {cpu:.3f} s"
    )
    point = one_lane("fig8_figure_eight", "sofnn_smc")
    pairs = [(race_wall(point)[1], race_wall(point, record=False)[1]) for _ in range(args.repeats)]
    print(
        f"one sweep point (eq. (28), T = 8π, one SOFNN-SMC lane, with digest and metrics): median CPU "
        f"{statistics.median(p[0] for p in pairs):.3f} s recording, {statistics.median(p[1] for p in pairs):.3f} s "
        f"with record=False (median ratio {statistics.median(p[0] / p[1] for p in pairs):.2f})"
    )
    quiet = one_lane("fig12_large_figure_eight", "sofnn_smc")
    noisy = quiet.model_copy(update={"disturbances": [ScheduledDisturbance(disturbance=Noise(seed=1))]})
    lane_rates(
        noisy.model_copy(update={"scenario": noisy.scenario.model_copy(update={"horizon": 0.01})}), K.advance_lane
    )
    pairs = [(lane_rates(quiet, K.advance_lane)[1], lane_rates(noisy, K.advance_lane)[1]) for _ in range(args.repeats)]
    print(
        f"eq. (30), one sofnn_smc lane with sensor noise on (σ 1 mm, 2 mrad, 0.05 rad/s): median "
        f"{statistics.median(p[1] for p in pairs) / 1e6:.2f} M steps per CPU-second with recording and digest, "
        f"{statistics.median(p[0] for p in pairs) / 1e6:.2f} M without noise (median ratio "
        f"{statistics.median(p[0] / p[1] for p in pairs):.2f})"
    )
    for n in (10, 100, 1000):
        per, bound, fr, seconds = lookup_figures(n)
        print(
            f"{n:5d} rules: {per:.2f} membership evaluations per lookup (mean FR {fr:.2f}; bound FR + ⌈log₂N⌉ + 3 "
            f"= {bound:.2f}), {seconds * 1e9:.0f} ns (CPU) per lookup"
        )


if __name__ == "__main__":
    main()
