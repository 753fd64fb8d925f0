"""Break on event (omr_core.breaks): the pause lands at the exact step, the numbers are Algorithm 1's (method.md §5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omr_core import breaks
from omr_core.config import RunConfig
from omr_core.disturbances import Kick, ScheduledDisturbance
from omr_core.engine import Simulation

from .helpers import preset, run

DT = 1e-4


def every_step(name: str = "fig8_figure_eight", horizon: float = 0.3) -> RunConfig:
    """A short run that records a sample at every step (so its rule counts are a per-step history)."""
    return preset(name, horizon=horizon, record_rate=1 / DT, sample_cap=8192)


def birth_steps(cols: dict[str, np.ndarray], lanes: int) -> list[int]:
    """The steps at which some wheel's rule count R_i grew, from a per-step recorded history."""
    counts = np.stack([cols[f"L{j}.R{i}"] for j in range(lanes) for i in range(1, 5)], axis=1)
    grew = np.any(np.diff(np.vstack([np.zeros(counts.shape[1]), counts]), axis=0) > 0, axis=1)
    return np.flatnonzero(grew).tolist()


def pause_on_births(cfg, limit: int) -> tuple[Simulation, list[tuple[breaks.Stop, list[dict]]]]:
    """Run with a break on every rule birth (up to ``limit`` of them), keeping each stop and the rules before it."""
    sim = Simulation(cfg)
    stops = []
    while not sim.finished and len(stops) < limit:
        before = [sim.rule_bases(j) for j in range(len(sim.lanes))]
        stop = breaks.advance_to_event(sim, 10**6, births=True, divergence=False, window=16)  # as the server
        if stop is not None:
            assert sim.step_index == stop.to_step
            stops.append((stop, before, [breaks.birth_report(sim, b) for b in stop.births]))
    return sim, stops


def test_the_pause_lands_on_the_step_of_each_birth_and_the_run_replays_the_same():
    """Two lanes in lockstep: every stop is a step where the unpaused run's R_i grew, none is skipped, and the
    paused-and-continued run has the unpaused run's digest and rule counts (the break is a viewing aid)."""
    cfg = every_step()
    plain = run(cfg)
    cols = plain.samples()
    expected = birth_steps(cols, len(cfg.lanes))
    assert len(expected) >= 5  # the start transient grows rules in several steps
    sim, stops = pause_on_births(cfg, limit=len(expected))
    assert [s.step for s, _, _ in stops] == expected
    for stop, _, _ in stops:
        for b in stop.births:  # paused right after the birth's step; the rule is stamped with it
            assert b.step == stop.step and b.rule_id == int(cols[f"L{b.lane}.R{b.wheel + 1}"][stop.step]) - 1
    sim.run_to_end()
    assert sim.digest() == plain.digest()
    assert [sim.rule_bases(j) for j in range(2)] == [plain.rule_bases(j) for j in range(2)]


def test_a_scheduled_disturbance_inside_the_look_ahead_is_not_stepped_over():
    """A kick scheduled among the births (only ``advance`` applies it): the look-ahead stops at it, so the
    stops are still the births of the unpaused, kicked run, and the digests agree."""
    kick = ScheduledDisturbance(at=0.1, disturbance=Kick(impulse=20.0, direction=90.0))
    cfg = every_step().model_copy(update={"disturbances": [kick]})
    plain = run(cfg)
    expected = birth_steps(plain.samples(), len(cfg.lanes))
    assert any(k >= 1000 for k in expected), "births after the kick, or the test shows nothing"
    sim, stops = pause_on_births(cfg, limit=len(expected))
    assert [s.step for s, _, _ in stops] == expected
    sim.run_to_end()
    assert sim.digest() == plain.digest()


def test_every_wheel_born_in_the_step_is_reported():
    """The stop lists every wheel (of every lane) whose R_i grew in that step, nothing else."""
    cfg = every_step()
    cols = run(cfg).samples()
    _, stops = pause_on_births(cfg, limit=6)
    for stop, _, _ in stops:
        k = stop.step
        grew = {
            (j, i)
            for j in range(len(cfg.lanes))
            for i in range(4)
            if cols[f"L{j}.R{i + 1}"][k] > (cols[f"L{j}.R{i + 1}"][k - 1] if k else 0)
        }
        assert {(b.lane, b.wheel) for b in stop.births} == grew


def test_birth_numbers_are_algorithm_1_recomputed_from_method_md():
    """x1 is the recorded ω_i of the step; M_max = max_k exp(−((x1 − c_k)/σ_k)²) over the rules before is below
    Mt; c_new = x1 + offset, σ_new = width; R_tab1 = {k : μ_k > Mt1} over the rules after; W = σ_max·√ln(1/Mt1)."""
    cfg = every_step()
    cols = run(cfg).samples()
    _, stops = pause_on_births(cfg, limit=8)
    checked = 0
    for stop, before, reports in stops:
        for b, rep in zip(stop.births, reports, strict=True):
            lane = cfg.lanes[b.lane]
            x = float(cols[f"L{b.lane}.omega{b.wheel + 1}"][stop.step])  # ω_i as the step read it
            old = before[b.lane][b.wheel]
            mus = [math.exp(-(((x - c) / s) ** 2)) for c, s in zip(old["centre"], old["width"], strict=True)]
            m_max = max(mus, default=0.0)
            assert rep["x"] == x and rep["wheel"] == b.wheel + 1 and rep["t"] == pytest.approx(stop.step * DT)
            assert rep["criterion"]["m_max"] == pytest.approx(m_max, rel=1e-12, abs=0.0)
            assert m_max < lane.Mt and rep["criterion"]["Mt"] == lane.Mt and rep["criterion"]["grows"]
            if mus:
                assert rep["criterion"]["best_id"] == old["id"][int(np.argmax(mus))]
            assert rep["before"]["id"] == old["id"] and rep["before"]["centre"] == old["centre"]
            assert rep["new"]["centre"] == x + lane.rule_offset and rep["new"]["width"] == lane.rule_width
            assert rep["new"]["mu"] == pytest.approx(math.exp(-((lane.rule_offset / lane.rule_width) ** 2)))
            after = list(zip(rep["after"]["id"], rep["after"]["centre"], rep["after"]["width"], strict=True))
            assert sorted(rep["after"]["id"]) == sorted([*old["id"], rep["new"]["id"]])
            fired = sorted(k for k, c, s in after if math.exp(-(((x - c) / s) ** 2)) > lane.Mt1)
            assert sorted(rep["access"]["id"]) == fired and rep["new"]["id"] in fired
            assert sum(rep["access"]["zeta"]) == pytest.approx(1.0)
            sigma_max = max(s for _, _, s in after)
            assert rep["access"]["half_width"] == pytest.approx(sigma_max * math.sqrt(math.log(1 / lane.Mt1)))
            assert set(fired) <= set(rep["access"]["in_window"])
            checked += 1
    assert checked >= 8


def test_the_pause_lands_on_the_divergence_step():
    """An unstable lane (dt·h/Iw = 3) diverges at the same time paused or not; the other lane is in lockstep."""
    cfg = preset("fig8_figure_eight", horizon=0.5)
    plain = Simulation(cfg)
    plain.set(1, "H", 150.0)
    plain.run_to_end()
    sim = Simulation(cfg)
    sim.set(1, "H", 150.0)
    stop = None
    while stop is None and not sim.finished:
        stop = breaks.next_stop(sim, 5_000, births=False, divergence=True)
        if stop is None:
            sim.advance(5_000)
    assert stop is not None and stop.kind == "divergence" and stop.diverged == (1,)
    sim.advance(stop.to_step - sim.step_index)
    assert sim.lanes[1].status == "diverged" and sim.lanes[1].diverged_at == plain.lanes[1].diverged_at
    assert sim.lanes[1].diverged_at == pytest.approx(stop.step * DT)
    assert sim.lanes[0].status == "running" and sim.step_index == stop.step + 1
    sim.run_to_end()
    assert sim.digest() == plain.digest()


def test_a_look_ahead_changes_nothing():
    """dry_run leaves the state, rules, samples, digest and step as they were."""
    sim = Simulation(preset("fig8_figure_eight", horizon=0.2))
    sim.advance(700)
    digest, state, rules, n = sim.digest(), sim.lanes[1].state.copy(), sim.rule_bases(1), sim.recorder.appended
    breaks.next_stop(sim, 5_000, births=True, divergence=True)
    assert (sim.digest(), sim.step_index, sim.recorder.appended) == (digest, 700, n)
    assert np.array_equal(sim.lanes[1].state, state) and sim.rule_bases(1) == rules


def test_nothing_armed_or_no_event_gives_no_stop():
    """No break armed: no look-ahead; an SMC lane has no network, so no birth."""
    sim = Simulation(preset("fig8_figure_eight", lanes=[0], horizon=0.1))
    assert sim.lanes[0].config.controller == "smc"
    assert breaks.next_stop(sim, 1000, births=False, divergence=False) is None
    assert breaks.next_stop(sim, 1000, births=True, divergence=True) is None


def test_a_report_is_read_right_after_its_step():
    """Reading a birth anywhere but right after its step is refused (the access list would be another step's)."""
    sim = Simulation(every_step())
    stop = breaks.next_stop(sim, 100, births=True, divergence=False)
    with pytest.raises(ValueError, match="step \\+ 1"):
        breaks.birth_report(sim, stop.births[0])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mt=st.floats(0.2, 0.9),
    mt1_frac=st.floats(0.1, 0.9),
    width=st.floats(1.0, 8.0),
    offset_frac=st.floats(-0.9, 0.9),
)
def test_pauses_match_the_unpaused_history_for_any_network_settings(mt, mt1_frac, width, offset_frac):
    """Property: for any sane Mt1 < Mt and new-rule offset/width (method.md §5), the pauses are exactly the steps
    where the unpaused run's R_i grew, each report's M_max is below Mt and its new rule is accessed."""
    offset = offset_frac * width * math.sqrt(math.log(1 / mt))  # |c_new − x1| < σ_new·√ln(1/Mt): sane
    cfg = every_step(horizon=0.05)
    lane = cfg.lanes[1].model_copy(update={"Mt": mt, "Mt1": mt1_frac * mt, "rule_width": width, "rule_offset": offset})
    cfg = RunConfig.model_validate({**cfg.model_dump(), "lanes": [cfg.lanes[0].model_dump(), lane.model_dump()]})
    expected = birth_steps(run(cfg).samples(), 2)
    _, stops = pause_on_births(cfg, limit=len(expected) + 1)
    assert [s.step for s, _, _ in stops] == expected
    for _, _, reports in stops:
        for rep in reports:
            assert rep["criterion"]["m_max"] < mt and rep["new"]["id"] in rep["access"]["id"]
