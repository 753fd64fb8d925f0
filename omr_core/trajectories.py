r"""Reference trajectories, eqs. (28), (30)-(32), and their families: one registry (:data:`FAMILIES`).

A family is its fields (the :class:`~omr_core.config.TrajectoryConfig` fields it reads, packed into the kernel
array ``traj`` at :data:`SLOTS`), its branch of :func:`reference` (the one implementation of Pd(t): the kernel,
the preview, the scene and the page's points all come from it) and its :func:`period` (what the page draws and
the preview searches). ``traj[FAM]`` says which family an array is.

**harmonic** (index 0), analytic position and velocity:

.. math::

    x_d(t) = c_x + v_x t + a_x \sin(w_x t + \varphi_x), \qquad
    y_d(t) = c_y + a_y \sin(w_y t + \varphi_y), \qquad \theta_d = \theta_0

**rounded_square** (index 1), not harmonic: a square of side L centred at (c_x, c_y) with corners rounded
to radius r (at most L/2), run anticlockwise at constant speed v from the start of its bottom edge, and a
heading that turns while it translates, θ_d(t) = θ_0 + a_θ sin(2π t / T), T = (4(L − 2r) + 2πr) / v the
period. Its velocity is continuous (tangent at every joint), its acceleration jumps at the joints (v²/r on the
arcs, 0 on the straights).

The paper's curves are members of the harmonic family (method.md §9):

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
traj       (params)     mixed   (15,)
ref        Pd, dPd/dt   m, m/s  (6,)
=========  ===========  ======  =====
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from numba import njit

# Index constants of the parameter array ``traj`` (numba freezes them as constants).
CX, VX, AX, WX, PHX, CY, AY, WY, PHY, TH0 = range(10)
FAM, SIDE, RADIUS, SPEED, TURN = range(10, 15)  # the family's index; the rounded square's own fields
N_TRAJ = 15
SLOTS = {  # TrajectoryConfig field → its slot in ``traj``
    "centre_x": CX,
    "speed_x": VX,
    "amp_x": AX,
    "freq_x": WX,
    "phase_x": PHX,
    "centre_y": CY,
    "amp_y": AY,
    "freq_y": WY,
    "phase_y": PHY,
    "heading": TH0,
    "side": SIDE,
    "corner_radius": RADIUS,
    "speed": SPEED,
    "turn": TURN,
}

# Index constants of the reference output ``ref``.
RX, RY, RTH, RDX, RDY, RDTH = range(6)


@dataclass(frozen=True)
class Family:
    """A trajectory family: its name, its index in ``traj[FAM]``, the fields it reads and its period.

    ``period`` maps a packed array to the period [s] of its closed curve, or None for an open one.
    """

    name: str
    index: int
    fields: tuple[str, ...]
    period: Callable[[np.ndarray], float | None]
    doc: str


def trajectory_params(family: str = "harmonic", **fields: float) -> np.ndarray:
    """Pack a family's parameters into a kernel array (every slot not given is 0).

    Parameters
    ----------
    family : str
        A key of :data:`FAMILIES`.
    **fields : float
        TrajectoryConfig fields by name (:data:`SLOTS`): for the harmonic family c_x, c_y [m] ``centre_*``,
        v_x [m/s] ``speed_x``, a_x, a_y [m] ``amp_*``, w_x, w_y [rad/s] ``freq_*``, phases [rad] ``phase_*``,
        θ_0 [rad] ``heading``; the rounded square's L [m] ``side``, r [m] ``corner_radius``, v [m/s] ``speed``,
        a_θ [rad] ``turn`` (and ``centre_*``, ``heading``).

    Returns
    -------
    ndarray, shape (N_TRAJ,)
        The parameter array ``traj``.
    """
    traj = np.zeros(N_TRAJ, dtype=np.float64)
    traj[FAM] = FAMILIES[family].index
    for name, value in fields.items():
        traj[SLOTS[name]] = value
    return traj


@njit(cache=True, nogil=True, _nrt=False)
def reference(t: float, traj: np.ndarray, out: np.ndarray) -> None:
    """Desired pose Pd(t) and its velocity, eqs. (28), (30)-(32).

    Parameters
    ----------
    t : float
        Trajectory time (phase) [s].
    traj : ndarray, shape (N_TRAJ,)
        Parameters from :func:`trajectory_params` (the family in ``traj[FAM]``).
    out : ndarray, shape (6,)
        Receives (x_d, y_d, theta_d) [m, m, rad] and their rates [m/s, m/s, rad/s].

    Returns
    -------
    None
    """
    if traj[FAM] == 1.0:
        _rounded_square(t, traj, out)
        return
    arg_x = traj[WX] * t + traj[PHX]
    arg_y = traj[WY] * t + traj[PHY]
    out[RX] = traj[CX] + traj[VX] * t + traj[AX] * math.sin(arg_x)
    out[RY] = traj[CY] + traj[AY] * math.sin(arg_y)
    out[RTH] = traj[TH0]
    out[RDX] = traj[VX] + traj[AX] * traj[WX] * math.cos(arg_x)
    out[RDY] = traj[AY] * traj[WY] * math.cos(arg_y)
    out[RDTH] = 0.0


@njit(cache=True, nogil=True, _nrt=False)
def _rounded_square(t: float, traj: np.ndarray, out: np.ndarray) -> None:
    """Pd(t) and its rates on the rounded square (module docstring): one quarter, rotated by k·90°.

    Each quarter is a straight of length L − 2r along +x at y = −L/2, then a quarter circle about
    (L/2 − r, −L/2 + r); quarter k is the first turned by k·90° about the centre.
    """
    side, v = traj[SIDE], traj[SPEED]
    r = min(traj[RADIUS], 0.5 * side)
    straight = side - 2.0 * r
    quarter = straight + 0.5 * math.pi * r
    period = 4.0 * quarter / v
    s = (v * t) % (4.0 * quarter)
    k = min(int(s // quarter), 3)
    u = s - k * quarter
    if u < straight:
        x, y, dx, dy = -0.5 * side + r + u, -0.5 * side, v, 0.0
    else:
        phi = (u - straight) / r
        x, y = 0.5 * side - r + r * math.sin(phi), -0.5 * side + r - r * math.cos(phi)
        dx, dy = v * math.cos(phi), v * math.sin(phi)
    for _ in range(k):  # turn by +90°: (x, y) → (−y, x)
        x, y, dx, dy = -y, x, -dy, dx
    arg = 2.0 * math.pi * t / period
    out[RX], out[RY] = traj[CX] + x, traj[CY] + y
    out[RTH] = traj[TH0] + traj[TURN] * math.sin(arg)
    out[RDX], out[RDY] = dx, dy
    out[RDTH] = traj[TURN] * (2.0 * math.pi / period) * math.cos(arg)


@njit(cache=True, nogil=True)
def sample(traj: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position and velocity of the reference at times ``t``: :func:`reference` at each one.

    Parameters
    ----------
    traj : ndarray, shape (N_TRAJ,)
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
    traj : ndarray, shape (N_TRAJ,)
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
    """Period of a closed reference, or None for an open one: its family's (:data:`FAMILIES`).

    Parameters
    ----------
    traj : ndarray, shape (N_TRAJ,)
        Parameters from :func:`trajectory_params`.

    Returns
    -------
    float or None
        The period [s], None when the curve does not close.
    """
    return next(f for f in FAMILIES.values() if f.index == traj[FAM]).period(traj)


def _harmonic_period(traj: np.ndarray) -> float | None:
    """The harmonic curve's period: it closes without drift and with commensurate frequencies.

    Commensurate: their ratio is a fraction with a denominator up to 100.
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


def _rounded_square_period(traj: np.ndarray) -> float | None:
    """The perimeter 4(L − 2r) + 2πr over the speed (None when it stands still)."""
    r = min(traj[RADIUS], 0.5 * traj[SIDE])
    return (4.0 * (traj[SIDE] - 2.0 * r) + 2.0 * math.pi * r) / traj[SPEED] if traj[SPEED] > 0.0 else None


_HARMONIC = ("centre_x", "speed_x", "amp_x", "freq_x", "phase_x", "centre_y", "amp_y", "freq_y", "phase_y", "heading")
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("harmonic", 0, _HARMONIC, _harmonic_period, "sines on x and y, a drift along x, a fixed heading"),
        Family(
            "rounded_square",
            1,
            ("centre_x", "centre_y", "side", "corner_radius", "speed", "heading", "turn"),
            _rounded_square_period,
            "a square with rounded corners at constant speed, the heading turning while it translates",
        ),
    )
}
