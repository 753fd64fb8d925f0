r"""The one-step stability margin of method.md §10: the spectral radius ρ of the closed-loop step's Jacobian.

The closed-loop step of method.md §11 is a map x_{k+1} = Φ(x_k; t_k). Its state is

- the pose q = (X, Y, θ) and the wheel speeds ω (eqs. (1)-(4), (14)-(16));
- the previous step's ω_d, which enters the backward difference ω̇_d = (ω_d − ω_d,k−1)/dt of the feed-forward
  M ω̇_d in eq. (13) (method.md §4): without it the map is not a function of its state;
- for SOFNN-SMC, the consequents θ of the rules accessed at the current ω (eq. (12)).

The reference is held at t_k and the rule structure is frozen (a rule grown by Alg. 1, step 3 is an event, not
a slope). Linearised, the step reads

.. math::

    \omega_{k+1} = \omega_k + (\omega_{d,k} - \omega_{d,k-1})
                   - dt\,M^{-1}\big(H s_k + F(\omega_k, t_k) - \hat F(\omega_k|\theta_k)\big),

so the inner loop's effective gain is H_eff = H + ∂F/∂ω − ∂F̂/∂ω (method.md §10), and the adaptation
θ_{k+1} = θ_k + dt·γ·s_k·ζ(ω_k) couples through the same ζ. The Jacobian is written as the identity plus one
increment per term, J = I + Σ_t ΔJ_t, with the terms

- ``outer loop``: pose kinematics (§2), the P loop and feed-forward (16) through ω_d and ω̇_d;
- ``inner gain``: −dt M⁻¹ H ∂s/∂x (eq. (13));
- ``F slope``: −dt M⁻¹ ∂F/∂ω (eq. (29), ``dynamics.uncertainty_slope``, plus the optional gyroscopic term);
- ``F̂ slope``: +dt M⁻¹ ∂F̂/∂ω = dt M⁻¹ θᵀζ'(ω) (eq. (11));
- ``adaptation``: the coupling of θ into ω and of s into θ (eq. (12)).
- ``plant change``: where a disturbance has moved the plant's M and Dω away from the controller's nominal ones,
  M_p⁻¹M − I on the feed-forward entries and dt·M_p⁻¹(Dω − Dω,p) on ω (eqs. (4) and (13)); zero otherwise.

θ directions orthogonal to ζ(ω_k) leave F̂(ω_k) unchanged and are left unchanged by the step (eq. (12) only
moves θ along ζ): they form an invariant subspace with eigenvalue exactly 1 (parameter drift, not growth). The
margin is taken on the quotient by that subspace, whose coordinate per wheel is α_i = ζ_iᵀθ_i = F̂_i. The state
of the reduced map is therefore (q, ω, ω_d,k−1, α): 11 entries for SMC, up to 15 for SOFNN-SMC.

ρ < 1: locally contracting; ρ > 1: a perturbation grows. The dominant term is the one whose increment moves
the dominant eigenvalue λ furthest: with right and left eigenvectors v, w of λ, λ = 1 + Σ_t c_t exactly,
c_t = wᴴ ΔJ_t v / wᴴ v, and the term with the largest |c_t| is named.

The engine's live check (compiled in :func:`advance_checked` between kernel segments; :func:`margin_check`
from Python) takes the eigenvalues of the whole reduced state, the pose included, wherever dt·max k ≥
``POSE_KDT`` = 0.005: taken alone the outer loop's modes are 1 − dt·k, but coupled to the inner loop through ω_d
they leave the unit circle once k·dt nears 1 (k = 500 at dt = 2e-3 gives ρ ≈ 1.4). Below that the pose couples
to the ω and α block at O(dt·k) and the check takes that block alone (half the cost; tests/core/test_margin.py
checks on generated states that the full ρ then exceeds the block's by < 1e-3). A check also runs right after every
step that grew a rule (:func:`advance_checked`), where the network changes. The
plant is the lane's as it is now: after a disturbance its M⁻¹ and friction are the plant's and the difference from
the controller's model is the ``plant change`` term. The check returns ρ and the warning's margin ρ̄
(:func:`envelope_numbers`): ρ with the uncertainty's bounded sinusoids at a finite amplitude (their slopes times
``SINE_GAIN`` = 2/π, the secant a perturbation of π/2 rad/s sees) and over their phase, because their slopes
(``dynamics.uncertainty_slope``) sweep their range within a second while a check sees one phase. The page warns
(level ``unstable``, :func:`alarm_at`) when ln ρ̄ exceeds :func:`step_limit` per step (3 % growth per step, or
300 s⁻¹ below dt = 1e-4) at two regular checks in a row, or far exceeds it (benchmarks/stability_skill.py
measures how well that predicts).

References
----------
.. [1] P. Qin, T. Zhao, Y. Zhang, Entropy 25(2):248 (2023), eqs. (1)-(4), (11)-(16), (29); method.md §10-§11.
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
    N_COL,
    SC_GYRO,
    SC_L,
    SC_MASS,
    SC_MU,
    SC_R,
    SC_READING,
    SC_SCALE,
    ST_BORN,
    ST_DIVERGED,
    advance_lane,
)
from .control import outer_loop, tracking_errors
from .dynamics import READING_A, READING_B, READING_C, READING_NONE, SINE_SLOPE, uncertainty_slope
from .fuzzy import membership
from .kinematics import body_velocity, wheel_speeds
from .preview import reference_point

TERMS = ("outer loop", "inner gain", "F slope", "F̂ slope", "adaptation", "plant change")
T_OUTER, T_INNER, T_F, T_FHAT, T_ADAPT, T_PLANT = range(6)
N_TERMS = 6

# Reduced state layout: pose, wheel speeds, previous ω_d, one α per wheel.
X_Q, X_OMEGA, X_PREV, X_ALPHA = 0, 3, 7, 11
N_X = 15

RATE_LIMIT = 300.0  # [1/s] the alarm at fine dt: ρ̄ grows a perturbation e-fold in less than 1/RATE_LIMIT
STEP_LIMIT = 0.03  # [-] the alarm at coarse dt: ln ρ̄ > 0.03 per step (3 % growth per step; stability_skill.py)
FAST = 0.1  # a mode is fast when |λ − 1| > FAST: further from 1 than a continuous-time rate of FAST/dt
# :func:`jacobian_terms`'s arguments after (t, dt), as the engine passes them (``Simulation.margin_args``): where
# the plant's scalars, its M⁻¹ and the lane's state sit in that tuple
MA_SCEN, MA_MINV, MA_LP, MA_STATE, MA_RULES = 2, 3, 7, 8, 9  # MA_RULES: centres, widths, theta, n_rules
POSE_KDT = 0.005  # [-] the live check takes the pose too from dt·max(k1, k2, k3) = 0.005 on (0.01 left 1.04e-3)
BAR_IMMEDIATE = 3.0  # [-] ρ or ρ̄ alarms at once when its ln exceeds this many times the per-step limit
LOOK_AHEAD = 0.02  # [s] how far the check at a rule birth runs a copy of the lane (:func:`escape_ahead`)
UNIT_TOL = 1e-9  # ρ within this of 1 counts as 1 (a neutral mode, e.g. k3 = 0), not as growing
SINE_GAIN = 2.0 / math.pi  # [-] sin(A)/A at A = π/2: eq. (29)'s slope as ρ̄ takes it (:func:`envelope_numbers`)

ADVICE = {
    "outer loop": "the outer P gains k1-k3 are too high for dt: lower k1-k3 or dt",
    "inner gain": "H is too high for dt (dt·h/Iw near 2): lower H or dt",
    "F slope": "the uncertainty's slope ∂F/∂ω adds to H: lower the uncertainty scale, H or dt",
    "F̂ slope": "learned network too steep: lower γ = 1/Γr, i.e. raise Γr",
    "adaptation": "the coupled (s, θ) loop is too fast (dt·γ/h): raise Γr or lower dt",
    "plant change": (
        "a disturbance moved the plant (mass, friction) away from the controller's model: lower H or dt, "
        "or undo the change"
    ),
}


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
def network_slope(i, x, Mt1, centres, widths, theta, n_rules):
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
    centres, widths, theta : ndarray, shape (4, cap)
        Rule base (internals.md §1.1).
    n_rules : ndarray, shape (4,)
        Rule counts.

    Returns
    -------
    slope : float
        ∂F̂_i/∂ω_i [N·m·s/rad].
    s2 : float
        Σζ_k² [-] (0 when no rule fires).
    zz : float
        Σζ_kζ'_k [s/rad].
    """
    tot = 0.0
    tg = 0.0
    for k in range(n_rules[i]):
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
    for k in range(n_rules[i]):
        mu = membership(x, centres[i, k], widths[i, k])
        if mu > Mt1:
            z = mu / tot
            dz = z * (-2.0 * (x - centres[i, k]) / (widths[i, k] * widths[i, k]) - g_bar)
            slope += theta[i, k] * dz
            s2 += z * z
            zz += z * dz
    return slope, s2, zz


@njit(cache=True, nogil=True)
def jacobian_terms(t, dt, traj, plan, scen, M_inv, M_nom, D_nom, J_plus, lp, state, centres, widths, theta, n_rules):
    """The increments ΔJ_t of the one-step Jacobian, J = I + Σ_t ΔJ_t, at the current state (module docstring).

    Parameters
    ----------
    t : float
        Time of the step about to run [s] (the reference is held there).
    dt : float
        Time step [s].
    traj, plan, scen, M_inv, J_plus, lp : ndarray
        As passed to ``_kernel.advance_lane``: ``scen`` and ``M_inv`` are the lane's plant as it is now, after every
        disturbance (its M⁻¹, friction, F's reading and scale).
    M_nom, D_nom : ndarray, shapes (4, 4) and (4,)
        The controller's nominal M and Dω of eq. (13) (``advance_lane``'s ``M`` and ``D_omega``). Where the plant
        differs, the ``plant change`` term holds the difference: the feed-forward M ω̇_d reaches ω through
        M_p⁻¹M instead of the identity, and the friction through dt·M_p⁻¹(Dω − Dω,p).
    state : ndarray, shape (7,)
        Pose and wheel speeds. (The step is affine in ω_d,k−1, so its Jacobian does not depend on its value.)
    centres, widths, theta, n_rules : ndarray
        The lane's rule base.

    Returns
    -------
    terms : ndarray, shape (6, 15, 15)
        ΔJ for outer loop, inner gain, F slope, F̂ slope, adaptation, plant change (``TERMS`` order).
    keep : ndarray, shape (15,), bool
        Which state entries exist (α_i only for SOFNN-SMC and a wheel with a firing rule).
    """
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
    reference_point(t, traj, plan, ref)
    tracking_errors(q, ref, E, e)  # eqs. (14)-(15)
    k = lp[LP_K1 : LP_K1 + 3]
    outer_loop(q, ref, e, k, v_c)  # eq. (16)
    wheel_speeds(v_c, R, L, omega_d)  # eq. (1)
    c, s = math.cos(q[2]), math.sin(q[2])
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
            dFhat[i], s2[i], zz[i] = network_slope(i, omega[i], lp[LP_MT1], centres, widths, theta, n_rules)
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


def growth_rate(rho_bar: float, dt: float) -> float:
    """The continuous-time growth rate ln ρ̄ / dt of a perturbation under the step [1/s] (∞ if not finite)."""
    return math.log(rho_bar) / dt if rho_bar > 0.0 and math.isfinite(rho_bar) else math.inf


def step_limit(dt: float) -> float:
    """The alarm's limit on ln ρ̄ per step for a time step dt: min(``STEP_LIMIT``, ``RATE_LIMIT`` · dt).

    A fixed rate would let a coarse step grow a lot per step before it fires (300/s at dt = 2.5e-3 is ρ̄ > 2.1);
    per step, the limit is ``STEP_LIMIT`` (3 % growth) from dt = 1e-4 on, and the rate ``RATE_LIMIT`` below it.
    """
    return min(STEP_LIMIT, RATE_LIMIT * dt)


def alarm_rho(dt: float) -> float:
    """The ρ̄ at which the alarm fires for a time step dt: exp(:func:`step_limit`)."""
    return math.exp(step_limit(dt))


def _log(rho: float) -> float:
    """The natural log of ρ, ∞ for a ρ that is not a positive finite number."""
    return math.log(rho) if rho > 0.0 and math.isfinite(rho) else math.inf


def alarm_at(rho_bar: float, before: bool, dt: float) -> bool:
    """The page's alarm at one check, from ρ̄ (:func:`envelope_numbers`) and the previous regular check.

    ln ρ̄ far over :func:`step_limit` (more than ``BAR_IMMEDIATE`` times), or ρ̄ not finite (a rule birth's
    look-ahead that escaped, or a state that is no longer finite), alarms at once. A little over it, ρ̄ is one
    phase of F's sweep, and a phase that grows mildly usually passes: it alarms when the previous regular check
    (``before``: ρ̄ over the limit there, :func:`over`) was over the limit too, i.e. when it has held for a check
    period. A birth check's state does not count as "before" (births come milliseconds apart).
    """
    return _alarm(_log(rho_bar), before, step_limit(dt))


def _alarm(log_bar: float, before: bool, limit: float) -> bool:
    """:func:`alarm_at` from ln ρ̄ (∞ if not finite) and the per-step limit."""
    return log_bar > BAR_IMMEDIATE * limit or (log_bar > limit and before)


def over(rho_bar: float, dt: float) -> bool:
    """Whether ρ̄ is over :func:`step_limit`: what a regular check passes on to the next (:func:`alarm_at`)."""
    return _log(rho_bar) > step_limit(dt)


def alarms(rho_bar: np.ndarray, dt: float, regular: np.ndarray | None = None) -> np.ndarray:
    """:func:`alarm_at` at every check of a series (booleans); ``regular`` marks the regular checks (default all)."""
    out = np.zeros(rho_bar.size, dtype=bool)
    before = False
    for i in range(rho_bar.size):
        out[i] = alarm_at(float(rho_bar[i]), before, dt)
        if regular is None or regular[i]:
            before = over(float(rho_bar[i]), dt)
    return out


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
def _balance(a, n):
    """Balance a (1-based, n×n) by powers of 2 so that rows and columns have similar norms (eigenvalues kept)."""
    done = False
    while not done:
        done = True
        for i in range(1, n + 1):
            r = 0.0
            c = 0.0
            for j in range(1, n + 1):
                if j != i:
                    c += abs(a[j, i])
                    r += abs(a[i, j])
            if c != 0.0 and r != 0.0:
                g = r / 2.0
                f = 1.0
                tot = c + r
                while c < g:
                    f *= 2.0
                    c *= 4.0
                g = r * 2.0
                while c > g:
                    f /= 2.0
                    c /= 4.0
                if (c + r) / f < 0.95 * tot:
                    done = False
                    for j in range(1, n + 1):
                        a[i, j] /= f
                        a[j, i] *= f


@njit(cache=True, nogil=True)
def _hessenberg(a, n):
    """Reduce a (1-based) to upper Hessenberg form by stabilised elimination (eigenvalues kept)."""
    for m in range(2, n):
        x = 0.0
        i = m
        for j in range(m, n + 1):
            if abs(a[j, m - 1]) > abs(x):
                x = a[j, m - 1]
                i = j
        if i != m:
            for j in range(m - 1, n + 1):
                a[i, j], a[m, j] = a[m, j], a[i, j]
            for j in range(1, n + 1):
                a[j, i], a[j, m] = a[j, m], a[j, i]
        if x != 0.0:
            for i in range(m + 1, n + 1):
                y = a[i, m - 1]
                if y != 0.0:
                    y /= x
                    a[i, m - 1] = y
                    for j in range(m, n + 1):
                        a[i, j] -= y * a[m, j]
                    for j in range(1, n + 1):
                        a[j, m] += y * a[j, i]
    for i in range(3, n + 1):
        for j in range(1, i - 1):
            a[i, j] = 0.0


@njit(cache=True, nogil=True)
def _hqr(a, n, wr, wi):
    """Eigenvalues of an upper Hessenberg a (1-based) by the shifted (Francis double-step) QR algorithm.

    Returns False if an eigenvalue did not converge in 60 iterations (the caller falls back to LAPACK).
    """
    anorm = 0.0
    for i in range(1, n + 1):
        for j in range(max(i - 1, 1), n + 1):
            anorm += abs(a[i, j])
    nn = n
    t = 0.0
    p = q = r = x = y = z = w = 0.0
    while nn >= 1:
        its = 0
        while True:
            l = 1  # noqa: E741
            for ll in range(nn, 1, -1):
                s = abs(a[ll - 1, ll - 1]) + abs(a[ll, ll])
                if s == 0.0:
                    s = anorm
                if abs(a[ll, ll - 1]) + s == s:
                    a[ll, ll - 1] = 0.0
                    l = ll  # noqa: E741
                    break
            x = a[nn, nn]
            if l == nn:  # one root found
                wr[nn] = x + t
                wi[nn] = 0.0
                nn -= 1
            else:
                y = a[nn - 1, nn - 1]
                w = a[nn, nn - 1] * a[nn - 1, nn]
                if l == nn - 1:  # two roots found
                    p = 0.5 * (y - x)
                    q = p * p + w
                    z = math.sqrt(abs(q))
                    x += t
                    if q >= 0.0:
                        z = p + (z if p >= 0.0 else -z)
                        wr[nn - 1] = wr[nn] = x + z
                        if z != 0.0:
                            wr[nn] = x - w / z
                        wi[nn - 1] = wi[nn] = 0.0
                    else:
                        wr[nn - 1] = wr[nn] = x + p
                        wi[nn - 1] = -z
                        wi[nn] = z
                    nn -= 2
                else:  # no roots yet: a double-shift QR step
                    if its == 60:
                        return False
                    if its == 10 or its == 20 or its == 40:  # exceptional shift
                        t += x
                        for i in range(1, nn + 1):
                            a[i, i] -= x
                        s = abs(a[nn, nn - 1]) + abs(a[nn - 1, nn - 2])
                        y = x = 0.75 * s
                        w = -0.4375 * s * s
                    its += 1
                    m = nn - 2
                    while m >= l:
                        z = a[m, m]
                        r = x - z
                        s = y - z
                        p = (r * s - w) / a[m + 1, m] + a[m, m + 1]
                        q = a[m + 1, m + 1] - z - r - s
                        r = a[m + 2, m + 1]
                        s = abs(p) + abs(q) + abs(r)
                        p /= s
                        q /= s
                        r /= s
                        if m == l:
                            break
                        u = abs(a[m, m - 1]) * (abs(q) + abs(r))
                        v = abs(p) * (abs(a[m - 1, m - 1]) + abs(z) + abs(a[m + 1, m + 1]))
                        if u + v == v:
                            break
                        m -= 1
                    for i in range(m + 2, nn + 1):
                        a[i, i - 2] = 0.0
                        if i != m + 2:
                            a[i, i - 3] = 0.0
                    for k in range(m, nn):
                        if k != m:
                            p = a[k, k - 1]
                            q = a[k + 1, k - 1]
                            r = 0.0
                            if k != nn - 1:
                                r = a[k + 2, k - 1]
                            x = abs(p) + abs(q) + abs(r)
                            if x != 0.0:
                                p /= x
                                q /= x
                                r /= x
                        s = math.sqrt(p * p + q * q + r * r)
                        if p < 0.0:
                            s = -s
                        if s != 0.0:
                            if k == m:
                                if l != m:
                                    a[k, k - 1] = -a[k, k - 1]
                            else:
                                a[k, k - 1] = -s * x
                            p += s
                            x = p / s
                            y = q / s
                            z = r / s
                            q /= p
                            r /= p
                            for j in range(k, nn + 1):
                                p = a[k, j] + q * a[k + 1, j]
                                if k != nn - 1:
                                    p += r * a[k + 2, j]
                                    a[k + 2, j] -= p * z
                                a[k + 1, j] -= p * y
                                a[k, j] -= p * x
                            mmin = nn if nn < k + 3 else k + 3
                            for i in range(l, mmin + 1):
                                p = x * a[i, k] + y * a[i, k + 1]
                                if k != nn - 1:
                                    p += z * a[i, k + 2]
                                    a[i, k + 2] -= p * r
                                a[i, k + 1] -= p * q
                                a[i, k] -= p
            if l >= nn - 1:  # the active block is solved: restart on the deflated matrix
                break
    return True


@njit(cache=True, nogil=True)
def eigenvalues(J):
    """Eigenvalues of a small real square matrix: balancing, Hessenberg reduction, shifted QR.

    Parameters
    ----------
    J : ndarray, shape (n, n)

    Returns
    -------
    lam : ndarray, shape (n,), complex128
        The eigenvalues (in no particular order).
    ok : bool
        False if the QR iteration did not converge (``lam`` is then meaningless).
    """
    n = J.shape[0]
    a = np.zeros((n + 1, n + 1))
    for i in range(n):
        for j in range(n):
            a[i + 1, j + 1] = J[i, j]
    _balance(a, n)
    _hessenberg(a, n)
    wr = np.zeros(n + 1)
    wi = np.zeros(n + 1)
    ok = _hqr(a, n, wr, wi)
    lam = np.empty(n, dtype=np.complex128)
    for i in range(n):
        lam[i] = complex(wr[i + 1], wi[i + 1])
    return lam, ok


@njit(cache=True, nogil=True)
def _lu(B):
    """In-place LU factorisation with partial pivoting of a complex square matrix; returns the pivots."""
    n = B.shape[0]
    piv = np.arange(n)
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(B[r, c]) > abs(B[p, c]):
                p = r
        if p != c:
            for k in range(n):
                B[c, k], B[p, k] = B[p, k], B[c, k]
            piv[c], piv[p] = piv[p], piv[c]
        if B[c, c] == 0.0:
            B[c, c] = 1e-300  # exactly singular: the shift makes this a direction of the eigenvector
        for r in range(c + 1, n):
            f = B[r, c] / B[c, c]
            B[r, c] = f
            for k in range(c + 1, n):
                B[r, k] -= f * B[c, k]
    return piv


@njit(cache=True, nogil=True)
def _lu_solve(B, piv, b, transpose):
    """Solve (P⁻¹LU) x = b, or its transpose, with the factors of :func:`_lu` (P B = L U)."""
    n = B.shape[0]
    x = np.empty(n, dtype=np.complex128)
    if not transpose:
        for r in range(n):
            x[r] = b[piv[r]]
        for r in range(n):
            for k in range(r):
                x[r] -= B[r, k] * x[k]
        for r in range(n - 1, -1, -1):
            for k in range(r + 1, n):
                x[r] -= B[r, k] * x[k]
            x[r] /= B[r, r]
        return x
    y = b.copy()  # Bᵀ = Uᵀ Lᵀ P: solve Uᵀ z = b, Lᵀ u = z, x = Pᵀ u
    for r in range(n):
        for k in range(r):
            y[r] -= B[k, r] * y[k]
        y[r] /= B[r, r]
    for r in range(n - 1, -1, -1):
        for k in range(r + 1, n):
            y[r] -= B[k, r] * y[k]
    for r in range(n):
        x[piv[r]] = y[r]
    return x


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


def margin_check(*args: np.ndarray | float) -> tuple[float, float, float, int, bool]:
    """The engine's live check at the current state: ρ, ρ_fast and ρ̄ of the fast block, and the term of ρ̄.

    Arguments as :func:`jacobian_terms`. Returns ``(rho, rho_fast, rho_bar, term_index, ok)``
    (:func:`envelope_numbers`); when ``ok`` is False the engine uses :func:`margin_at`, which falls back to LAPACK.
    (Two compiled calls: fused into one, LLVM made it slower.)
    """
    t, dt, margin = args[0], args[1], args[2:]
    terms, keep = jacobian_terms(*args)
    pose = pose_counts(dt, margin[MA_LP])
    return envelope_numbers(terms, keep, t, dt, margin[MA_MINV], margin[MA_SCEN], margin[MA_STATE][3:7], pose, True)


@njit(cache=True, nogil=True)
def check_due(k, every):
    """Whether the live check runs before step k: k = 1 + m·``every`` (m = 0, 1, ...; ``every`` = 0: never)."""
    return every > 0 and k > 0 and (k - 1) % every == 0


@njit(cache=True, nogil=True)
def segment(k, left, every):
    """Steps of the kernel segment from step k: up to the next check step, at most ``left``."""
    if every <= 0:
        return left
    return min(left, every - (k - 1) % every if k > 0 else 1)


@njit(cache=True, nogil=True)
def advance_checked(k0, n, every, check_first, dt, kernel, margin, noise, checks, qw_out, samp_out):
    """``_kernel.advance_lane`` for n steps from k0 with the live check before every step 1 + m·``every``.

    The checks run in compiled code between kernel segments (no return to Python per check): each writes
    (step, ρ, ρ_fast, ρ̄, term) into the next row of ``checks``. The kernel is called exactly as the engine
    would call it, so the run (and its digest) is the same with or without checks.

    Parameters
    ----------
    k0, n : int
        First step and number of steps.
    every : int
        Steps between checks (0: none).
    check_first : bool
        False skips a check due at k0 (the caller has just done it).
    dt : float
        Time step [s].
    kernel : tuple
        ``advance_lane``'s arguments from ``dt`` to ``acc_n``.
    margin : tuple
        :func:`jacobian_terms`'s arguments from ``traj`` to ``n_rules`` (the same arrays;
        ``Simulation.margin_args``).
    noise : ndarray, shape (n, 7) or (0, 7)
        ``advance_lane``'s sensor noise rows of the n steps (none: exact measurements).
    checks : ndarray, shape (m, 5)
        Receives the checks, the regular ones and one after every step that grew a rule; when it is full the call
        returns early (``pending`` False) and the caller, having read the rows, calls again from ``k0 + steps``.
    qw_out, samp_out : ndarray
        As for ``advance_lane``.

    Returns
    -------
    steps, samples, bits : int
        As ``advance_lane`` returns them, summed over the segments.
    n_checks : int
        Rows written to ``checks``.
    pending : bool
        True if the run stopped before a check whose compiled eigenvalues failed: the caller does that check
        (LAPACK) and calls again from ``k0 + steps``.
    """
    steps, n_samp, bits, m = 0, 0, 0, 0
    scen, M_inv, state = margin[MA_SCEN], margin[MA_MINV], margin[MA_STATE]
    pose = pose_counts(dt, margin[MA_LP])
    while steps < n and not bits & ST_DIVERGED:
        if every > 0 and m + 2 > checks.shape[0]:  # no room for a check and a birth check: drain, call again
            return steps, n_samp, bits, m, False
        k = k0 + steps
        if check_due(k, every) and (check_first or steps > 0):
            terms, keep = jacobian_terms(k * dt, dt, *margin)
            rho, rho_fast, rho_bar, term, ok = envelope_numbers(
                terms, keep, k * dt, dt, M_inv, scen, state[3:7], pose, True
            )
            if not ok and math.isnan(rho_bar):
                return steps, n_samp, bits, m, True
            checks[m, 0], checks[m, 1], checks[m, 2], checks[m, 3], checks[m, 4] = k, rho, rho_fast, rho_bar, term
            m += 1
        seg = segment(k, n - steps, every)
        done, samp, b = advance_lane(k, seg, *kernel, noise[steps:], qw_out[steps:], samp_out[n_samp:])
        steps, n_samp, bits = steps + done, n_samp + samp, bits | b
        if every > 0 and b & ST_BORN and not b & ST_DIVERGED:
            k = k0 + steps  # the step after the birth: the network as Alg. 1 just changed it
            rho, rho_fast, rho_bar, term, ok = birth_numbers(k, dt, kernel, margin, pose)
            if ok:
                checks[m, 0], checks[m, 1], checks[m, 2], checks[m, 3], checks[m, 4] = k, rho, rho_fast, rho_bar, term
                m += 1
    return steps, n_samp, bits, m, False


@njit(cache=True, nogil=True)
def birth_numbers(k, dt, kernel, margin, pose):
    """The check right after a step that grew a rule, where the network changed.

    ρ at the current phase (no envelope: ρ̄ = ρ), and under reading C the look-ahead :func:`escape_ahead` (ρ̄ = ∞
    and the term of the copy's last sane state if the copy escapes).

    Parameters
    ----------
    k : int
        The step after the birth.
    dt : float
        Time step [s].
    kernel, margin : tuple
        ``advance_lane``'s arguments from ``dt`` to ``acc_n`` and :func:`jacobian_terms`'s after (t, dt), as
        :func:`advance_checked` has them.
    pose : bool
        Whether the check takes the pose (:func:`pose_counts`).

    Returns
    -------
    rho, rho_fast, rho_bar : float
    term : int
    ok : bool
        False if the numbers could not be computed and nothing escaped (no row to record).
    """
    scen = margin[MA_SCEN]
    terms, keep = jacobian_terms(k * dt, dt, *margin)
    rho, rho_fast, rho_bar, term, ok = envelope_numbers(
        terms, keep, k * dt, dt, margin[MA_MINV], scen, margin[MA_STATE][3:7], pose, False
    )
    if int(scen[SC_READING]) == READING_C:  # where F steepens with ω, a birth's jump of F̂ can start an escape
        escapes, esc_term = escape_ahead(k, int(round(LOOK_AHEAD / dt)), kernel)
        if escapes:
            return rho, rho_fast, math.inf, esc_term, True
    return rho, rho_fast, rho_bar, term, ok


@njit(cache=True, nogil=True)
def escape_ahead(k, n, kernel):
    """Whether the lane escapes within n steps of step k: a copy of it stepped by ``advance_lane`` (rules may grow).

    The check at a rule birth. A new rule takes part of the normalised weight (eq. (11)), so F̂ jumps in one step;
    where F steepens with ω (reading C's 4ω3²) the jump can start a finite-time escape that no linearisation at
    the frozen rules sees, so :func:`advance_checked` runs it under reading C (under A and B, F's slopes are
    bounded and the jump's transient is what the check's ρ sees). The copy runs without sensor noise and records
    nothing; the lane is not touched.

    Parameters
    ----------
    k, n : int
        The step the copy starts from and how many steps it runs at most.
    kernel : tuple
        ``advance_lane``'s arguments from ``dt`` to ``acc_n``, as :func:`advance_checked` has them.

    Returns
    -------
    escapes : bool
        True if the copy diverged (the engine's definition) within the n steps.
    term : int
        Index in ``TERMS`` of the term that dominated the copy's last sane state (``T_INNER`` if not escaping).
    """
    (dt, _, traj, scen, M, M_inv, D_omega, J_plus, lp, plan, state, wd_prev, tau_prev, acc) = kernel[:14]
    centres, widths, theta, rule_id, born, n_rules, sigma_max, acc_idx, acc_zeta, acc_n = kernel[14:]
    st, wd, tp, ac = state.copy(), wd_prev.copy(), tau_prev.copy(), acc.copy()
    c, w, th, rid, bo, nr = centres.copy(), widths.copy(), theta.copy(), rule_id.copy(), born.copy(), n_rules.copy()
    sm, ai, az, an = sigma_max.copy(), acc_idx.copy(), acc_zeta.copy(), acc_n.copy()
    qw = np.empty((n, 7))
    no_rows = np.empty((0, N_COL))
    no_noise = np.empty((0, 7))
    done = 0
    while done < n:
        d, _, b = advance_lane(
            k + done, n - done, dt, 0, traj, scen, M, M_inv, D_omega, J_plus, lp, plan, st, wd, tp, ac,
            c, w, th, rid, bo, nr, sm, ai, az, an, no_noise, qw[done:], no_rows,
        )  # fmt: skip
        done += d
        if b & ST_DIVERGED:
            t = (k + done) * dt
            terms, keep = jacobian_terms(t, dt, traj, plan, scen, M_inv, M, D_omega, J_plus, lp, st, c, w, th, nr)
            _, _, _, term, _ = envelope_numbers(terms, keep, t, dt, M_inv, scen, st[3:7], True, False)
            return True, term
    return False, T_INNER


def margin_at(t: float, dt: float, *margin: np.ndarray) -> Margin:
    """The margin of a lane at its current state (the arrays the engine holds; nothing is modified).

    Parameters
    ----------
    t : float
        Time of the step about to run [s].
    dt : float
        Time step [s].
    *margin : ndarray
        :func:`jacobian_terms`'s remaining arguments (``Simulation.margin_args``).

    Returns
    -------
    Margin
    """
    return spectral_margin(*jacobian_terms(t, dt, *margin))


class MarginSeries:
    """A lane's margin as a low-rate signal: step, ρ, ρ_fast, ρ̄ and the term of ρ̄ at every check.

    Memory is bounded by the horizon and the check rate (``config.ScenarioConfig.margin_rate``): at most
    3600 s × 50 Hz = 180,000 checks of 21 bytes.

    Parameters
    ----------
    dt : float
        Time step [s], to turn steps into times and ρ̄ into a growth rate.
    every : int
        Steps between the regular checks (``Simulation.margin_every``; 0: every check counts as regular). The
        others follow a rule birth (:func:`alarm_at` passes only a regular check's state on).
    """

    COLUMNS = ("_step", "_rho", "_fast", "_bar", "_term")

    def __init__(self, dt: float, every: int = 0) -> None:
        self.dt = dt
        self.every = every
        self._limit = step_limit(dt)
        self.n = 0
        self._step = np.empty(64, dtype=np.int64)
        self._rho = np.empty(64, dtype=np.float32)
        self._fast = np.empty(64, dtype=np.float32)
        self._bar = np.empty(64, dtype=np.float32)
        self._term = np.empty(64, dtype=np.int8)
        self.max_rho = -math.inf
        self.max_step = -1
        self.max_term = ""
        self.first_above_step = -1
        self.max_bar = -math.inf
        self.first_alarm_step = -1
        self.alarm_term = ""
        self.alarm_escape = False  # the first alarm was a rule birth's look-ahead escaping (ρ̄ = ∞, ρ finite)
        self._before = False  # the previous regular check's ρ̄ was over the limit
        self._level = "ok"

    def append(self, step: int, rho: float, rho_fast: float, rho_bar: float, term: int) -> None:
        """Record one check at ``step``: ρ, ρ_fast, ρ̄ and the index in ``TERMS`` of the term of ρ̄."""
        if self.n == self._step.size:
            for name in self.COLUMNS:
                a = getattr(self, name)
                setattr(self, name, np.concatenate([a, np.empty_like(a)]))
        i = self.n
        self._step[i], self._rho[i], self._fast[i], self._bar[i], self._term[i] = step, rho, rho_fast, rho_bar, term
        self.n += 1
        if not rho <= self.max_rho:
            self.max_rho, self.max_step, self.max_term = rho, step, TERMS[term]
        if not rho_bar <= self.max_bar:
            self.max_bar = rho_bar
        if self.first_above_step < 0 and not rho <= 1.0 + UNIT_TOL:
            self.first_above_step = step
        log_bar = _log(rho_bar)
        alarm = _alarm(log_bar, self._before, self._limit)
        if self.every <= 0 or check_due(step, self.every):  # a regular check, not a birth's
            self._before = log_bar > self._limit
        if self.first_alarm_step < 0 and alarm:
            self.first_alarm_step, self.alarm_term = step, TERMS[term]
            self.alarm_escape = math.isinf(rho_bar) and math.isfinite(rho)
        self._level = "unstable" if alarm else ("warn" if rho_bar > 1.0 + UNIT_TOL else "ok")

    @property
    def level(self) -> str | None:
        """The level of the latest check, None before the first.

        ``unstable`` where :func:`alarm_at` alarms, ``warn`` where ρ̄ > 1, else ``ok``.
        """
        return self._level if self.n else None

    @property
    def first_above(self) -> float | None:
        """Time ρ first exceeded 1 [s], or None."""
        return None if self.first_above_step < 0 else self.first_above_step * self.dt

    @property
    def first_alarm(self) -> float | None:
        """Time of the first alarm (:func:`alarm_at`) [s], or None."""
        return None if self.first_alarm_step < 0 else self.first_alarm_step * self.dt

    def since(self, start: int) -> dict[str, list]:
        """The checks from index ``start`` on, as JSON-ready columns (those of :meth:`arrays`, term names)."""
        cols = self.arrays(start)
        return {k: (v.tolist() if k != "term" else [TERMS[i] for i in v]) for k, v in cols.items()}

    def arrays(self, start: int = 0) -> dict[str, np.ndarray]:
        """The checks from index ``start`` on: ``t`` [s], ``rho``, ``rho_fast``, ``rho_bar``, ``term`` (index)."""
        sl = slice(start, self.n)
        return {
            "t": self._step[sl] * self.dt,
            "rho": self._rho[sl].astype(np.float64),
            "rho_fast": self._fast[sl].astype(np.float64),
            "rho_bar": self._bar[sl].astype(np.float64),
            "term": self._term[sl].astype(np.int64),
        }

    def summary(self) -> dict[str, float | str | None]:
        """The run so far: the largest ρ, its time and term, the first ρ > 1 and the alarm.

        Keys ``max``, ``max_t`` [s], ``max_term``, ``first_above_1`` [s] (None if ρ never exceeded 1), ``max_rate``
        (largest ln ρ̄ / dt [1/s]), ``first_alarm`` [s] and ``alarm_term`` (None if the alarm never fired).
        """
        if self.n == 0:
            return dict.fromkeys(("max", "max_t", "max_term", "first_above_1", "max_rate", "first_alarm", "alarm_term"))
        rate = growth_rate(self.max_bar, self.dt)
        return {
            "max": self.max_rho if math.isfinite(self.max_rho) else None,
            "max_t": self.max_step * self.dt,
            "max_term": self.max_term,
            "first_above_1": self.first_above,
            "max_rate": rate if math.isfinite(rate) else None,
            "first_alarm": self.first_alarm,
            "alarm_term": self.alarm_term or None,
        }


def step_jacobian(t: float, dt: float, *args: np.ndarray) -> np.ndarray:
    """The full reduced one-step Jacobian I + Σ_t ΔJ_t over the existing state entries (for tests and tools).

    Parameters
    ----------
    t, dt : float
        As in :func:`jacobian_terms`.
    *args : ndarray
        The remaining arguments of :func:`jacobian_terms`.

    Returns
    -------
    ndarray, shape (n, n)
    """
    terms, keep = jacobian_terms(t, dt, *args)
    d = terms[:, keep][:, :, keep]
    return np.eye(d.shape[1]) + d.sum(axis=0)
