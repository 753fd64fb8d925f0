"""Re-planning a preview lane after a κ or D_min change, at t = 0 or during a run (method.md §7, §7.5; issue 23)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omr_core import preview as pv
from omr_core.config import apply_change
from omr_core.engine import Simulation
from omr_core.trajectories import period, sample

from .helpers import preset

HORIZON = {"fig15_line_preview": 10.0, "fig16_circle_preview": 4 * math.pi}


def sim_of(name: str, path: str | None = None, value: float | None = None) -> Simulation:
    """The preset's preview lane alone (record off), optionally started with ``path = value``."""
    cfg = preset(name, lanes=[0])
    if path is not None:
        cfg = apply_change(cfg, "lane", 0, path, value)
    return Simulation(cfg, record=False)


def reference_now(sim: Simulation) -> np.ndarray:
    out = np.empty(6)
    pv.reference_point(sim.time, sim.traj, sim.lanes[0].plan, out)
    return out


def pd_xy(traj, t) -> np.ndarray:
    x, y, _, _ = sample(traj, np.atleast_1d(np.asarray(t, dtype=np.float64)))
    return np.stack([x, y], axis=-1)


def closest_distance(traj, robot, t0: float, length: float) -> float:
    """Brute force min |Pd(τ) - P_r| over τ in [t0, t0 + length] on a 1e-4 s grid (independent of preview.py)."""
    tau = t0 + np.linspace(0.0, length, int(length / 1e-4) + 1)
    return float(np.hypot(*(pd_xy(traj, tau) - robot).T).min())


@pytest.mark.parametrize(
    ("name", "path", "value"),
    [
        ("fig16_circle_preview", "D_min", 0.6),  # lesson 8: zeroed the plan, the reference jumped 7.6 cm
        ("fig16_circle_preview", "D_min", 0.3),
        ("fig16_circle_preview", "kappa", 6.0),
        ("fig15_line_preview", "kappa", 4.0),  # lesson 7: worked by the rounding of λ at the mapping point
        ("fig15_line_preview", "D_min", 2.0),
    ],
)
def test_change_at_start_plans_as_a_run_started_with_it(name, path, value):
    """A change at t = 0 re-plans from τ = 0, exactly as a run started with the new value (§7 steps 1-4)."""
    sim, fresh = sim_of(name), sim_of(name, path, value)
    sim.set(0, path, value)
    lane = sim.lanes[0]
    assert len(lane.plans) == 2
    assert lane.plans[-1] == fresh.lanes[0].plans[0]
    np.testing.assert_array_equal(lane.plan, fresh.lanes[0].plan)
    np.testing.assert_allclose(reference_now(sim)[:2], lane.state[:2], atol=1e-12)  # no jump: starts at the robot
    cfg = lane.config
    assert lane.plans[-1].D_e == pytest.approx(max(cfg.kappa * lane.plans[-1].d_map, cfg.D_min), rel=1e-12)


def test_lesson_8_entry_is_longer():
    """Fig. 16, D_min 0.2 -> 0.6 m at t = 0: the entry moves 0.4 m further along the circle, tf grows."""
    sim = sim_of("fig16_circle_preview")
    first = sim.lanes[0].plans[0]
    sim.set(0, "D_min", 0.6)
    plan = sim.lanes[0].plans[-1]
    assert plan.t_map == pytest.approx(first.t_map, abs=1e-12) and plan.D_e == 0.6
    assert (plan.t_ety - first.t_ety) * 0.3 == pytest.approx(0.4, rel=1e-6)  # arc = r·Δτ, r = 0.3 m, speed 0.3 m/s
    assert plan.tf > first.tf


@settings(max_examples=30, deadline=None)
@given(
    name=st.sampled_from(sorted(HORIZON)),
    path=st.sampled_from(["kappa", "D_min"]),
    u=st.floats(0.0, 1.0),
    t_change=st.floats(0.0, 3.0),
)
def test_change_at_any_time_replans_from_the_reference_phase(name, path, u, t_change):
    """§7.5 at any time: the lag test and the search start at the phase of the reference the lane tracks.

    That phase is t (the start plan's curve replaced the unshifted Pd) until the first curve ends, then
    t + shift. A new plan starts at the robot, finds the closest point of Pd in the search window, enters at
    D_e = max(κ d_map, D_min) and meets eqs. (19)-(21); without lag the reference is Pd at that phase.
    """
    value = 0.5 + 7.5 * u if path == "kappa" else 0.05 + 1.45 * u
    sim = sim_of(name)
    sim.advance(int(round(t_change / sim.dt)))
    lane, t = sim.lanes[0], sim.time
    first = lane.plans[0]
    phase = t if t < first.t_start + first.tf else t + first.shift
    robot = lane.state[:2].copy()
    sim.set(0, path, value)
    cfg = lane.config
    if len(lane.plans) == 1:  # no lag
        x, y, dx, dy = (float(c[0]) for c in sample(sim.traj, np.array([phase])))
        assert pv.lag(robot, (x, y), (dx, dy)) <= cfg.eps_lag
        np.testing.assert_allclose(reference_now(sim)[:2], (x, y), atol=1e-12)
        return
    plan = lane.plans[-1]
    assert plan.t_start == t and plan.p0 == tuple(robot)
    np.testing.assert_allclose(reference_now(sim)[:2], robot, atol=1e-12)
    window = period(sim.traj) or HORIZON[name] - t
    assert phase - 1e-12 <= plan.t_map <= phase + window + 1e-12
    assert plan.d_map <= closest_distance(sim.traj, robot, phase, window) + 1e-9
    assert plan.D_e == pytest.approx(max(cfg.kappa * plan.d_map, cfg.D_min), rel=1e-12)
    assert plan.tf == pytest.approx(max(plan.t_ety - plan.t_map, cfg.tf_floor), rel=1e-12)
    x, y, dx, dy = (float(c[0]) for c in sample(sim.traj, np.array([plan.t_ety])))
    np.testing.assert_allclose(plan.p_ety, (x, y), atol=1e-12)
    np.testing.assert_allclose(plan.p_vir, (x - dx * plan.tf / 2, y - dy * plan.tf / 2), atol=1e-12)  # eq. (21)


@pytest.mark.parametrize("steps", [1, 100, 3000])
def test_change_on_the_start_curve_replans(steps):
    """Fig. 16, D_min = 0.6 on the start plan's curve (tf = 0.67 s): a new plan from the robot, none dropped."""
    sim = sim_of("fig16_circle_preview")
    sim.advance(steps)
    robot = sim.lanes[0].state[:2].copy()
    sim.set(0, "D_min", 0.6)
    lane = sim.lanes[0]
    assert len(lane.plans) == 2 and lane.plan[pv.PL_ACTIVE] == 1.0
    plan = lane.plans[-1]
    assert plan.t_start == sim.time and plan.D_e == 0.6
    assert plan.d_map == pytest.approx(closest_distance(sim.traj, robot, sim.time, 2 * math.pi), abs=1e-9)


def test_a_decision_without_lag_is_counted_with_its_lag():
    """Fig. 15, κ = 4 at t = 5 s (the robot on its path, behind its reference): no plan, but the decision is
    counted with its λ ≤ ε_lag and τ_now = t + shift, so a break on re-plan can say why there is none."""
    sim = sim_of("fig15_line_preview")
    sim.advance(50_000)
    lane = sim.lanes[0]
    before, shift = lane.replans, lane.plans[0].shift
    sim.set(0, "kappa", 4.0)
    assert len(lane.plans) == 1 and lane.replans == before + 1
    lam, phase = lane.lag
    assert phase == pytest.approx(5.0 + shift, abs=1e-12) and lam <= lane.config.eps_lag
    x, y, dx, dy = (float(c[0]) for c in sample(sim.traj, np.array([phase])))
    assert lam == pytest.approx(pv.lag(lane.state[:2], (x, y), (dx, dy)), abs=1e-15)


def test_phase_at_inside_and_after_a_curve():
    """preview.phase_at: t + base_shift inside [t0, t0 + tf) of an active plan, t + shift elsewhere."""
    plan = sim_of("fig16_circle_preview").lanes[0].plans[0]
    a = plan.to_array()
    assert pv.phase_at(0.0, a, 0.0) == 0.0 and pv.phase_at(plan.tf / 2, a, 0.25) == plan.tf / 2 + 0.25
    assert pv.phase_at(plan.tf, a, 0.25) == plan.tf + plan.shift
    assert pv.phase_at(0.3, pv.no_plan_array(0.5), 9.0) == 0.8
