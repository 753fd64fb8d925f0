import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from omr_core.control import outer_loop, sliding_surface, smc_torque, tracking_errors

angles = st.floats(-np.pi, np.pi)
small = st.floats(-2, 2)


@given(angles, small, small)
def test_body_error_is_rotated_world_error(theta, dx, dy):
    """eqs. (14)-(15): e = Rot(θ)ᵀ E and |e_xy| = |E_xy|."""
    q = np.array([0.3, -0.2, theta])
    ref = np.array([0.3 + dx, -0.2 + dy, 0.0, 0.0, 0.0, 0.0])
    E, e = np.empty(3), np.empty(3)
    tracking_errors(q, ref, E, e)
    c, s = np.cos(theta), np.sin(theta)
    assert np.allclose(E, [dx, dy, -theta])
    assert np.allclose(e, [c * dx + s * dy, -s * dx + c * dy, -theta])


def test_outer_loop_feedforward_in_body_frame():
    """eq. (16), method.md §6: V_c = Rot(θ)ᵀ Ṗ_ref + k e."""
    q = np.array([0.0, 0.0, np.pi / 2])
    ref = np.array([0.0, 0.0, np.pi / 2, 1.0, 0.0, 0.2])
    e = np.array([0.1, -0.2, 0.05])
    v_c = np.empty(3)
    outer_loop((np.cos(q[2]), np.sin(q[2])), ref, e, np.array([3.0, 4.0, 5.0]), v_c)
    assert np.allclose(v_c, [0.0 + 0.3, -1.0 - 0.8, 0.2 + 0.25])


def test_sliding_surface_and_torque():
    """eqs. (5)-(8), (13): s = ωd − ω and τ = M ω̇d + Dω ω + F̂ + H s."""
    rng = np.random.default_rng(0)
    M = rng.normal(size=(4, 4))
    D, wdd, w, F_hat, H = (rng.normal(size=4) for _ in range(5))
    wd = rng.normal(size=4)
    s, tau = np.empty(4), np.empty(4)
    sliding_surface(wd, w, s)
    assert np.allclose(s, wd - w)
    smc_torque(M, D, wdd, w, F_hat, H, s, tau)
    assert np.allclose(tau, M @ wdd + D * w + F_hat + H * s)
