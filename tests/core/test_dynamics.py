import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from omr_core.config import LaneConfig, RunConfig
from omr_core.dynamics import (
    READING_A,
    READING_B,
    READING_C,
    READING_NONE,
    inertia_matrix,
    inertia_matrix_closed_form,
    stability_ratios,
    uncertainty,
    uncertainty_slope,
    wheel_step,
)
from omr_core.engine import Simulation

ROBOT = dict(R=0.05, lx=0.20, ly=0.15, m=10.0, Iz=0.30, Iw=0.005)
pos = st.floats(0.01, 5.0)


def test_inertia_matches_closed_form():
    """eq. (3): M from J⁺ᵀGJ⁺ + Iw I equals the closed form with Ξ and Υ to 1e-12."""
    assert np.allclose(inertia_matrix(**ROBOT), inertia_matrix_closed_form(**ROBOT), atol=1e-12, rtol=0)


def test_defaults_xi_upsilon():
    """method.md §10: Ξ = 3.125e-3 and Υ ≈ 3.83e-4 kg·m² at the defaults."""
    M = inertia_matrix(**ROBOT)
    assert np.isclose(M[0, 2] + M[0, 3], 3.125e-3)
    assert np.isclose(M[0, 3], 3.827e-4, rtol=1e-3)


@given(pos, pos, pos, pos, pos, pos)
def test_inertia_spd_with_known_spectrum(R, lx, ly, m, Iz, Iw):
    """method.md §3: M is symmetric with eigenvalues {Iw+2Ξ, Iw+2Ξ, Iw+4Υ, Iw}, so positive definite."""
    M = inertia_matrix(R, lx, ly, m, Iz, Iw)
    assert np.allclose(M, M.T)
    Xi, Ups = m * R**2 / 8, Iz * R**2 / (16 * (lx + ly) ** 2)
    expected = np.sort([Iw + 2 * Xi, Iw + 2 * Xi, Iw + 4 * Ups, Iw])
    assert np.allclose(np.sort(np.linalg.eigvalsh(M)), expected, rtol=1e-9, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    assert np.allclose(M, inertia_matrix_closed_form(R, lx, ly, m, Iz, Iw), rtol=1e-10, atol=1e-14)


def test_uncertainty_readings():
    """eq. (29): the three readings and 'none', with the scale factor."""
    w, t, out = np.array([0.3, -0.7, 2.0, -3.0]), 1.5, np.empty(4)
    uncertainty(w, t, READING_A, 1.0, out)
    assert np.allclose(out, [10 * np.sin(0.3 + 15), 10 * np.cos(-0.7 + 7.5), 8.0, -6.0])
    uncertainty(w, t, READING_B, 2.0, out)
    assert np.allclose(out, 2 * np.array([10 * np.sin(0.3) + 15, 10 * np.cos(-0.7) + 7.5, 8.0, -6.0]))
    uncertainty(w, t, READING_C, 1.0, out)
    assert np.allclose(out, [10 * np.sin(15.3), 10 * np.cos(6.8), 16.0, -3.0])
    uncertainty(w, t, READING_NONE, 1.0, out)
    assert np.all(out == 0)


@given(
    st.lists(st.floats(-50.0, 50.0), min_size=4, max_size=4),
    st.floats(0.0, 30.0),
    st.sampled_from([READING_NONE, READING_A, READING_B, READING_C]),
    st.floats(-3.0, 3.0),
)
def test_uncertainty_slope_is_the_derivative_of_eq_29(w, t, reading, scale):
    """method.md §10: uncertainty_slope is ∂F_i/∂ω_i of eq. (29) (central differences; F_i depends on ω_i only)."""
    omega, h, lo, hi, slope = np.array(w), 1e-5, np.empty(4), np.empty(4), np.empty(4)
    uncertainty_slope(omega, t, reading, scale, slope)
    for i in range(4):
        step = np.zeros(4)
        step[i] = h
        uncertainty(omega + step, t, reading, scale, hi)
        uncertainty(omega - step, t, reading, scale, lo)
        assert np.allclose((hi - lo)[np.arange(4) != i], 0.0)  # diagonal
        assert np.isclose(slope[i], (hi[i] - lo[i]) / (2 * h), rtol=1e-6, atol=1e-6)


def _euler(omega0, tau, dt, T, M_inv, D):
    omega, F = omega0.copy(), np.empty(4)
    for k in range(int(round(T / dt))):
        uncertainty(omega, k * dt, READING_A, 1.0, F)
        wheel_step(omega, tau, F, D, M_inv, dt)
    return omega


def test_wheel_ode_first_order_against_solve_ivp():
    """eq. (4), method.md §13: explicit-Euler error against solve_ivp shrinks at first order as dt halves."""
    M = inertia_matrix(**ROBOT)
    M_inv, D = np.linalg.inv(M), np.full(4, 0.05)
    tau, omega0, T = np.array([1.0, -0.5, 0.2, 0.8]), np.array([0.1, 0.0, -0.2, 0.3]), 0.05

    def rhs(t, w):
        F = np.empty(4)
        uncertainty(w, t, READING_A, 1.0, F)
        return M_inv @ (tau - D * w - F)

    exact = solve_ivp(rhs, (0, T), omega0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    errors = [np.linalg.norm(_euler(omega0, tau, dt, T, M_inv, D) - exact) for dt in (2e-4, 1e-4, 5e-5)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.8 < r < 2.2 for r in ratios), (errors, ratios)


# --- stability ratios (method.md §10) -----------------------------------------------------------------


def test_stability_ratios_at_defaults():
    """Defaults: inner = dt·h/Iw = 0.4, adaptation = dt/(Γr h) = 0.025, with limits and warning levels."""
    sim = Simulation(RunConfig(lanes=[LaneConfig(), LaneConfig(name="SMC", controller="smc")]))
    r = sim.stability(0)
    assert r["inner"] == pytest.approx(1e-4 * 20 / 0.005, rel=1e-12) == pytest.approx(0.4)
    assert r["adaptation"] == pytest.approx(0.025, rel=1e-12)
    assert (r["inner_limit"], r["inner_warn"], r["adaptation_limit"], r["adaptation_warn"]) == (2, 1, 1, 0.5)
    assert sim.stability(1)["adaptation"] == 0.0 and sim.stability(1)["inner"] == r["inner"]


@given(
    h=st.lists(st.floats(0.1, 1e4), min_size=4, max_size=4),
    Iw=st.floats(1e-4, 0.1),
    dt=st.floats(1e-5, 1e-3),
    Gamma_r=st.floats(1e-6, 1.0),
)
def test_stability_ratios_against_eigenvalues(h, Iw, dt, Gamma_r):
    """inner = dt·λmax(M⁻¹H) with M from the closed form of §3; adaptation = dt/(Γr min h)."""
    robot = {**ROBOT, "Iw": Iw}
    r = stability_ratios(inertia_matrix(**robot), h, dt, Gamma_r)
    lam = max(np.linalg.eigvals(np.linalg.solve(inertia_matrix_closed_form(**robot), np.diag(h))).real)
    assert r["inner"] == pytest.approx(dt * lam, rel=1e-9)
    assert r["adaptation"] == pytest.approx(dt / (Gamma_r * min(h)), rel=1e-12)
    if len(set(h)) == 1:
        assert r["inner"] == pytest.approx(dt * h[0] / Iw, rel=1e-9)
