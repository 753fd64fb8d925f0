"""Mecanum kinematics, eqs. (1)-(2), and pose integration.

Wheels are numbered 1 = front-left, 2 = front-right, 3 = rear-right, 4 = rear-left (code index 0..3);
``lx`` and ``ly`` are half distances and ``L = lx + ly`` (method.md §1-§2).

Symbols
-------
=========  =======================  ==========  ======
code       paper                    unit        shape
=========  =======================  ==========  ======
J          (1/R)·Ā, eq. (1)         1/m, 1      (4, 3)
J_plus     J⁺ = (JᵀJ)⁻¹Jᵀ, eq. (2)  m, m/L     (3, 4)
v          (Vx, Vy, Vz)             m/s, rad/s  (3,)
omega      ω = (ω1..ω4)             rad/s       (4,)
q          (X, Y, θ)                m, m, rad   (3,)
=========  =======================  ==========  ======
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Sign pattern of eq. (1): rows are wheels FL, FR, RR, RL; columns multiply Vx, Vy, L·Vz.
_SIGNS = np.array([[1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]])


def jacobian(R: float, lx: float, ly: float) -> np.ndarray:
    r"""Inverse kinematic matrix J of eq. (1), ω = J v.

    .. math:: \omega_i = (V_x \mp V_y \mp L V_z) / R

    Parameters
    ----------
    R : float
        Wheel radius [m].
    lx, ly : float
        Half track width and half wheelbase [m].

    Returns
    -------
    ndarray, shape (4, 3)
        J [1/m for the first two columns, 1 for the third].
    """
    L = lx + ly
    return _SIGNS * np.array([1.0, 1.0, L]) / R


def jacobian_pinv(R: float, lx: float, ly: float) -> np.ndarray:
    r"""Forward kinematic matrix J⁺ of eq. (2), v = J⁺ ω.

    .. math:: V_x = \tfrac{R}{4}\textstyle\sum_i \omega_i,\quad
              V_y = \tfrac{R}{4}(-\omega_1+\omega_2-\omega_3+\omega_4),\quad
              V_z = \tfrac{R}{4L}(-\omega_1+\omega_2+\omega_3-\omega_4)

    Parameters
    ----------
    R : float
        Wheel radius [m].
    lx, ly : float
        Half track width and half wheelbase [m].

    Returns
    -------
    ndarray, shape (3, 4)
        J⁺ = (JᵀJ)⁻¹Jᵀ, written in closed form.
    """
    L = lx + ly
    return _SIGNS.T * (R / 4.0) / np.array([[1.0], [1.0], [L]])


@njit(cache=True, nogil=True, _nrt=False)
def wheel_speeds(v: np.ndarray, R: float, L: float, out: np.ndarray) -> None:
    """Wheel speeds from body velocity, eq. (1).

    Parameters
    ----------
    v : ndarray, shape (3,)
        Body velocity (Vx, Vy, Vz) [m/s, m/s, rad/s].
    R : float
        Wheel radius [m].
    L : float
        lx + ly [m].
    out : ndarray, shape (4,)
        Receives ω [rad/s].

    Returns
    -------
    None
    """
    a, b, c = v[0] / R, v[1] / R, L * v[2] / R
    out[0] = a - b - c  # eq. (1), FL
    out[1] = a + b + c  # FR
    out[2] = a - b + c  # RR
    out[3] = a + b - c  # RL


@njit(cache=True, nogil=True, _nrt=False)
def body_velocity(omega: np.ndarray, R: float, L: float, out: np.ndarray) -> None:
    """Body velocity from wheel speeds, eq. (2).

    Parameters
    ----------
    omega : ndarray, shape (4,)
        Wheel speeds [rad/s].
    R : float
        Wheel radius [m].
    L : float
        lx + ly [m].
    out : ndarray, shape (3,)
        Receives (Vx, Vy, Vz) [m/s, m/s, rad/s].

    Returns
    -------
    None
    """
    w1, w2, w3, w4 = omega[0], omega[1], omega[2], omega[3]
    out[0] = 0.25 * R * (w1 + w2 + w3 + w4)  # eq. (2)
    out[1] = 0.25 * R * (-w1 + w2 - w3 + w4)
    out[2] = 0.25 * R / L * (-w1 + w2 + w3 - w4)


@njit(cache=True, nogil=True, _nrt=False)
def pose_step(q: np.ndarray, v: np.ndarray, rot: tuple[float, float], dt: float) -> None:
    r"""Advance the pose one explicit-Euler step in place (method.md §2, §11 step 7).

    .. math:: \dot X = \cos\theta V_x - \sin\theta V_y,\quad
              \dot Y = \sin\theta V_x + \cos\theta V_y,\quad \dot\theta = V_z

    Parameters
    ----------
    q : ndarray, shape (3,)
        Pose (X, Y, θ) [m, m, rad], updated in place.
    v : ndarray, shape (3,)
        Body velocity at the start of the step [m/s, m/s, rad/s].
    rot : tuple of float
        (cos θ, sin θ) at the start of the step, as ``control.tracking_errors`` returns it for this pose (the
        step loop's one sine and cosine of θ).
    dt : float
        Time step [s].

    Returns
    -------
    None
    """
    c, s = rot
    q[0] += dt * (c * v[0] - s * v[1])
    q[1] += dt * (s * v[0] + c * v[1])
    q[2] += dt * v[2]
