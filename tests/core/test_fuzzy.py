"""Tests of omr_core.fuzzy: eqs. (9)-(12) and Algorithm 1 (method.md §5)."""

from __future__ import annotations

import decimal
import math
import sys
from decimal import Decimal

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from omr_core.fuzzy import (
    BAD_INPUT,
    OK,
    RULE_ARRAYS,
    RULES_FULL,
    access_window,
    adapt,
    empty_rule_bases,
    grow_rule,
    membership,
    offset_is_sane,
    rule_base,
    rule_base_snapshot,
    sofnn_output,
)

from .naive_fuzzy import NaiveNetwork

MT, MT1, OFFSET, WIDTH = 0.5, 0.1, 0.5, 5.0  # paper / config defaults
HYP = settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])


def call(rb, i, x, Mt=MT, Mt1=MT1, offset=OFFSET, width=WIDTH, step=0):
    """Run sofnn_output on wheel i of the lane rule bases ``rb``."""
    return sofnn_output(
        i,
        float(x),
        Mt,
        Mt1,
        offset,
        width,
        step,
        rule_base(rb),
    )


def accessed(rb, i):
    """{rule id: zeta} of the last access of wheel i."""
    n = rb["acc_n"][i]
    pos = rb["acc_idx"][i, :n]
    return dict(zip(rb["rule_id"][i, pos].tolist(), rb["acc_zeta"][i, :n].tolist(), strict=True))


def by_id(snap):
    """Snapshot as {id: (centre, width, theta, born)}."""
    return {k: v for k, *v in zip(snap["id"], snap["centre"], snap["width"], snap["theta"], snap["born"], strict=True)}


def build(n_target, width=1.0, offset=0.1, cap=2048, seed=0):
    """A rule base of wheel 0 with exactly n_target rules from a shuffled grid of spread inputs."""
    rb = empty_rule_bases(cap)
    xs = np.arange(n_target) * 3.0 * width
    np.random.default_rng(seed).shuffle(xs)
    for step, x in enumerate(xs):
        call(rb, 0, x, offset=offset, width=width, step=step)
    assert rb["n_rules"][0] == n_target
    return rb


# --- eq. (10), eq. (11) -------------------------------------------------------------------------


def exact_membership(x: float, c: float, sigma: float) -> float:
    """eq. (10) in 60-digit decimal arithmetic from the exact float inputs, rounded once to float."""
    with decimal.localcontext(decimal.Context(prec=60)):
        d = (Decimal(x) - Decimal(c)) / Decimal(sigma)
        return float((-(d * d)).exp())


@HYP
@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(1e-3, 1e3))
@example(620.5396426865623, 439.54478900242543, 15.519618930698236)  # (x-c)/σ squared by pow differs by 1 ulp
def test_membership_range(x, c, sigma):
    """eq. (10): memberships lie in [0, 1] (in (0, 1] within a few widths) and equal the formula.

    Against the exact value, within what double rounding allows: x − c and the division give d to 1 ε, its square
    to 2.5 ε, and exp(−z) turns a relative error δ of z into z·δ, plus its own rounding (the same z·ε that made a
    float oracle with ``** 2`` flaky against the code's ``d * d``).
    """
    mu = membership(x, c, sigma)
    assert 0.0 <= mu <= 1.0
    z = ((x - c) / sigma) ** 2
    eps = sys.float_info.epsilon
    assert math.isclose(mu, exact_membership(x, c, sigma), rel_tol=(3.0 * z + 2.0) * eps, abs_tol=1e-323)
    if abs(x - c) < 5 * sigma:
        assert mu > 0.0


@HYP
@given(st.floats(-1e3, 1e3), st.floats(1e-3, 1e3))
def test_membership_centre(c, sigma):
    """eq. (10): membership is exactly 1 at the centre."""
    assert membership(c, c, sigma) == 1.0


def test_access_window():
    """Alg. 1, step 4: W = sigma_max sqrt(ln(1/Mt1)); a rule at distance W has mu = Mt1."""
    W = access_window(5.0, 0.1)
    assert W == pytest.approx(5.0 * math.sqrt(math.log(10.0)))
    assert membership(W, 0.0, 5.0) == pytest.approx(0.1)
    assert access_window(5.0, 1.0) == 0.0 and access_window(5.0, 0.0) == math.inf


def test_normalised_output():
    """eq. (11): zeta sums to 1 over the accessed rules and F_hat = theta^T zeta."""
    rb = empty_rule_bases(64)
    for x in (-4.0, 0.0, 4.0, 8.0):
        call(rb, 2, x)
    rb["theta"][2, : rb["n_rules"][2]] = np.arange(1.0, rb["n_rules"][2] + 1)
    F_hat, _, status = call(rb, 2, 1.3)
    n = rb["acc_n"][2]
    assert status == OK and n >= 2
    zeta = rb["acc_zeta"][2, :n]
    pos = rb["acc_idx"][2, :n]
    assert zeta.sum() == pytest.approx(1.0, abs=1e-14)
    assert F_hat == pytest.approx(float(rb["theta"][2, pos] @ zeta), abs=1e-14)
    mus = np.array([membership(1.3, c, s) for c, s in zip(rb["centres"][2, pos], rb["widths"][2, pos], strict=True)])
    np.testing.assert_allclose(zeta, mus / mus.sum(), rtol=0, atol=1e-15)


# --- Alg. 1, step 3: growth ---------------------------------------------------------------------


def test_first_call_creates_rule_zero():
    """Alg. 1, step 3: starting empty, the first call creates rule 0 at x + 0.5 with sigma = 5."""
    rb = empty_rule_bases(16)
    F_hat, n_evals, status = call(rb, 1, 2.0, step=7)
    snap = rule_base_snapshot(1, rb)
    assert snap == {"id": [0], "centre": [2.5], "width": [5.0], "theta": [0.0], "born": [7]}
    assert (F_hat, n_evals, status) == (0.0, 1, OK)
    assert rb["acc_n"][1] == 1 and rb["acc_zeta"][1, 0] == 1.0
    assert rb["sigma_max"][1] == 5.0
    assert rb["n_rules"].tolist() == [0, 1, 0, 0]  # other wheels untouched


def test_empty_rule_bases_layout():
    """internals.md §1.1: array names, shapes, dtypes, zero-filled."""
    rb = empty_rule_bases(8)
    assert tuple(rb) == RULE_ARRAYS
    for name, a in rb.items():
        assert a.shape == ((4,) if name in ("n_rules", "sigma_max", "acc_n") else (4, 8))
        assert a.dtype == (np.float64 if name in ("centres", "widths", "theta", "sigma_max", "acc_zeta") else np.int64)
        assert not a.any()
    with pytest.raises(ValueError):
        empty_rule_bases(0)


def test_ids_stable_centres_sorted():
    """Alg. 1, step 3: rules never deleted, ids are creation order and stable while positions shift."""
    rb = empty_rule_bases(64)
    xs = [0.0, -20.0, 20.0, -40.0, 10.0, -30.0, 0.2, -40.1, 5.0]
    seen = {}
    last_n = 0
    for step, x in enumerate(xs):
        call(rb, 0, x, step=step)
        n = rb["n_rules"][0]
        assert n >= last_n
        if n > last_n:
            seen[n - 1] = (x + OFFSET, step)  # the new rule has id n - 1
        last_n = n
        snap = rule_base_snapshot(0, rb)
        assert snap["centre"] == sorted(snap["centre"])
        assert sorted(snap["id"]) == list(range(n))
        for k, (c, _, _, born) in by_id(snap).items():
            assert (c, born) == seen[k]
    assert last_n == 7  # 0.2 and -40.1 match existing rules
    assert rule_base_snapshot(0, rb)["id"][:3] == [3, 5, 1]  # -39.5, -29.5, -19.5: inserted in front


def test_grow_rule_direct():
    """Alg. 1, step 3: grow_rule inserts sorted, returns its position, -1 at capacity."""
    rb = empty_rule_bases(2)
    rules = rule_base(rb)
    assert grow_rule(0, 1.0, 0.5, 2.0, 3, rules) == 0
    assert grow_rule(0, -1.0, 0.5, 7.0, 4, rules) == 0
    assert rb["rule_id"][0, :2].tolist() == [1, 0] and rb["centres"][0, :2].tolist() == [-0.5, 1.5]
    assert rb["sigma_max"][0] == 7.0
    assert grow_rule(0, 9.0, 0.5, 2.0, 5, rules) == -1 and rb["n_rules"][0] == 2


def test_access_positions_after_insertion():
    """Alg. 1, step 4: acc_idx holds positions after an insertion made in the same call."""
    rb = empty_rule_bases(16)
    call(rb, 0, 10.0)  # rule 0 at 10.5
    call(rb, 0, 4.0)  # mu(rule 0) = exp(-(6.5/5)^2) ~ 0.18 < Mt: rule 1 inserted at 4.5 before it
    assert rule_base_snapshot(0, rb)["id"] == [1, 0]
    n = rb["acc_n"][0]
    assert n == 2 and rb["acc_idx"][0, :n].tolist() == [0, 1]
    assert rb["rule_id"][0, rb["acc_idx"][0, :n]].tolist() == [1, 0]
    assert rb["acc_zeta"][0, 0] > rb["acc_zeta"][0, 1]


# --- property tests against the naive oracle ----------------------------------------------------


@st.composite
def scenarios(draw):
    Mt = draw(st.floats(0.05, 0.95))
    Mt1 = Mt * draw(st.floats(0.01, 0.99))
    n = draw(st.integers(1, 60))
    base = draw(st.lists(st.floats(-50, 50), min_size=1, max_size=8))
    xs = [draw(st.sampled_from(base)) + draw(st.sampled_from([0.0, 1e-3, -0.3, 2.0, 7.5])) for _ in range(n)]
    if draw(st.booleans()):
        widths = [draw(st.floats(0.1, 10.0))] * n
    else:
        widths = draw(st.lists(st.floats(0.1, 10.0), min_size=n, max_size=n))
    # sane offsets (method.md §5): |offset| < width sqrt(ln(1/Mt))
    fracs = draw(st.lists(st.floats(-0.95, 0.95), min_size=n, max_size=n))
    offsets = [f * w * math.sqrt(math.log(1 / Mt)) for f, w in zip(fracs, widths, strict=True)]
    s = draw(st.lists(st.floats(-10, 10), min_size=n, max_size=n))
    return Mt, Mt1, xs, widths, offsets, s


@HYP
@given(scenarios())
def test_matches_naive_oracle(sc):
    """Alg. 1 steps 1-6: access, zeta, F_hat and rule bases equal the naive O(N) oracle; 1 <= FR <= R."""
    Mt, Mt1, xs, widths, offsets, s = sc
    rb = empty_rule_bases(256)
    ref = NaiveNetwork(capacity=256)
    for step, (x, w, off, s_i) in enumerate(zip(xs, widths, offsets, s, strict=True)):
        F_hat, n_evals, status = call(rb, 3, x, Mt, Mt1, off, w, step)
        F_ref, status_ref = ref.output(x, Mt, Mt1, off, w, step)
        assert status == status_ref == OK
        acc = accessed(rb, 3)
        assert sorted(acc) == sorted(ref.access)
        for k, z in acc.items():
            assert z == pytest.approx(ref.access[k], abs=1e-12)
        assert F_hat == pytest.approx(F_ref, rel=1e-12, abs=1e-12)
        assert 1 <= rb["acc_n"][3] <= rb["n_rules"][3]
        assert n_evals <= rb["n_rules"][3]
        adapt(3, s_i, 0.01, rule_base(rb))
        ref.adapt(s_i, 0.01)
        snap = by_id(rule_base_snapshot(3, rb))
        want = by_id(ref.snapshot())
        assert snap.keys() == want.keys()
        for k, v in want.items():
            assert snap[k][0] == v[0] and snap[k][1] == v[1] and snap[k][3] == v[3]
            assert snap[k][2] == pytest.approx(v[2], rel=1e-12, abs=1e-12)
    assert rb["sigma_max"][3] == max(r.width for r in ref.rules)


@pytest.mark.parametrize("n_rules", [10, 100, 1000])
def test_membership_evaluation_count(n_rules):
    """Complexity (method.md §5): n_evals <= FR + ceil(log2 N) + 3 with uniform widths."""
    rb = build(n_rules)
    bound_log = math.ceil(math.log2(n_rules)) + 3
    queries = np.random.default_rng(1).uniform(-5.0, 3.0 * n_rules + 5.0, 400)
    for x in queries:
        n_before = rb["n_rules"][0]
        _, n_evals, status = call(rb, 0, x, offset=0.1, width=1.0)
        assert status == OK
        assert n_evals <= rb["acc_n"][0] + bound_log
        assert rb["n_rules"][0] - n_before <= 1
    assert rb["n_rules"][0] < 2048


# --- capacity -----------------------------------------------------------------------------------


def test_capacity():
    """Capacity (method.md §5): growth stops at cap, status 1, F_hat = 0 when nothing fires, no NaN."""
    rb = empty_rule_bases(3)
    results = [call(rb, 0, x, step=k) for k, x in enumerate([0.0, 100.0, 200.0, 300.0, 400.0])]
    assert [r[2] for r in results] == [OK, OK, OK, RULES_FULL, RULES_FULL]
    assert rb["n_rules"][0] == 3
    for F_hat, _, _ in results:
        assert F_hat == 0.0 and math.isfinite(F_hat)
    assert rb["acc_n"][0] == 0
    rb["theta"][0, :3] = [1.0, 2.0, 3.0]
    F_hat, _, status = call(rb, 0, 400.0)
    assert (F_hat, status, rb["acc_n"][0]) == (0.0, RULES_FULL, 0)
    F_hat, _, status = call(rb, 0, 105.5)  # growth needed (mu = e^-1 < Mt) but a rule still fires
    assert status == RULES_FULL and rb["acc_n"][0] == 1 and F_hat == 2.0
    F_hat, _, status = call(rb, 0, 100.2)  # no growth needed: ok even when full
    assert status == OK and F_hat == 2.0


def test_nonfinite_input():
    """Alg. 1 guard: a non-finite input accesses nothing, grows nothing and returns BAD_INPUT."""
    rb = empty_rule_bases(8)
    call(rb, 0, 1.0)
    for x in (math.nan, math.inf, -math.inf):
        assert call(rb, 0, x) == (0.0, 0, BAD_INPUT)
        assert rb["n_rules"][0] == 1 and rb["acc_n"][0] == 0


# --- eq. (12) -----------------------------------------------------------------------------------


def test_adapt_only_accessed():
    """eq. (12): adapt changes only the accessed rules, by gamma_dt * s * zeta."""
    rb = empty_rule_bases(8)
    for k, c in enumerate([0.0, 3.0, 6.0, 9.0, 30.0]):
        grow_rule(0, c, 0.0, 5.0, k, rule_base(rb))
    theta0 = np.array([0.3, -1.0, 2.0, 0.7, 5.0])
    rb["theta"][0, :5] = theta0
    call(rb, 0, 4.0)
    n = rb["acc_n"][0]
    pos = rb["acc_idx"][0, :n].copy()
    zeta = rb["acc_zeta"][0, :n].copy()
    assert pos.tolist() == [0, 1, 2, 3] and rb["n_rules"][0] == 5  # rule at 30 not accessed, no growth
    adapt(0, -0.8, 2e-3, rule_base(rb))
    want = theta0.copy()
    want[pos] += 2e-3 * -0.8 * zeta
    np.testing.assert_array_equal(rb["theta"][0, :5], want)
    assert not rb["theta"][0, 5:].any() and not rb["theta"][1:].any()


# --- offset sanity ------------------------------------------------------------------------------


def test_offset_sanity_rule():
    """Offset sanity (method.md §5): |offset| < width sqrt(ln(1/Mt)); paper pair sane."""
    assert offset_is_sane(0.5, 5.0, 0.5)
    assert offset_is_sane(-0.5, 5.0, 0.5)
    limit = 5.0 * math.sqrt(math.log(2.0))
    assert not offset_is_sane(limit, 5.0, 0.5)
    assert not offset_is_sane(-limit * 1.01, 5.0, 0.5)
    assert not offset_is_sane(0.5, 0.0, 0.5) and not offset_is_sane(0.5, 5.0, 1.0)


@pytest.mark.parametrize(
    ("offset", "sane"), [(0.5, True), (5.0 * math.sqrt(math.log(2.0)) * 1.05, False), (5.0, False)]
)
def test_offset_sanity_failure_mode(offset, sane):
    """Offset sanity: an insane pair misses its own input, so a constant input adds a rule every call."""
    assert offset_is_sane(offset, 5.0, MT) is sane
    rb = empty_rule_bases(64)
    for step in range(10):
        call(rb, 0, 1.0, offset=offset, width=5.0, step=step)
    assert rb["n_rules"][0] == (1 if sane else 10)
