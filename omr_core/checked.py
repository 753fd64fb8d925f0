"""The checked stepping loop: ``_kernel.advance_lane`` with the live margin check between its segments.

Regular checks before the steps 1 + m·``every`` and one after every step that grew a rule (:func:`birth_numbers`,
with the look-ahead :func:`escape_ahead` under reading C), all in compiled code, so a check costs no return to
Python and the run (and its digest) is the same with or without checks (method.md §10; :mod:`omr_core.margin`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._kernel import (
    N_COL,
    SC_READING,
    ST_BORN,
    ST_DIVERGED,
    advance_lane,
)
from .dynamics import READING_C
from .jacobian import MA_LP, MA_MINV, MA_SCEN, MA_STATE, T_INNER, envelope_numbers, jacobian_terms, pose_counts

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
