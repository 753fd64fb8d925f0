r"""Self-organizing fuzzy neural network, eqs. (9)-(12) and Alg. 1.

One single-input network per wheel i: the input is x1 = omega_i, each rule (9) has one Gaussian
antecedent (10), the output (11) is the normalised weighted mean over the rules *accessed* this
step, and the consequents adapt by (12). A rule base is a fixed-capacity struct of arrays with the
centres kept sorted (internals.md §1.1), so the accessed rules are found exactly by binary search
over the window x1 ± sigma_max·sqrt(ln(1/Mt1)) with O(log N + FR) membership evaluations.

Symbols
-------
=========  ================  ==========  ========
code       paper             unit        shape
=========  ================  ==========  ========
x          x1 = omega_i      rad/s       scalar
centres    c_k (m_j^i)       rad/s       (4, cap)
widths     sigma_k           rad/s       (4, cap)
theta      theta_k           N·m         (4, cap)
rule_id    creation index    --          (4, cap)
born       creation step     --          (4, cap)
n_rules    R_i = N(x1)       --          (4,)
sigma_max  max_k sigma_k     rad/s       (4,)
acc_idx    R_tab1 positions  --          (4, cap)
acc_zeta   zeta_k            --          (4, cap)
acc_n      FR_i = |R_tab1|   --          (4,)
Mt, Mt1    Mt, Mt1           --          scalar
offset     c_new - x1        rad/s       scalar
width      sigma_new         rad/s       scalar
F_hat      F_hat_i           N·m         scalar
s_i        s_i               rad/s       scalar
gamma_dt   dt / Gamma_r      N·m·s/rad   scalar
=========  ================  ==========  ========

References
----------
.. [1] P. Qin, T. Zhao, Y. Zhang, Entropy 25(2):248 (2023), eqs. (9)-(12), Alg. 1; method.md §5.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

# Status codes of ``sofnn_output`` (numba freezes them as constants).
OK = 0
RULES_FULL = 1  # growth was needed but the rule base is at capacity
BAD_INPUT = 2  # x is not finite: no growth, nothing accessed, F_hat = 0

# Relative widening of the search window so that rules on its edge, whose rounded membership may
# exceed Mt1 by an ulp, are still evaluated (the set stays exact: each candidate is tested by mu > Mt1).
_WINDOW_SLACK = 1e-9


class RuleBase(NamedTuple):
    """One lane's four rule bases (one row per wheel) as the compiled code takes them: Alg. 1's arrays.

    The module docstring's table gives each field's symbol, unit and shape. The kernel changes them in place;
    the engine keeps them as a dict named by these fields (:func:`empty_rule_bases`, :func:`rule_base`).
    """

    centres: np.ndarray
    widths: np.ndarray
    theta: np.ndarray
    rule_id: np.ndarray
    born: np.ndarray
    n_rules: np.ndarray
    sigma_max: np.ndarray
    acc_idx: np.ndarray
    acc_zeta: np.ndarray
    acc_n: np.ndarray


RULE_ARRAYS = RuleBase._fields


@njit(cache=True, nogil=True, _nrt=False)
def membership(x, c, sigma):
    r"""Gaussian membership of one rule, eq. (10).

    .. math:: \mu_k(x) = \exp\left(-\left(\frac{x - c_k}{\sigma_k}\right)^2\right)

    Parameters
    ----------
    x : float
        Network input x1 [rad/s].
    c : float
        Centre c_k [rad/s].
    sigma : float
        Width sigma_k > 0 [rad/s].

    Returns
    -------
    float
        mu_k(x) in [0, 1], equal to 1 at the centre.
    """
    d = (x - c) / sigma
    return math.exp(-d * d)  # eq. (10)


@njit(cache=True, nogil=True, _nrt=False)
def access_window(sigma_max, Mt1):
    r"""Half-width of the local-access window, Alg. 1, step 4.

    Every rule with sigma_k <= sigma_max and |x1 - c_k| >= W has mu_k <= Mt1 (eq. (10)), so R_tab1
    lies inside x1 ± W.

    .. math:: W = \sigma_{max} \sqrt{\ln(1/M_{t1})}

    Parameters
    ----------
    sigma_max : float
        Widest rule width so far [rad/s].
    Mt1 : float
        Activation threshold in (0, 1) [-].

    Returns
    -------
    float
        W [rad/s]; 0 for Mt1 >= 1 (nothing can fire), inf for Mt1 <= 0.
    """
    if Mt1 >= 1.0:
        return 0.0
    if Mt1 <= 0.0:
        return math.inf
    return sigma_max * math.sqrt(-math.log(Mt1))


@njit(cache=True, nogil=True, _nrt=False)
def _lower_bound(row, n, v):
    """First position k < n with row[k] >= v (n if none), by bisection."""
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) >> 1
        if row[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True, _nrt=False)
def grow_rule(i, x, offset, width, step, rules):
    """Add one rule by sorted insertion, Alg. 1, step 3.

    The new rule is (c, sigma, theta) = (x1 + offset, width, 0) with id ``n_rules[i]`` (creation
    index) and birth step ``step``; the tail is shifted right so centres stay sorted.

    Parameters
    ----------
    i : int
        Wheel index 0..3.
    x : float
        Network input x1 [rad/s].
    offset : float
        c_new - x1 [rad/s] (paper: 0.5).
    width : float
        sigma_new > 0 [rad/s] (paper: 5).
    step : int
        Current step index, stored in ``born``.
    rules : RuleBase
        The rule bases: wheel i's centres, widths, theta, rule_id and born get the new rule, its ``n_rules``
        is incremented and its ``sigma_max`` updated.

    Returns
    -------
    int
        Position of the new rule, or -1 at capacity (nothing changed).
    """
    centres, widths, theta, rule_id, born = rules.centres, rules.widths, rules.theta, rules.rule_id, rules.born
    n = rules.n_rules[i]
    if n >= centres.shape[1]:
        return -1
    c = x + offset  # Alg. 1, step 3: c_new = x1 + 0.5
    p = _lower_bound(centres[i], n, c)
    for k in range(n, p, -1):  # shift the tail right by one
        centres[i, k] = centres[i, k - 1]
        widths[i, k] = widths[i, k - 1]
        theta[i, k] = theta[i, k - 1]
        rule_id[i, k] = rule_id[i, k - 1]
        born[i, k] = born[i, k - 1]
    centres[i, p] = c
    widths[i, p] = width  # sigma_new = 5
    theta[i, p] = 0.0  # theta_new = 0
    rule_id[i, p] = n
    born[i, p] = step
    rules.n_rules[i] = n + 1
    if width > rules.sigma_max[i]:
        rules.sigma_max[i] = width
    return p


@njit(cache=True, nogil=True, _nrt=False)
def _insert_access(i, p, mu_new, Mt1, acc_idx, acc_zeta, m):
    """Renumber the access list after an insertion at position p; add the new rule if it fires."""
    fires = mu_new > Mt1
    j = m - 1
    while j >= 0 and acc_idx[i, j] >= p:  # positions >= p moved one to the right
        if fires:
            acc_idx[i, j + 1] = acc_idx[i, j] + 1
            acc_zeta[i, j + 1] = acc_zeta[i, j]
        else:
            acc_idx[i, j] += 1
        j -= 1
    if not fires:
        return m
    acc_idx[i, j + 1] = p
    acc_zeta[i, j + 1] = mu_new
    return m + 1


# Called four times per closed-loop step with the ten arrays of a RuleBase, so two compiler options (measured in
# benchmarks/core_speed.py against a hand-written kernel, issue 12):
# - _nrt=False: compile without numba's reference counting. By default every array argument is
#   incref'd on entry and decref'd on each exit (an atomic add each: 80 per step, half the step's
#   time in perf); numba's pruning pass removes such pairs only in functions with simpler control
#   flow. Safe here because this function allocates nothing and keeps no reference past the call
#   (an allocation would fail to compile). The option is spelled with an underscore but is shown in
#   the public docstring of numba.extending.register_jitable and used by numba's own string kernels;
#   if numba ever drops it, the first compile (warm(), or the first run) raises "Unrecognized
#   options" rather than silently slowing down.
#   Its callees (grow_rule, membership, ...) state it too: numba reuses a callee's first compilation
#   for every caller, so one compiled elsewhere first would not inherit it (docs/internals.md §1).
# - forceinline=True: LLVM inlines it into the step loop, which can then hoist the loop-invariant
#   sqrt(-log(min(Mt, Mt1))) of access_window out of the loop (the same value, computed once).
@njit(cache=True, nogil=True, _nrt=False, forceinline=True)
def sofnn_output(
    i,
    x,
    Mt,
    Mt1,
    offset,
    width,
    step,
    rules,
):
    r"""Network output with rule growth and local access, Alg. 1, steps 1-5, eq. (11).

    .. math:: \hat F_i = \sum_{k \in R_{tab1}} \theta_k \zeta_k, \qquad
              \zeta_k = \mu_k / \sum_{l \in R_{tab1}} \mu_l, \qquad R_{tab1} = \{k : \mu_k > M_{t1}\}

    A rule is grown (``grow_rule``) when M_max < Mt. Only rules within x1 ± W (``access_window``,
    with min(Mt, Mt1)) are evaluated; the access list is built after growth, so ``acc_idx`` holds
    positions after any insertion of this call.

    Parameters
    ----------
    i : int
        Wheel index 0..3.
    x : float
        Network input x1 = omega_i [rad/s].
    Mt : float
        Rule-generation threshold on M_max, in (0, 1) [-].
    Mt1 : float
        Activation threshold, in (0, Mt) [-].
    offset : float
        c_new - x1 of a grown rule [rad/s].
    width : float
        sigma_new of a grown rule, > 0 [rad/s].
    step : int
        Current step index (birth step of a grown rule).
    rules : RuleBase
        The rule bases (centres sorted). Wheel i's ``acc_idx`` receives the positions of R_tab1 (ascending) in
        its first ``acc_n[i]`` entries, ``acc_zeta`` their zeta_k and ``acc_n`` FR_i = |R_tab1|; a grown rule
        goes in by :func:`grow_rule`.

    Returns
    -------
    F_hat : float
        Network output F_hat_i [N·m]; 0 if no rule fires.
    n_evals : int
        Number of membership evaluations (eq. (10)) made.
    status : int
        ``OK`` (0), ``RULES_FULL`` (1: growth needed but at capacity) or ``BAD_INPUT`` (2: x not finite).
    """
    centres, widths, theta = rules.centres, rules.widths, rules.theta
    acc_idx, acc_zeta, acc_n = rules.acc_idx, rules.acc_zeta, rules.acc_n
    acc_n[i] = 0
    if not math.isfinite(x):  # never insert a NaN centre: it would break the sorted order
        return 0.0, 0, BAD_INPUT
    n = rules.n_rules[i]
    # Outside x1 ± W every rule has mu <= min(Mt, Mt1): it is not accessed (mu > Mt1 fails) and, as
    # Mt1 < Mt, it cannot lift M_max to Mt, so the growth decision over the window is exact.
    W = access_window(rules.sigma_max[i], min(Mt, Mt1))
    W += _WINDOW_SLACK * (W + abs(x))
    k = _lower_bound(centres[i], n, x - W)
    hi = x + W
    M_max = 0.0
    m = 0
    n_evals = 0
    while k < n and centres[i, k] <= hi:
        mu = membership(x, centres[i, k], widths[i, k])  # Alg. 1, step 1
        n_evals += 1
        if mu > M_max:
            M_max = mu  # Alg. 1, step 2
        if mu > Mt1:  # Alg. 1, step 4 (the pre-normalised mu is kept in acc_zeta)
            acc_idx[i, m] = k
            acc_zeta[i, m] = mu
            m += 1
        k += 1
    status = OK
    if M_max < Mt:  # Alg. 1, step 3: no rule matches well enough, grow one
        p = grow_rule(i, x, offset, width, step, rules)
        if p < 0:
            status = RULES_FULL
        else:
            # Only the new rule can join R_tab1: a wider sigma_max widens the window but every older
            # rule outside the old window still has mu <= Mt1.
            mu_new = membership(x, centres[i, p], widths[i, p])
            n_evals += 1
            m = _insert_access(i, p, mu_new, Mt1, acc_idx, acc_zeta, m)
    total = 0.0
    for j in range(m):
        total += acc_zeta[i, j]
    F_hat = 0.0
    for j in range(m):
        acc_zeta[i, j] /= total  # eq. (11): zeta_k = mu_k / sum mu_l (total > 0 when m > 0)
        F_hat += theta[i, acc_idx[i, j]] * acc_zeta[i, j]  # eq. (11): y = theta^T zeta
    acc_n[i] = m
    return F_hat, n_evals, status


@njit(cache=True, nogil=True, _nrt=False, forceinline=True)
def adapt(i, s_i, gamma_dt, rules):
    r"""Adapt the accessed consequents, eq. (12) discretised, Alg. 1, step 6.

    .. math:: \hat\theta_k \leftarrow \hat\theta_k + \frac{dt}{\Gamma_r} s_i \zeta_k,
              \qquad k \in R_{tab1}

    Parameters
    ----------
    i : int
        Wheel index 0..3.
    s_i : float
        Sliding variable s_i = omega_d,i - omega_i of this step [rad/s].
    gamma_dt : float
        dt / Gamma_r [N·m·s/rad].
    rules : RuleBase
        The rule bases: wheel i's accessed rules (``acc_idx``, ``acc_zeta``, ``acc_n`` from ``sofnn_output``)
        have their ``theta`` updated in place.

    Returns
    -------
    None
    """
    g = gamma_dt * s_i
    for j in range(rules.acc_n[i]):
        rules.theta[i, rules.acc_idx[i, j]] += g * rules.acc_zeta[i, j]  # eq. (12)


def empty_rule_bases(cap: int = 1024) -> dict[str, np.ndarray]:
    """Allocate the empty rule bases of one lane, eqs. (9)-(10).

    Parameters
    ----------
    cap : int
        Rule capacity per wheel (>= 1).

    Returns
    -------
    dict of str to ndarray
        Zero-filled arrays named as in ``RULE_ARRAYS`` (internals.md §1.1).
    """
    if int(cap) < 1:
        raise ValueError(f"rule capacity must be at least 1, got {cap}")
    cap = int(cap)
    out = {}
    for name in RULE_ARRAYS:
        shape = (4,) if name in ("n_rules", "sigma_max", "acc_n") else (4, cap)
        dtype = np.int64 if name in ("rule_id", "born", "n_rules", "acc_idx", "acc_n") else np.float64
        out[name] = np.zeros(shape, dtype=dtype)
    return out


def rule_base(arrays: dict[str, np.ndarray]) -> RuleBase:
    """A lane's rule arrays (:func:`empty_rule_bases`' dict) as the compiled code takes them (the same arrays)."""
    return RuleBase(**arrays)


def rule_base_snapshot(i: int, arrays: dict[str, np.ndarray]) -> dict[str, list]:
    """Plain-list copy of wheel i's rule base (9)-(10), sorted by centre.

    Parameters
    ----------
    i : int
        Wheel index 0..3.
    arrays : dict of str to ndarray
        The lane's rule arrays (``empty_rule_bases`` layout).

    Returns
    -------
    dict of str to list
        ``id``, ``centre`` [rad/s], ``width`` [rad/s], ``theta`` [N·m], ``born`` (step); one entry
        per rule.
    """
    n = int(arrays["n_rules"][i])
    keys = (
        ("id", "rule_id"),
        ("centre", "centres"),
        ("width", "widths"),
        ("theta", "theta"),
        ("born", "born"),
    )
    return {key: arrays[name][i, :n].tolist() for key, name in keys}


def offset_is_sane(offset: float, width: float, Mt: float) -> bool:
    r"""Whether a new rule matches its own input, method.md §5 (eq. (10)).

    A grown rule must match its own input, mu_new(x1) = exp(-(offset/width)^2) > Mt, i.e.

    .. math:: |c_{new} - x_1| < \sigma_{new} \sqrt{\ln(1/M_t)}

    Otherwise M_max < Mt stays true at a constant input and a rule is added on every step.

    Parameters
    ----------
    offset : float
        c_new - x1 [rad/s].
    width : float
        sigma_new [rad/s].
    Mt : float
        Rule-generation threshold [-].

    Returns
    -------
    bool
        True if the pair is sane; False also for width <= 0, Mt outside (0, 1) or non-finite values.
    """
    if not (math.isfinite(offset) and math.isfinite(width) and width > 0.0 and 0.0 < Mt < 1.0):
        return False
    return abs(offset) < width * math.sqrt(math.log(1.0 / Mt))
