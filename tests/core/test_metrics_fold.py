"""The whole run's row-read metrics (e_pd, peak |τ|, the maxima) are folded on per read, not read from every row.

The oracle is numpy over every recorded row of the window, written here from the definitions
(omr_core/metrics.py): e_pd = |Pd − P| at each row after the window's first, weighted by the interval before
it; peak |τ| over every row of the window; a maximum accumulator's largest value over the rows after the
first (and now, when the window ends now).
"""

from __future__ import annotations

import numpy as np
import pytest

from omr_core import _kernel as K
from omr_core.engine import Simulation
from omr_core.metrics import LaneRecord, lane_columns, time_per_step_us, window_metrics

from .helpers import preset

SAMPLED = ("rms_e_pd", "max_e_pd", "peak_tau", "max_e_p", "max_e_x", "max_e_theta", "firing_peak")


def oracle(sim: Simulation, j: int, t0: float, t1: float | None) -> dict[str, object]:
    """The sampled metrics of lane ``j`` over [t0, t1] (None: now), from every recorded row of the window."""
    rows, base = sim.recorder.rows, 1 + j * (K.N_COL - 1)
    t, c = rows[:, 0], rows[:, base - 1 : base - 1 + K.N_COL]
    at_now = t1 is None or t1 >= sim.time
    inside = (t >= t0 - 1e-12) & (True if at_now else t <= t1 + 1e-12)
    t, c = t[inside], c[inside]
    pd = np.hypot(c[1:, K.C_XD] - c[1:, K.C_X], c[1:, K.C_YD] - c[1:, K.C_Y])
    h = np.diff(t)
    acc = c[1:, K.N_SIG :].max(axis=0)
    if at_now:
        acc = np.maximum(acc, sim.lanes[j].acc)
    return {
        "rms_e_pd": float(np.sqrt(np.sum(pd**2 * h) / np.sum(h))),
        "max_e_pd": float(pd.max()),
        "peak_tau": float(np.abs(c[:, K.C_TAU : K.C_TAU + 4]).max()),
        "max_e_x": float(acc[K.A_MAX_E]),
        "max_e_theta": float(acc[K.A_MAX_E + 2]),
        "max_e_p": float(acc[K.A_MAX_E + 3]),
        "firing_peak": [int(acc[K.A_MAX_FR + i]) for i in range(4)],
    }


def windows(sim: Simulation, rng: np.random.Generator) -> list[tuple[float, float | None]]:
    """The whole run, then windows ending now or before, starting on a sample, between two or at 0 (each
    holding two rows at least)."""
    t = sim.recorder.rows[:, 0]
    if len(t) < 3:
        return []
    on = lambda: float(t[rng.integers(0, len(t) - 1)])  # noqa: E731 - a sample time, not the last
    between = lambda: on() + 0.5 * float(np.min(np.diff(t)))  # noqa: E731
    starts = [0.0, on(), between()]
    out: list[tuple[float, float | None]] = [(0.0, None)]
    for t0 in starts:
        later = t[t > t0 + 1e-9]
        if len(later) < 3:
            continue
        out += [(t0, None), (t0, sim.time + 1.0), (t0, float(later[-2])), (t0, float(later[-1]) - 1e-4)]
    return out


def check(sim: Simulation, rng: np.random.Generator) -> None:
    for j in range(len(sim.lanes)):
        for t0, t1 in windows(sim, rng):
            got, want = sim.metrics(j, t0, t1), oracle(sim, j, t0, t1)
            for name in SAMPLED:
                assert got[name] == pytest.approx(want[name], rel=1e-12, abs=1e-15), (name, j, t0, t1, sim.time)
        assert sim.metrics(j) == read_once(sim, j)  # to the bit: a run file's metrics replay exactly


def read_once(sim: Simulation, j: int) -> dict[str, object]:
    """The whole run's metrics of lane ``j`` from one read of every row (no running fold)."""
    times, cols = lane_columns(sim.recorder.rows, j)
    lane = sim.lanes[j]
    record = LaneRecord(times, cols, lane.acc, lane.rules["n_rules"], sim.time, True, time_per_step_us(lane))
    return window_metrics(record)


@pytest.mark.parametrize("name, seed", [("fig8_figure_eight", 0), ("fig8_figure_eight", 1), ("fig15_line_preview", 2)])
def test_running_fold_matches_every_row(name: str, seed: int):
    """Chunks of random length through several thinnings of a small sample buffer and a lane restart: after
    each, the whole run (folded on) and windows with their edges on, between and beyond samples (folded over
    their rows) equal numpy over every row."""
    rng = np.random.default_rng(seed)
    sim = Simulation(preset(name, horizon=8.0, sample_cap=256))
    restart = int(rng.integers(2000, 5000))
    while not sim.finished:
        before = sim.step_index
        sim.advance(int(rng.integers(1, 600)))
        if before < restart <= sim.step_index:
            sim.restart_lane(0)
        check(sim, rng)
    assert sim.recorder.thinned >= 3


def test_the_whole_run_reads_only_the_rows_since_its_last_read():
    """A row already folded is not read again (until the recorder thins its rows, which folds them all anew)."""
    sim = Simulation(preset("fig8_figure_eight", horizon=3.0, sample_cap=4096))
    sim.advance(1000)
    col = K.C_TAU  # lane 0's τ_1, one past the time column
    peak = sim.metrics(0)["peak_tau"]
    sim.recorder.data[1, col] = 1e6  # a row folded already: the running fold does not see it
    sim.advance(100)
    assert sim.metrics(0)["peak_tau"] < 1e6
    assert sim.metrics(0, 0.0, sim.time - 0.05)["peak_tau"] == 1e6  # a window's rows are read, every one
    sim.recorder.data[1, col] = 0.0
    assert sim.metrics(0)["peak_tau"] >= peak
