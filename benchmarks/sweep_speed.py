"""Sweep speed (design.md §6): 400 points of the Fig. 8 scenario, one SOFNN-SMC lane each, on threads and Dask.

Scenario: eq. (28), T = 8π, dt = 1e-4 (251,327 steps a point), the SOFNN-SMC lane of ``fig8_figure_eight``,
recording and digest on. The grid is 20 × 20 over k1 ∈ [2, 8] 1/s and h ∈ [10, 40] N·m·s/rad (log), every
point stable, so no point is cut short by a divergence.

Prints:
- the wall time of the whole sweep on worker threads over every core (bar ≤ 20 s on 2 cores), points/s per
  core, and the steps/s that implies;
- the speed-up from 1 to 2 threads (bar ≥ 1.8x), the median of ``--repeats`` alternating runs of a smaller
  sweep (``--speedup-points``), with the per-run ratios; and, because a shared machine may not give the
  process two cores, how many CPUs the 2-thread run kept busy and its points per CPU-second against one
  thread's (what the GIL and the shared process cost, whatever the machine's load);
- the same sweep on a 2-worker ``dask.distributed.LocalCluster`` (processes), its wall time, its ratio to the
  threads, and whether its rows equal the threads' rows point for point.
- one sweep point's CPU per step against the hand-written kernel of ``_reference_kernel.py`` on the same point
  (bar ≤ 1.2x), ``--repeats`` rounds alternating the two in this run, the median of the round-by-round ratios:
  the point as a sweep evaluates it (``tuning.evaluate``: build, run, metrics over the window), the reference
  as the kernel's own CPU (``_reference_kernel.kernel_rate``);
- the load average at the start and the end (ratios measured in the same run are what a shared machine leaves
  comparable).

Run: ``python benchmarks/sweep_speed.py [--points 400] [--repeats 3] [--speedup-points 16] [--no-dask]``.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

from _reference_kernel import kernel_rate, reference_advance_lane

from omr_core.config import RunConfig
from omr_core.engine import warm
from omr_core.scenarios import get_preset
from omr_core.tuning import Axis, DaskRunner, SweepSpec, ThreadRunner, TuneResult, run_sweep
from omr_core.tuning.evaluate import DEFAULT_METRICS, Window, evaluate


def fig8_sofnn() -> RunConfig:
    cfg = get_preset("fig8_figure_eight")
    lane = next(lane for lane in cfg.lanes if lane.controller == "sofnn_smc")
    return cfg.model_copy(update={"lanes": [lane]})


def spec(points: int) -> SweepSpec:
    n = max(1, math.isqrt(points))
    m = max(1, points // n)
    return SweepSpec(
        axes=[
            Axis(name="lane.k1", low=2.0, high=8.0, steps=n),
            Axis(name="lane.H", low=10.0, high=40.0, steps=m, scale="log"),
        ]
    )


def timed(base: RunConfig, s: SweepSpec, runner) -> tuple[float, TuneResult]:
    wall, _, result = timed_cpu(base, s, runner)
    return wall, result


def timed_cpu(base: RunConfig, s: SweepSpec, runner) -> tuple[float, float, TuneResult]:
    """Wall time, this process's CPU time (all threads) and the result of a sweep."""
    t0, c0 = time.perf_counter(), time.process_time()
    result = run_sweep(base, s, runner)
    return time.perf_counter() - t0, time.process_time() - c0, result


def point_cpu_per_step(base: RunConfig, window: Window) -> float:
    """One sweep point as ``tuning`` evaluates it (build, run, metrics): CPU seconds (this thread) per step."""
    t0 = time.thread_time()
    evaluate(base, window, DEFAULT_METRICS)
    return (time.thread_time() - t0) / round(base.scenario.horizon / base.scenario.dt)


def point_race(base: RunConfig, repeats: int) -> tuple[list[float], list[float]]:
    """Per round, a sweep point's and the reference kernel's CPU per step on the same point, in turn."""
    window = Window()
    point_cpu_per_step(base, window)
    kernel_rate(base, reference_advance_lane)  # compiled or loaded before the rounds
    points, refs = [], []
    for _ in range(repeats):
        points.append(point_cpu_per_step(base, window))
        refs.append(kernel_rate(base, reference_advance_lane)[0])
    return points, refs


def speedup(base: RunConfig, points: int, repeats: int) -> tuple[list[float], list[float], list[float]]:
    """Per repeat: wall-time ratio 1 → 2 threads, CPU/wall of the 2-thread run, points per CPU-s ratio 2 : 1."""
    s = spec(points)
    ratios, busy, efficiency = [], [], []
    for _ in range(repeats):
        w1, c1, _ = timed_cpu(base, s, ThreadRunner(1))
        w2, c2, _ = timed_cpu(base, s, ThreadRunner(2))
        ratios.append(w1 / w2)
        busy.append(c2 / w2)
        efficiency.append(c1 / c2)
    return ratios, busy, efficiency


def on_dask(base: RunConfig, s: SweepSpec, threads: TuneResult) -> float:
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        runner = DaskRunner(client)
        run_sweep(base, spec(2), runner)  # workers import omr_core and load the kernels from the cache
        wall, result = timed(base, s, runner)
    n = len(result.rows)
    same = "yes" if result.rows == threads.rows else "NO"
    print(f"dask LocalCluster, 2 worker processes: {n} points in {wall:.2f} s wall ({n / wall:.2f} points/s)")
    print(f"  rows equal to the threads' rows point for point: {same}")
    return wall


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--points", type=int, default=400, help="points of the main sweep (a near-square grid)")
    p.add_argument("--repeats", type=int, default=3, help="runs of the 1 → 2 thread comparison")
    p.add_argument("--speedup-points", type=int, default=16, help="points of each 1 → 2 thread run")
    p.add_argument("--no-dask", action="store_true", help="skip the LocalCluster run")
    args = p.parse_args()
    warm()
    base = fig8_sofnn()
    cores = os.cpu_count() or 1
    load = os.getloadavg()[0]
    print(f"machine: {cores} cores, load average {load:.2f} at start (shared machine: read the ratios)")
    points, refs = point_race(base, args.repeats)
    ratios = [p / r for p, r in zip(points, refs, strict=True)]
    ref = 1.0 / statistics.median(refs)
    print(
        f"one sweep point (eq. (28), T = 8π, one SOFNN-SMC lane, metrics over the whole run), CPU per step: "
        f"median {statistics.median(points) * 1e9:.0f} ns, hand-written kernel {statistics.median(refs) * 1e9:.0f} ns"
    )
    print(
        f"  sweep point / hand kernel: median of {args.repeats} round-by-round ratios "
        f"{statistics.median(ratios):.3f} (bar ≤ 1.2; rounds {', '.join(f'{r:.3f}' for r in ratios)})"
    )

    s = spec(args.points)
    steps = round(base.scenario.horizon / base.scenario.dt)
    wall, cpu, threads = timed_cpu(base, s, ThreadRunner())
    n = len(threads.rows)
    counts = threads.summary["counts"]
    print(f"threads ({cores}): {n} points in {wall:.2f} s wall (bar ≤ 20 s for 400 points on 2 cores); {counts}")
    print(f"  {n / wall / cores:.2f} points/s per core, {n * steps / wall / 1e6:.2f} M steps/s in all")
    ideal = n * steps / ref / cores
    print(f"  at the reference rate, {n} points on {cores} perfectly parallel cores would take {ideal:.2f} s")
    print(
        f"  CPU time {cpu:.2f} s ({n / cpu:.2f} points per CPU-second): on {cores} cores of its own the sweep "
        f"would take {cpu / cores:.2f} s (the relative bar when the machine is shared: CPU time / cores ≤ 20 s)"
    )

    ratios, busy, efficiency = speedup(base, args.speedup_points, args.repeats)
    runs = ", ".join(f"{r:.2f}" for r in ratios)
    print(
        f"speed-up 1 → 2 threads ({args.speedup_points} points): median {statistics.median(ratios):.2f}x "
        f"(bar ≥ 1.8x); runs {runs}"
    )
    print(
        f"  2 threads kept {statistics.median(busy):.2f} CPUs busy (median CPU time / wall; above 1 only when the "
        f"kernel runs without the GIL, 2.0 = both cores all the time); points per CPU-second, 2 threads : 1 thread "
        f"= {statistics.median(efficiency):.2f} (1.0 = no cost from sharing the process)"
    )
    if not args.no_dask:
        dask_wall = on_dask(base, s, threads)
        print(f"  dask wall / threads wall: {dask_wall / wall:.2f}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
