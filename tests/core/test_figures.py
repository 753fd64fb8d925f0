"""The paper's figures as pass/fail checks T1-T5 and P1-P4 (method.md §13), on the real presets."""

from __future__ import annotations

import functools
import tracemalloc

import numpy as np
import pytest

from omr_core.checks import approximation_error, peak_torque, turning, v_along
from omr_core.checks import wheel_columns as wheel

from .helpers import preset, run

pytestmark = pytest.mark.slow


@functools.cache
def race(name: str, dt: float = 1e-4):
    """The SMC (lane 0) vs SOFNN-SMC (lane 1) race of a preset, run to T = 8π."""
    return run(preset(name, dt=dt))


def rms_w(sim, lane):
    T = sim.config.scenario.horizon
    return sim.metrics(lane, T / 2, None)


@pytest.mark.parametrize("name", ["fig8_figure_eight", "fig12_large_figure_eight"])
def test_T1_T3_sofnn_error_at_most_a_fifth_of_smc(name):
    """Checks T1 (eq. 28) and T3 (eq. 30): RMS_w(e_p) of SOFNN-SMC ≤ 0.2 × SMC's (and ≤ 10 mm on (30))."""
    sim = race(name)
    smc, sofnn = rms_w(sim, 0)["rms_e_p"], rms_w(sim, 1)["rms_e_p"]
    assert sofnn <= 0.2 * smc, (sofnn, smc)
    if name == "fig12_large_figure_eight":
        assert sofnn <= 0.010


def test_T2_every_error_component_smaller():
    """Check T2 (Figs. 9-11): RMS_w and window max of e_x, e_y, e_θ are lower for SOFNN-SMC than for SMC."""
    smc, sofnn = rms_w(race("fig8_figure_eight"), 0), rms_w(race("fig8_figure_eight"), 1)
    for e in ("e_x", "e_y", "e_theta"):
        assert sofnn[f"rms_{e}"] < smc[f"rms_{e}"]
        assert sofnn[f"max_{e}"] < smc[f"max_{e}"]


@pytest.mark.parametrize(("name", "bound"), [("fig8_figure_eight", 0.3), ("fig12_large_figure_eight", 0.5)])
def test_T4_approximation_error(name, bound):
    """Check T4 (Fig. 13): ‖F_i − F̂_i‖_RMS / ‖F_i‖_RMS over [1 s, T] ≤ 0.3 on (28), ≤ 0.5 on (30)."""
    ratio = approximation_error(race(name), 1, t0=1.0)
    assert np.all(ratio <= bound), ratio


@functools.cache
def full_rate_growth():
    """Eq. (30) with one SOFNN-SMC lane recorded at every step."""
    return run(preset("fig14_rule_growth", record_rate=1e4, sample_cap=260_000))


def test_T5_rule_growth_at_every_step():
    """Check T5a, c, d, e (Fig. 14): R_i never decreases, 1 ≤ FR_i ≤ R_i at every step, R_i(T) ≥ 5, max FR ≤ R/2."""
    sim = full_rate_growth()
    cols = sim.samples()
    assert len(cols["t"]) == sim.total_steps
    R, FR = wheel(cols, 0, "R"), wheel(cols, 0, "FR")
    assert np.all(np.diff(R, axis=0) >= 0)  # T5a
    assert np.all(FR <= R) and np.all(FR >= 1)  # T5c, T5e
    final = np.array([len(rb["id"]) for rb in sim.rule_bases(0)])
    assert np.all(final >= 5)  # T5d
    assert np.all(FR.max(axis=0) <= 0.5 * final)


@pytest.mark.parametrize("name", ["fig8_figure_eight", "fig12_large_figure_eight"])
def test_T5b_plateau(name):
    """Check T5b: no rule is added in [0.75 T, T] on (28) and (30)."""
    sim = race(name)
    last_birth = max(max(rb["born"]) for rb in sim.rule_bases(1))
    assert last_birth * sim.dt < 0.75 * sim.config.scenario.horizon


@pytest.mark.parametrize("name", ["fig8_figure_eight", "fig12_large_figure_eight"])
def test_dt_halving(name):
    """method.md §13: halving dt changes RMS_w(e_p) by ≤ 1 % for SMC and ≤ 15 % for SOFNN-SMC."""
    coarse, fine = race(name), race(name, 5e-5)
    for lane, tol in ((0, 0.01), (1, 0.15)):
        a, b = rms_w(coarse, lane)["rms_e_p"], rms_w(fine, lane)["rms_e_p"]
        assert abs(b - a) / a <= tol, (lane, a, b)


def test_smc_sliding_variable_plausible():
    """method.md §13: for SMC under reading A, |s_i| is about |F_i|/h (within a factor of two, wheels 1-2)."""
    sim = race("fig8_figure_eight")
    cols = sim.samples()
    s, F = wheel(cols, 0, "s")[:, :2], wheel(cols, 0, "F")[:, :2]
    ratio = np.sqrt(np.mean(s**2, axis=0)) / (np.sqrt(np.mean(F**2, axis=0)) / 20.0)
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


# --- preview: P1-P4 at full rate over [0, 3 s], against the original trajectory Pd -----------------------


@functools.cache
def preview_run(name: str):
    """A preview preset over [0, 3 s], recorded at every step."""
    cfg = preset(name, horizon=3.0, record_rate=1e4, sample_cap=40_000)
    return run(cfg)


@pytest.mark.parametrize("name", ["fig15_line_preview", "fig16_circle_preview"])
def test_P1_no_reversal_with_preview(name):
    """Check P1: min v_along < −0.1 m/s without PS, ≥ −0.01 m/s with PS (lane 0 has PS, lane 1 not)."""
    sim = preview_run(name)
    with_ps, without = v_along(sim, 0), v_along(sim, 1)
    assert without < -0.1, without
    assert with_ps >= -0.01, with_ps


def test_P1_memory_is_bounded():
    """v_along's nearest-point search holds blocks, not the dense 29 500 × 13 000 distance matrix (which
    peaked at gigabytes): the whole check allocates at most 128 MiB beyond what the run holds."""
    sim = preview_run("fig15_line_preview")
    sim.samples()
    tracemalloc.start()
    try:
        v_along(sim, 1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 128 * 2**20, f"{peak / 2**20:.0f} MiB"


@pytest.mark.parametrize("name", ["fig15_line_preview", "fig16_circle_preview"])
def test_P2_less_turning_with_preview(name):
    """Check P2: the robot's velocity direction turns less over [0, 3 s] with PS."""
    sim = preview_run(name)
    assert turning(sim, 0) < turning(sim, 1), (turning(sim, 0), turning(sim, 1))


def test_P3_lower_peak_torque_with_preview():
    """Check P3: peak |τ| over [0, 3 s] (t = 0 included) is lower with PS on the line (31)."""
    sim = preview_run("fig15_line_preview")
    peak = [peak_torque(sim, lane) for lane in (0, 1)]
    assert peak[0] < peak[1], peak


def test_P4_entry_distance_on_the_circle():
    """Check P4 (circle): turning(κ=4, D_min=0.4) < turning(κ=1, D_min=0.1)."""
    sim = preview_run("fig16_entry_sweep")
    assert turning(sim, 2) < turning(sim, 0), [turning(sim, j) for j in range(4)]


def test_P4_entry_distance_on_the_line():
    """Check P4 (line): with the same sweep, turning(κ=4) < turning(κ=1), where κ decides (d_map = 0.70 m)."""
    base = preset("fig15_line_preview", [0], horizon=3.0, record_rate=1e4, sample_cap=40_000)
    lanes = [
        base.lanes[0].model_copy(update={"name": f"k{k}", "kappa": k, "D_min": d}) for k, d in ((1.0, 0.1), (4.0, 0.4))
    ]
    sim = run(base.model_copy(update={"lanes": lanes}))
    assert turning(sim, 1) < turning(sim, 0), (turning(sim, 0), turning(sim, 1))
