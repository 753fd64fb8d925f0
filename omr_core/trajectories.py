r"""Reference trajectories, eqs. (28), (30)-(32), and their families.

Every reference is one harmonic family with analytic position and velocity:

.. math::

    x_d(t) = c_x + v_x t + a_x \sin(w_x t + \varphi_x), \qquad
    y_d(t) = c_y + a_y \sin(w_y t + \varphi_y), \qquad \theta_d = \theta_0

The paper's curves are members of it (method.md §9):

=========  =========================================================
eq. (28)   a_x = 0.1, w_x = 0.5, a_y = 0.2, w_y = 1 (figure-eight)
eq. (30)   a_x = 1, w_x = 0.5, a_y = 2, w_y = 1 (larger figure-eight)
eq. (31)   v_x = 1, a_y = 0.25, w_y = 1, c_y = 2 (line with sine)
eq. (32)   a_x = a_y = 0.3, w = 1, phi_y = pi/2, c = (-0.2, -0.1) (circle)
=========  =========================================================

Symbols
-------
=========  ===========  ======  =====
code       paper        unit    shape
=========  ===========  ======  =====
traj       (params)     mixed   (10,)
ref        Pd, dPd/dt   m, m/s  (6,)
=========  ===========  ======  =====
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from numba import njit

# Index constants of the parameter array ``traj`` (numba freezes them as constants).
CX, VX, AX, WX, PHX, CY, AY, WY, PHY, TH0 = range(10)
N_TRAJ = 10

# Index constants of the reference output ``ref``.
RX, RY, RTH, RDX, RDY, RDTH = range(6)


def trajectory_params(
    centre_x: float = 0.0,
    speed_x: float = 0.0,
    amp_x: float = 0.0,
    freq_x: float = 0.0,
    phase_x: float = 0.0,
    centre_y: float = 0.0,
    amp_y: float = 0.0,
    freq_y: float = 0.0,
    phase_y: float = 0.0,
    heading: float = 0.0,
) -> np.ndarray:
    """Pack the harmonic family's parameters into a kernel array.

    Parameters
    ----------
    centre_x, centre_y : float
        Offsets c_x, c_y [m].
    speed_x : float
        Constant drift v_x along X [m/s].
    amp_x, amp_y : float
        Amplitudes a_x, a_y [m].
    freq_x, freq_y : float
        Angular frequencies w_x, w_y [rad/s].
    phase_x, phase_y : float
        Phases [rad].
    heading : float
        Constant desired heading theta_d [rad].

    Returns
    -------
    ndarray, shape (10,)
        The parameter array ``traj``.
    """
    return np.array(
        [centre_x, speed_x, amp_x, freq_x, phase_x, centre_y, amp_y, freq_y, phase_y, heading],
        dtype=np.float64,
    )


@njit(cache=True, nogil=True)
def reference(t: float, traj: np.ndarray, out: np.ndarray) -> None:
    """Desired pose Pd(t) and its velocity, eqs. (28), (30)-(32).

    Parameters
    ----------
    t : float
        Trajectory time (phase) [s].
    traj : ndarray, shape (10,)
        Parameters from :func:`trajectory_params`.
    out : ndarray, shape (6,)
        Receives (x_d, y_d, theta_d) [m, m, rad] and their rates [m/s, m/s, rad/s].

    Returns
    -------
    None
    """
    arg_x = traj[WX] * t + traj[PHX]
    arg_y = traj[WY] * t + traj[PHY]
    out[RX] = traj[CX] + traj[VX] * t + traj[AX] * math.sin(arg_x)
    out[RY] = traj[CY] + traj[AY] * math.sin(arg_y)
    out[RTH] = traj[TH0]
    out[RDX] = traj[VX] + traj[AX] * traj[WX] * math.cos(arg_x)
    out[RDY] = traj[AY] * traj[WY] * math.cos(arg_y)
    out[RDTH] = 0.0


@njit(cache=True, nogil=True)
def sample(traj: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position and velocity of the reference at times ``t``: :func:`reference` at each one.

    Parameters
    ----------
    traj : ndarray, shape (10,)
        Parameters from :func:`trajectory_params`.
    t : ndarray of float64, shape (n,)
        Times [s].

    Returns
    -------
    x, y, dx, dy : ndarray, shape (n,)
        Position [m] and velocity [m/s].
    """
    n = t.shape[0]
    x, y, dx, dy = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    out = np.empty(6)
    for k in range(n):
        reference(t[k], traj, out)
        x[k], y[k], dx[k], dy[k] = out[RX], out[RY], out[RDX], out[RDY]
    return x, y, dx, dy


def path_span(traj: np.ndarray, horizon: float, cap: float = 60.0) -> float:
    """Time span over which the reference path is drawn: one period of a closed curve, else the horizon ≤ ``cap``.

    Parameters
    ----------
    traj : ndarray, shape (10,)
        Parameters from :func:`trajectory_params`.
    horizon : float
        The run's horizon [s].
    cap : float
        Longest span of an open curve [s].

    Returns
    -------
    float
        The span [s], starting at t = 0.
    """
    return period(traj) or min(float(horizon), cap)


def period(traj: np.ndarray) -> float | None:
    """Period of a closed reference, or None for an open one.

    The curve is closed when it has no drift and the two frequencies are commensurate
    (ratio a fraction with a denominator up to 100).

    Parameters
    ----------
    traj : ndarray, shape (10,)
        Parameters from :func:`trajectory_params`.

    Returns
    -------
    float or None
        The period [s], None when the curve does not close.
    """
    if traj[VX] != 0.0:
        return None
    freqs = [abs(traj[i]) for i, amp in ((WX, AX), (WY, AY)) if traj[amp] != 0.0 and traj[i] != 0.0]
    if not freqs:
        return None
    if len(freqs) == 1:
        return 2.0 * math.pi / freqs[0]
    ratio = Fraction(freqs[0] / freqs[1]).limit_denominator(100)
    if abs(float(ratio) - freqs[0] / freqs[1]) > 1e-9 * freqs[0] / freqs[1]:
        return None
    # w0 / w1 = p / q, so w0 = p g and w1 = q g with g = w0 / p: the period is 2π / g.
    return 2.0 * math.pi * ratio.numerator / freqs[0]
