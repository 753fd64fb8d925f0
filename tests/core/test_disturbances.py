"""Live disturbances (omr_core/disturbances.py): each one's effect against its equation, noise, replay, presets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from omr_core import _kernel as K
from omr_core.config import ConfigError, RobotConfig, RunConfig, UncertaintyConfig
from omr_core.disturbances import (
    INERTIA_MAX,
    MASS_MAX,
    MU_MAX,
    RAMP_PERIOD,
    SCALE_MAX,
    FrictionChange,
    InertiaStep,
    Kick,
    MassStep,
    Noise,
    Ramp,
    ScaleChange,
    ScheduledDisturbance,
    kick_delta,
    noise_block,
)
from omr_core.dynamics import inertia_matrix, uncertainty
from omr_core.engine import Simulation
from omr_core.kinematics import jacobian_pinv
from omr_core.runs import dumps, export_run, load_run, replay
from omr_core.scenarios import get_preset

from .helpers import preset, run


def every_step(horizon=0.05, **kw):
    """The Fig. 8 race recording every step (decim = 1), so one step can be checked against eq. (4)."""
    return preset("fig8_figure_eight", horizon=horizon, record_rate=1e4, **kw)


def _le(model, name):
    return next(m.le for m in model.model_fields[name].metadata if hasattr(m, "le"))


def test_plant_bounds_are_the_configs():
    """One fact, two places: the disturbance bounds equal RobotConfig's m, Iz, μ and UncertaintyConfig's scale."""
    assert (MASS_MAX, INERTIA_MAX, MU_MAX) == (_le(RobotConfig, "m"), _le(RobotConfig, "Iz"), _le(RobotConfig, "mu"))
    assert SCALE_MAX == _le(UncertaintyConfig, "scale")


# --- kick -----------------------------------------------------------------------------------------


def _kick_dv(m, Iz, Iw, theta, impulse, direction, yaw):
    r = RobotConfig()
    J_plus = jacobian_pinv(r.R, r.lx, r.ly)
    M_inv = np.linalg.inv(inertia_matrix(r.R, r.lx, r.ly, m, Iz, Iw))
    dw = kick_delta(M_inv, J_plus, theta, Kick(impulse=impulse, direction=direction, yaw_impulse=yaw))
    return r, J_plus @ dw


@settings(max_examples=60, deadline=None)
@given(
    m=st.floats(0.5, 100.0),
    Iz=st.floats(0.01, 10.0),
    Iw=st.floats(1e-5, 0.1),
    theta=st.floats(-math.pi, math.pi),
    impulse=st.floats(0.0, 100.0),
    direction=st.floats(-360.0, 360.0),
    yaw=st.floats(-10.0, 10.0),
)
def test_kick_velocity_jump(m, Iz, Iw, theta, impulse, direction, yaw):
    """Kick: Δv = J⁺M⁻¹J⁺ᵀ(R(θ)ᵀp, L_z) = (R(θ)ᵀp / (m + 4Iw/R²), L_z / (Iz + 4IwL²/R²)) (docs/internals.md §3.2)."""
    r, dv = _kick_dv(m, Iz, Iw, theta, impulse, direction, yaw)
    L = r.lx + r.ly
    phi = math.radians(direction)
    world = np.array(
        [math.cos(theta) * dv[0] - math.sin(theta) * dv[1], math.sin(theta) * dv[0] + math.cos(theta) * dv[1]]
    )
    m_eff = m + 4 * Iw / r.R**2
    np.testing.assert_allclose(world, impulse / m_eff * np.array([math.cos(phi), math.sin(phi)]), atol=1e-9, rtol=1e-9)
    assert dv[2] == pytest.approx(yaw / (Iz + 4 * Iw * L**2 / r.R**2), rel=1e-9, abs=1e-9)


def test_kick_is_p_over_m_without_wheel_inertia():
    """As Iw → 0 the kick's velocity jump is the brief's Δv = p/m in the world frame."""
    _, dv = _kick_dv(10.0, 0.3, 1e-9, 0.0, 2.0, 90.0, 0.0)
    np.testing.assert_allclose(dv, [0.0, 0.2, 0.0], atol=1e-6)  # M is near singular as Iw → 0 (null mode)


def test_kick_in_the_engine_adds_delta_omega_before_its_step():
    """sim.disturb(kick): ω jumps by Δω of the plant's M at the current θ, recorded with its step; q is unchanged."""
    sim = Simulation(every_step())
    sim.advance(123)
    before = [lane.state.copy() for lane in sim.lanes]
    kick = Kick(impulse=3.0, direction=30.0, yaw_impulse=0.5)
    applied = sim.disturb(kick, lanes=[1])
    assert (applied.step, applied.lanes) == (123, (1,))
    np.testing.assert_array_equal(sim.lanes[0].state, before[0])
    expect = before[1][3:] + kick_delta(sim.M_inv, sim.J_plus, before[1][2], kick)
    np.testing.assert_array_equal(sim.lanes[1].state[3:], expect)
    np.testing.assert_array_equal(sim.lanes[1].state[:3], before[1][:3])


# --- plant steps and ramps against eq. (4) ---------------------------------------------------------


def _wheel_step_residual(sim, j, k, m, Iz, mu):
    """ω_{k+1} − [ω_k + dt M_p⁻¹(τ_k − μ ω_k − F_k)] from the recorded rows of steps k and k+1, eq. (4)."""
    S = sim.samples()
    r = sim.config.scenario.robot
    M_inv = np.linalg.inv(inertia_matrix(r.R, r.lx, r.ly, m, Iz, r.Iw))
    w = np.array([S[f"L{j}.omega{i}"][k] for i in range(1, 5)])
    tau = np.array([S[f"L{j}.tau{i}"][k] for i in range(1, 5)])
    F = np.array([S[f"L{j}.F{i}"][k] for i in range(1, 5)])
    w1 = np.array([S[f"L{j}.omega{i}"][k + 1] for i in range(1, 5)])
    return w1 - (w + sim.dt * M_inv @ (tau - mu * w - F))


@pytest.mark.parametrize(
    ("disturbance", "m", "Iz", "mu"),
    [
        (MassStep(m=20.0), 20.0, 0.3, 0.05),
        (InertiaStep(Iz=1.2), 10.0, 1.2, 0.05),
        (FrictionChange(mu=0.8), 10.0, 0.3, 0.8),
    ],
)
def test_plant_step_follows_eq4_with_the_new_plant(disturbance, m, Iz, mu):
    """Mass, inertia, friction steps: after the step ω follows eq. (4) with the plant's M and μ, not the nominal."""
    sim = Simulation(every_step())
    sim.advance(200)
    sim.disturb(disturbance)
    sim.advance(10)
    for j in range(2):
        assert np.abs(_wheel_step_residual(sim, j, 203, m, Iz, mu)).max() < 1e-12
        assert np.abs(_wheel_step_residual(sim, j, 203, 10.0, 0.3, 0.05)).max() > 1e-9  # the nominal plant misses
    np.testing.assert_array_equal(sim.M, inertia_matrix(0.05, 0.2, 0.15, 10.0, 0.3, 0.005))  # controller's M


def _recorded_factor(sim, j, k):
    """F_k recorded / (scale · F of eq. (29) at the recorded ω_k, t_k): the lane's uncertainty factor at step k."""
    S = sim.samples()
    w = np.array([S[f"L{j}.omega{i}"][k] for i in range(1, 5)])
    F = np.empty(4)
    uncertainty(w, S["t"][k], 1, sim.config.scenario.uncertainty.scale, F)
    return S[f"L{j}.F3"][k] / F[2]  # wheel 3: 4 ω3, never zero while moving


def test_scale_step_and_ramp_staircase():
    """Scale: a step multiplies F (eq. (29)) at once; a ramp is the staircase of Ramp.value every 10 ms."""
    sim = Simulation(every_step(horizon=0.2))
    sim.advance(100)
    sim.disturb(ScaleChange(factor=3.0), lanes=[0])
    sim.disturb(ScaleChange(factor=2.0, ramp=0.05), lanes=[1])
    sim.advance(1000)
    period = round(RAMP_PERIOD / sim.dt)
    ramp = Ramp(100, 500, period, 1.0, 2.0)
    for k in (100, 150, 199, 200, 250, 399, 400, 599, 600, 601, 900):
        assert _recorded_factor(sim, 0, k) == pytest.approx(3.0, rel=1e-12)
        assert _recorded_factor(sim, 1, k) == pytest.approx(ramp.value(k), rel=1e-12)
    assert ramp.value(199) == 1.0 and ramp.value(200) == 1.2 and ramp.value(600) == 2.0


def test_a_live_scale_change_keeps_the_lane_factor():
    """A live set of uncertainty.scale applies to every lane, each still times its own disturbance factor."""
    sim = Simulation(every_step())
    sim.disturb(ScaleChange(factor=2.0), lanes=[0])
    sim.set("scenario", "uncertainty.scale", 0.5)
    assert sim.lanes[0].scen[K.SC_SCALE] == 1.0 and sim.lanes[1].scen[K.SC_SCALE] == 0.5


# --- sensor noise ------------------------------------------------------------------------------------

_MASK = (1 << 64) - 1


def _splitmix_oracle(seed, n):
    """splitmix64 value n of stream ``seed`` in plain Python integers (Steele, Lea, Flood 2014)."""
    z = (seed + (n + 1) * 0x9E3779B97F4A7C15) & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return (z ^ (z >> 31)) >> 11


def test_noise_block_against_a_python_oracle():
    """Noise: ν_{k,c} = σ_c √(−2 ln(1 − u1)) cos(2π u2), u_b the splitmix64 value 16k + 2c + b of the seed."""
    sigma = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    out = np.empty((3, 7))
    noise_block(12345, 1000, sigma, out)
    for j in range(3):
        for c in range(7):
            u1, u2 = (_splitmix_oracle(12345, 16 * (1000 + j) + 2 * c + b) * 2.0**-53 for b in (0, 1))
            assert out[j, c] == pytest.approx(sigma[c] * math.sqrt(-2 * math.log(1 - u1)) * math.cos(2 * math.pi * u2))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k0=st.integers(0, 10**8), split=st.integers(0, 50))
def test_noise_does_not_depend_on_chunking(seed, k0, split):
    """Noise is a function of (seed, step, channel): two blocks split anywhere equal one block."""
    sigma = np.ones(7)
    whole, a, b = np.empty((50, 7)), np.empty((split, 7)), np.empty((50 - split, 7))
    noise_block(seed, k0, sigma, whole)
    noise_block(seed, k0, sigma, a)
    noise_block(seed, k0 + split, sigma, b)
    np.testing.assert_array_equal(whole, np.vstack([a, b]))


def test_noise_statistics():
    """Noise is zero-mean with the asked σ on every channel (200 000 draws: 4.5 standard errors)."""
    sigma = np.array([0.01, 0.01, 0.02, 0.5, 0.5, 0.5, 0.5])
    out = np.empty((200_000, 7))
    noise_block(7, 0, sigma, out)
    n = out.shape[0]
    assert np.all(np.abs(out.mean(axis=0)) < 4.5 * sigma / math.sqrt(n))
    np.testing.assert_allclose(out.std(axis=0), sigma, rtol=4.5 * math.sqrt(0.5 / n))


def test_noise_is_deterministic_and_seeded():
    """Same seed: the same digest, whatever the chunking; another seed: another run; off again: exact measurements."""

    def noisy(seed, chunks=(20_000,)):
        sim = Simulation(every_step(horizon=0.3))
        sim.advance(100)
        sim.disturb(Noise(seed=seed))
        for n in chunks:
            sim.advance(n)
        sim.run_to_end()
        return sim

    a, b, c = noisy(5), noisy(5, (1, 17, 900, 3)), noisy(6)
    assert a.digest() == b.digest() != c.digest()
    assert a.digest() != run(every_step(horizon=0.3)).digest()
    off = Simulation(every_step())
    off.disturb(Noise(seed=1))
    off.disturb(Noise(pose=0.0, heading=0.0, omega=0.0, seed=1))
    off.run_to_end()
    assert off.digest() == run(every_step()).digest()


def test_noise_reaches_the_controller_not_the_plant_or_the_metrics():
    """With noise the recorded pose is the true one: E = P_ref − q holds on the record, and F uses the true ω."""
    sim = Simulation(every_step(horizon=0.1))
    sim.disturb(Noise(pose=0.01, heading=0.01, omega=1.0, seed=3))
    sim.run_to_end()
    S = sim.samples()
    for j in range(2):
        np.testing.assert_allclose(S[f"L{j}.EX"], S[f"L{j}.Xref"] - S[f"L{j}.X"], atol=1e-15)
        assert np.abs(S[f"L{j}.s1"] - (S[f"L{j}.omega_d1"] - S[f"L{j}.omega1"])).max() > 1e-3  # s saw noisy ω
        w = np.array([S[f"L{j}.omega{i}"][50] for i in range(1, 5)])
        F = np.empty(4)
        uncertainty(w, S["t"][50], 1, 1.0, F)
        assert S[f"L{j}.F1"][50] == F[0]


# --- replay, schedule, divergence, validation --------------------------------------------------------


def test_replay_with_disturbances_is_bit_exact():
    """A run with every kind of disturbance, live and scheduled, exports and replays bit for bit."""
    cfg = every_step(horizon=0.4)
    cfg = cfg.model_copy(
        update={"disturbances": [ScheduledDisturbance(at=0.1, lanes=[0], disturbance=MassStep(m=15.0))]}
    )
    cfg = RunConfig.model_validate(cfg.model_dump())
    sim = Simulation(cfg)
    sim.advance(300)
    sim.disturb(Kick(impulse=5.0, direction=-45.0))
    sim.disturb(Noise(seed=11), lanes=[1])
    sim.set(0, "k1", 4.0)
    sim.advance(777)
    sim.disturb(FrictionChange(mu=0.3, ramp=0.05))
    sim.disturb(InertiaStep(Iz=0.5), lanes=[0])
    sim.advance(1500)
    sim.disturb(ScaleChange(factor=0.5, ramp=0.1))
    sim.advance(200)
    sim.disturb(Kick(impulse=1.0))  # at the last step: recorded, replayed at the same step
    record = load_run(dumps(export_run(sim)))
    assert [d.step for d in record.disturbances] == [300, 300, 1000, 1077, 1077, 2577, 2777]
    assert record.disturbances[2].scheduled and not record.disturbances[0].scheduled
    result = replay(record)
    assert result.matches, result.reason
    assert result.digest == sim.digest()


def test_replay_flags_an_edited_disturbance():
    """A disturbance edited in the file: the replay does not reproduce and says the inputs were edited."""
    sim = Simulation(every_step(horizon=0.1))
    sim.advance(100)
    sim.disturb(Kick(impulse=5.0))
    sim.run_to_end()
    doc = export_run(sim)
    doc["disturbances"][0]["disturbance"]["impulse"] = 6.0
    result = replay(load_run(dumps(doc)))
    assert not result.matches and "disturbances were edited" in result.reason


def test_a_disturbance_that_diverges_a_lane_is_a_divergence():
    """Uncertainty ×10 on one lane at dt = 4e-4 (stable without it): that lane diverges with the margin's reason
    (the F slope), the other runs to the horizon."""
    cfg = preset("fig8_figure_eight", horizon=0.5, dt=4e-4, record_rate=100.0)
    assert [lane.status for lane in run(cfg).lanes] == ["finished", "finished"]
    sim = Simulation(cfg)
    sim.advance(100)
    sim.disturb(ScaleChange(factor=10.0), lanes=[0])
    sim.run_to_end()
    assert sim.lanes[0].status == "diverged" and sim.lanes[0].reason.startswith("diverged at t =")
    assert "F slope" in sim.lanes[0].reason
    assert sim.lanes[1].status == "finished"


def test_preset_schedule_is_applied_at_its_step():
    """A preset's scheduled kick is applied before step round(at/dt) to every lane, like a live one."""
    sim = Simulation(get_preset("fig8_kick").model_copy(update={"scenario": get_preset("fig8_kick").scenario}))
    sim.advance(100_001)
    (applied,) = sim.disturbances
    assert applied.step == 100_000 and applied.lanes == (0, 1) and applied.scheduled


def test_refused_disturbances():
    """Bounds and targets: a refused disturbance names its field; lanes must exist; strict types."""
    with pytest.raises(ValidationError):
        Kick(impulse=101.0)
    with pytest.raises(ValidationError):
        Noise(seed=-1)
    with pytest.raises(ValidationError):
        MassStep(m=True)
    sim = Simulation(every_step())
    with pytest.raises(ConfigError, match="no lane 2"):
        sim.disturb(Kick(), lanes=[2])
    with pytest.raises(ValidationError, match="disturbance 0 targets lanes"):
        RunConfig.model_validate(
            {**every_step().model_dump(), "disturbances": [{"at": 0.0, "lanes": [5], "disturbance": {"kind": "kick"}}]}
        )
    with pytest.raises(ValidationError, match="beyond the horizon"):
        RunConfig.model_validate(
            {**every_step().model_dump(), "disturbances": [{"at": 1.0, "disturbance": {"kind": "kick"}}]}
        )


# --- the presets' "what to watch" ---------------------------------------------------------------------


def _e_p(S, j):
    return np.hypot(S[f"L{j}.e_x"], S[f"L{j}.e_y"])


def test_kick_preset_shows_what_it_says():
    """fig8_kick: SOFNN-SMC's e_p jumps over threefold after the kick and is back under 1.5× within 0.5-2 s."""
    sim = run(get_preset("fig8_kick"))
    S, t = sim.samples(), sim.samples()["t"]
    e = _e_p(S, 1)
    before, peak, after = e[(t > 8) & (t < 10)].max(), e[(t >= 10) & (t < 10.5)].max(), e[(t > 10.5) & (t < 12)].max()
    assert peak > 3 * before and after < 1.5 * before
    tau = max(np.abs(S[f"L1.tau{i}"][(t >= 10) & (t < 10.5)]).max() for i in range(1, 5))
    assert 300 < tau < 600
    assert sum(S[f"L1.R{i}"][-1] for i in range(1, 5)) > sum(S[f"L1.R{i}"][t < 10][-1] for i in range(1, 5))


def test_payload_preset_shows_what_it_says():
    """fig8_payload: after the mass doubles both lanes' RMS e_p over [12, T] stay within 1 % of the undisturbed run."""
    a, b = run(get_preset("fig8_payload")), run(get_preset("fig8_figure_eight"))
    t = a.samples()["t"]
    for j in range(2):
        ra, rb = (math.sqrt(np.mean(_e_p(s.samples(), j)[t > 12] ** 2)) for s in (a, b))
        assert abs(ra / rb - 1) < 0.01
    assert a.digest() != b.digest()


# --- the robustness Monte Carlo's sensor noise, the CLI ------------------------------------------------


def test_robust_noise_is_drawn_per_sample_from_the_seed():
    """RobustSpec.noise: a factor and a seed per sample, after the parameter draws, reproducible from the seed."""
    from omr_core.tuning.robust import draw_samples
    from omr_core.tuning.specs import NoiseDraw, RobustSpec

    base = every_step()
    plain = RobustSpec(samples=20, seed=4)
    noisy = RobustSpec(samples=20, seed=4, noise=NoiseDraw(sigma=Noise(pose=0.002), low=0.5, high=2.0))
    a, b = draw_samples(base, noisy), draw_samples(base, noisy)
    assert a == b
    assert [{k: v for k, v in s.items() if not k.startswith("noise.")} for s in a] == draw_samples(base, plain)
    assert all(0.5 <= s["noise.factor"] <= 2.0 and 0 <= s["noise.seed"] < 2**32 for s in a)
    assert len({s["noise.seed"] for s in a}) == 20
    cfg = noisy.point_config(base, a[0])
    (d,) = cfg.disturbances
    assert d.at == 0.0 and d.lanes is None and d.disturbance.seed == int(a[0]["noise.seed"])
    assert d.disturbance.pose == pytest.approx(0.002 * a[0]["noise.factor"])


def test_robust_with_noise_runs_and_reruns_point_by_point():
    """Robustness with sensor noise: noisy samples differ from exact ones; a row re-runs to the same metrics."""
    from omr_core.tuning import ThreadRunner, run_robust
    from omr_core.tuning.results import rerun_row
    from omr_core.tuning.specs import Draw, NoiseDraw, RobustSpec

    base = preset("fig8_figure_eight", horizon=0.3)
    draws = [Draw(name="scenario.uncertainty.scale", a=0.9, b=1.1)]
    exact = run_robust(base, RobustSpec(samples=2, seed=1, draws=draws), ThreadRunner(1))
    noisy = run_robust(base, RobustSpec(samples=2, seed=1, draws=draws, noise=NoiseDraw()), ThreadRunner(1))
    assert [r.metrics for r in exact.rows] != [r.metrics for r in noisy.rows]
    again = rerun_row(noisy, 1)
    assert again.metrics == noisy.rows[1].metrics


def test_cli_disturb_option(capsys):
    """omr-sim run --disturb AT:KIND:fields@lanes schedules the disturbance and lists it; a bad one is refused."""
    from omr_core.cli import main, parse_disturbance

    assert parse_disturbance("1.5:scale:factor=2,ramp=0.5@1") == {
        "at": 1.5,
        "lanes": [1],
        "disturbance": {"kind": "scale", "factor": 2, "ramp": 0.5},
    }
    cfg = preset("fig8_figure_eight", horizon=0.2)
    import json
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        f.write(json.dumps(cfg.model_dump()))
    assert main(["run", "--config", f.name, "--quiet", "--disturb", "0.1:kick:impulse=5@0"]) == 0
    out = capsys.readouterr().out
    assert "disturbances:" in out and "t = 0.1000 s, lanes 0: {'kind': 'kick', 'impulse': 5.0" in out
    assert main(["run", "--config", f.name, "--quiet", "--disturb", "0.1:kick:impulse=500"]) == 2
    assert main(["run", "--config", f.name, "--quiet", "--disturb", "kick"]) == 2
    assert "AT:KIND" in capsys.readouterr().err
