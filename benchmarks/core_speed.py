"""Core speed figures (design.md §6), as medians over several runs.

Prints, for one SOFNN-SMC lane and one SMC lane on eq. (30) at dt = 1e-4, CPU time per step of three things run
in turn, round after round: the engine as users call it (``Simulation(cfg).run_to_end()`` and its digest:
recording, the live margin checks and the digest all on), the hand-written flat kernel of
``_reference_kernel.py`` and the package's kernel (``omr_core._kernel.advance_lane``), both of these timed alone
inside the same engine (checks deferred, so that the engine calls the kernel through ``_kernel.advance_lane``).
Their ratios to the reference: the public API's (issue 18 bar ≤ 1.2) and the kernel's alone, and the public
API's cost over the kernel split into the digest, the live checks and the rest (the public API run without
each). Then the SHA-256 digest's own cost per step; the wall time of eq. (28) for T = 8π with two lanes,
recording and digest (bar ≤ 1 s); one sweep point with and without recording; the cost of sensor noise
(issue 13: noise rows generated per chunk, the controller's errors computed twice) against the same lane
without it; and at 10, 100 and 1000 rules the membership evaluations per lookup (bar ≤ FR + ⌈log₂N⌉ + 3) and
the time per lookup. CPU time (of this thread) is what a shared machine disturbs least; the load average is
printed at the start and the end.
Run: ``python benchmarks/core_speed.py [--repeats 7]``.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import statistics
import time

import numpy as np
from _reference_kernel import kernel_rate, reference_advance_lane
from numba import njit

from omr_core import _kernel as K
from omr_core.config import RunConfig
from omr_core.disturbances import Noise, ScheduledDisturbance
from omr_core.engine import CHUNK, Simulation, warm
from omr_core.fuzzy import empty_rule_bases, grow_rule, rule_base, sofnn_output
from omr_core.scenarios import get_preset


def one_lane(preset: str, controller: str) -> RunConfig:
    cfg = get_preset(preset)
    lane = next(lane for lane in cfg.lanes if lane.controller == controller)
    return cfg.model_copy(update={"lanes": [lane]})


def public_rate(cfg: RunConfig, digest: bool = True) -> tuple[float, str]:
    """A run as users make it: ``Simulation(cfg).run_to_end()`` and its digest (recording, live margin checks and
    digest on); CPU seconds per step of the whole, and the digest (``digest=False``: none kept, "")."""
    t0 = time.thread_time()
    sim = Simulation(cfg, digest=digest)
    sim.run_to_end()
    hexdigest = sim.digest() if digest else ""
    return (time.thread_time() - t0) / sim.total_steps, hexdigest


def without_checks(cfg: RunConfig) -> RunConfig:
    """The same run with the live margin checks off (``margin_rate = 0``: the same steps, no checks)."""
    return cfg.model_copy(update={"scenario": cfg.scenario.model_copy(update={"margin_rate": 0.0})})


def kernel_race(cfg: RunConfig, repeats: int) -> dict[str, list[tuple[float, str]]]:
    """The public API, the reference kernel and the package's kernel on the same configuration, in turn.

    Also, for the split of the public API's cost, the public API without the digest and without the live checks.
    """
    runs: dict[str, list[tuple[float, str]]] = {
        "public": [], "reference": [], "kernel": [], "no digest": [], "no checks": []
    }  # fmt: skip
    for _ in range(repeats):
        runs["public"].append(public_rate(cfg))
        runs["reference"].append(kernel_rate(cfg, reference_advance_lane))
        runs["kernel"].append(kernel_rate(cfg, K.advance_lane))
        runs["no digest"].append(public_rate(cfg, digest=False))
        runs["no checks"].append(public_rate(without_checks(cfg)))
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
def _lookups(xs, rules):
    evals = 0
    fired = 0
    for k in range(xs.size):
        _, n_ev, _ = sofnn_output(0, xs[k], 0.5, 0.1, 0.5, 5.0, k, rules)
        evals += n_ev
        fired += rules.acc_n[0]
    return evals, fired


def lookup_figures(n_rules: int, n_lookups: int = 200_000) -> tuple[float, float, float, float]:
    """Membership evaluations and time per lookup in a rule base of ``n_rules`` spaced 2σ√ln2 apart."""
    rb = empty_rule_bases(max(n_rules, 16))
    spacing = 5.0 * math.sqrt(math.log(2.0)) * 0.95  # adjacent rules overlap above Mt: no growth on lookups
    rules = rule_base(rb)
    for j in range(n_rules):
        grow_rule(0, j * spacing - 0.5, 0.5, 5.0, 0, rules)
    xs = np.random.default_rng(1).uniform(0.0, (n_rules - 1) * spacing, n_lookups)
    _lookups(xs[:10], rules)
    t0 = time.thread_time()
    evals, fired = _lookups(xs, rules)
    elapsed = time.thread_time() - t0
    assert rb["n_rules"][0] == n_rules, "lookups must not grow the rule base"
    fr = fired / n_lookups
    return evals / n_lookups, fr + math.ceil(math.log2(n_rules)) + 3, fr, elapsed / n_lookups


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args()
    print(f"load average at the start {os.getloadavg()[0]:.2f} (2 cores shared: read the ratios)")
    warm()
    for controller in ("sofnn_smc", "smc"):
        cfg = one_lane("fig12_large_figure_eight", controller)
        tiny = cfg.model_copy(update={"scenario": cfg.scenario.model_copy(update={"horizon": 0.01})})
        kernel_rate(tiny, reference_advance_lane)  # compile or load this layout first
        runs = kernel_race(cfg, args.repeats)
        med = {name: statistics.median(r[0] for r in rs) for name, rs in runs.items()}
        pairs = {
            name: statistics.median(a[0] / b[0] for a, b in zip(runs[name], runs["reference"], strict=True))
            for name in ("public", "kernel")
        }
        same = len({r[1] for name, rs in runs.items() if name != "no digest" for r in rs}) == 1
        print(
            f"eq. (30), one {controller} lane, dt = 1e-4, median of {args.repeats} rounds (public API, reference "
            f"kernel, package kernel in turn), CPU per step: public API {med['public'] * 1e9:.0f} ns (recording, "
            f"live margin checks, digest), reference kernel {med['reference'] * 1e9:.0f} ns, package kernel "
            f"{med['kernel'] * 1e9:.0f} ns"
        )
        print(
            f"  public API / reference kernel: {med['public'] / med['reference']:.3f} (bar ≤ 1.2; median of the "
            f"round-by-round ratios {pairs['public']:.3f}); package kernel / reference kernel "
            f"{med['kernel'] / med['reference']:.3f} (round by round {pairs['kernel']:.3f}); same digest in every "
            f"run: {'yes' if same else 'NO'}"
        )
        digest, checks = (med["public"] - med[name] for name in ("no digest", "no checks"))
        rest = med["public"] - med["kernel"] - digest - checks
        print(
            f"  the public API's CPU per step over the package kernel's: digest {digest * 1e9:.0f} ns, live margin "
            f"checks {checks * 1e9:.0f} ns, the rest (recording, the engine's Python per call) {rest * 1e9:.0f} ns "
            f"(as fractions of the reference kernel: {digest / med['reference']:.3f}, {checks / med['reference']:.3f}, "
            f"{rest / med['reference']:.3f})"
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
    public_rate(noisy.model_copy(update={"scenario": noisy.scenario.model_copy(update={"horizon": 0.01})}))
    pairs = [(public_rate(quiet)[0], public_rate(noisy)[0]) for _ in range(args.repeats)]
    print(
        f"eq. (30), one sofnn_smc lane with sensor noise on (σ 1 mm, 2 mrad, 0.05 rad/s), public API: median "
        f"{1e-6 / statistics.median(p[1] for p in pairs):.2f} M steps per CPU-second, "
        f"{1e-6 / statistics.median(p[0] for p in pairs):.2f} M without noise (median ratio "
        f"{statistics.median(p[1] / p[0] for p in pairs):.2f})"
    )
    for n in (10, 100, 1000):
        per, bound, fr, seconds = lookup_figures(n)
        print(
            f"{n:5d} rules: {per:.2f} membership evaluations per lookup (mean FR {fr:.2f}; bound FR + ⌈log₂N⌉ + 3 "
            f"= {bound:.2f}), {seconds * 1e9:.0f} ns (CPU) per lookup"
        )
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
