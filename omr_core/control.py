"""Outer feed-forward P loop, eqs. (14)-(16), and the inner sliding-mode law, eqs. (5)-(8), (13).

Controllers: ``smc`` (the baseline, F̂ ≡ 0) and ``sofnn_smc`` (F̂ from the SOFNN of :mod:`omr_core.fuzzy`),
both with the same gain H (method.md §4).

Symbols
-------
===========  ===============  ==========  ======
code         paper            unit        shape
===========  ===============  ==========  ======
E            E, eq. (14)      m, m, rad   (3,)
e            (ex, ey, eθ)     m, m, rad   (3,)
k            (k1, k2, k3)     1/s         (3,)
v_c          (Vxc, Vyc, ωc)   m/s, rad/s  (3,)
omega_d      ωd               rad/s       (4,)
s            s = ωd − ω       rad/s       (4,)
H            diag(h1..h4)     N·m·s/rad   (4,)
tau          τ, eq. (13)      N·m         (4,)
===========  ===============  ==========  ======
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CONTROLLERS = {"smc": 0, "sofnn_smc": 1}


@njit(cache=True, nogil=True, _nrt=False)
def tracking_errors(q: np.ndarray, ref: np.ndarray, E: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    r"""World and body-frame tracking errors, eqs. (14)-(15).

    .. math:: E = P_{ref} - q,\qquad e = \mathrm{Rot}(\theta)^\top E

    Parameters
    ----------
    q : ndarray, shape (3,)
        Robot pose (X, Y, θ) [m, m, rad].
    ref : ndarray, shape (6,)
        Reference pose and rates (x, y, θ, ẋ, ẏ, θ̇) [m, rad, m/s, rad/s].
    E : ndarray, shape (3,)
        Receives the world error [m, m, rad].
    e : ndarray, shape (3,)
        Receives the body error (ex, ey, eθ) [m, m, rad].

    Returns
    -------
    rot : tuple of float
        (cos θ, sin θ), the rotation of eq. (15), for :func:`outer_loop` and ``kinematics.pose_step`` (one sine
        and cosine a step, not three).
    """
    E[0] = ref[0] - q[0]  # eq. (14)
    E[1] = ref[1] - q[1]
    E[2] = ref[2] - q[2]
    c, s = math.cos(q[2]), math.sin(q[2])
    e[0] = c * E[0] + s * E[1]  # eq. (15)
    e[1] = -s * E[0] + c * E[1]
    e[2] = E[2]
    return c, s


@njit(cache=True, nogil=True, _nrt=False)
def outer_loop(rot: tuple[float, float], ref: np.ndarray, e: np.ndarray, k: np.ndarray, v_c: np.ndarray) -> None:
    r"""Commanded body velocity of the feed-forward P loop, eq. (16).

    .. math:: V_{xc} = v_{rx} + k_1 e_x,\quad V_{yc} = v_{ry} + k_2 e_y,\quad \omega_c = \omega_r + k_3 e_\theta

    with (v_rx, v_ry) = Rot(θ)ᵀ (ẋ_ref, ẏ_ref), the feed-forward in the robot's frame (method.md §6).

    Parameters
    ----------
    rot : tuple of float
        (cos θ, sin θ) of the robot's heading, as :func:`tracking_errors` returns it.
    ref : ndarray, shape (6,)
        Reference pose and rates.
    e : ndarray, shape (3,)
        Body-frame error from :func:`tracking_errors`.
    k : ndarray, shape (3,)
        Gains (k1, k2, k3) [1/s].
    v_c : ndarray, shape (3,)
        Receives the commanded body velocity [m/s, m/s, rad/s].

    Returns
    -------
    None
    """
    c, s = rot
    v_rx = c * ref[3] + s * ref[4]
    v_ry = -s * ref[3] + c * ref[4]
    v_c[0] = v_rx + k[0] * e[0]  # eq. (16)
    v_c[1] = v_ry + k[1] * e[1]
    v_c[2] = ref[5] + k[2] * e[2]


@njit(cache=True, nogil=True, _nrt=False)
def sliding_surface(omega_d: np.ndarray, omega: np.ndarray, s: np.ndarray) -> None:
    """Sliding variable s = ωd − ω, eq. (5)-(6).

    Parameters
    ----------
    omega_d : ndarray, shape (4,)
        Desired wheel speeds [rad/s].
    omega : ndarray, shape (4,)
        Measured wheel speeds [rad/s].
    s : ndarray, shape (4,)
        Receives s [rad/s].

    Returns
    -------
    None
    """
    for i in range(4):
        s[i] = omega_d[i] - omega[i]


@njit(cache=True, nogil=True, _nrt=False)
def smc_torque(
    M: np.ndarray,
    D_omega: np.ndarray,
    omega_dot_d: np.ndarray,
    omega: np.ndarray,
    F_hat: np.ndarray,
    H: np.ndarray,
    s: np.ndarray,
    out: np.ndarray,
) -> None:
    r"""Inner-loop wheel torques of SOFNN-SMC, eq. (13).

    .. math:: \tau = M \dot\omega_d + D_\omega \omega + \hat F(\omega|\hat\theta) + H s

    The baseline SMC is the same law with F̂ = 0 (method.md §4).

    Parameters
    ----------
    M : ndarray, shape (4, 4)
        Nominal inertia matrix of eq. (4) [kg·m²].
    D_omega : ndarray, shape (4,)
        Viscous friction coefficients [N·m·s/rad].
    omega_dot_d : ndarray, shape (4,)
        Desired wheel acceleration [rad/s²].
    omega : ndarray, shape (4,)
        Measured wheel speeds [rad/s].
    F_hat : ndarray, shape (4,)
        Estimated uncertainty [N·m].
    H : ndarray, shape (4,)
        Diagonal of the reaching gain H [N·m·s/rad].
    s : ndarray, shape (4,)
        Sliding variable [rad/s].
    out : ndarray, shape (4,)
        Receives the torques τ [N·m].

    Returns
    -------
    None
    """
    for i in range(4):
        inertial = (
            M[i, 0] * omega_dot_d[0] + M[i, 1] * omega_dot_d[1] + M[i, 2] * omega_dot_d[2] + M[i, 3] * omega_dot_d[3]
        )
        out[i] = inertial + D_omega[i] * omega[i] + F_hat[i] + H[i] * s[i]  # eq. (13)
