"""The one-step stability margin ρ of method.md §10 (omr_core.margin) and how the engine records it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from omr_core import _kernel as K
from omr_core import margin as mg
from omr_core.config import RunConfig
from omr_core.disturbances import FrictionChange, InertiaStep, MassStep
from omr_core.dynamics import inertia_matrix
from omr_core.engine import Simulation
from omr_core.fuzzy import membership, rule_base
from omr_core.scenarios import get_preset

from .helpers import preset, run


def lanes_with(cfg, **update):
    """The configuration with every lane updated."""
    return cfg.model_copy(update={"lanes": [lane.model_copy(update=update) for lane in cfg.lanes]})


def kernel_args(sim, lane):
    """jacobian_terms's arguments for a lane at the simulation's current step: (t, the lane's K.LaneArgs)."""
    return sim.time, sim.lane_args(sim.lanes[lane])


def accessed(sim, lane):
    """Per wheel: positions and ζ of the rules with μ > Mt1 at the current ω (Alg. 1, step 4)."""
    L = sim.lanes[lane]
    r, Mt1 = L.rules, L.config.Mt1
    out = []
    for i in range(4):
        x = L.state[3 + i]
        pos = [k for k in range(r["n_rules"][i]) if membership(x, r["centres"][i, k], r["widths"][i, k]) > Mt1]
        mu = np.array([membership(x, r["centres"][i, k], r["widths"][i, k]) for k in pos])
        out.append((pos, mu / mu.sum() if pos else mu))
    return out


def one_step(sim, lane, x, acc):
    """The compiled closed-loop step (``_kernel.advance_lane``, one step) applied to the full state x, on copies.

    x = (q, ω, ω_d,k−1, θ of the accessed rules wheel by wheel); returns the same layout after the step.
    """
    L = sim.lanes[lane]
    rules = {k: v.copy() for k, v in L.rules.items()}
    state = x[:7].copy()
    prev = x[7:11].copy()
    j = 11
    for i, (pos, _) in enumerate(acc):
        for k in pos:
            rules["theta"][i, k] = x[j]
            j += 1
    n_before = rules["n_rules"].copy()
    qw = np.empty((1, 7))
    rows = np.empty((2, K.N_COL))
    args = sim.lane_args(L)._replace(
        lp=L.lp.copy(), plan=L.plan.copy(), state=state, omega_d_prev=prev, tau_prev=L.tau_prev.copy(),
        acc=L.acc.copy(), rules=rule_base(rules),
    )  # fmt: skip
    done, _, bits = K.advance_lane(sim.step_index, 1, 10**9, args, np.empty((0, 7)), qw, rows)
    assert done == 1 and bits == 0 and (rules["n_rules"] == n_before).all(), "the step grew a rule: pick another state"
    out = [state, prev] + [rules["theta"][i, pos] for i, (pos, _) in enumerate(acc)]
    return np.concatenate(out)


def full_state(sim, lane, acc):
    """The lane's full state (q, ω, ω_d,k−1, accessed θ)."""
    L = sim.lanes[lane]
    return np.concatenate([L.state, L.omega_d_prev] + [L.rules["theta"][i, pos] for i, (pos, _) in enumerate(acc)])


def fd_jacobian(sim, lane, acc):
    """Central finite differences of the compiled step over the full state."""
    x0 = full_state(sim, lane, acc)
    n = x0.size
    J = np.empty((n, n))
    for c in range(n):
        h = 1e-6 * max(1.0, abs(x0[c]))
        xp, xm = x0.copy(), x0.copy()
        xp[c] += h
        xm[c] -= h
        J[:, c] = (one_step(sim, lane, xp, acc) - one_step(sim, lane, xm, acc)) / (2 * h)
    return J


def quotient_maps(acc, sofnn):
    """L (full → reduced: α_i = ζ_iᵀθ_i) and C (reduced → full: θ_i = α_i ζ_i/|ζ_i|²) of the module docstring."""
    n_theta = sum(len(pos) for pos, _ in acc)
    wheels = [i for i, (pos, _) in enumerate(acc) if sofnn and pos]
    Lm = np.zeros((11 + len(wheels), 11 + n_theta))
    Cm = np.zeros((11 + n_theta, 11 + len(wheels)))
    Lm[:11, :11] = Cm[:11, :11] = np.eye(11)
    j = 11
    for i, (pos, zeta) in enumerate(acc):
        if i in wheels:
            a = 11 + wheels.index(i)
            Lm[a, j : j + len(pos)] = zeta
            Cm[j : j + len(pos), a] = zeta / (zeta @ zeta)
        j += len(pos)
    return Lm, Cm


def mid_run(name="fig8_figure_eight", t=1.0, **lane_update):
    """A simulation advanced to about t, with the lanes updated."""
    cfg = lanes_with(get_preset(name), **lane_update) if lane_update else get_preset(name)
    sim = Simulation(cfg)
    sim.advance(int(round(t / sim.dt)) + 37)
    return sim


@pytest.mark.parametrize(
    "name, lane, gyroscopic, reading, plant",
    [
        ("fig12_large_figure_eight", 1, False, "A", None),  # eq. (30): several rules fire at once
        ("fig12_large_figure_eight", 0, False, "A", None),
        ("fig8_figure_eight", 1, True, "C", None),
        ("fig12_large_figure_eight", 1, False, "B", None),
        ("fig8_figure_eight", 1, False, "A", FrictionChange(mu=10.0)),  # the plant no longer the controller's model
        ("fig8_figure_eight", 0, True, "A", MassStep(m=25.0)),
        ("fig12_large_figure_eight", 1, False, "A", InertiaStep(Iz=0.9)),
    ],
)
def test_analytic_jacobian_matches_finite_differences_of_the_compiled_step(name, lane, gyroscopic, reading, plant):
    """The analytic Jacobian (quotient by θ ⊥ ζ) equals central differences of _kernel.advance_lane, one step, also
    after a disturbance has changed the plant (its M⁻¹ and friction differ from the controller's model)."""
    cfg = get_preset(name)
    sc = cfg.scenario.model_copy(
        update={
            "robot": cfg.scenario.robot.model_copy(update={"gyroscopic": gyroscopic}),
            "uncertainty": cfg.scenario.uncertainty.model_copy(update={"reading": reading}),
        }
    )
    sim = Simulation(cfg.model_copy(update={"scenario": sc}))
    sim.advance(30_037 if name == "fig12_large_figure_eight" else 10_037)
    if plant is not None:
        sim.disturb(plant)
        sim.advance(3)
    sofnn = sim.lanes[lane].config.controller == "sofnn_smc"
    acc = accessed(sim, lane) if sofnn else [([], np.zeros(0))] * 4
    J_full = fd_jacobian(sim, lane, acc)
    Lm, Cm = quotient_maps(acc, sofnn)
    J_red = Lm @ J_full @ Cm
    J = mg.step_jacobian(*kernel_args(sim, lane))
    assert J.shape == J_red.shape
    np.testing.assert_allclose(J, J_red, rtol=1e-5, atol=1e-6)
    if sofnn:  # θ ⊥ ζ is invariant with eigenvalue 1, which the quotient removes
        i = max(range(4), key=lambda w: len(acc[w][0]))
        pos, zeta = acc[i]
        if name == "fig12_large_figure_eight":
            assert len(pos) >= 2, "pick a state with two rules firing on a wheel"
        start = 11 + sum(len(acc[w][0]) for w in range(i))
        perp = np.zeros(J_full.shape[0])
        perp[start : start + len(pos)] = np.linalg.svd(zeta[None, :])[2][1]
        np.testing.assert_allclose(J_full @ perp, perp, atol=1e-6)


def test_spectral_radius_and_terms_against_numpy():
    """ρ is numpy's spectral radius of the same matrix, and the contributions sum to λ* − 1."""
    sim = mid_run(t=2.0)
    for lane in range(2):
        m = sim.margin(lane)
        J = mg.step_jacobian(*kernel_args(sim, lane))
        lam = np.linalg.eigvals(J)
        assert m.rho == pytest.approx(np.abs(lam).max(), rel=1e-10)
        assert np.min(np.abs(lam - m.eigenvalue)) < 1e-9
        assert 1 + sum(m.contributions.values()) == pytest.approx(m.eigenvalue, abs=1e-9)
        fast = np.abs(lam[np.abs(lam - 1) > mg.FAST])
        assert m.rho_fast == pytest.approx(fast.max() if fast.size else 0.0, rel=1e-10)


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(1, 15),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(0.0, 6.0),
    near_identity=st.booleans(),
)
def test_eigenvalues_match_lapack(n, seed, spread, near_identity):
    """The compiled QR eigenvalues equal LAPACK's (numpy.linalg.eigvals), also for badly scaled matrices."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-spread, spread, size=(n, n))
    if near_identity:
        A = np.eye(n) + 1e-3 * A
    lam, ok = mg.eigenvalues(A)
    ref = np.linalg.eigvals(A)
    assert ok
    scale = max(1.0, np.abs(ref).max())
    assert max(np.min(np.abs(ref - x)) for x in lam) <= 1e-7 * scale
    assert abs(np.abs(lam).max() - np.abs(ref).max()) <= 1e-9 * scale


@settings(max_examples=60, deadline=None)
@given(h=st.floats(1.0, 500.0), Iw=st.floats(1e-3, 0.05), dt=st.floats(1e-5, 5e-4))
def test_decoupled_inner_loop_has_the_explicit_euler_eigenvalues(h, Iw, dt):
    """No outer gain, a resting reference, no F, SMC: the wheel modes are 1 − dt·h·λ(M⁻¹), the rest 1 and 0.

    In particular the null mode d gives |1 − dt·h/Iw| (method.md §10), the scalar explicit-Euler factor.
    """
    cfg = get_preset("fig8_figure_eight")
    traj = cfg.scenario.trajectory.model_copy(update={"amp_x": 0.0, "amp_y": 0.0})
    robot = cfg.scenario.robot.model_copy(update={"Iw": Iw})
    unc = cfg.scenario.uncertainty.model_copy(update={"reading": "none"})
    sc = cfg.scenario.model_copy(update={"trajectory": traj, "robot": robot, "uncertainty": unc, "dt": dt})
    lane = cfg.lanes[0].model_copy(update={"controller": "smc", "H": [h] * 4, "k1": 0.0, "k2": 0.0, "k3": 0.0})
    sim = Simulation(cfg.model_copy(update={"scenario": sc, "lanes": [lane]}))
    r = robot
    mu = np.linalg.eigvalsh(inertia_matrix(r.R, r.lx, r.ly, r.m, r.Iz, r.Iw))
    wheel = 1 - dt * h / mu
    expected = np.sort_complex(np.concatenate([wheel, [1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]]).astype(complex))
    lam = np.sort_complex(np.linalg.eigvals(mg.step_jacobian(*kernel_args(sim, 0))))
    np.testing.assert_allclose(lam, expected, atol=1e-9)
    m = sim.margin(0)
    assert m.rho == pytest.approx(max(1.0, np.abs(wheel).max()), rel=1e-9)
    assert abs(1 - dt * h / Iw) <= m.rho + 1e-12  # the null mode d, eigenvalue 1/Iw of M⁻¹
    assert m.term == "inner gain" if m.rho_fast > 0.0 else m.rho == 1.0


def test_defaults_stay_below_one_on_eq_28():
    """method.md §10: at the defaults on eq. (28) ρ < 1 at every check, both lanes, the whole 8π."""
    sim = run(preset("fig8_figure_eight"))
    for lane in range(2):
        s = sim.margin_summary(lane)
        assert sim.lanes[lane].status == "finished"
        births = {b for wheel in sim.rule_bases(lane) for b in wheel["born"]}  # one check after each birth step
        assert sim.margins(lane)["rho"].size == len(range(1, sim.total_steps, sim.margin_every)) + len(births)
        assert s["first_above_1"] is None and s["max"] < 1.0
        assert s["first_alarm"] is None and s["max_rate"] < mg.RATE_LIMIT
        m = sim.margins(lane)
        assert not mg.alarms(m["rho_bar"], sim.dt).any()


def test_h99_exceeds_one_before_it_diverges_on_eq_28():
    """H = 99 (inner ratio 1.98 < 2) diverges on eq. (28) at about 0.92 s; ρ exceeds 1 and the alarm fires at a
    check before that, and the reason cites the margin and its term."""
    sim = run(lanes_with(preset("fig8_figure_eight", horizon=2.0), H=[99.0] * 4))
    smc = sim.lanes[0]
    assert smc.status == "diverged"
    t_div = smc.kernel_steps * sim.dt
    assert 0.8 < t_div < 1.0
    s = sim.margin_summary(0)
    assert s["first_above_1"] is not None and s["first_above_1"] < t_div and s["max"] > 1.0
    assert s["max_term"] == "inner gain"
    assert s["first_alarm"] is not None and s["first_alarm"] < t_div and s["max_rate"] > mg.RATE_LIMIT
    assert "the stability margin warned at t = " in smc.reason and f"{s['alarm_term']} (" in smc.reason
    assert "lower H or dt" in smc.reason


def test_margin_checks_do_not_change_the_run():
    """The checks read the state only: the digest is the one of a run without them."""
    a = run(preset("fig8_figure_eight", horizon=0.5, margin_rate=0.0))
    b = run(preset("fig8_figure_eight", horizon=0.5, margin_rate=50.0))
    assert a.digest() == b.digest()
    np.testing.assert_array_equal(a.recorder.rows, b.recorder.rows)
    assert a.margins(0)["t"].size == 0 and b.margins(0)["t"].size == len(range(1, b.total_steps, b.margin_every))


def test_checks_sit_at_fixed_steps_whatever_the_chunking():
    """Checks before steps 1 + m·margin_every and after every step that grew a rule, identical when the run is
    advanced in odd chunks."""
    a = run(preset("fig8_figure_eight", horizon=0.5, margin_rate=20.0))
    b = Simulation(preset("fig8_figure_eight", horizon=0.5, margin_rate=20.0))
    for n in (1, 7, 333, 50, 4609, 1):
        b.advance(n)
    b.run_to_end()
    for lane in range(2):
        ma, mb = a.margins(lane), b.margins(lane)
        np.testing.assert_array_equal(ma["t"], mb["t"])
        np.testing.assert_array_equal(ma["rho"], mb["rho"])
        regular = list(range(1, a.total_steps, a.margin_every))
        after_births = [b + 1 for b in {b for wheel in a.rule_bases(lane) for b in wheel["born"]}]
        np.testing.assert_allclose(ma["t"], np.array(sorted(regular + after_births)) * a.dt)


def test_alarm_thresholds_per_step():
    """The alarm, on ρ̄ alone: far over the per-step limit, or not finite, at once; a little over it, only when the
    previous regular check was over it too (that phase held for a check period); the limit is ln ρ̄ ≤ min(0.03,
    300·dt) per step."""
    for dt in (5e-5, 1e-4, 2.5e-3):
        lim = mg.alarm_rho(dt)
        mild = lim * (1 + 1e-9)
        assert math.log(lim) == pytest.approx(min(0.03, 300.0 * dt))
        assert not mg.alarm_at(lim * (1 - 1e-9), True, dt)
        assert not mg.alarm_at(mild, False, dt)  # a mild excess, first check: not yet
        assert mg.alarm_at(mild, True, dt)  # ... held for a second check: alarm
        assert mg.alarm_at(math.inf, False, dt) and mg.alarm_at(math.nan, False, dt)
        big = math.exp(3.01 * math.log(lim))  # far over the limit: at once
        assert mg.alarm_at(big, False, dt)
        assert not mg.alarm_at(math.exp(2.9 * math.log(lim)), False, dt)
        assert mg.over(mild, dt) and not mg.over(lim * (1 - 1e-9), dt)
    # at dt = 2.5e-3 a fixed 300/s would have needed ρ̄ > 2.1 per step; per step it is 3 %
    assert mg.alarm_rho(2.5e-3) == pytest.approx(math.exp(0.03))
    bar = np.array([1.05, 1.05, 0.9, 1.04, 1.04, 1.04])
    np.testing.assert_array_equal(mg.alarms(bar, 1e-4), [False, True, False, False, True, True])
    # a birth check (not regular) does not pass its state on: births over the limit milliseconds apart stay quiet,
    # until two regular checks in a row are over it
    r = np.array([0.9, 1.04, 1.04, 1.04, 1.04])
    regular = np.array([True, False, False, True, True])
    np.testing.assert_array_equal(mg.alarms(r, 1e-4, regular), [False, False, False, False, True])
    assert mg.growth_rate(math.exp(0.02), 1e-4) == pytest.approx(200.0)


def test_run_file_records_the_margin_and_reads_files_without_it():
    """Export has each lane's checks and summary (finite, JSON); a version-1 file from before the margin imports."""
    from omr_core.runs import dumps, export_run, load_run

    sim = run(lanes_with(preset("fig8_figure_eight", horizon=1.2), H=[99.0] * 4))
    rec = load_run(dumps(export_run(sim)))
    m = rec.lanes[0].margin
    assert m.t == sim.margins(0)["t"].tolist() and len(m.rho) == len(m.rho_bar) == len(m.term) == len(m.t)
    assert m.first_above_1 == sim.margin_summary(0)["first_above_1"] and m.max > 1.0 and m.max_term == "inner gain"
    assert m.first_alarm == sim.margin_summary(0)["first_alarm"] is not None and m.alarm_term in mg.TERMS
    doc = export_run(sim)
    for lane in doc["lanes"]:
        del lane["margin"]
    old = load_run(dumps(doc))
    assert old.lanes[0].margin.t == [] and old.lanes[0].margin.first_above_1 is None


def fast_block_of(J_red, keep):
    """The (ω, α) rows and columns of a reduced Jacobian (the entries ``keep`` marks, in state order)."""
    idx = np.flatnonzero(keep)
    fast = [a for a, e in enumerate(idx) if mg.X_OMEGA <= e < mg.X_PREV or e >= mg.X_ALPHA]
    return J_red[np.ix_(fast, fast)]


def with_sine_slopes(sim, J_red, w0, dF, slopes):
    """J_red with ∂F_1/∂ω_1 and ∂F_2/∂ω_2 (now ``dF``) set to ``slopes`` (the F-slope entries are −dt M⁻¹ ∂F/∂ω)."""
    J = J_red.copy()
    for w in range(2):
        J[w0 : w0 + 4, w0 + w] += sim.dt * sim.M_inv[:, w] * (dF[w] - slopes[w])
    return J


def reading_a_slopes(sim, lane):
    """∂F_1/∂ω_1 and ∂F_2/∂ω_2 of eq. (29), reading A, by hand."""
    L = sim.lanes[lane]
    w1, w2, t = L.state[3], L.state[4], sim.time
    return np.array([10 * math.cos(w1 + 10 * t), -10 * math.sin(w2 + 5 * t)]) * sim.config.scenario.uncertainty.scale


def independent_envelope(sim, lane, J_red, w0):
    """ρ and ρ̄ by numpy from a finite-difference Jacobian (its ω entries from ``w0``) and eq. (29)'s slopes by
    hand (reading A): ρ̄ takes the sinusoids' slopes at the gain g = 2/π, at the current phase where ρ > 1 and at
    the corners ±g·10·scale, where only the eigenvalues with Re λ < 0 count."""
    g, scale = 2 / math.pi, sim.config.scenario.uncertainty.scale
    dF = reading_a_slopes(sim, lane)
    rho = np.abs(np.linalg.eigvals(J_red)).max()
    current = with_sine_slopes(sim, J_red, w0, dF, g * dF)
    radii = [rho if rho <= 1 + 1e-9 else np.abs(np.linalg.eigvals(current)).max()]
    for c in (-1.0, 1.0):
        lam = np.linalg.eigvals(with_sine_slopes(sim, J_red, w0, dF, [c * g * 10 * scale] * 2))
        radii.append(np.abs(lam[lam.real < 0]).max(initial=0.0))  # the corners count the overshoot modes only
    return rho, max(radii)


@pytest.mark.parametrize(
    "name, lane, t, H, k",
    [
        ("fig12_large_figure_eight", 1, 3.0, 20.0, 3.0),
        ("fig8_figure_eight", 1, 1.0, 60.0, 3.0),
        ("fig8_figure_eight", 0, 0.5, 99.0, 3.0),
        ("fig8_figure_eight", 1, 0.5, 20.0, 150.0),  # dt·k = 0.015: the pose counts
        ("fig12_large_figure_eight", 0, 1.0, 20.0, 400.0),
    ],
)
def test_live_check_against_numpy_on_finite_differences_of_the_compiled_step(name, lane, t, H, k):
    """The engine's live check (ρ and ρ̄ on the whole reduced state, pose included) equals numpy's eigvals of central
    differences of _kernel.advance_lane, with the sinusoids' slopes at 2/π of the current ones and at ±2/π·10·scale
    for ρ̄."""
    sim = mid_run(name, t=t, H=[H] * 4, k1=k, k2=k, k3=k)
    sofnn = sim.lanes[lane].config.controller == "sofnn_smc"
    acc = accessed(sim, lane) if sofnn else [([], np.zeros(0))] * 4
    Lm, Cm = quotient_maps(acc, sofnn)
    J_red = Lm @ fd_jacobian(sim, lane, acc) @ Cm
    assert mg.pose_counts(sim.dt, sim.lanes[lane].lp) == (sim.dt * k >= mg.POSE_KDT)
    if not mg.pose_counts(sim.dt, sim.lanes[lane].lp):  # dt·k < POSE_KDT: the live check takes the ω, α block
        _, keep = mg.jacobian_terms(*kernel_args(sim, lane))
        J_red = fast_block_of(J_red, keep)
    rho_ref, bar_ref = independent_envelope(sim, lane, J_red, 0 if J_red.shape[0] < 11 else mg.X_OMEGA)
    rho, rho_fast, rho_bar, term, ok = mg.margin_check(*kernel_args(sim, lane))
    assert ok and 0 <= term < len(mg.TERMS)
    assert rho == pytest.approx(rho_ref, rel=1e-5) and rho_bar == pytest.approx(bar_ref, rel=1e-5)
    assert rho_fast <= rho


def test_the_engine_records_the_live_check_of_the_state_it_reached():
    """A check recorded before step k holds margin_check of the state the lane had there."""
    sim = Simulation(preset("fig12_large_figure_eight", horizon=2.0))
    k = 1 + 7 * sim.margin_every
    sim.advance(k)
    expected = [mg.margin_check(*kernel_args(sim, j)) for j in range(2)]
    sim.advance(1)
    for j in range(2):
        m = sim.margins(j)
        assert m["t"][-1] == pytest.approx(k * sim.dt)
        rho, rho_fast, rho_bar, term, _ = expected[j]
        np.testing.assert_allclose(
            [m["rho"][-1], m["rho_fast"][-1], m["rho_bar"][-1]], [rho, rho_fast, rho_bar], rtol=1e-6
        )
        assert m["term"][-1] == term


@settings(max_examples=25, deadline=None)
@given(
    t=st.floats(0.2, 3.0),
    H=st.floats(10.0, 99.0),
    Gamma_r=st.sampled_from([2e-4, 2e-5, 7e-6]),
    scale=st.sampled_from([0.0, 0.5, 2.0]),
    lane=st.integers(0, 1),
    k=st.sampled_from([0.0, 3.0, 30.0, 99.0, 100.0, 300.0]),
)
@example(t=0.4375, H=10.0, Gamma_r=2e-5, scale=0.5, lane=1, k=99.0)  # dt·k = 0.0099: 1.04e-3 with POSE_KDT = 0.01
def test_envelope_properties(t, H, Gamma_r, scale, lane, k):
    """ρ̄ ≥ ρ where ρ ≤ 1, and there taking the current phase's slopes at the gain g too would not lift ρ̄ past 1
    (the shortcut of envelope_numbers); ρ̄ = ρ without the sinusoids (scale 0); ρ is that of the whole reduced state
    where the pose counts (dt·k ≥ POSE_KDT), and below that the whole state's exceeds max(1, the ω, α block's) by
    less than 1e-3."""
    cfg = lanes_with(get_preset("fig8_figure_eight"), H=[H] * 4, Gamma_r=Gamma_r, k1=k, k2=k, k3=k)
    unc = cfg.scenario.uncertainty.model_copy(update={"scale": scale})
    sim = Simulation(cfg.model_copy(update={"scenario": cfg.scenario.model_copy(update={"uncertainty": unc})}))
    sim.advance(int(round(t / sim.dt)))
    if sim.lanes[lane].status == "diverged":
        return
    rho, _, rho_bar, _, ok = mg.margin_check(*kernel_args(sim, lane))
    assert ok and (rho_bar >= rho or rho > 1.0)
    if scale == 0.0:
        assert rho_bar == rho
    J = mg.step_jacobian(*kernel_args(sim, lane))
    full = np.abs(np.linalg.eigvals(J)).max()
    if rho <= 1.0:
        pose = mg.pose_counts(sim.dt, sim.lanes[lane].lp)
        Jb = J if pose else fast_block_of(J, mg.jacobian_terms(*kernel_args(sim, lane))[1])
        dF = reading_a_slopes(sim, lane)
        current = with_sine_slopes(sim, Jb, mg.X_OMEGA if pose else 0, dF, 2 / math.pi * dF)
        current = np.abs(np.linalg.eigvals(current))
        assert current.max() - max(rho_bar, 1.0) < 1e-6
    if mg.pose_counts(sim.dt, sim.lanes[lane].lp):
        assert rho == pytest.approx(full, rel=1e-6)
    else:  # the pose modes sit at 1 − dt·k ≤ 1; they cannot lift a growth past the block's
        assert full - max(rho, 1.0) < 1e-3


def test_the_lapack_fallback_records_the_full_margin_without_envelope():
    """When the compiled eigenvalues fail the engine records the full margin (LAPACK), with ρ̄ = ρ."""
    sim = mid_run(t=0.5)
    lane = sim.lanes[1]
    n = lane.margin.n
    sim._check_margin(lane, sim.step_index)
    full = sim.margin(1)
    m = sim.margins(1)
    assert lane.margin.n == n + 1 and m["t"][-1] == pytest.approx(sim.time)
    assert m["rho"][-1] == pytest.approx(full.rho, rel=1e-6) and m["rho_bar"][-1] == m["rho"][-1]
    assert mg.TERMS[m["term"][-1]] == full.term


def test_a_rule_birth_that_starts_an_escape_is_warned_before_the_divergence():
    """Reading C on eq. (28), defaults otherwise: a rule born mid-run takes half the normalised weight, F̂ drops,
    and with F3 = 4ω3² the lane escapes within milliseconds. No frozen-rule linearisation sees it; the check after
    the birth runs a copy of the lane ahead (margin.LOOK_AHEAD) and warns at the birth, before the divergence."""
    cfg = get_preset("fig8_figure_eight")
    unc = cfg.scenario.uncertainty.model_copy(update={"reading": "C"})
    sofnn = [lane for lane in cfg.lanes if lane.controller == "sofnn_smc"]
    cfg = cfg.model_copy(
        update={"scenario": cfg.scenario.model_copy(update={"uncertainty": unc, "horizon": 8.0}), "lanes": sofnn}
    )
    sim = run(cfg)
    lane = sim.lanes[0]
    assert lane.status == "diverged"
    t_div = lane.kernel_steps * sim.dt
    assert t_div > 1.0, "a mid-run escape, not a start-up one"
    series = lane.margin
    assert series.alarm_escape and series.first_alarm is not None and series.first_alarm < t_div
    births = {b for wheel in sim.rule_bases(0) for b in wheel["born"]}
    assert round(series.first_alarm / sim.dt) - 1 in births  # the alarm is the check right after a birth
    m = sim.margins(0)
    at = np.flatnonzero(np.round(m["t"] / sim.dt) == series.first_alarm_step)
    assert at.size and math.isinf(m["rho_bar"][at[0]])
    assert "a rule born there started an escape" in lane.reason
    # the regular checks alone (no birth checks: the series without the rows after births) saw no alarm before it
    regular = np.isin(np.round(m["t"] / sim.dt).astype(int), list(range(1, sim.total_steps, sim.margin_every)))
    assert not mg.alarms(m["rho_bar"][regular], sim.dt)[m["t"][regular] < t_div].any()


def test_a_phase_of_f_that_grows_for_a_while_does_not_warn():
    """The circle preset with F ramped to ×1.9 (a held-out lane of benchmarks/stability_skill.py, seed 7): at
    single checks ρ at the current phase of F grows more than 3 % per step (the old alarm fired there at once, at
    8.0 s), yet the lane keeps tracking; no regular check confirms it at the next, and the page stays quiet."""
    cfg = get_preset("fig16_circle_preview")
    lane = next(ln for ln in cfg.lanes if ln.controller == "sofnn_smc").model_copy(
        update={"H": [11.2] * 4, "Gamma_r": 7.6e-4}
    )
    data = {
        **cfg.model_dump(),
        "scenario": cfg.scenario.model_copy(update={"dt": 3.4e-4}).model_dump(),
        "lanes": [lane.model_dump()],
        "disturbances": [{"at": 5.3, "disturbance": {"kind": "scale", "factor": 1.9, "ramp": 2.0}}],
    }
    sim = run(RunConfig.model_validate(data))
    T = sim.config.scenario.horizon
    assert sim.lanes[0].status == "finished" and sim.metrics(0, T / 2, T)["rms_e_p"] < 0.005
    m = sim.margins(0)
    assert (np.log(m["rho"]) > mg.step_limit(sim.dt)).any()  # the current phase grew past the limit at a check
    assert sim.lanes[0].margin.first_alarm is None and sim.lanes[0].margin.level != "unstable"


@settings(max_examples=100, deadline=None)
@given(w=st.floats(-200.0, 200.0), t=st.floats(0.0, 30.0), scale=st.floats(0.1, 3.0), reading=st.sampled_from("ABC"))
def test_the_sinusoids_slope_at_an_amplitude_of_half_pi_is_two_over_pi_of_it(w, t, scale, reading):
    """ρ̄'s gain for F's sinusoids (margin.SINE_GAIN): a two-step oscillation ω ± A of wheel 1 or 2 sees the secant
    (F(ω + A) − F(ω − A)) / 2A of eq. (29), which is sin(A)/A times the slope ∂F/∂ω at ω; at A = π/2, 2/π."""
    from omr_core.dynamics import READINGS, uncertainty, uncertainty_slope

    code = READINGS[reading]
    A = math.pi / 2
    omega = np.array([w, -0.7 * w, 3.0, -2.0])
    slope = np.empty(4)
    uncertainty_slope(omega, t, code, scale, slope)
    for i in range(2):
        F = []
        for sign in (1.0, -1.0):
            x = omega.copy()
            x[i] += sign * A
            out = np.empty(4)
            uncertainty(x, t, code, scale, out)
            F.append(out[i])
        secant = (F[0] - F[1]) / (2 * A)
        assert secant == pytest.approx(mg.SINE_GAIN * slope[i], abs=1e-9 * scale)
    assert mg.SINE_GAIN == pytest.approx(math.sin(A) / A)


def test_growth_that_only_the_sinusoids_full_slope_drives_does_not_warn():
    """The line preset, SOFNN-SMC without preview at dt = 1.33e-4 with H = 5.86 and F stepped to ×1.88 at 1.18 s,
    a held-out lane of benchmarks/stability_skill.py (seed 7): F_1's slope, up to 18.8 N·m·s/rad at full value,
    makes the effective gain H + ∂F/∂ω negative, and at a check the Jacobian's ρ grew 12 % per step (the alarm
    fired there at once, at 2.3 s), yet the lane keeps tracking. A drift of π/2 rad/s already sees only 2/π of that
    slope (the sinusoid is bounded), and with it ρ̄ stays within the limit: no alarm."""
    cfg = get_preset("fig15_line_preview")
    lane = next(ln for ln in cfg.lanes if not ln.preview).model_copy(
        update={"H": [5.855711424839272] * 4, "Gamma_r": 2.0309671158492482e-4}
    )
    data = {
        **cfg.model_dump(),
        "scenario": cfg.scenario.model_copy(update={"dt": 1.3332340052603977e-4}).model_dump(),
        "lanes": [lane.model_dump()],
        "disturbances": [{"at": 1.1772351083651433, "disturbance": {"kind": "scale", "factor": 1.8815218568406358}}],
    }
    sim = run(RunConfig.model_validate(data))
    T = sim.config.scenario.horizon
    assert sim.lanes[0].status == "finished" and sim.metrics(0, T / 2, T)["rms_e_p"] < 0.005
    m = sim.margins(0)
    assert (np.log(m["rho"]) > mg.BAR_IMMEDIATE * mg.step_limit(sim.dt)).any()  # the full slope: far over the limit
    regular = (np.round(m["t"] / sim.dt).astype(int) - 1) % sim.margin_every == 0
    assert sim.lanes[0].margin.first_alarm is None and not mg.alarms(m["rho_bar"], sim.dt, regular).any()
