"""What sending the reference as points costs: the time to sample Pd and the bytes it adds.

``trajectories.sample`` is now :func:`~omr_core.trajectories.reference` per time (one formula of Pd); this
compares it with the vectorised numpy expression it replaced (written here only as the comparison), on the
sizes the server uses (1 point: a plan's mapping point; 40: its arc; 1500: the page's path; 2000: the scene's),
and prints the size of a ``reference`` message and of a plan's added points. Medians of 9 runs; the machine
may be shared, so compare the ratios, measured in the same run.

Usage: ``python benchmarks/reference_cost.py``.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from omr_core.scenarios import get_preset, trajectory_array  # noqa: E402
from omr_core.trajectories import AX, AY, CX, CY, PHX, PHY, VX, WX, WY, sample  # noqa: E402
from server.sessions import frames  # noqa: E402


def _numpy_sample(traj: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """The replaced vectorised form (for the comparison only)."""
    ax, ay = traj[WX] * t + traj[PHX], traj[WY] * t + traj[PHY]
    x = traj[CX] + traj[VX] * t + traj[AX] * np.sin(ax)
    y = traj[CY] + traj[AY] * np.sin(ay)
    return x, y, traj[VX] + traj[AX] * traj[WX] * np.cos(ax), traj[AY] * traj[WY] * np.cos(ay)


def _median_us(fn, *args, reps: int) -> float:
    runs = []
    for _ in range(9):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn(*args)
        runs.append((time.perf_counter() - t0) / reps * 1e6)
    return statistics.median(runs)


def main() -> None:
    """Print the timings, their ratio, and the message sizes."""
    traj = trajectory_array(get_preset("fig16_circle_preview").scenario.trajectory)
    sample(traj, np.zeros(1))  # compile or load from the cache
    print(f"{'points':>7} {'sample (njit) µs':>17} {'numpy µs':>9} {'ratio':>6}")
    for n in (1, 40, 1500, 2000):
        t = np.linspace(0.0, 12.0, n)
        a = _median_us(sample, traj, t, reps=2000)
        b = _median_us(_numpy_sample, traj, t, reps=2000)
        x1, y1, _, _ = sample(traj, t)
        x2, y2, _, _ = _numpy_sample(traj, t)
        same = np.array_equal(x1, x2) and np.array_equal(y1, y2)
        print(f"{n:>7} {a:>17.2f} {b:>9.2f} {a / b:>6.2f}   identical: {same}")
    ref = frames.dumps({"type": "reference", **frames.reference_path(traj, 8 * np.pi)})
    print(f"reference message: {len(ref)} bytes (sent with hello/resync and after a trajectory change)")
    t_build = _median_us(frames.reference_path, traj, 8 * np.pi, reps=50)
    print(f"building it: {t_build:.0f} µs (median)")


if __name__ == "__main__":
    main()
