r"""Wheel-space dynamics, eqs. (3)-(4), and the uncertainty of eq. (29).

.. math:: M \dot\omega + D_\omega \omega + F(\omega, t) = \tau

M is derived from the kinematic matrix (method.md §3): M = J⁺ᵀ G J⁺ + Iw I₄, G = diag(m, m, Iz).

Symbols
-------
=========  ==============  =========  ======
code       paper           unit       shape
=========  ==============  =========  ======
M          M               kg·m²      (4, 4)
D_omega    Dω = diag(μi)   N·m·s/rad  (4,)
F          F(ω, t)         N·m        (4,)
tau        τ               N·m        (4,)
Xi         Ξ = m R²/8      kg·m²      scalar
Upsilon    Υ = Iz R²/(16L²) kg·m²     scalar
=========  ==============  =========  ======
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from .kinematics import jacobian_pinv

# Readings of eq. (29) (method.md §9); the kernel receives the integer.
READING_NONE, READING_A, READING_B, READING_C = 0, 1, 2, 3
READINGS = {"none": READING_NONE, "A": READING_A, "B": READING_B, "C": READING_C}
SINE_SLOPE = 10.0  # [N·m·s/rad] amplitude of ∂F_1/∂ω_1 and ∂F_2/∂ω_2 of eq. (29), readings A-C, before the scale


def inertia_matrix(R: float, lx: float, ly: float, m: float, Iz: float, Iw: float) -> np.ndarray:
    r"""Inertia matrix M of eq. (3), derived from the kinematics.

    .. math:: M = J^{+\top} \operatorname{diag}(m, m, I_z) J^+ + I_w I_4

    Parameters
    ----------
    R : float
        Wheel radius [m].
    lx, ly : float
        Half track width and half wheelbase [m].
    m : float
        Robot mass [kg].
    Iz : float
        Yaw inertia [kg·m²].
    Iw : float
        Wheel spin inertia [kg·m²].

    Returns
    -------
    ndarray, shape (4, 4)
        M [kg·m²].
    """
    J_plus = jacobian_pinv(R, lx, ly)
    return J_plus.T @ np.diag([m, m, Iz]) @ J_plus + Iw * np.eye(4)


def inertia_matrix_closed_form(R: float, lx: float, ly: float, m: float, Iz: float, Iw: float) -> np.ndarray:
    """Closed form of M with Ξ and Υ, eq. (3) (method.md §3).

    Parameters
    ----------
    R, lx, ly, m, Iz, Iw : float
        As in :func:`inertia_matrix`.

    Returns
    -------
    ndarray, shape (4, 4)
        M [kg·m²].
    """
    Xi = m * R**2 / 8.0
    Ups = Iz * R**2 / (16.0 * (lx + ly) ** 2)
    d = Iw + Xi + Ups
    return np.array(
        [
            [d, -Ups, Xi - Ups, Ups],
            [-Ups, d, Ups, Xi - Ups],
            [Xi - Ups, Ups, d, -Ups],
            [Ups, Xi - Ups, -Ups, d],
        ]
    )


@njit(cache=True, nogil=True, _nrt=False)
def uncertainty(omega: np.ndarray, t: float, reading: int, scale: float, out: np.ndarray) -> None:
    """Lumped uncertainty F(ω, t) of eq. (29), per wheel.

    Reading A (default): (10 sin(ω1 + 10t), 10 cos(ω2 + 5t), 4 ω3, 2 ω4); reading B:
    (10 sin ω1 + 10t, 10 cos ω2 + 5t, 4 ω3, 2 ω4); reading C: as A with 4 ω3² and ω4; none: 0.

    Parameters
    ----------
    omega : ndarray, shape (4,)
        Wheel speeds [rad/s].
    t : float
        Time [s].
    reading : int
        One of READING_NONE, READING_A, READING_B, READING_C.
    scale : float
        Factor applied to the whole of F [-].
    out : ndarray, shape (4,)
        Receives F [N·m].

    Returns
    -------
    None
    """
    w1, w2, w3, w4 = omega[0], omega[1], omega[2], omega[3]
    if reading == READING_A:  # eq. (29), reading A
        out[0], out[1], out[2], out[3] = (
            10.0 * math.sin(w1 + 10.0 * t),
            10.0 * math.cos(w2 + 5.0 * t),
            4.0 * w3,
            2.0 * w4,
        )
    elif reading == READING_B:
        out[0], out[1], out[2], out[3] = (
            10.0 * math.sin(w1) + 10.0 * t,
            10.0 * math.cos(w2) + 5.0 * t,
            4.0 * w3,
            2.0 * w4,
        )
    elif reading == READING_C:
        out[0], out[1], out[2], out[3] = (
            10.0 * math.sin(w1 + 10.0 * t),
            10.0 * math.cos(w2 + 5.0 * t),
            4.0 * w3 * w3,
            w4,
        )
    else:
        out[0], out[1], out[2], out[3] = 0.0, 0.0, 0.0, 0.0
    for i in range(4):
        out[i] *= scale


@njit(cache=True, nogil=True)
def uncertainty_slope(omega: np.ndarray, t: float, reading: int, scale: float, out: np.ndarray) -> None:
    """Diagonal slope ∂F_i/∂ω_i of :func:`uncertainty`, eq. (29) (F_i depends on ω_i only).

    The one source of F's slope: it adds to the inner loop's effective gain (method.md §10, the ``F slope`` term
    of ``omr_core.margin``). Its sinusoid terms (wheels 1 and 2, readings A-C) swing within ±``SINE_SLOPE`` ×
    ``scale``.

    Parameters
    ----------
    omega, t, reading, scale : ndarray, float, int, float
        As for :func:`uncertainty`.
    out : ndarray, shape (4,)
        Receives ∂F_i/∂ω_i [N·m·s/rad].

    Returns
    -------
    None
    """
    w1, w2, w3 = omega[0], omega[1], omega[2]
    out[:] = 0.0
    if reading == READING_A:
        out[0], out[1], out[2], out[3] = 10.0 * math.cos(w1 + 10.0 * t), -10.0 * math.sin(w2 + 5.0 * t), 4.0, 2.0
    elif reading == READING_B:
        out[0], out[1], out[2], out[3] = 10.0 * math.cos(w1), -10.0 * math.sin(w2), 4.0, 2.0
    elif reading == READING_C:
        out[0], out[1], out[2], out[3] = 10.0 * math.cos(w1 + 10.0 * t), -10.0 * math.sin(w2 + 5.0 * t), 8.0 * w3, 1.0
    for i in range(4):
        out[i] *= scale


@njit(cache=True, nogil=True, _nrt=False)
def gyroscopic_torque(v: np.ndarray, m: float, J_plus: np.ndarray, out: np.ndarray) -> None:
    """Optional gyroscopic term J⁺ᵀ C(v) v projected into wheel space (method.md §3 caveat).

    C(v) v = (−m Vz Vy, m Vz Vx, 0); the paper's ideal model drops it.

    Parameters
    ----------
    v : ndarray, shape (3,)
        Body velocity [m/s, m/s, rad/s].
    m : float
        Robot mass [kg].
    J_plus : ndarray, shape (3, 4)
        Forward kinematic matrix of eq. (2).
    out : ndarray, shape (4,)
        Receives the term [N·m], added on the left of eq. (4).

    Returns
    -------
    None
    """
    cx = -m * v[2] * v[1]
    cy = m * v[2] * v[0]
    for i in range(4):
        out[i] = J_plus[0, i] * cx + J_plus[1, i] * cy


@njit(cache=True, nogil=True, _nrt=False)
def wheel_step(
    omega: np.ndarray, tau: np.ndarray, F: np.ndarray, D_omega: np.ndarray, M_inv: np.ndarray, dt: float
) -> None:
    r"""Advance the wheel speeds one explicit-Euler step in place, eq. (4).

    .. math:: \omega_{k+1} = \omega_k + dt\, M^{-1} (\tau_k - D_\omega \omega_k - F(\omega_k, t_k))

    Parameters
    ----------
    omega : ndarray, shape (4,)
        Wheel speeds [rad/s], updated in place.
    tau : ndarray, shape (4,)
        Torques held over the step (ZOH) [N·m].
    F : ndarray, shape (4,)
        Uncertainty (plus any extra left-hand term) at the start of the step [N·m].
    D_omega : ndarray, shape (4,)
        Viscous friction coefficients [N·m·s/rad].
    M_inv : ndarray, shape (4, 4)
        Inverse of the plant's M [1/(kg·m²)].
    dt : float
        Time step [s].

    Returns
    -------
    None
    """
    r0 = tau[0] - D_omega[0] * omega[0] - F[0]
    r1 = tau[1] - D_omega[1] * omega[1] - F[1]
    r2 = tau[2] - D_omega[2] * omega[2] - F[2]
    r3 = tau[3] - D_omega[3] * omega[3] - F[3]
    for i in range(4):
        omega[i] += dt * (M_inv[i, 0] * r0 + M_inv[i, 1] * r1 + M_inv[i, 2] * r2 + M_inv[i, 3] * r3)


def stability_ratios(M: np.ndarray, H: Sequence[float], dt: float, Gamma_r: float | None) -> dict[str, float]:
    r"""Explicit-Euler stability ratios of the inner loop and of the adaptation, method.md §10.

    .. math:: r_{inner} = dt\,\lambda_{max}(M^{-1}H) < 2, \qquad r_{adapt} = dt / (\Gamma_r \min_i h_i) < 1

    Parameters
    ----------
    M : ndarray, shape (4, 4)
        Inertia matrix of eq. (3) (:func:`inertia_matrix`) [kg·m²].
    H : sequence of 4 float
        Sliding-mode gains h1..h4 of eq. (13) [N·m·s/rad], each > 0.
    dt : float
        Time step [s].
    Gamma_r : float or None
        Adaptation weight of eq. (12) [rad/(N·m)]; None for a lane without adaptation (``smc``: ratio 0).

    Returns
    -------
    dict
        ``inner``, ``inner_limit`` (2), ``inner_warn`` (1), ``adaptation``, ``adaptation_limit`` (1),
        ``adaptation_warn`` (0.5).
    """
    h = np.sqrt(np.asarray(H, dtype=np.float64))
    # λ(M⁻¹H) = λ(H^½ M⁻¹ H^½), symmetric positive definite
    lam = float(np.linalg.eigvalsh(h[:, None] * np.linalg.inv(M) * h[None, :]).max())
    adapt = 0.0 if Gamma_r is None else dt / (Gamma_r * min(H))
    return {
        "inner": dt * lam,
        "inner_limit": 2.0,
        "inner_warn": 1.0,
        "adaptation": adapt,
        "adaptation_limit": 1.0,
        "adaptation_warn": 0.5,
    }
