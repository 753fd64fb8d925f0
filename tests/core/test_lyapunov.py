"""The stability argument, eqs. (22)-(27), on the discrete loop (method.md §8, §13)."""

from __future__ import annotations

import numpy as np

from omr_core.control import smc_torque
from omr_core.dynamics import inertia_matrix, wheel_step
from omr_core.fuzzy import adapt, empty_rule_bases, rule_base, sofnn_output


def test_lyapunov_function_does_not_increase():
    """eq. (22): with F constant (one rule represents it exactly), ωd = 0, V falls to zero; any one-step rise
    stays within the discrete-time excess (about 1 % on the first steps at the defaults)."""
    M = inertia_matrix(0.05, 0.20, 0.15, 10.0, 0.30, 0.005)
    M_inv, D, H = np.linalg.inv(M), np.full(4, 0.05), np.full(4, 20.0)
    F, dt, Gamma_r = np.array([3.0, -2.0, 1.0, 0.5]), 1e-4, 2e-4
    rb = empty_rule_bases(16)
    rules = rule_base(rb)
    omega, F_hat, tau, zero = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
    V = []
    for k in range(20_000):
        s = -omega.copy()  # eq. (5): s = ωd − ω with ωd = 0
        for i in range(4):
            F_hat[i], _, _ = sofnn_output(i, omega[i], 0.5, 0.1, 0.5, 5.0, k, rules)
        theta_tilde = F - rb["theta"][:, 0]  # θ* = F for a single rule (ζ = 1)
        V.append(0.5 * s @ M @ s + 0.5 * Gamma_r * theta_tilde @ theta_tilde)  # eq. (22)
        smc_torque(M, D, zero, omega, F_hat, H, s, tau)  # eq. (13)
        wheel_step(omega, tau, F, D, M_inv, dt)  # eq. (4)
        for i in range(4):
            adapt(i, s[i], dt / Gamma_r, rules)  # eq. (12)
    V = np.array(V)
    assert np.all(rb["n_rules"] == 1)
    assert np.all(np.diff(V) <= 0.01 * V[:-1])
    assert V[-1] < 1e-12 * V[0]
    assert np.allclose(rb["theta"][:, 0], F, atol=1e-9)
