"""Tests of omr_core.preview: Bezier (17)-(18), quadratic plan (19)-(21), the four PS steps (method.md §7)."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.integrate import quad
from scipy.interpolate import BPoly

from omr_core import preview as pv
from omr_core.trajectories import period, reference, sample, trajectory_params

LINE = trajectory_params(speed_x=1, centre_y=2, amp_y=0.25, freq_y=1)  # eq. (31)
CIRCLE = trajectory_params(
    centre_x=-0.2, amp_x=0.3, freq_x=1, centre_y=-0.1, amp_y=0.3, freq_y=1, phase_y=math.pi / 2
)  # eq. (32)
FIG8 = trajectory_params(amp_x=0.1, freq_x=0.5, amp_y=0.2, freq_y=1)  # eq. (28)
TRAJS = {"line": LINE, "circle": CIRCLE, "fig8": FIG8}
KW = {"kappa": 2.0, "D_min": 0.2}
LINE_PLAN = pv.plan_entry(0.0, 0.0, (1.0, 1.5), LINE, horizon=10.0, **KW)
CIRCLE_PLAN = pv.plan_entry(0.0, 0.0, (0.0, 0.0), CIRCLE, horizon=4 * math.pi, **KW)
PLANS = {"line": (LINE, LINE_PLAN), "circle": (CIRCLE, CIRCLE_PLAN)}


def pd(traj, t):
    out = np.zeros(6)
    reference(t, traj, out)
    return out


def ref(t, traj, plan_array):
    out = np.zeros(6)
    pv.reference_point(t, traj, plan_array, out)
    return out


def ctrl(plan):
    return np.array([plan.p0, plan.p_vir, plan.p_ety])


def speed(traj, t):
    v = pd(traj, t)
    return math.hypot(v[3], v[4])


def check_plan(traj, plan, t_now, robot, tol=1e-9):
    """Shared end conditions of a plan, method.md §13 (each to 1e-9) plus the shift of §7 step 4."""
    a, t_end = plan.to_array(), plan.t_start + plan.tf
    assert plan.t_start == t_now
    np.testing.assert_allclose(ref(t_now, traj, a)[:2], robot, atol=tol)
    np.testing.assert_allclose(pv.bezier_point(ctrl(plan), 1.0), plan.p_ety, atol=tol)
    v_end = pv.bezier_velocity(ctrl(plan), 1.0, plan.tf)
    np.testing.assert_allclose(v_end, pd(traj, plan.t_ety)[3:5], atol=tol)
    np.testing.assert_allclose(plan.p_ety, pd(traj, plan.t_ety)[:2], atol=tol)
    assert plan.shift == pytest.approx(plan.t_ety - t_now - plan.tf, abs=1e-12)
    eps = 1e-8
    before, after = ref(t_end - eps, traj, a), ref(t_end + eps, traj, a)
    np.testing.assert_allclose(before[:2], after[:2], atol=1e-6)
    np.testing.assert_allclose(before[3:5], after[3:5], atol=1e-6)
    np.testing.assert_allclose(ref(t_end, traj, a), pd(traj, plan.t_ety), atol=tol)


# --- eqs. (17)-(18): general Bezier -----------------------------------------------------------------


@pytest.mark.parametrize("n", range(11))
def test_bernstein_partition_of_unity(n):
    """Eq. (18): the Bernstein basis is non-negative and sums to 1 on [0, 1]."""
    u = np.linspace(0.0, 1.0, 101)
    B = np.array([pv.bernstein(n, i, u) for i in range(n + 1)])
    assert np.all(B >= 0.0)
    np.testing.assert_allclose(B.sum(axis=0), 1.0, atol=1e-13)


def test_bernstein_rejects_bad_index():
    """Eq. (18): B_i^n is defined for 0 <= i <= n only."""
    with pytest.raises(ValueError):
        pv.bernstein(3, 4, 0.5)


@pytest.mark.parametrize("n", range(1, 7))
def test_bezier_matches_scipy_bpoly(n):
    """Eq. (17): value and time derivative agree with scipy's BPoly for random control points."""
    rng = np.random.default_rng(n)
    P, tf = rng.normal(size=(n + 1, 2)), 1.7
    bp = BPoly(P[:, None, :], [0.0, tf])
    t = np.linspace(0.0, tf, 57)
    np.testing.assert_allclose(pv.bezier_point(P, t / tf), bp(t), atol=1e-12)
    np.testing.assert_allclose(pv.bezier_velocity(P, t / tf, tf), bp.derivative()(t), atol=1e-11)
    np.testing.assert_allclose(pv.bezier_point(P, 0.3), bp(0.3 * tf), atol=1e-12)


control_points = st.integers(1, 8).flatmap(
    lambda n: arrays(np.float64, (n + 1, 2), elements=st.floats(-10.0, 10.0, allow_nan=False))
)


@given(P=control_points, tf=st.floats(0.05, 20.0))
def test_bezier_end_points_and_tangents(P, tf):
    """Eq. (17): P(0) = P0, P(1) = Pn, and the end tangents are n/tf (P1 - P0), n/tf (Pn - Pn-1)."""
    n = P.shape[0] - 1
    np.testing.assert_allclose(pv.bezier_point(P, 0.0), P[0], atol=1e-12)
    np.testing.assert_allclose(pv.bezier_point(P, 1.0), P[-1], atol=1e-12)
    np.testing.assert_allclose(pv.bezier_velocity(P, 0.0, tf), n / tf * (P[1] - P[0]), atol=1e-9)
    np.testing.assert_allclose(pv.bezier_velocity(P, 1.0, tf), n / tf * (P[-1] - P[-2]), atol=1e-9)


# --- eqs. (19)-(21): the quadratic plan through reference_point ------------------------------------


def test_kernel_matches_general_quadratic_bezier():
    """Eqs. (19)-(20) in the kernel equal the n = 2 case of eq. (17) and its derivative."""
    plan = LINE_PLAN
    for u in np.linspace(0.0, 0.999, 13):
        r = ref(plan.t_start + u * plan.tf, LINE, plan.to_array())
        np.testing.assert_allclose(r[:2], pv.bezier_point(ctrl(plan), u), atol=1e-12)
        np.testing.assert_allclose(r[3:5], pv.bezier_velocity(ctrl(plan), u, plan.tf), atol=1e-12)
        assert r[2] == LINE[9] and r[5] == 0.0


@pytest.mark.parametrize("name", PLANS)
def test_plan_end_conditions(name):
    """Eqs. (19)-(21): P_ref(0) = P_r, P_ref(tf) = Pety, dP_ref(tf) = dPd(t_ety), continuous at the end."""
    traj, plan = PLANS[name]
    check_plan(traj, plan, 0.0, plan.p0)


@pytest.mark.parametrize("name", PLANS)
def test_eq20_is_derivative_of_eq19(name):
    """Eq. (20) equals a central difference of eq. (19)."""
    traj, plan = PLANS[name]
    a, h = plan.to_array(), 1e-6
    for u in (0.05, 0.3, 0.5, 0.77, 0.95):
        t = plan.t_start + u * plan.tf
        fd = (ref(t + h, traj, a)[:2] - ref(t - h, traj, a)[:2]) / (2 * h)
        np.testing.assert_allclose(ref(t, traj, a)[3:5], fd, atol=1e-7)


def test_virtual_point_eq21():
    """Eq. (21): Pvir = Pety - dPd(t_ety) tf / 2."""
    assert pv.virtual_point((1.0, 2.0), (0.5, -1.0), 0.4) == pytest.approx((0.9, 2.2), abs=1e-15)


def test_after_plan_follows_shifted_pd():
    """§7 step 4: after the plan, P_ref(t) = Pd(t - tf + t_ety)."""
    plan = LINE_PLAN
    for t in (plan.tf, plan.tf + 0.5, plan.tf + 3.0):
        expected = pd(LINE, t - plan.tf + plan.t_ety)
        np.testing.assert_allclose(ref(t, LINE, plan.to_array()), expected, atol=1e-12)


# --- §7 steps 1-4 and the §9 numbers ---------------------------------------------------------------


@pytest.mark.parametrize("name", TRAJS)
def test_no_preview_at_start(name):
    """§7 step 1: no preview when the robot sits exactly at Pd(0)."""
    traj = TRAJS[name]
    assert pv.plan_entry(0.0, 0.0, tuple(pd(traj, 0.0)[:2]), traj, horizon=10.0, **KW) is None


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(sorted(TRAJS)), back=st.floats(1e-6, 2.0), side=st.floats(-2.0, 2.0))
def test_no_preview_behind_start(name, back, side):
    """§7 step 1: no preview when the robot is behind Pd(0) (λ < 0), whatever its lateral offset."""
    traj = TRAJS[name]
    p = pd(traj, 0.0)
    T = p[3:5] / np.hypot(*p[3:5])
    robot = p[:2] - back * T + side * np.array([-T[1], T[0]])
    assert pv.plan_entry(0.0, 0.0, robot, traj, horizon=10.0, **KW) is None


def test_no_preview_on_stationary_reference():
    """§7 step 1: with |dPd| = 0 there is no direction of travel, so no lag."""
    traj = trajectory_params(centre_x=1.0, centre_y=-1.0)
    assert pv.lag((5.0, 0.0), (1.0, -1.0), (0.0, 0.0)) == 0.0
    assert pv.plan_entry(0.0, 0.0, (5.0, 0.0), traj, horizon=10.0, **KW) is None


def test_lag_normalises_tangent():
    """§7 step 1: λ = (P_r - P0)·T0 with T0 the unit tangent."""
    assert pv.lag((1.0, 1.5), (0.0, 2.0), (2.0, 0.0)) == pytest.approx(1.0)
    assert pv.lag((0.0, 0.0), (0.0, 1.0), (0.0, -5.0)) == pytest.approx(1.0)


def test_line_numbers():
    """§9, eq. (31) from (1.0, 1.5): λ ≈ 0.85 m, d_map ≈ 0.70 m, t_map ≈ 0.89 s."""
    p = pd(LINE, 0.0)
    assert pv.lag((1.0, 1.5), p[:2], p[3:5]) == pytest.approx(0.85, abs=0.01)
    assert LINE_PLAN.d_map == pytest.approx(0.70, abs=0.01)
    assert LINE_PLAN.t_map == pytest.approx(0.89, abs=0.01)


def test_circle_numbers():
    """§9, eq. (32) from (0, 0): λ = 0.2 m, d_map ≈ 0.076 m, t_map ≈ 1.107 s (exactly atan 2, 0.3 - √0.05)."""
    p = pd(CIRCLE, 0.0)
    assert pv.lag((0.0, 0.0), p[:2], p[3:5]) == pytest.approx(0.2, abs=1e-12)
    assert CIRCLE_PLAN.d_map == pytest.approx(0.076, abs=0.01)
    assert CIRCLE_PLAN.t_map == pytest.approx(1.107, abs=0.01)
    assert CIRCLE_PLAN.d_map == pytest.approx(0.3 - math.sqrt(0.05), abs=1e-12)
    assert CIRCLE_PLAN.t_map == pytest.approx(math.atan(2.0), abs=1e-7)


@pytest.mark.parametrize("robot", [(0.3, 0.1), (-0.05, 0.25), (0.12, -0.3), (0.0, 0.0)])
def test_mapping_point_is_global_minimum(robot):
    """§7 step 2: d_map is the smallest distance over one period (brute force at 1e-5 s)."""
    T = period(FIG8)
    t_map, d_map = pv.mapping_point(FIG8, robot, 0.0, T)
    t = np.linspace(0.0, T, int(T / 1e-5) + 1)
    x, y, _, _ = sample(FIG8, t)
    assert 0.0 <= t_map <= T
    assert d_map <= np.hypot(x - robot[0], y - robot[1]).min() + 1e-12
    assert d_map == pytest.approx(np.hypot(*(pd(FIG8, t_map)[:2] - robot)), abs=1e-15)


def test_mapping_point_across_the_windows_seam():
    """§7 step 2 on a closed path whose nearest point lies at the window's seam: the samples' best sits at the
    window's end, the true minimum just past its start; both basins are refined and the closer one wins (found by
    hypothesis in test_replan: d_map was 2.8e-7 m above the brute-force minimum)."""
    robot, phase = (-0.26421479330612996, -0.39319806854423617), 3.3571487199592305
    T = period(CIRCLE)
    t_map, d_map = pv.mapping_point(CIRCLE, robot, phase, T)
    t = phase + np.linspace(0.0, T, int(T / 1e-5) + 1)
    x, y, _, _ = sample(CIRCLE, t)
    assert phase <= t_map <= phase + T
    assert d_map <= np.hypot(x - robot[0], y - robot[1]).min() + 1e-12


def test_mapping_point_ties_to_smallest_t():
    """§7 step 2: from the circle's centre every point ties, so t_map is the window start."""
    assert pv.mapping_point(CIRCLE, (-0.2, -0.1), 0.7, period(CIRCLE)) == pytest.approx((0.7, 0.3), abs=1e-12)


def test_open_curve_window_is_bounded_by_horizon():
    """§7 step 2: on an open curve T_search is the remaining horizon."""
    plan = pv.plan_entry(0.0, 0.0, (5.0, 2.0), LINE, horizon=2.0, **KW)
    assert plan.t_map == pytest.approx(2.0, abs=1e-9)
    late = pv.plan_entry(9.999, 9.999, (20.0, 2.0), LINE, horizon=10.0, **KW)
    assert 9.999 < late.t_map <= 9.999 + 1e-2 + 1e-12


@pytest.mark.parametrize("name", PLANS)
def test_entry_distance(name):
    """§7 step 3: D_e = D_min on the circle, κ·d_map on the line, and the arc length to t_ety equals D_e."""
    traj, plan = PLANS[name]
    expected = 0.2 if name == "circle" else 2.0 * plan.d_map
    assert plan.D_e == pytest.approx(expected, abs=1e-15)
    arc, _ = quad(lambda t: speed(traj, t), plan.t_map, plan.t_ety, epsabs=1e-13, epsrel=1e-13)
    assert arc == pytest.approx(plan.D_e, abs=1e-10)
    assert plan.tf == pytest.approx(plan.t_ety - plan.t_map, abs=1e-15)


def test_entry_point_long_arc_spans_chunks():
    """§7 step 3: an entry distance beyond one grid chunk (and one circle lap) is still met."""
    t_ety = pv.entry_point(CIRCLE, 1.0, 30.0)  # 100 s at 0.3 m/s, more than 65536 grid steps
    assert t_ety == pytest.approx(1.0 + 100.0, abs=1e-9)
    assert pv.entry_point(CIRCLE, 1.0, 0.0) == 1.0


def test_tf_floor():
    """§7 step 4: tf is floored at tf_floor, and the plan still meets Pd continuously."""
    robot = (0.3, 1.9)
    plan = pv.plan_entry(0.0, 0.0, robot, LINE, kappa=0.05, D_min=0.05, horizon=10.0, tf_floor=0.2)
    assert plan.t_ety - plan.t_map < 0.2 and plan.tf == 0.2
    check_plan(LINE, plan, 0.0, robot)


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(sorted(TRAJS)), ahead=st.floats(0.01, 1.0), side=st.floats(-0.5, 0.5))
def test_random_plans_meet_end_conditions(name, ahead, side):
    """Eqs. (19)-(21): every plan from a lagging start meets the end conditions to 1e-9."""
    traj = TRAJS[name]
    p = pd(traj, 0.0)
    T = p[3:5] / np.hypot(*p[3:5])
    robot = p[:2] + ahead * T + side * np.array([-T[1], T[0]])
    plan = pv.plan_entry(0.0, 0.0, robot, traj, horizon=10.0, **KW)
    assert plan is not None and plan.t_map > 0.0
    check_plan(traj, plan, 0.0, robot)


# --- §7.5: re-planning during a run ----------------------------------------------------------------


@pytest.mark.parametrize("name", ["line", "circle", "fig8"])
def test_replan_mid_run(name):
    """§7.5: re-planning at t_now = 3, τ_now = 3.5 searches from τ_now, shift = t_ety - t_now - tf."""
    traj, t_now, phase_now = TRAJS[name], 3.0, 3.5
    p = pd(traj, phase_now)
    T = p[3:5] / np.hypot(*p[3:5])
    robot = p[:2] + 0.15 * T + 0.05 * np.array([-T[1], T[0]])
    plan = pv.plan_entry(t_now, phase_now, robot, traj, horizon=10.0, **KW)
    window = period(traj) or 10.0 - t_now
    assert phase_now < plan.t_map <= phase_now + window
    check_plan(traj, plan, t_now, robot)
    t = t_now + plan.tf + 1.0
    np.testing.assert_allclose(ref(t, traj, plan.to_array()), pd(traj, plan.t_ety + 1.0), atol=1e-12)


def test_replan_without_lag_follows_unshifted_phase():
    """§7.5: no lag at re-planning -> the lane follows Pd(τ) from τ_now on, shift = τ_now - t_now."""
    t_now, phase_now = 3.0, 3.5
    p = pd(LINE, phase_now)
    assert pv.plan_entry(t_now, phase_now, p[:2] - (0.2, 0.1), LINE, horizon=10.0, **KW) is None
    a = pv.no_plan_array(phase_now - t_now)
    np.testing.assert_allclose(ref(t_now, LINE, a), p, atol=1e-15)
    np.testing.assert_allclose(ref(t_now + 1.0, LINE, a), pd(LINE, phase_now + 1.0), atol=1e-15)


def test_ps_off_reference_is_pd():
    """§7.5: with PS off (no_plan_array(0)) or an inactive plan, the reference is Pd(t + shift)."""
    for t in (0.0, 0.4, 2.0):
        np.testing.assert_allclose(ref(t, LINE, pv.no_plan_array()), pd(LINE, t), atol=0.0)
        inactive = LINE_PLAN.to_array()
        inactive[pv.PL_ACTIVE] = 0.0
        np.testing.assert_allclose(ref(t, LINE, inactive), pd(LINE, t + LINE_PLAN.shift), atol=0.0)


def test_plan_array_and_dict():
    """§7.5: the plan array follows the PL_* layout and the dict is JSON-friendly."""
    plan, a = LINE_PLAN, LINE_PLAN.to_array()
    assert a.shape == (pv.N_PLAN,) and a.dtype == np.float64
    assert a[pv.PL_ACTIVE] == 1.0 and a[pv.PL_T0] == plan.t_start and a[pv.PL_TF] == plan.tf
    assert tuple(a[[pv.PL_X0, pv.PL_Y0]]) == plan.p0 and tuple(a[[pv.PL_XV, pv.PL_YV]]) == plan.p_vir
    assert tuple(a[[pv.PL_XE, pv.PL_YE]]) == plan.p_ety and a[pv.PL_SHIFT] == plan.shift
    d = json.loads(json.dumps(plan.to_dict()))
    assert d["p_ety"] == list(plan.p_ety) and d["D_e"] == plan.D_e and len(d) == 10
    assert pv.no_plan_array(0.5).tolist() == [0.0] * 9 + [0.5]
