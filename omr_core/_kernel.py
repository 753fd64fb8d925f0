"""The compiled closed-loop step of method.md §11, composed from the paper modules.

One call advances one lane by ``n`` steps of dt with τ held over each step (ZOH) and explicit Euler.
Lanes do not interact, so lockstep is the caller's loop over lanes at equal chunk boundaries.

Layouts (index constants; numba freezes them as compile-time constants):

- ``state`` (7,): X, Y, θ, ω1..ω4.
- ``lp`` (N_LP,): lane parameters, see the ``LP_*`` names.
- ``scen`` (N_SC,): scenario scalars, see the ``SC_*`` names.
- ``acc`` (N_ACC,): running metric accumulators (``A_*``): cumulative integrals over all steps so far, then the
  maxima since the last recorded sample.
- ``samp`` rows (N_COL,): one recorded sample (``C_*``), the signals of its step followed by ``acc`` as it stood
  before that step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .control import outer_loop, sliding_surface, smc_torque, tracking_errors
from .dynamics import gyroscopic_torque, uncertainty, wheel_step
from .fuzzy import RULES_FULL, RuleBase, adapt, sofnn_output
from .kinematics import body_velocity, pose_step, wheel_speeds
from .preview import reference_point
from .trajectories import reference

# Lane parameters.
LP_K1, LP_K2, LP_K3, LP_H1, LP_H2, LP_H3, LP_H4 = 0, 1, 2, 3, 4, 5, 6
LP_GAMMA_DT, LP_MT, LP_MT1, LP_OFFSET, LP_WIDTH, LP_SOFNN = 7, 8, 9, 10, 11, 12
N_LP = 13

# Scenario scalars.
SC_R, SC_L, SC_READING, SC_SCALE, SC_GYRO, SC_MASS = 0, 1, 2, 3, 4, 5
SC_MU = 6  # the plant's viscous friction of wheels 1..4 (SC_MU .. SC_MU + 3), Dω of eq. (4)
N_SC = 10

# Sample columns: signals.
C_T = 0
C_X, C_Y, C_TH = 1, 2, 3
C_XD, C_YD, C_THD = 4, 5, 6
C_XREF, C_YREF, C_THREF = 7, 8, 9
C_EX_W, C_EY_W, C_ETH_W = 10, 11, 12
C_EX, C_EY, C_ETH = 13, 14, 15
C_OMEGA_D, C_OMEGA, C_S, C_TAU, C_F, C_F_HAT, C_R, C_FR = 16, 20, 24, 28, 32, 36, 40, 44
N_SIG = 48
# The signals' names by column (the run file's and the page's ``L{j}.<name>``): one per column, per wheel 1..4.
SIGNAL_COLUMNS = {
    "X": C_X, "Y": C_Y, "theta": C_TH, "Xd": C_XD, "Yd": C_YD, "thetad": C_THD,
    "Xref": C_XREF, "Yref": C_YREF, "thetaref": C_THREF, "EX": C_EX_W, "EY": C_EY_W, "Etheta": C_ETH_W,
    "e_x": C_EX, "e_y": C_EY, "e_theta": C_ETH,
    **{
        f"{name}{i + 1}": c + i
        for name, c in (
            ("omega_d", C_OMEGA_D), ("omega", C_OMEGA), ("s", C_S), ("tau", C_TAU),
            ("F", C_F), ("F_hat", C_F_HAT), ("R", C_R), ("FR", C_FR),
        )
        for i in range(4)
    },
}  # fmt: skip

# Accumulators (also the tail of every sample row, at offset N_SIG).
A_ISE, A_IAE, A_ITAE = 0, 4, 8  # each over (e_x, e_y, e_theta, e_p)
A_EFFORT, A_CHATTER = 12, 13
A_MAX_E, A_MAX_FR = 14, 18  # maxima since the last sample: |e_x|, |e_y|, |e_theta|, e_p; FR_1..FR_4
N_ACC = 22
N_COL = N_SIG + N_ACC

# Status bits returned by the kernel.
ST_DIVERGED, ST_RULES_FULL, ST_BORN = 1, 2, 4  # ST_BORN: the call returned right after a rule birth


class LaneArgs(NamedTuple):
    """One lane as the compiled code takes it: :func:`advance_lane`, the margin's Jacobian and the checked loop.

    The run's step, reference and nominal model, the lane's plant, parameters, plan, and the arrays the kernel
    advances in place (from ``state`` on). Built by ``Simulation.lane_args`` from the engine's arrays (the
    same arrays, not copies).
    """

    dt: float  # time step [s]
    traj: np.ndarray  # the reference's parameters (trajectories.reference)
    scen: np.ndarray  # (N_SC,) the lane's plant as it is now, after every disturbance (SC_*)
    M: np.ndarray  # (4, 4) the controller's nominal inertia matrix of eq. (13)
    M_inv: np.ndarray  # (4, 4) the plant's M⁻¹ of eq. (4) (disturbances may change it)
    D_omega: np.ndarray  # (4,) the controller's nominal viscous friction Dω of eq. (13)
    J_plus: np.ndarray  # (3, 4) the pseudo-inverse of eq. (2)
    lp: np.ndarray  # (N_LP,) the lane's parameters (LP_*)
    plan: np.ndarray  # the preview's Bezier plans (preview.PL_*)
    state: np.ndarray  # (7,) X, Y, θ, ω1..ω4
    omega_d_prev: np.ndarray  # (4,) ω_d of the step before (for ω̇_d)
    tau_prev: np.ndarray  # (4,) τ of the step before (the chattering metric)
    acc: np.ndarray  # (N_ACC,) the metric accumulators (A_*)
    rules: RuleBase  # the four SOFNN rule bases (Alg. 1)


# Sane bounds: beyond these a lane has diverged even if its numbers are still finite.
OMEGA_BOUND = 1.0e5  # [rad/s]
POSITION_BOUND = 1.0e4  # [m]


@njit(cache=True, nogil=True, _nrt=False, forceinline=True)
def _accumulate(
    t: float,
    dt: float,
    e: np.ndarray,
    tau: np.ndarray,
    tau_prev: np.ndarray,
    first: bool,
    acc_n: np.ndarray,
    acc: np.ndarray,
) -> None:
    """Add one step to the metric accumulators (method.md §13 metrics, full rate)."""
    e_p = math.sqrt(e[0] * e[0] + e[1] * e[1])
    for j in range(4):
        a = abs(e[j]) if j < 3 else e_p
        acc[A_ISE + j] += a * a * dt
        acc[A_IAE + j] += a * dt
        acc[A_ITAE + j] += t * a * dt
        if a > acc[A_MAX_E + j]:
            acc[A_MAX_E + j] = a
        if acc_n[j] > acc[A_MAX_FR + j]:
            acc[A_MAX_FR + j] = acc_n[j]
    for i in range(4):
        acc[A_EFFORT] += tau[i] * tau[i] * dt
        if not first:
            acc[A_CHATTER] += abs(tau[i] - tau_prev[i])
        tau_prev[i] = tau[i]


@njit(cache=True, nogil=True, _nrt=False)
def _record(
    row: np.ndarray,
    t: float,
    state: np.ndarray,
    traj: np.ndarray,
    ref: np.ndarray,
    E: np.ndarray,
    e: np.ndarray,
    omega_d: np.ndarray,
    s: np.ndarray,
    tau: np.ndarray,
    F: np.ndarray,
    F_hat: np.ndarray,
    n_rules: np.ndarray,
    acc_n: np.ndarray,
    acc: np.ndarray,
    pd: np.ndarray,
) -> None:
    """Write one decimated sample row (design.md §3 columns)."""
    reference(t, traj, pd)
    row[C_T] = t
    for j in range(3):
        row[C_X + j] = state[j]
        row[C_XD + j] = pd[j]
        row[C_XREF + j] = ref[j]
        row[C_EX_W + j] = E[j]
        row[C_EX + j] = e[j]
    for i in range(4):
        row[C_OMEGA_D + i] = omega_d[i]
        row[C_OMEGA + i] = state[3 + i]
        row[C_S + i] = s[i]
        row[C_TAU + i] = tau[i]
        row[C_F + i] = F[i]
        row[C_F_HAT + i] = F_hat[i]
        row[C_R + i] = n_rules[i]
        row[C_FR + i] = acc_n[i]
    for j in range(N_ACC):
        row[N_SIG + j] = acc[j]
    for j in range(8):
        acc[A_MAX_E + j] = 0.0


@njit(cache=True, nogil=True, _nrt=False)
def _is_sane(state: np.ndarray) -> bool:
    """Whether the pose and wheel speeds are finite and within the sane bounds."""
    for j in range(2):
        if not abs(state[j]) < POSITION_BOUND:
            return False
    if not math.isfinite(state[2]):
        return False
    for i in range(4):
        if not abs(state[3 + i]) < OMEGA_BOUND:
            return False
    return True


@njit(cache=True, nogil=True, _nrt=False)
def _finite(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every entry of two 4-vectors (τ and F) is finite."""
    for i in range(4):
        if not (math.isfinite(a[i]) and math.isfinite(b[i])):
            return False
    return True


@njit(cache=True, nogil=True, _nrt=False)
def _copy(src: np.ndarray, dst: np.ndarray) -> None:
    """``dst[:] = src`` for two arrays of one length, as a loop.

    A slice assignment would compile numba's shape-mismatch error, string formatting and all (1.5 s of the
    first compile, issue 18).
    """
    for i in range(src.size):
        dst[i] = src[i]


@njit(cache=True, nogil=True)
def advance_lane(k0, n, decim, lane, noise, qw_out, samp_out):
    """Advance one lane ``n`` closed-loop steps from step ``k0`` (method.md §11).

    A sample row goes to ``samp_out`` at every step k with ``k % decim == 0``; ``decim = 0`` records none (the
    accumulators' maxima then run over every step since the lane started). Returns ``(steps_done,
    samples_written, status_bits)``; on divergence the state is left at its last sane value and ``steps_done``
    counts the steps before it. A step in which Algorithm 1 grew a rule is the call's last (``ST_BORN`` set), so
    that the caller can check the margin where the network changed; the caller goes on from there, and the run
    is the same step for step.

    ``lane`` is a :class:`LaneArgs`: its ``scen`` and ``M_inv`` are the lane's plant
    (:mod:`~omr_core.disturbances`), ``M`` and ``D_omega`` the controller's nominal model. ``noise`` holds one row
    per step (X, Y, θ, ω1..ω4) added to the state the controller measures; with no rows the controller measures
    the true state. The plant, the recorded pose, wheel speeds and errors, and every metric use the true state.
    """
    dt, traj, scen, lp, plan, state = lane.dt, lane.traj, lane.scen, lane.lp, lane.plan, lane.state
    omega_d_prev, tau_prev, acc, rules = lane.omega_d_prev, lane.tau_prev, lane.acc, lane.rules
    n_rules, acc_n = rules.n_rules, rules.acc_n
    ref = np.empty(6)
    pd = np.empty(6)
    E = np.empty(3)
    e = np.empty(3)
    v_c = np.empty(3)
    v = np.empty(3)
    omega_d = np.empty(4)
    omega_dot_d = np.empty(4)
    s = np.empty(4)
    F_hat = np.zeros(4)
    tau = np.empty(4)
    F = np.empty(4)
    gyro = np.empty(4)
    saved = np.empty(7)
    k_gain = lp[LP_K1 : LP_K3 + 1]
    H = lp[LP_H1 : LP_H4 + 1]
    R, L = scen[SC_R], scen[SC_L]
    reading = int(scen[SC_READING])
    sofnn = lp[LP_SOFNN] != 0.0
    # Read once: as locals they are loop-invariant to LLVM, which then computes sofnn_output's window
    # factor sqrt(-log(min(Mt, Mt1))) once per call instead of four times per step.
    Mt, Mt1, offset, width = lp[LP_MT], lp[LP_MT1], lp[LP_OFFSET], lp[LP_WIDTH]
    omega = state[3:7]
    q = state[0:3]
    D_plant = scen[SC_MU : SC_MU + 4]
    noisy = noise.shape[0] > 0
    meas = np.empty(7) if noisy else state  # what the controller measures (the state itself without noise)
    omega_m = meas[3:7]
    q_m = meas[0:3]
    E_t = np.empty(3) if noisy else E  # the true errors, for the record and the metrics
    e_t = np.empty(3) if noisy else e
    status = 0
    n_samp = 0
    for j in range(n):
        k = k0 + j
        t = k * dt
        if noisy:
            for c in range(7):
                meas[c] = state[c] + noise[j, c]
        reference_point(t, traj, plan, ref)  # step 2
        rot = tracking_errors(q_m, ref, E, e)  # step 3: eqs. (14)-(15)
        outer_loop(rot, ref, e, k_gain, v_c)  # eq. (16)
        wheel_speeds(v_c, R, L, omega_d)  # eq. (1)
        for i in range(4):
            omega_dot_d[i] = 0.0 if k == 0 else (omega_d[i] - omega_d_prev[i]) / dt
            omega_d_prev[i] = omega_d[i]
        sliding_surface(omega_d, omega_m, s)  # step 4
        rules_before = n_rules[0] + n_rules[1] + n_rules[2] + n_rules[3]
        if sofnn:  # step 5: Algorithm 1 per wheel
            for i in range(4):
                F_hat[i], _, full = sofnn_output(i, omega_m[i], Mt, Mt1, offset, width, k, rules)
                if full == RULES_FULL:
                    status |= ST_RULES_FULL
        smc_torque(lane.M, lane.D_omega, omega_dot_d, omega_m, F_hat, H, s, tau)  # step 6: eq. (13)
        uncertainty(omega, t, reading, scen[SC_SCALE], F)  # eq. (29)
        body_velocity(omega, R, L, v)  # eq. (2), at ω_k
        if scen[SC_GYRO] != 0.0:
            gyroscopic_torque(v, scen[SC_MASS], lane.J_plus, gyro)
            for i in range(4):
                F[i] += gyro[i]
        if not _finite(tau, F):  # diverged before step k: record nothing of it
            return j, n_samp, status | ST_DIVERGED
        rot_q = rot  # (cos θ, sin θ) of the true heading, for the pose step
        if noisy:
            rot_q = tracking_errors(q, ref, E_t, e_t)
        if decim > 0 and k % decim == 0:  # step 9 (the signals of step k, accumulators before it)
            _record(
                samp_out[n_samp],
                t,
                state,
                traj,
                ref,
                E_t,
                e_t,
                omega_d,
                s,
                tau,
                F,
                F_hat,
                n_rules,
                acc_n,
                acc,
                pd,
            )
            n_samp += 1
        _accumulate(t, dt, e_t, tau, tau_prev, k == 0, acc_n, acc)
        _copy(state, saved)
        wheel_step(omega, tau, F, D_plant, lane.M_inv, dt)  # step 7: eq. (4), the plant's Dω and M⁻¹
        pose_step(q, v, rot_q, dt)
        if not _is_sane(state):
            _copy(saved, state)
            return j, n_samp, status | ST_DIVERGED
        if sofnn:  # step 8: eq. (12)
            for i in range(4):
                adapt(i, s[i], lp[LP_GAMMA_DT], rules)
        for c in range(7):  # a row view would cost a reference-count increment and decrement per step
            qw_out[j, c] = state[c]
        if n_rules[0] + n_rules[1] + n_rules[2] + n_rules[3] != rules_before:
            return j + 1, n_samp, status | ST_BORN
    return n, n_samp, status
