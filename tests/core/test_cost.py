"""The cost model (omr_core.cost, omr_core.tuning.jobcost): its figures are the engine's, its refusals say what fits."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omr_core.config import ConfigError
from omr_core.cost import Budget, Scale, check_run, check_scale, cost, frame_row_bytes, row_bytes
from omr_core.engine import Simulation
from omr_core.scenarios import get_preset
from omr_core.tuning.jobcost import check_job, worst_scale
from omr_core.tuning.specs import RobustSpec, StudySpec, SweepSpec
from tests.core.helpers import preset

MIB = 2**20
BUDGET = Budget()


def _four_smc(**scenario) -> object:
    base = get_preset("fig16_entry_sweep")  # four lanes
    lanes = [lane.model_copy(update={"controller": "smc"}) for lane in base.lanes]
    sc = base.scenario.model_copy(update=scenario)
    return base.model_copy(update={"lanes": lanes, "scenario": sc})


def test_rows_and_bytes_are_the_recorders():
    """Rows recorded, the buffer's row size and the step count are what a Simulation of that config holds."""
    cfg = preset("fig8_figure_eight", horizon=0.3, record_rate=1e3, sample_cap=1000)
    sim = Simulation(cfg)
    sim.advance(10**9)
    c = cost(Scale.of(cfg), 30.0)
    assert c.steps == sim.total_steps == 3000 and c.lane_steps == 2 * 3000
    assert c.rows == sim.recorder.appended == 300  # under the cap: every recorded row is kept
    rec = sim.recorder
    assert c.row_bytes == rec.data.shape[1] * rec.data.itemsize + rec.seq.itemsize + rec._count.itemsize
    capped = cost(Scale.of(preset("fig8_figure_eight", horizon=3.0, record_rate=1e4, sample_cap=1001)), 30.0)
    assert capped.rows == Simulation(preset("fig8_figure_eight", sample_cap=1001)).recorder.data.shape[0] == 1002


def test_frame_rows_at_the_fastest_playback():
    """A frame carries speed_max / frame_rate simulated seconds of rows, at most every row kept."""
    c = cost(Scale(2, 25.0, 1e-4, 200.0, 16384), 30.0)
    assert c.frame_rows == 667 and c.frame_bytes == 667 * frame_row_bytes(2)  # 100 s/s × 200 Hz / 30 Hz
    assert cost(Scale(2, 25.0, 1e-4, 1e4, 8192), 30.0).frame_rows == 8192  # capped by the rows kept


def test_every_preset_fits_the_default_budget_with_eight_lanes():
    """The defaults refuse no preset, even grown to the most lanes."""
    from omr_core.scenarios import PRESETS

    for name in PRESETS:
        cfg = get_preset(name)
        check_scale(Scale.of(cfg, 8), BUDGET, "scenario.")


def test_four_smc_lanes_at_full_cap_are_refused_with_what_fits():
    """Issue 19 item 2: 4 SMC lanes, 1e4 Hz, sample_cap 2^20, 3600 s → refused; the cap it names fits."""
    cfg = _four_smc(horizon=3600.0, record_rate=1e4, sample_cap=2**20)
    with pytest.raises(ConfigError) as exc:
        check_run(cfg, BUDGET)
    err = exc.value
    assert err.code == "limit" and err.field == "scenario.sample_cap" and err.allowed.max_bytes == BUDGET.session_bytes
    assert "4 lane(s)" in err.message and "MiB" in err.message
    cap = int(err.allowed.max)
    fits = cost(Scale(4, 3600.0, 1e-4, 1e4, cap), 30.0)
    assert fits.recorded_bytes <= BUDGET.session_bytes < cost(Scale(4, 3600.0, 1e-4, 1e4, cap + 2), 30.0).recorded_bytes


def test_frames_above_the_budget_name_a_record_rate_that_fits():
    """A frame budget refusal names the highest record_rate whose frames fit."""
    small = Budget(frame_bytes=2 * MIB)
    scale = Scale(8, 100.0, 1e-4, 1e4, 60_000)
    with pytest.raises(ConfigError) as exc:
        check_scale(scale, small, "scenario.")
    assert exc.value.field == "scenario.record_rate"
    rate = exc.value.allowed.max
    assert cost(Scale(8, 100.0, 1e-4, rate, 60_000), 30.0).frame_bytes <= small.frame_bytes


@settings(max_examples=200, deadline=None)
@given(
    lanes=st.integers(1, 8),
    horizon=st.floats(0.01, 3600.0),
    dt=st.floats(1e-5, 1e-2),
    rate=st.floats(1.0, 1e5),
    cap=st.integers(256, 2**20),
)
def test_a_check_passes_exactly_when_the_cost_fits(lanes, horizon, dt, rate, cap):
    """Accepted scales are within every budget term; a refused one exceeds the term its field names."""
    scale = Scale(lanes, horizon, dt, min(rate, 1.0 / dt), cap)
    c = cost(scale, BUDGET.frame_rate)
    assert c.recorded_bytes == c.rows * row_bytes(lanes) and 1 <= c.rows <= cap + 1 and c.frame_rows <= c.rows
    try:
        check_scale(scale, BUDGET, "")
    except ConfigError as exc:
        over_memory, over_frame = c.recorded_bytes > BUDGET.session_bytes, c.frame_bytes > BUDGET.frame_bytes
        assert {"sample_cap": over_memory, "record_rate": over_frame}[exc.field]
    else:
        assert c.recorded_bytes <= BUDGET.session_bytes and c.frame_bytes <= BUDGET.frame_bytes


def _base(**scenario):
    return preset("fig8_figure_eight", **scenario)


def test_a_sweep_over_the_horizon_is_counted_at_its_longest():
    """Issue 19 item 1: horizon axis 3500-3600 s (100 steps) × k1 (100 steps) is refused for its lane-steps."""
    spec = SweepSpec(
        axes=[
            {"name": "scenario.horizon", "low": 3500.0, "high": 3600.0, "steps": 100},
            {"name": "lane.k1", "low": 1.0, "high": 9.0, "steps": 100},
        ]
    )
    assert worst_scale(_base(horizon=1.0), spec).horizon == 3600.0
    with pytest.raises(ConfigError) as exc:
        check_job(_base(horizon=1.0), spec, BUDGET, 1)
    assert exc.value.code == "limit" and exc.value.allowed.max_steps == int(BUDGET.job_steps)
    assert "3.6e+11 lane-steps" in exc.value.message


def test_a_robust_job_counts_every_lane_of_every_sample():
    """Issue 19 item 1: the horizon drawn at 3600 s for 10 000 samples is refused; lanes multiply the steps."""
    spec = RobustSpec(samples=10_000, draws=[{"name": "scenario.horizon", "a": 3600.0, "b": 3600.0}])
    with pytest.raises(ConfigError) as exc:
        check_job(_base(horizon=1.0), spec, BUDGET, 1)
    assert "10000 points × 2 lane(s)" in exc.value.message
    small = RobustSpec(samples=10, draws=[{"name": "scenario.robot.m", "a": 9.0, "b": 11.0}])
    job = check_job(_base(horizon=1.0), small, BUDGET, 1)
    assert job.lane_steps == 10 * 2 * 10_000


@pytest.mark.parametrize(
    "base, draw",
    [
        ({"sample_cap": 2**20}, {"name": "scenario.record_rate", "a": 9e3, "b": 1e4}),
        ({"record_rate": 1e4}, {"name": "scenario.sample_cap", "a": 1e6, "b": 2**20}),
    ],
)
def test_draws_on_recording_are_bounded_per_point(base, draw):
    """Issue 19 item 1: draws on the record rate and the sample cap count at their largest drawn value."""
    cfg = _base(horizon=200.0, **base)
    check_run(cfg, BUDGET)  # the base alone fits
    with pytest.raises(ConfigError) as exc:
        check_job(cfg, RobustSpec(samples=20, draws=[draw]), BUDGET, 1)
    assert exc.value.field == "spec.scenario.sample_cap" and "one point of a job" in exc.value.message


def test_a_studys_search_bounds_count():
    """A study over sample_cap counts at the range's upper bound."""
    spec = StudySpec(
        params=[{"name": "scenario.sample_cap", "low": 256, "high": 2**20}, {"name": "lane.k1", "low": 1, "high": 9}],
        n_trials=4,
    )
    scale = worst_scale(_base(horizon=200.0, record_rate=1e4), spec)
    assert scale.sample_cap == 2**20 and scale.lanes == 1


def test_jobs_running_together_share_one_memory_budget():
    """A job that fits alone is refused while others hold the memory; the refusal says how much is free."""
    spec = SweepSpec(axes=[{"name": "lane.k1", "low": 1.0, "high": 9.0, "steps": 4}])
    base = _base(horizon=100.0, record_rate=1e4, sample_cap=500_000)
    job = check_job(base, spec, BUDGET, 2)
    assert job.peak_bytes == 2 * job.point_cost.recorded_bytes
    with pytest.raises(ConfigError) as exc:
        check_job(base, spec, BUDGET, 2, in_flight_bytes=BUDGET.job_bytes - job.peak_bytes + 1)
    assert exc.value.allowed.max_bytes == job.peak_bytes - 1 and "other jobs are running" in exc.value.message
