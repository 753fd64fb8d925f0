"""What the one-step margin checks cost a lane: A/B of the same run with and without them.

One SOFNN-SMC lane on eq. (30) (preset ``fig12_large_figure_eight``) and one on eq. (28), dt = 1e-4, run to
the horizon with ``margin_rate`` = 0 (off) and at the rates given; runs interleaved (A, A', B, A, A', B, ...)
so that a busy machine slows all alike. Times are the thread's CPU time (``time.thread_time``: on a shared
machine wall time mostly measures the other users); prints the median of each and the slowdown ratio B/A, the
median of the paired ratios, and the ratio of the fastest runs (contention only adds time, so the fastest run of
each is the least disturbed estimate when the machine is loaded). The floor is the same ratios for A' / A, a
second run with the margin off: what the machine's noise alone makes of two identical runs.

    python benchmarks/margin_cost.py [--repeats 7] [--rates 5 10 20]
"""

from __future__ import annotations

import argparse
import statistics
import time

from omr_core import Simulation, get_preset, warm
from omr_core.config import RunConfig


def config(preset: str, rate: float) -> RunConfig:
    """The preset's SOFNN-SMC lane alone, with margin checks at ``rate`` Hz."""
    cfg = get_preset(preset)
    lane = next(lane for lane in cfg.lanes if lane.controller == "sofnn_smc")
    sc = cfg.scenario.model_copy(update={"margin_rate": rate})
    return RunConfig.model_validate({**cfg.model_dump(), "scenario": sc.model_dump(), "lanes": [lane.model_dump()]})


def cpu(cfg: RunConfig) -> float:
    """CPU time of one run to the horizon [s]."""
    sim = Simulation(cfg)
    t0 = time.thread_time()
    sim.run_to_end()
    return time.thread_time() - t0


def main() -> None:
    """Interleave runs with and without margin checks and print medians and ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rates", type=float, nargs="+", default=[5.0, 10.0, 20.0])
    args = ap.parse_args()
    warm()
    for preset in ("fig12_large_figure_eight", "fig8_figure_eight"):
        rates = [0.0, -1.0, *args.rates]  # -1: the margin off again, for the floor
        cfgs = {r: config(preset, max(r, 0.0)) for r in rates}
        times: dict[float, list[float]] = {r: [] for r in rates}
        for _ in range(args.repeats):
            for r in rates:
                times[r].append(cpu(cfgs[r]))
        base = statistics.median(times[0.0])
        print(f"{preset}: one SOFNN-SMC lane, 8π s at dt = 1e-4, median of {args.repeats}")
        print(f"  margin off: {base:.3f} s CPU")
        for r in [-1.0, *args.rates]:
            name = "floor (off again)" if r < 0 else f"margin at {r:g} Hz"
            print(f"  {name}: {ratios(times[0.0], times[r])}")


def ratios(a: list[float], b: list[float]) -> str:
    """Median of b, its ratio to the median of a, the paired ratios b/a (range, median) and the fastest runs'."""
    med_a, med_b = statistics.median(a), statistics.median(b)
    paired = sorted(y / x for x, y in zip(a, b, strict=True))
    return (
        f"{med_b:.3f} s, slowdown {med_b / med_a:.3f} (paired ratios {paired[0]:.3f}..{paired[-1]:.3f}, "
        f"median {statistics.median(paired):.3f}; fastest runs {min(b):.4f} / {min(a):.4f} s = {min(b) / min(a):.3f})"
    )


if __name__ == "__main__":
    main()
