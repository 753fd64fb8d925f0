r"""The one-step Jacobian of the closed-loop step by term, and its spectrum: ρ, ρ_fast, ρ̄ and the dominant term.

The method is in :mod:`omr_core.margin`'s docstring (method.md §10-§11): the reduced state, the terms, the live
check's ρ̄ (:func:`envelope_numbers`). The eigenvalues come from :mod:`omr_core.eigen`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ._kernel import (
    LP_GAMMA_DT,
    LP_H1,
    LP_K1,
    LP_MT1,
    LP_SOFNN,
    SC_GYRO,
    SC_L,
    SC_MASS,
    SC_MU,
    SC_R,
    SC_READING,
    SC_SCALE,
    LaneArgs,
)
from .control import outer_loop, tracking_errors
from .dynamics import READING_A, READING_B, READING_C, READING_NONE, SINE_SLOPE, uncertainty_slope
from .eigen import _lu, _lu_solve, eigenvalues
from .fuzzy import membership
from .kinematics import body_velocity, wheel_speeds
from .preview import reference_point

TERMS = ("outer loop", "inner gain", "F slope", "F̂ slope", "adaptation", "plant change")
T_OUTER, T_INNER, T_F, T_FHAT, T_ADAPT, T_PLANT = range(6)
N_TERMS = 6

# Reduced state layout: pose, wheel speeds, previous ω_d, one α per wheel.
X_Q, X_OMEGA, X_PREV, X_ALPHA = 0, 3, 7, 11
N_X = 15

FAST = 0.1  # a mode is fast when |λ − 1| > FAST: further from 1 than a continuous-time rate of FAST/dt
POSE_KDT = 0.005  # [-] the live check takes the pose too from dt·max(k1, k2, k3) = 0.005 on (0.01 left 1.04e-3)
UNIT_TOL = 1e-9  # ρ within this of 1 counts as 1 (a neutral mode, e.g. k3 = 0), not as growing
SINE_GAIN = 2.0 / math.pi  # [-] sin(A)/A at A = π/2: eq. (29)'s slope as ρ̄ takes it (:func:`envelope_numbers`)


@njit(cache=True, nogil=True)
def _gyro_slope(omega, R, L, m, J_plus, out):
    """∂/∂ω of the gyroscopic term J⁺ᵀ C(v) v, v = J⁺ω (method.md §3 caveat), into ``out`` (4, 4)."""
    v = np.empty(3)
    body_velocity(omega, R, L, v)
    for j in range(4):
        dcx = -m * (J_plus[2, j] * v[1] + v[2] * J_plus[1, j])  # C v = (−m Vz Vy, m Vz Vx, 0)
        dcy = m * (J_plus[2, j] * v[0] + v[2] * J_plus[0, j])
        for i in range(4):
            out[i, j] = J_plus[0, i] * dcx + J_plus[1, i] * dcy


@njit(cache=True, nogil=True)
def network_slope(i, x, Mt1, rules):
    r"""The SOFNN of wheel i at x over the rules with μ > Mt1 (Alg. 1, step 4): F̂', Σζ², Σζζ'.

    With μ_k from eq. (10), g_k = −2(x − c_k)/σ_k² and ζ_k = μ_k/Σμ (eq. (11)),

    .. math:: \zeta_k' = \zeta_k (g_k - \textstyle\sum_l \zeta_l g_l), \qquad
              \hat F' = \textstyle\sum_k \theta_k \zeta_k'

    Parameters
    ----------
    i : int
        Wheel index 0..3.
    x : float
        Network input ω_i [rad/s].
    Mt1 : float
        Activation threshold [-].
    rules : RuleBase
        The lane's rule bases (its centres, widths, theta and n_rules are read).

    Returns
    -------
    slope : float
        ∂F̂_i/∂ω_i [N·m·s/rad].
    s2 : float
        Σζ_k² [-] (0 when no rule fires).
    zz : float
        Σζ_kζ'_k [s/rad].
    """
    centres, widths, theta, n = rules.centres, rules.widths, rules.theta, rules.n_rules[i]
    tot = 0.0
    tg = 0.0
    for k in range(n):
        mu = membership(x, centres[i, k], widths[i, k])
        if mu > Mt1:
            tot += mu
            tg += mu * (-2.0 * (x - centres[i, k]) / (widths[i, k] * widths[i, k]))
    if tot <= 0.0:
        return 0.0, 0.0, 0.0
    g_bar = tg / tot
    slope = 0.0
    s2 = 0.0
    zz = 0.0
    for k in range(n):
        mu = membership(x, centres[i, k], widths[i, k])
        if mu > Mt1:
            z = mu / tot
            dz = z * (-2.0 * (x - centres[i, k]) / (widths[i, k] * widths[i, k]) - g_bar)
            slope += theta[i, k] * dz
            s2 += z * z
            zz += z * dz
    return slope, s2, zz


@njit(cache=True, nogil=True)
def jacobian_terms(t, lane):
    """The increments ΔJ_t of the one-step Jacobian, J = I + Σ_t ΔJ_t, at the current state (module docstring).

    Parameters
    ----------
    t : float
        Time of the step about to run [s] (the reference is held there).
    lane : LaneArgs
        The lane as ``_kernel.advance_lane`` takes it (nothing is modified). Its ``scen`` and ``M_inv`` are the
        plant as it is now, after every disturbance (its M⁻¹, friction, F's reading and scale); ``M`` and
        ``D_omega`` are the controller's nominal model of eq. (13). Where the plant differs, the ``plant change``
        term holds the difference: the feed-forward M ω̇_d reaches ω through M_p⁻¹M instead of the identity, and
        the friction through dt·M_p⁻¹(Dω − Dω,p). (The step is affine in ω_d,k−1, so its Jacobian does not
        depend on ``omega_d_prev``.)

    Returns
    -------
    terms : ndarray, shape (6, 15, 15)
        ΔJ for outer loop, inner gain, F slope, F̂ slope, adaptation, plant change (``TERMS`` order).
    keep : ndarray, shape (15,), bool
        Which state entries exist (α_i only for SOFNN-SMC and a wheel with a firing rule).
    """
    dt, scen, M_inv, M_nom, D_nom, J_plus = lane.dt, lane.scen, lane.M_inv, lane.M, lane.D_omega, lane.J_plus
    lp, state = lane.lp, lane.state
    terms = np.zeros((N_TERMS, N_X, N_X))
    keep = np.ones(N_X, dtype=np.bool_)
    R, L = scen[SC_R], scen[SC_L]
    q = state[0:3]
    omega = state[3:7]
    ref = np.empty(6)
    E = np.empty(3)
    e = np.empty(3)
    v_c = np.empty(3)
    omega_d = np.empty(4)
    reference_point(t, lane.traj, lane.plan, ref)
    rot = tracking_errors(q, ref, E, e)  # eqs. (14)-(15)
    k = lp[LP_K1 : LP_K1 + 3]
    outer_loop(rot, ref, e, k, v_c)  # eq. (16)
    wheel_speeds(v_c, R, L, omega_d)  # eq. (1)
    c, s = rot
    v_rx, v_ry = c * ref[3] + s * ref[4], -s * ref[3] + c * ref[4]
    dvc = np.zeros((3, 3))  # ∂v_c/∂q of eq. (16) with (15)
    dvc[0, 0], dvc[0, 1], dvc[0, 2] = -k[0] * c, -k[0] * s, v_ry + k[0] * e[1]
    dvc[1, 0], dvc[1, 1], dvc[1, 2] = k[1] * s, -k[1] * c, -v_rx - k[1] * e[0]
    dvc[2, 2] = -k[2]
    dwd = np.zeros((4, 3))  # ∂ω_d/∂q = J ∂v_c/∂q, eq. (1) column by column
    col_in = np.empty(3)
    col_out = np.empty(4)
    for j in range(3):
        for r in range(3):
            col_in[r] = dvc[r, j]
        wheel_speeds(col_in, R, L, col_out)
        for r in range(4):  # element loops, not slice assignments: those compile numba's shape error (issue 18)
            dwd[r, j] = col_out[r]
    ds = np.zeros((4, N_X))  # ∂s/∂x, s = ω_d − ω
    for i in range(4):
        for j in range(3):
            ds[i, X_Q + j] = dwd[i, j]
        ds[i, X_OMEGA + i] = -1.0
    # outer loop: pose kinematics (§2), ω_d and ω̇_d through q, the previous ω_d
    v = np.empty(3)
    body_velocity(omega, R, L, v)
    to = terms[T_OUTER]
    to[0, 2] = dt * (-s * v[0] - c * v[1])
    to[1, 2] = dt * (c * v[0] - s * v[1])
    for j in range(4):
        to[0, X_OMEGA + j] = dt * (c * J_plus[0, j] - s * J_plus[1, j])
        to[1, X_OMEGA + j] = dt * (s * J_plus[0, j] + c * J_plus[1, j])
        to[2, X_OMEGA + j] = dt * J_plus[2, j]
    for i in range(4):
        for j in range(3):
            to[X_OMEGA + i, X_Q + j] = dwd[i, j]
            to[X_PREV + i, X_Q + j] = dwd[i, j]
        to[X_OMEGA + i, X_PREV + i] = -1.0
        to[X_PREV + i, X_PREV + i] = -1.0  # ω_d,k replaces ω_d,k−1: J_pp = 0
    # plant change: ω' = ω + M_p⁻¹M (ω_d − ω_d,k−1) + dt M_p⁻¹ (Dω − Dω,p) ω + ..., eqs. (4) and (13) with the plant's
    # M_p and Dω,p; zero while the plant is the controller's model
    tp = terms[T_PLANT]
    for r in range(4):
        for i in range(4):
            p_ri = -1.0 if r == i else 0.0
            for j in range(4):
                p_ri += M_inv[r, j] * M_nom[j, i]
            for col in range(3):
                tp[X_OMEGA + r, X_Q + col] += p_ri * dwd[i, col]
            tp[X_OMEGA + r, X_PREV + i] -= p_ri
            tp[X_OMEGA + r, X_OMEGA + i] += dt * M_inv[r, i] * (D_nom[i] - scen[SC_MU + i])
    # inner gain, F slope, F̂ slope: rows of ω through dt M⁻¹ (eq. (13) in eq. (4))
    H = lp[LP_H1 : LP_H1 + 4]
    dF = np.empty(4)
    uncertainty_slope(omega, t, int(scen[SC_READING]), scen[SC_SCALE], dF)
    dFm = np.zeros((4, 4))
    for i in range(4):
        dFm[i, i] = dF[i]
    if scen[SC_GYRO] != 0.0:
        dG = np.empty((4, 4))
        _gyro_slope(omega, R, L, scen[SC_MASS], J_plus, dG)
        for i in range(4):
            for j in range(4):
                dFm[i, j] += dG[i, j]
    sofnn = lp[LP_SOFNN] != 0.0
    dFhat = np.zeros(4)
    s2 = np.zeros(4)
    zz = np.zeros(4)
    if sofnn:
        for i in range(4):
            dFhat[i], s2[i], zz[i] = network_slope(i, omega[i], lp[LP_MT1], lane.rules)
    for r in range(4):
        for i in range(4):
            a = dt * M_inv[r, i]
            for col in range(N_X):
                terms[T_INNER, X_OMEGA + r, col] += a * H[i] * ds[i, col]
            for j in range(4):
                terms[T_F, X_OMEGA + r, X_OMEGA + j] -= a * dFm[i, j]
            terms[T_FHAT, X_OMEGA + r, X_OMEGA + i] += a * dFhat[i]
            if sofnn and s2[i] > 0.0:
                terms[T_ADAPT, X_OMEGA + r, X_ALPHA + i] = a  # ∂ω'/∂α_i: F̂_i enters τ
    # adaptation, eq. (12) seen through α_i = ζ_iᵀθ_i: α_i' = α_i + dt·γ·(Σζ² s_i)
    sd = np.empty(4)
    for i in range(4):
        sd[i] = omega_d[i] - omega[i]
    gdt = lp[LP_GAMMA_DT]
    for i in range(4):
        if not (sofnn and s2[i] > 0.0):
            keep[X_ALPHA + i] = False
            continue
        for col in range(N_X):
            terms[T_ADAPT, X_ALPHA + i, col] = gdt * s2[i] * ds[i, col]
        terms[T_ADAPT, X_ALPHA + i, X_OMEGA + i] += gdt * sd[i] * zz[i]
    return terms, keep


@dataclass(frozen=True)
class Margin:
    """The one-step margin at one state.

    Attributes
    ----------
    rho : float
        Spectral radius ρ of the one-step Jacobian (reduced state, module docstring) [-].
    rho_fast : float
        The largest |λ| among the fast modes, |λ − 1| > ``FAST`` (0 if none) [-]. Slow modes (the outer loop,
        λ ≈ 1 − dt·k; slow adaptation) sit just below 1 by nature; the fast ones are those the explicit-Euler
        step pushes out of the unit circle.
    eigenvalue : complex
        The critical eigenvalue λ*: the dominant one if ρ > 1, else the largest fast mode (else the dominant).
    term : str
        The term with the largest |c_t| for λ* (one of ``TERMS``).
    contributions : dict of str to complex
        c_t for every term: λ* = 1 + Σ_t c_t.
    """

    rho: float
    rho_fast: float
    eigenvalue: complex
    term: str
    contributions: dict[str, complex]

    @property
    def term_index(self) -> int:
        """Index of the critical term in ``TERMS``."""
        return TERMS.index(self.term)


@njit(cache=True, nogil=True)
def _restrict(terms, idx, n):
    """The increments ΔJ_t and J = I + Σ_t ΔJ_t restricted to the state entries ``idx[:n]`` (rows and columns)."""
    d = np.empty((terms.shape[0], n, n))
    J = np.eye(n)
    for t in range(terms.shape[0]):
        for a in range(n):
            for b in range(n):
                d[t, a, b] = terms[t, idx[a], idx[b]]
                J[a, b] += d[t, a, b]
    return d, J


@njit(cache=True, nogil=True)
def _reduced(terms, keep):
    """The increments and J = I + Σ_t ΔJ_t over the existing state entries (:func:`_restrict`)."""
    idx = np.nonzero(keep)[0]
    return _restrict(terms, idx, idx.size)


@njit(cache=True, nogil=True)
def _contributions(J, d, lam):
    """c_t = wᵀ ΔJ_t v / wᵀ v for the eigenvalue λ, with J v = λ v and Jᵀ w = λ w (λ = 1 + Σ_t c_t).

    v and w come from three steps of inverse iteration with a shift just off λ.
    """
    n = J.shape[0]
    B = J.astype(np.complex128)
    shift = lam + 1e-9 * max(1.0, abs(lam))
    for r in range(n):
        B[r, r] -= shift
    piv = _lu(B)
    v = np.empty(n, dtype=np.complex128)
    for k in range(n):  # a start with no symmetry (all-ones is orthogonal to the null mode d = (1, 1, −1, −1))
        v[k] = 1.0 + (0.6180339887 * (k + 1)) % 1.0
    w = v.copy()
    for _ in range(3):
        v = _lu_solve(B, piv, v, False)
        v /= np.sqrt(np.sum(np.abs(v) ** 2))
        w = _lu_solve(B, piv, w, True)
        w /= np.sqrt(np.sum(np.abs(w) ** 2))
    wv = np.sum(w * v)
    out = np.zeros(d.shape[0], dtype=np.complex128)
    for t in range(d.shape[0]):
        for a in range(n):
            acc = 0.0j
            for b in range(n):
                acc += d[t, a, b] * v[b]
            out[t] += w[a] * acc
        out[t] /= wv
    return out


@njit(cache=True, nogil=True)
def _critical(lam):
    """ρ, ρ_fast and the index of the critical eigenvalue (``Margin.eigenvalue``) among ``lam``."""
    j = 0
    jf = -1
    rho_fast = 0.0
    for i in range(lam.size):
        m = abs(lam[i])
        if m > abs(lam[j]):
            j = i
        if abs(lam[i] - 1.0) > FAST and m > rho_fast:
            rho_fast = m
            jf = i
    rho = abs(lam[j])
    return rho, rho_fast, (jf if rho <= 1.0 + UNIT_TOL and jf >= 0 else j)


@njit(cache=True, nogil=True)
def margin_numbers(terms, keep):
    """ρ, ρ_fast, λ* and the contributions c_t of λ*, all in compiled code (see :func:`spectral_margin`).

    Returns ``(rho, rho_fast, lam, c, ok)``; ``ok`` is False when J is not finite or the QR iteration failed.
    """
    d, J = _reduced(terms, keep)
    c = np.zeros(N_TERMS, dtype=np.complex128)
    if not np.isfinite(J).all():
        return math.inf, math.inf, complex(math.inf), c, False
    lam, ok = eigenvalues(J)
    if not ok:
        return math.nan, math.nan, complex(math.nan), c, False
    rho, rho_fast, j = _critical(lam)
    c = _contributions(J, d, lam[j])
    if abs(1.0 + np.sum(c) - lam[j]) > 1e-6 * max(1.0, abs(lam[j])):  # inverse iteration missed: use LAPACK
        return rho, rho_fast, lam[j], c, False
    return rho, rho_fast, lam[j], c, True


@njit(cache=True, nogil=True)
def _fast_block(terms, keep):
    """The increments and J = I + Σ_t ΔJ_t over the existing ω and α entries (the fast block; :func:`_restrict`)."""
    idx = np.empty(8, dtype=np.int64)
    n = 0
    for e in range(X_OMEGA, X_OMEGA + 4):
        idx[n] = e
        n += 1
    for e in range(X_ALPHA, X_ALPHA + 4):
        if keep[e]:
            idx[n] = e
            n += 1
    return _restrict(terms, idx, n)


@njit(cache=True, nogil=True)
def pose_counts(dt, lp):
    """Whether the live check takes the pose too: dt·max(k1, k2, k3) ≥ ``POSE_KDT`` (:func:`envelope_numbers`)."""
    return dt * max(lp[LP_K1], lp[LP_K1 + 1], lp[LP_K1 + 2]) >= POSE_KDT


@njit(cache=True, nogil=True)
def _radius(lam):
    """The largest |λ| and its index."""
    j = 0
    for i in range(lam.size):
        if abs(lam[i]) > abs(lam[j]):
            j = i
    return abs(lam[j]), j


@njit(cache=True, nogil=True)
def _overshoot_radius(lam):
    """The largest |λ| among the eigenvalues with Re λ < 0, the explicit-Euler overshoot modes, and its index.

    (0, 0) if there is none.
    """
    j = -1
    for i in range(lam.size):
        if lam[i].real < 0.0 and (j < 0 or abs(lam[i]) > abs(lam[j])):
            j = i
    return (abs(lam[j]), j) if j >= 0 else (0.0, 0)


@njit(cache=True, nogil=True)
def envelope_numbers(terms, keep, t, dt, M_inv, scen, omega, pose, corners):
    r"""The live check: ρ and ρ_fast of the Jacobian, the alarm's margin ρ̄ (:func:`alarm_at`) and the term of ρ̄.

    **F's sinusoids at a finite amplitude.** F_1 = 10 sin(ω_1 + 10t) and F_2 = 10 cos(ω_2 + 5t) of eq. (29) (times
    the scale; reading B drops the t, reading C keeps it) are bounded, and a growth that needs their slope stops
    within their half period in ω: an oscillation ω_i ± A (the explicit-Euler overshoot alternates its sign every
    step), or a drift by A, sees the secant (F(ω + A) − F(ω − A)) / 2A = sin(A)/A · ∂F/∂ω, not the tangent. ρ̄ takes
    their slopes at the gain g = ``SINE_GAIN`` = 2/π, that of A = π/2 rad/s, a quarter of their period. Why that A:
    F's extremes are π apart in ω, so π/2 is the smallest amplitude whose two ends can span F's whole range; past
    it the secant is at most 2·10·scale / 2A ≤ g·10·scale, i.e. F adds no more than its bound (φ̄ of eq. (27)), and a
    growth that persists there is the loop's own, not the ripple of one steep phase. ρ̄ > 1 thus says that a
    perturbation still grows once it is π/2 rad/s large. g follows from eq. (29)'s period alone; it was not fitted
    to the benchmark's runs, and it is the same for SMC and SOFNN-SMC because F is the plant's (taking F out of
    ρ̄ for SMC missed H = 99 on eq. (28), whose core grows 1 % per step, README "Stability margin"). ρ keeps the
    slopes at their value (it is the Jacobian's radius, tests/core/test_margin.py).

    **The phase.** The phases 10t and 5t (readings A and C) sweep the slopes of wheels 1 and 2 within a second
    while a check sees one phase. ρ̄ is the largest of the current phase with the slopes at g·dF_1, g·dF_2 (every
    mode counts; where ρ ≤ 1 the current phase's overshoot modes lie within the corners' and its other modes stay
    within 1, so ρ stands in, saving an eigenvalue problem), and the two corners where both slopes are +g·a and
    both −g·a,

    .. math:: J_c = J + dt\,M^{-1}\,\mathrm{diag}(dF_1 - c\,g\,a,\ dF_2 - c\,g\,a,\ 0,\ 0), \quad c = \pm 1,

    on the ω rows and columns (the F-slope increment of :func:`jacobian_terms` is −dt M⁻¹ ∂F/∂ω), with
    a = ``SINE_SLOPE`` × the uncertainty scale (a = 0 for reading B, whose phase is the state, and without
    uncertainty). Every wheel mode of the symmetric M⁻¹ weighs the four wheels alike, so the two mixed corners lie
    between these two to first order. The corners count only the eigenvalues with Re λ < 0, the explicit-Euler
    overshoot modes: a slope that makes the effective gain H + ∂F/∂ω negative gives a real λ > 1 only while its
    phase lasts, and the growth it drives moves ω and with it the phase, whereas the overshoot of a too large
    effective gain grows whatever the phase.

    The pose is included where it can matter, ``pose`` (:func:`pose_counts`: dt·max k ≥ ``POSE_KDT``; the outer
    loop's modes leave the unit circle once k·dt nears 1), else the block of ω and α (below that the pose couples
    to it at O(dt·k) < 1 %, tests/core/test_margin.py); the plant is the lane's as it is now (``scen`` and
    ``M_inv``, after every disturbance; the ``plant change`` term of :func:`jacobian_terms`).

    Parameters
    ----------
    terms, keep : ndarray
        From :func:`jacobian_terms` at the same state.
    t, dt : float
        Time of the step about to run and the time step [s].
    M_inv : ndarray, shape (4, 4)
        Inverse inertia matrix of eq. (4).
    scen : ndarray
        Scenario scalars (``_kernel.SC_*``).
    omega : ndarray, shape (4,)
        Wheel speeds [rad/s].
    pose : bool
        Take the whole reduced state (True) or the block of ω and α.
    corners : bool
        Add the envelope's corners (False: the current phase only, the check after a rule birth).

    Returns
    -------
    rho, rho_fast, rho_bar : float
    term : int
        Index in ``TERMS`` of the largest contribution c_t to the eigenvalue that sets ρ̄.
    ok : bool
        False if J is not finite or an eigenvalue iteration failed (the numbers are then ∞ or NaN).
    """
    d, J = _reduced(terms, keep) if pose else _fast_block(terms, keep)
    w0 = X_OMEGA if pose else 0  # where the ω entries sit in J
    if not np.isfinite(J).all():
        return math.inf, math.inf, math.inf, T_INNER, False
    reading = int(scen[SC_READING])
    dF = np.empty(4)
    uncertainty_slope(omega, t, reading, scen[SC_SCALE], dF)
    sine = reading != READING_NONE and scen[SC_SCALE] != 0.0  # F_1, F_2 are sinusoids (eq. (29))
    amp = SINE_SLOPE * abs(scen[SC_SCALE]) if corners and reading in (READING_A, READING_C) else 0.0
    lam, ok = eigenvalues(J)
    if not ok:
        return math.nan, math.nan, math.nan, T_INNER, False
    rho, j = _radius(lam)
    rho_fast = 0.0
    for i in range(lam.size):
        if abs(lam[i] - 1.0) > FAST and abs(lam[i]) > rho_fast:
            rho_fast = abs(lam[i])
    rho_bar, J_bar, d_bar, lam_bar = rho, J, d, lam[j]
    # the current phase with the sinusoids' slopes at SINE_GAIN; where ρ ≤ 1 its overshoot modes lie within the
    # corners' (slopes ±SINE_GAIN·a) and its other modes cannot reach the alarm: ρ stands in
    if sine and (reading == READING_B or rho > 1.0 + UNIT_TOL):
        Jg, dg = _with_sine_slopes(J, d, w0, dt, M_inv, dF, SINE_GAIN * dF[0], SINE_GAIN * dF[1])
        lam_g, ok_g = eigenvalues(Jg)
        if not ok_g:
            return rho, rho_fast, math.nan, T_INNER, False
        rho_bar, j_g = _radius(lam_g)
        J_bar, d_bar, lam_bar = Jg, dg, lam_g[j_g]
    if amp > 0.0:
        for c in (-1.0, 1.0):
            slope = c * SINE_GAIN * amp
            Jc, dc = _with_sine_slopes(J, d, w0, dt, M_inv, dF, slope, slope)
            lam_c, ok_c = eigenvalues(Jc)
            if not ok_c:
                return rho, rho_fast, math.nan, T_INNER, False
            r_c, j_c = _overshoot_radius(lam_c)
            if r_c > rho_bar:
                rho_bar, J_bar, d_bar, lam_bar = r_c, Jc, dc, lam_c[j_c]
    c = _contributions(J_bar, d_bar, lam_bar)
    return rho, rho_fast, rho_bar, int(np.argmax(np.abs(c))), True


@njit(cache=True, nogil=True)
def _with_sine_slopes(J, d, w0, dt, M_inv, dF, slope_1, slope_2):
    """J and the increments with ∂F_1/∂ω_1, ∂F_2/∂ω_2 set to ``slope_1``, ``slope_2`` instead of ``dF``'s.

    The F-slope increment of :func:`jacobian_terms` is −dt M⁻¹ ∂F/∂ω on the ω rows and columns (from ``w0``).
    """
    Jc = J.copy()
    dc = d.copy()
    for w in range(2):
        slope = slope_1 if w == 0 else slope_2
        for r in range(4):
            inc = dt * M_inv[r, w] * (dF[w] - slope)
            Jc[w0 + r, w0 + w] += inc
            dc[T_F, w0 + r, w0 + w] += inc
    return Jc, dc


def spectral_margin(terms: np.ndarray, keep: np.ndarray) -> Margin:
    """ρ, ρ_fast, the critical eigenvalue and each term's share of it, from :func:`jacobian_terms`.

    Parameters
    ----------
    terms : ndarray, shape (5, 15, 15)
        ΔJ_t in ``TERMS`` order.
    keep : ndarray, shape (15,), bool
        Which state entries exist.

    Returns
    -------
    Margin
        ρ = ∞ (term ``inner gain``) if the Jacobian is not finite.
    """
    rho, rho_fast, lam, c, ok = margin_numbers(terms, keep)
    if not ok and not math.isinf(rho):  # QR or inverse iteration failed: LAPACK instead (not seen on this map)
        d, J = _reduced(terms, keep)
        ev, V = np.linalg.eig(J)
        rho, rho_fast, j = _critical(ev.astype(np.complex128))
        lam = complex(ev[j])
        w = np.linalg.pinv(V)[j]  # the left eigenvector with w v = 1
        c = np.array([w @ d[t] @ V[:, j] for t in range(N_TERMS)])
        ok = True
    if not ok:
        return Margin(
            math.inf, math.inf, complex(math.inf), TERMS[T_INNER], {name: complex(math.nan) for name in TERMS}
        )
    contributions = {name: complex(c[t]) for t, name in enumerate(TERMS)}
    term = TERMS[int(np.argmax(np.abs(c)))]
    return Margin(float(rho), float(rho_fast), complex(lam), term, contributions)


def margin_check(t: float, lane: LaneArgs) -> tuple[float, float, float, int, bool]:
    """The engine's live check at the current state: ρ, ρ_fast and ρ̄ of the fast block, and the term of ρ̄.

    Arguments as :func:`jacobian_terms`. Returns ``(rho, rho_fast, rho_bar, term_index, ok)``
    (:func:`envelope_numbers`); when ``ok`` is False the engine uses :func:`margin_at`, which falls back to LAPACK.
    (Two compiled calls: fused into one, LLVM made it slower.)
    """
    terms, keep = jacobian_terms(t, lane)
    pose = pose_counts(lane.dt, lane.lp)
    return envelope_numbers(terms, keep, t, lane.dt, lane.M_inv, lane.scen, lane.state[3:7], pose, True)


def margin_at(t: float, lane: LaneArgs) -> Margin:
    """The margin of a lane at its current state (the arrays the engine holds; nothing is modified).

    Parameters
    ----------
    t : float
        Time of the step about to run [s].
    lane : LaneArgs
        The lane (``Simulation.lane_args``).

    Returns
    -------
    Margin
    """
    return spectral_margin(*jacobian_terms(t, lane))


def step_jacobian(t: float, lane: LaneArgs) -> np.ndarray:
    """The full reduced one-step Jacobian I + Σ_t ΔJ_t over the existing state entries (for tests and tools).

    Parameters
    ----------
    t : float
        As in :func:`jacobian_terms`.
    lane : LaneArgs
        The lane (``Simulation.lane_args``).

    Returns
    -------
    ndarray, shape (n, n)
    """
    terms, keep = jacobian_terms(t, lane)
    d = terms[:, keep][:, :, keep]
    return np.eye(d.shape[1]) + d.sum(axis=0)
