"""The checked stepping loop: ``_kernel.advance_lane`` with the live margin check between its segments.

Regular checks before the steps 1 + m·``every`` and one after every step that grew a rule (:func:`birth_numbers`,
with the look-ahead :func:`escape_ahead` under reading C), all in compiled code, so a check costs no return to
Python and the run (and its digest) is the same with or without checks (method.md §10; :mod:`omr_core.margin`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._kernel import N_COL, SC_READING, ST_BORN, ST_DIVERGED, LaneArgs, advance_lane
from .dynamics import READING_C
from .fuzzy import RuleBase
from .jacobian import T_INNER, envelope_numbers, jacobian_terms, pose_counts

LOOK_AHEAD = 0.02  # [s] how far the check at a rule birth runs a copy of the lane (:func:`escape_ahead`)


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
def advance_checked(k0, n, every, check_first, decim, lane, noise, checks, qw_out, samp_out):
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
    decim, lane, noise, qw_out, samp_out
        As for ``advance_lane`` (``lane`` a :class:`~omr_core._kernel.LaneArgs`; the checks read the same arrays).
    checks : ndarray, shape (m, 5)
        Receives the checks, the regular ones and one after every step that grew a rule; when it is full the call
        returns early (``pending`` False) and the caller, having read the rows, calls again from ``k0 + steps``.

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
    dt = lane.dt
    pose = pose_counts(dt, lane.lp)
    while steps < n and not bits & ST_DIVERGED:
        if every > 0 and m + 2 > checks.shape[0]:  # no room for a check and a birth check: drain, call again
            return steps, n_samp, bits, m, False
        k = k0 + steps
        if check_due(k, every) and (check_first or steps > 0):
            terms, keep = jacobian_terms(k * dt, lane)
            rho, rho_fast, rho_bar, term, ok = envelope_numbers(
                terms, keep, k * dt, dt, lane.M_inv, lane.scen, lane.state[3:7], pose, True
            )
            if not ok and math.isnan(rho_bar):
                return steps, n_samp, bits, m, True
            checks[m, 0], checks[m, 1], checks[m, 2], checks[m, 3], checks[m, 4] = k, rho, rho_fast, rho_bar, term
            m += 1
        seg = segment(k, n - steps, every)
        done, samp, b = advance_lane(k, seg, decim, lane, noise[steps:], qw_out[steps:], samp_out[n_samp:])
        steps, n_samp, bits = steps + done, n_samp + samp, bits | b
        if every > 0 and b & ST_BORN and not b & ST_DIVERGED:
            k = k0 + steps  # the step after the birth: the network as Alg. 1 just changed it
            rho, rho_fast, rho_bar, term, ok = birth_numbers(k, lane, pose)
            if ok:
                checks[m, 0], checks[m, 1], checks[m, 2], checks[m, 3], checks[m, 4] = k, rho, rho_fast, rho_bar, term
                m += 1
    return steps, n_samp, bits, m, False


@njit(cache=True, nogil=True)
def birth_numbers(k, lane, pose):
    """The check right after a step that grew a rule, where the network changed.

    ρ at the current phase (no envelope: ρ̄ = ρ), and under reading C the look-ahead :func:`escape_ahead` (ρ̄ = ∞
    and the term of the copy's last sane state if the copy escapes).

    Parameters
    ----------
    k : int
        The step after the birth.
    lane : LaneArgs
        The lane after the birth (as :func:`advance_checked` has it; not modified).
    pose : bool
        Whether the check takes the pose (:func:`pose_counts`).

    Returns
    -------
    rho, rho_fast, rho_bar : float
    term : int
    ok : bool
        False if the numbers could not be computed and nothing escaped (no row to record).
    """
    dt, scen = lane.dt, lane.scen
    terms, keep = jacobian_terms(k * dt, lane)
    rho, rho_fast, rho_bar, term, ok = envelope_numbers(
        terms, keep, k * dt, dt, lane.M_inv, scen, lane.state[3:7], pose, False
    )
    if int(scen[SC_READING]) == READING_C:  # where F steepens with ω, a birth's jump of F̂ can start an escape
        escapes, esc_term = escape_ahead(k, int(round(LOOK_AHEAD / dt)), lane)
        if escapes:
            return rho, rho_fast, math.inf, esc_term, True
    return rho, rho_fast, rho_bar, term, ok


@njit(cache=True, nogil=True)
def escape_ahead(k, n, lane):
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
    lane : LaneArgs
        The lane, as :func:`advance_checked` has it.

    Returns
    -------
    escapes : bool
        True if the copy diverged (the engine's definition) within the n steps.
    term : int
        Index in ``TERMS`` of the term that dominated the copy's last sane state (``T_INNER`` if not escaping).
    """
    copy = stepped_copy(lane)
    qw = np.empty((n, 7))
    no_rows = np.empty((0, N_COL))
    no_noise = np.empty((0, 7))
    done = 0
    while done < n:
        d, _, b = advance_lane(k + done, n - done, 0, copy, no_noise, qw[done:], no_rows)
        done += d
        if b & ST_DIVERGED:
            t = (k + done) * copy.dt
            terms, keep = jacobian_terms(t, copy)
            _, _, _, term, _ = envelope_numbers(
                terms, keep, t, copy.dt, copy.M_inv, copy.scen, copy.state[3:7], True, False
            )
            return True, term
    return False, T_INNER


@njit(cache=True, nogil=True)
def stepped_copy(lane):
    """The lane with copies of the arrays ``advance_lane`` changes (state, ω_d,k−1, τ_k−1, accumulators, rules)."""
    r = lane.rules
    rules = RuleBase(
        r.centres.copy(), r.widths.copy(), r.theta.copy(), r.rule_id.copy(), r.born.copy(), r.n_rules.copy(),
        r.sigma_max.copy(), r.acc_idx.copy(), r.acc_zeta.copy(), r.acc_n.copy(),
    )  # fmt: skip
    return LaneArgs(
        lane.dt, lane.traj, lane.scen, lane.M, lane.M_inv, lane.D_omega, lane.J_plus, lane.lp, lane.plan,
        lane.state.copy(), lane.omega_d_prev.copy(), lane.tau_prev.copy(), lane.acc.copy(), rules,
    )  # fmt: skip
