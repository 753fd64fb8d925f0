r"""Preview strategy: Bezier re-planning of a lagging start, eqs. (17)-(21).

When the robot is ahead of the reference's start (start lag, Fig. 5), the reference is re-planned as a
quadratic Bezier curve from the robot to an entry point on Pd, then follows Pd with a phase shift
(method.md §7; re-planning during a run, §7.5). Reference: P. Qin, T. Zhao, Y. Zhang, Entropy 25(2):248
(2023).

Symbols
-------
=============  ==============  =====  ========
code           paper           unit   shape
=============  ==============  =====  ========
P, u           P_i, u          m, 1   (n+1, d)
robot_xy       P_r             m      (2,)
t_map, d_map   t_map, d_map    s, m   scalar
D_e, t_ety     D_e, t_ety      m, s   scalar
p_vir, p_ety   P_vir, P_ety    m      (2,)
tf             t_f             s      scalar
plan           (plan array)    mixed  (10,)
=============  ==============  =====  ========
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from .trajectories import RDTH, RDX, RDY, RTH, RX, RY, TH0, period, reference, sample

# Index constants of the plan array (numba freezes them as constants).
PL_ACTIVE, PL_T0, PL_TF, PL_X0, PL_Y0, PL_XV, PL_YV, PL_XE, PL_YE, PL_SHIFT = range(10)
N_PLAN = 10

DT_SEARCH = 1e-3  # grid step of the mapping-point search and of the arc length [s]
_T_SEARCH_MIN = 1e-2  # smallest search window of an open curve [s]
_CHUNK = 65536  # grid points per vectorised chunk (bounds memory on long horizons)
_T_ARC_MAX = 1e5  # give up the arc-length search this far past t_map [s]
_CANDIDATES = 4  # local minima of the samples refined by mapping_point, the best first
_TIE = 1e-12  # relative tolerance on |Pd - P_r|² under which two samples tie
_GL = ((-math.sqrt(0.6), 5.0 / 9.0), (0.0, 8.0 / 9.0), (math.sqrt(0.6), 5.0 / 9.0))  # Gauss-Legendre


def bernstein(n: int, i: int, u):
    r"""Bernstein basis polynomial, eq. (18).

    .. math:: B_i^n(u) = \binom{n}{i} u^i (1 - u)^{n - i}

    Parameters
    ----------
    n, i : int
        Order n ≥ 0 and index 0 ≤ i ≤ n.
    u : float or ndarray
        Curve parameter in [0, 1] [1].

    Returns
    -------
    float or ndarray
        B_i^n(u), shaped like ``u``.
    """
    if not 0 <= i <= n:
        raise ValueError(f"need 0 <= i <= n, got i={i}, n={n}")
    u = np.asarray(u, dtype=np.float64)
    return math.comb(n, i) * u**i * (1.0 - u) ** (n - i)  # eq. (18)


def bezier_point(P: np.ndarray, u) -> np.ndarray:
    r"""Point of the n-th order Bezier curve, eq. (17).

    .. math:: P(u) = \sum_{i=0}^{n} P_i B_i^n(u)

    Parameters
    ----------
    P : ndarray, shape (n+1, d)
        Control points P_0..P_n [m].
    u : float or ndarray, shape (m,)
        Curve parameter in [0, 1] [1].

    Returns
    -------
    ndarray, shape (d,) or (m, d)
        Curve points [m].
    """
    P = np.asarray(P, dtype=np.float64)
    n = P.shape[0] - 1
    return np.tensordot(np.stack([bernstein(n, i, u) for i in range(n + 1)]), P, axes=(0, 0))  # eq. (17)


def bezier_velocity(P: np.ndarray, u, tf: float) -> np.ndarray:
    r"""Time derivative of the Bezier curve for u = t/tf, from eq. (17).

    .. math:: \dot P = \frac{n}{t_f} \sum_{i=0}^{n-1} (P_{i+1} - P_i) B_i^{n-1}(u)

    Parameters
    ----------
    P : ndarray, shape (n+1, d)
        Control points [m].
    u : float or ndarray, shape (m,)
        Curve parameter in [0, 1] [1].
    tf : float
        Duration of the curve [s], > 0.

    Returns
    -------
    ndarray, shape (d,) or (m, d)
        Velocity [m/s].
    """
    P = np.asarray(P, dtype=np.float64)
    n = P.shape[0] - 1
    if n == 0:
        return np.zeros(np.shape(u) + P.shape[1:])
    return (n / tf) * bezier_point(np.diff(P, axis=0), u)


@njit(cache=True, nogil=True, _nrt=False, forceinline=True)
def reference_point(t: float, traj: np.ndarray, plan: np.ndarray, out: np.ndarray) -> None:
    """Evaluate the lane's reference with its plan, eqs. (19)-(20).

    Inside an active plan's window [t0, t0 + tf) the quadratic Bezier, otherwise Pd(t + shift).

    Parameters
    ----------
    t : float
        Simulation time [s].
    traj : ndarray, shape (10,)
        Trajectory parameters (``trajectories.trajectory_params``).
    plan : ndarray, shape (10,)
        Plan array (``PL_*`` layout), from :meth:`Plan.to_array` or :func:`no_plan_array`.
    out : ndarray, shape (6,)
        Receives (x, y, theta) [m, m, rad] and their rates [m/s, m/s, rad/s].
    """
    t0 = plan[PL_T0]
    tf = plan[PL_TF]
    if plan[PL_ACTIVE] != 0.0 and t >= t0 and t < t0 + tf:
        u = (t - t0) / tf
        w0, w1, w2 = (1.0 - u) * (1.0 - u), 2.0 * (1.0 - u) * u, u * u
        out[RX] = w0 * plan[PL_X0] + w1 * plan[PL_XV] + w2 * plan[PL_XE]  # eq. (19)
        out[RY] = w0 * plan[PL_Y0] + w1 * plan[PL_YV] + w2 * plan[PL_YE]  # eq. (19)
        # eq. (20): -2(1/tf - t/tf²) x0 + (2/tf - 4t/tf²) x_vir + (2t/tf²) x_ety, with t/tf -> u
        g0, g1, g2 = (2.0 / tf) * (u - 1.0), (2.0 / tf) * (1.0 - 2.0 * u), (2.0 / tf) * u
        out[RDX] = g0 * plan[PL_X0] + g1 * plan[PL_XV] + g2 * plan[PL_XE]  # eq. (20)
        out[RDY] = g0 * plan[PL_Y0] + g1 * plan[PL_YV] + g2 * plan[PL_YE]  # eq. (20)
        out[RTH] = traj[TH0]  # θ_ref = θd
        out[RDTH] = 0.0
    else:
        reference(t + plan[PL_SHIFT], traj, out)  # Pd(t + shift)


def phase_at(t: float, plan: np.ndarray, base_shift: float) -> float:
    """Phase τ of the reference at time ``t``, where a re-plan searches from (method.md §7.5).

    Inside an active plan's Bezier window [t0, t0 + tf) the lane tracks no point of Pd: its phase is that of
    the reference the plan replaced, ``t + base_shift`` (the plan's own shift only holds after the curve).
    Elsewhere the reference is Pd(t + shift), eq. (19) and §7 step 4.

    Parameters
    ----------
    t : float
        Simulation time [s].
    plan : ndarray, shape (10,)
        The lane's plan array (``PL_*`` layout).
    base_shift : float
        Shift of the reference the active plan replaced, τ_now - t_now at its planning [s].

    Returns
    -------
    float
        τ [s].
    """
    t0, tf = plan[PL_T0], plan[PL_TF]
    inside = plan[PL_ACTIVE] != 0.0 and t0 <= t < t0 + tf
    return float(t + (base_shift if inside else plan[PL_SHIFT]))


def no_plan_array(shift: float = 0.0) -> np.ndarray:
    """Inactive plan array: the reference is Pd(t + shift) [s]."""
    plan = np.zeros(N_PLAN)
    plan[PL_SHIFT] = shift
    return plan


@dataclass(frozen=True)
class Plan:
    """One preview plan (method.md §7, §7.5).

    Attributes
    ----------
    t_start : float
        Simulation time the plan starts at, t_now [s].
    p0, p_vir, p_ety : tuple of float
        Control points: P0 (robot position at t_start), P_vir and P_ety [m].
    t_map, t_ety : float
        Trajectory times (phases) of the mapping and entry points [s].
    tf : float
        Duration of the Bezier segment [s].
    d_map, D_e : float
        Robot to mapping-point distance, and entry arc length [m].
    shift : float
        Phase offset after the plan, t_ety - t_start - tf [s].
    """

    t_start: float
    p0: tuple[float, float]
    p_vir: tuple[float, float]
    p_ety: tuple[float, float]
    t_map: float
    t_ety: float
    tf: float
    d_map: float
    D_e: float
    shift: float

    def to_array(self) -> np.ndarray:
        """Kernel plan array (``PL_*`` layout, active)."""
        return np.array([1.0, self.t_start, self.tf, *self.p0, *self.p_vir, *self.p_ety, self.shift])

    def to_dict(self) -> dict:
        """JSON-friendly dict (points as lists of 2 floats)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def _pd(traj: np.ndarray, t):
    """Pd and Ṗd at times t (float or array) as (x, y, dx, dy) arrays."""
    return sample(traj, np.atleast_1d(np.asarray(t, dtype=np.float64)))


def lag(robot_xy, p0, tangent0) -> float:
    r"""Start lag λ along the direction of travel, §7 step 1.

    .. math:: \lambda = (P_r - P_0) \cdot T_0, \qquad T_0 = \dot P_d / |\dot P_d|

    Parameters
    ----------
    robot_xy, p0 : sequence of 2 float
        Robot position P_r and reference point P0 [m].
    tangent0 : sequence of 2 float
        Tangent at P0 of any length, normalised here [m/s].

    Returns
    -------
    float
        λ [m]; 0 when the tangent is zero (no direction, no lag).
    """
    norm = math.hypot(tangent0[0], tangent0[1])
    if norm == 0.0:
        return 0.0
    return float((robot_xy[0] - p0[0]) * tangent0[0] + (robot_xy[1] - p0[1]) * tangent0[1]) / norm


def lag_at(traj: np.ndarray, robot_xy, phase: float) -> float:
    """Start lag λ of the robot against the reference point Pd(phase) and its tangent, §7 step 1 [m]."""
    x0, y0, dx0, dy0 = (float(c[0]) for c in _pd(traj, phase))
    return lag(robot_xy, (x0, y0), (dx0, dy0))


def _golden(f, a: float, b: float, iters: int = 60) -> float:
    """Minimiser of f on [a, b] by golden section; ties keep the left part (smallest t)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return c if fc <= fd else d


def mapping_point(traj: np.ndarray, robot_xy, phase_now: float, T_search: float) -> tuple[float, float]:
    """Closest trajectory point to the robot, §7 step 2.

    Dense sampling at ``DT_SEARCH`` over [phase_now, phase_now + T_search], then golden-section refinement around
    the best samples: the best one and every other local minimum of the samples (the window's ends included)
    within a factor 4 of its squared distance, at most ``_CANDIDATES`` of them. Two basins can sample almost
    alike (a closed path whose nearest point lies at the window's seam: the samples' best at one end, the true
    minimum just past the other), so the one with the smallest refined distance wins; ties, within a relative
    1e-12 of |Pd - P_r|², go to the smallest t.

    Parameters
    ----------
    traj : ndarray, shape (10,)
        Trajectory parameters.
    robot_xy : sequence of 2 float
        Robot position P_r [m].
    phase_now, T_search : float
        Start τ_now and length (> 0) of the search window [s].

    Returns
    -------
    t_map, d_map : float
        Mapping time [s] and distance |P_r - Pd(t_map)| [m].
    """
    n = max(math.ceil(T_search / DT_SEARCH), 1)
    h = float(T_search) / n

    def dist2(t):
        x, y, _, _ = _pd(traj, t)
        return (x - robot_xy[0]) ** 2 + (y - robot_xy[1]) ** 2

    best_d2, best = math.inf, -1  # the best sample; ties go to the smallest t
    minima: list[tuple[float, int]] = []  # (d2, index) of the samples' other local minima
    for k0 in range(0, n + 1, _CHUNK):
        k1 = min(k0 + _CHUNK, n + 1)  # this chunk's samples k0..k1-1, with one neighbour each side
        a, b = max(k0 - 1, 0), min(k1 + 1, n + 1)
        d2 = dist2(phase_now + h * np.arange(a, b))
        padded = np.concatenate([[np.inf] * (a == k0), d2, [np.inf] * (b == k1)])
        core = padded[1:-1]
        m = float(core.min())
        if best < 0 or m < best_d2 * (1.0 - _TIE):
            best_d2, best = m, k0 + int(np.argmax(core <= m * (1.0 + _TIE)))
        local = np.flatnonzero((core <= padded[:-2]) & (core <= padded[2:]))
        for i in local[np.argsort(core[local], kind="stable")][:_CANDIDATES]:
            minima.append((float(core[i]), k0 + int(i)))
    minima.sort()
    others = [(d2_k, k) for d2_k, k in minima if k != best and d2_k <= 4.0 * best_d2][: _CANDIDATES - 1]
    t_map, d2_map = math.inf, math.inf
    for d2_k, k in [(best_d2, best), *others]:
        lo, hi = phase_now + h * max(k - 2, 0), phase_now + h * min(k + 2, n)
        t_ref = _golden(lambda t: float(dist2(t)[0]), lo, hi)
        d2_ref = float(dist2(t_ref)[0])
        # keep the (earliest) sample unless the refinement is better by more than a tie
        t_k, d2 = (t_ref, d2_ref) if d2_ref < d2_k * (1.0 - _TIE) else (phase_now + h * k, d2_k)
        if d2 < d2_map * (1.0 - _TIE):  # another basin wins only by more than a tie: the best sample's first
            t_map, d2_map = t_k, d2
    return float(t_map), math.sqrt(d2_map)


def _arc(traj: np.ndarray, a, b) -> np.ndarray:
    """Arc length of Pd over [a, b] (elementwise) by 3-point Gauss-Legendre."""
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    return half * sum(w * np.hypot(*_pd(traj, mid + half * x)[2:]) for x, w in _GL)


def entry_point(traj: np.ndarray, t_map: float, D_e: float) -> float:
    """Entry time t_ety at arc length D_e along Pd past the mapping point, §7 step 3.

    The arc length is accumulated on a ``DT_SEARCH`` grid (3-point Gauss-Legendre per step rather than
    the trapezoid: exact to rounding at the same cost order), then Newton steps on s(t) - D_e, with
    ds/dt = |Ṗd|, inside the bracketing step.

    Parameters
    ----------
    traj : ndarray, shape (10,)
        Trajectory parameters.
    t_map : float
        Mapping time [s].
    D_e : float
        Entry distance along the curve [m], ≥ 0.

    Returns
    -------
    float
        t_ety [s].
    """
    if D_e <= 0.0:
        return float(t_map)
    s0, t0 = 0.0, float(t_map)
    while t0 - t_map < _T_ARC_MAX:
        t = t0 + DT_SEARCH * np.arange(_CHUNK + 1)
        cum = s0 + np.concatenate(([0.0], np.cumsum(_arc(traj, t[:-1], t[1:]))))
        if cum[-1] >= D_e:
            k = int(np.searchsorted(cum, D_e)) - 1  # cum[k] < D_e <= cum[k+1]
            lo, hi = float(t[k]), float(t[k + 1])
            t_e = lo + (hi - lo) * (D_e - cum[k]) / (cum[k + 1] - cum[k])
            for _ in range(4):
                speed = float(np.hypot(*_pd(traj, t_e)[2:])[0])
                F = float(cum[k] + _arc(traj, lo, t_e)[0] - D_e)
                t_e = min(max(t_e - F / speed, lo), hi) if speed > 0.0 else t_e
            return float(t_e)
        s0, t0 = float(cum[-1]), float(t[-1])
    raise ValueError(f"the trajectory does not reach arc length {D_e} m within {_T_ARC_MAX} s")


def virtual_point(p_ety, v_ety, tf: float) -> tuple[float, float]:
    r"""Virtual control point from velocity continuity at entry, eq. (21).

    .. math:: P_{vir} = P_{ety} - \dot P_d(t_{ety})\, t_f / 2

    Parameters
    ----------
    p_ety : sequence of 2 float
        Entry point [m].
    v_ety : sequence of 2 float
        Ṗd(t_ety) [m/s].
    tf : float
        Duration of the Bezier segment [s].

    Returns
    -------
    tuple of float
        P_vir [m].
    """
    return (float(p_ety[0] - v_ety[0] * tf / 2.0), float(p_ety[1] - v_ety[1] * tf / 2.0))  # eq. (21)


def plan_entry(
    t_now: float,
    phase_now: float,
    robot_xy,
    traj: np.ndarray,
    kappa: float,
    D_min: float,
    horizon: float,
    eps_lag: float = 0.0,
    tf_floor: float = 0.2,
) -> Plan | None:
    """Preview decision and plan: the four steps of method.md §7, with §7.5.

    Parameters
    ----------
    t_now : float
        Simulation time of planning [s].
    phase_now : float
        Current phase τ_now of the reference (τ_now = t_now when unshifted) [s].
    robot_xy : sequence of 2 float
        Robot position P_r [m].
    traj : ndarray, shape (10,)
        Trajectory parameters.
    kappa, D_min : float
        Entry gain κ [1] and smallest entry distance [m]: D_e = max(κ d_map, D_min).
    horizon : float
        Run horizon [s]; bounds the search window of an open curve.
    eps_lag : float
        Lag threshold ε_lag [m].
    tf_floor : float
        Smallest Bezier duration [s].

    Returns
    -------
    Plan or None
        None when there is no lag: follow Pd unshifted from phase_now (``no_plan_array(phase_now - t_now)``).
    """
    P_r = (float(robot_xy[0]), float(robot_xy[1]))
    x0, y0, dx0, dy0 = (float(c[0]) for c in _pd(traj, phase_now))
    if lag(P_r, (x0, y0), (dx0, dy0)) <= eps_lag or math.hypot(dx0, dy0) == 0.0:  # step 1
        return None
    T = period(traj)
    T_search = float(T) if T is not None else max(horizon - t_now, _T_SEARCH_MIN)
    t_map, d_map = mapping_point(traj, P_r, phase_now, T_search)  # step 2
    D_e = max(kappa * d_map, D_min)
    t_ety = entry_point(traj, t_map, D_e)  # step 3
    tf = float(max(t_ety - t_map, tf_floor))  # step 4
    xe, ye, dxe, dye = (float(c[0]) for c in _pd(traj, t_ety))
    p_vir = virtual_point((xe, ye), (dxe, dye), tf)  # eq. (21)
    return Plan(float(t_now), P_r, p_vir, (xe, ye), t_map, t_ety, tf, d_map, float(D_e), t_ety - t_now - tf)
