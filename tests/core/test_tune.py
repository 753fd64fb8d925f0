"""omr_core.tuning: grids, sweeps, result files and re-runs, Optuna studies, Monte Carlo robustness."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from omr_core.config import ConfigError, apply_change
from omr_core.engine import Simulation
from omr_core.tuning import (
    Axis,
    Constraint,
    Draw,
    Objective,
    Range,
    RobustSpec,
    StudySpec,
    SweepSpec,
    ThreadRunner,
    draw_samples,
    grid,
    load,
    rerun_row,
    run_robust,
    run_study,
    run_sweep,
    save,
    to_csv,
)
from omr_core.tuning.robust import robust_summary

from .helpers import preset

HORIZON = 0.3  # s: 3,000 steps a point keeps the suite fast


@pytest.fixture(scope="module")
def base():
    return preset("fig8_figure_eight", horizon=HORIZON)


def test_linear_axis_has_equal_steps_and_both_ends():
    """Linear grid: ends included, equal differences."""
    v = Axis(name="lane.k1", low=1.0, high=5.0, steps=5).values()
    assert v.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]


@settings(max_examples=25, deadline=None)
@given(st.floats(1e-6, 1.0), st.floats(1.5, 1e4), st.integers(2, 40))
def test_log_axis_has_equal_ratios(low, factor, steps):
    """Log grid: ends included, equal ratios between neighbours."""
    v = Axis(name="lane.Gamma_r", low=low, high=min(low * factor, 1e3), steps=steps, scale="log").values()
    ratios = v[1:] / v[:-1]
    assert v[0] == pytest.approx(low) and len(v) == steps
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-9)


def test_two_axis_grid_is_row_major_and_integers_round():
    """2-D grid: point i*n1 + j holds value i of axis 0 and j of axis 1; integer parameters round."""
    a = Axis(name="lane.k1", low=1.0, high=3.0, steps=3)
    b = Axis(name="lane.rule_capacity", low=10, high=20, steps=4)
    points = grid([a, b])
    assert len(points) == 12
    assert points[1 * 4 + 2] == {"lane.k1": 2.0, "lane.rule_capacity": 17.0}


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"name": "lane.k1", "low": 1.0, "high": 3000.0, "steps": 3}, "bounds"),
        ({"name": "lane.k1", "low": 0.0, "high": 3.0, "steps": 3, "scale": "log"}, "positive"),
        ({"name": "lane.k1", "low": 3.0, "high": 1.0, "steps": 3}, "reversed"),
        ({"name": "lane.controller", "low": 1.0, "high": 2.0, "steps": 3}, "not a tunable"),
        ({"name": "lane.k1", "low": 1.0, "high": 2.0, "steps": 1001}, "less than or equal"),
    ],
)
def test_axis_refuses_what_the_config_would(fields, needle):
    """Axes outside the schema bounds, log ranges through zero, reversed ranges and non-numbers are refused."""
    with pytest.raises(ValidationError, match=needle):
        Axis(**fields)


def test_sweep_point_metrics_equal_a_direct_run(base):
    """Each sweep row holds what a direct Simulation of that lane with those gains gives."""
    spec = SweepSpec(lane=1, axes=[Axis(name="lane.k1", low=2.0, high=6.0, steps=2)], metrics=["rms_e_p", "peak_tau"])
    result = run_sweep(base, spec, ThreadRunner(2))
    assert [r.params["lane.k1"] for r in result.rows] == [2.0, 6.0]
    for row in result.rows:
        one = base.model_copy(update={"lanes": [base.lanes[1]]})
        sim = Simulation(apply_change(one, "lane", 0, "k1", row.params["lane.k1"]))
        sim.run_to_end()
        tau = np.column_stack([sim.samples()[f"L0.tau{i}"] for i in range(1, 5)])
        assert row.status == "finished" and row.lane == "SOFNN-SMC"
        assert row.metrics == {"rms_e_p": sim.metrics(0)["rms_e_p"], "peak_tau": float(np.abs(tau).max())}


def test_diverged_and_refused_points_are_marked_not_numbers(base, tmp_path):
    """A diverging point is 'diverged' with null metrics; a refused one is 'invalid' with the reason."""
    spec = SweepSpec(lane=1, axes=[Axis(name="lane.H", low=20.0, high=5000.0, steps=2, scale="log")])
    rows = run_sweep(base, spec).rows
    assert rows[0].status == "finished" and all(v is not None for v in rows[0].metrics.values())
    assert rows[1].status == "diverged" and "inner-loop ratio" in rows[1].reason
    assert set(rows[1].metrics.values()) == {None}
    refused = run_sweep(base, SweepSpec(axes=[Axis(name="lane.Mt1", low=0.2, high=0.7, steps=2)])).rows
    assert refused[0].status == "finished"
    assert refused[1].status == "invalid" and "Mt1" in refused[1].reason
    result = run_sweep(base, spec)
    json_path, csv_path = save(result, tmp_path / "d.json")
    assert json.loads(json_path.read_text())["rows"][1]["metrics"]["rms_e_p"] is None
    line = csv_path.read_text().splitlines()[2].split(",")
    assert line[3] == "diverged" and line[5] == ""


def test_file_round_trip_and_rerun_of_a_point(base, tmp_path):
    """A saved result loads back equal, and re-running a row gives the same metrics."""
    spec = SweepSpec(
        lane=1,
        axes=[
            Axis(name="lane.k1", low=2.0, high=4.0, steps=2),
            Axis(name="scenario.uncertainty.scale", low=0.5, high=1.5, steps=2),
        ],
        window={"t0": 0.1},
    )
    result = run_sweep(base, spec)
    path, _ = save(result, tmp_path / "sweep.json")
    again = load(path.read_bytes())
    assert again == result
    assert rerun_row(again, 3) == again.rows[3]
    assert to_csv(again) == (tmp_path / "sweep.csv").read_text()


def test_hostile_result_files_are_refused(base, tmp_path):
    """Another format, a NaN and an oversized file are refused with the field named."""
    result = run_sweep(base, SweepSpec(axes=[Axis(name="lane.k1", low=2.0, high=2.0, steps=1)]))
    doc = result.model_dump(mode="json")
    with pytest.raises(ConfigError, match="format"):
        load(json.dumps({**doc, "format": "omr-run"}))
    doc["rows"][0]["metrics"]["rms_e_p"] = float("nan")
    with pytest.raises(ConfigError, match=r"rows\[0\]\.metrics"):
        load(json.dumps(doc))
    with pytest.raises(ConfigError, match="bytes"):
        load(b" " * 100, max_bytes=99)


def test_cancel_stops_a_sweep(base):
    """Setting the cancel event stops the sweep: status cancelled, the finished points kept."""
    cancel = threading.Event()
    spec = SweepSpec(axes=[Axis(name="lane.k1", low=1.0, high=9.0, steps=9)])
    result = run_sweep(base, spec, ThreadRunner(1), on_rows=lambda *_: cancel.set(), cancel=cancel)
    assert result.status == "cancelled" and len(result.rows) == 1


def test_threads_give_the_same_rows_as_one_thread(base):
    """Two worker threads give the rows one thread gives, point for point."""
    spec = SweepSpec(axes=[Axis(name="lane.k2", low=1.0, high=8.0, steps=4)])
    assert run_sweep(base, spec, ThreadRunner(2)).rows == run_sweep(base, spec, ThreadRunner(1)).rows


def _study(n_trials: int) -> StudySpec:
    return StudySpec(
        lane=1,
        params=[
            Range(name="lane.k1", low=1.0, high=20.0),
            Range(name="lane.Gamma_r", low=1e-5, high=1e-2, scale="log"),
        ],
        objectives=[Objective(metric="rms_e_p"), Objective(metric="effort", weight=1e-6)],
        constraints=[Constraint(metric="peak_tau", limit=1e4)],
        n_trials=n_trials,
        batch=2,
        seed=3,
    )


def test_study_resumes_from_its_journal(base, tmp_path):
    """A study stopped after 3 trials resumes from the journal: the count continues to 5, the first 3 kept."""
    journal = tmp_path / "j.journal"
    first = run_study(base, _study(3), journal)
    assert [r.trial for r in first.rows] == [0, 1, 2]
    live = []
    resumed = run_study(base, _study(5), journal, on_rows=lambda done, total, rows: live.extend(rows))
    assert [r.trial for r in resumed.rows] == [0, 1, 2, 3, 4]
    assert resumed.rows[:3] == first.rows
    assert sorted(live, key=lambda r: r.trial) == resumed.rows[3:]  # progress rows are the study's rows
    best = resumed.summary["best"]
    values = {r.trial: r.values[0] for r in resumed.rows}
    assert best["value"] == min(values.values()) and values[best["trial"]] == best["value"]
    row = resumed.rows[4]
    assert row.values == [row.metrics["rms_e_p"] + 1e-6 * row.metrics["effort"]]
    assert rerun_row(resumed, 4) == row
    with pytest.raises(ConfigError, match="another problem"):
        run_study(base, _study(5).model_copy(update={"seed": 4}), journal)


def test_pareto_front_is_the_non_dominated_feasible_trials(base, tmp_path):
    """Pareto mode: the front is exactly the feasible trials no other feasible trial dominates."""
    spec = _study(6).model_copy(update={"pareto": True, "constraints": [Constraint(metric="peak_tau", limit=200.0)]})
    result = run_study(base, spec, tmp_path / "p.journal")
    ok = [r for r in result.rows if r.values and r.metrics["peak_tau"] <= 200.0]
    front = {
        r.trial
        for r in ok
        if not any(all(a <= b for a, b in zip(o.values, r.values, strict=True)) and o.values != r.values for o in ok)
    }
    assert set(result.summary["pareto"]) == front


def test_study_spec_refuses_cmaes_with_constraints():
    """CMA-ES in Optuna takes no constraints: the spec says so before any work."""
    with pytest.raises(ValidationError, match="CMA-ES"):
        StudySpec.model_validate({**_study(4).model_dump(), "sampler": "cmaes"})


def _robust(seed: int) -> RobustSpec:
    return RobustSpec(
        draws=[
            Draw(name="scenario.robot.m", a=0.8, b=1.2, mode="scale"),
            Draw(name="scenario.initial_pose.X", dist="normal", a=0.0, b=0.05, mode="shift"),
            Draw(name="scenario.robot.mu", dist="normal", a=0.05, b=10.0),
        ],
        samples=4,
        seed=seed,
        metrics=["rms_e_p", "effort"],
    )


def test_robustness_is_reproducible_and_its_quantiles_are_numpys(base):
    """A seed gives the same samples and summary; draws are clipped to the bounds; quantiles are numpy's."""
    a, b = run_robust(base, _robust(7)), run_robust(base, _robust(7))
    assert a == b
    assert draw_samples(base, _robust(8)) != draw_samples(base, _robust(7))
    samples = draw_samples(base, _robust(7))
    assert all(8.0 <= s["scenario.robot.m"] <= 12.0 and 0.0 <= s["scenario.robot.mu"] <= 10.0 for s in samples)
    assert {r.lane for r in a.rows} == {"SMC", "SOFNN-SMC"} and len(a.rows) == 8
    smc = [r.metrics["rms_e_p"] for r in a.rows if r.lane == "SMC"]
    got = a.summary["SMC"]["metrics"]["rms_e_p"]["q"]
    assert [got[k] for k in ("0.05", "0.5", "0.95")] == np.quantile(smc, [0.05, 0.5, 0.95]).tolist()
    assert a.summary["SMC"]["share_diverged"] == 0.0
    assert rerun_row(a, 5) == a.rows[5]


def test_robustness_counts_diverged_samples(base):
    """Diverged samples are counted in the share and left out of the quantiles."""
    result = run_robust(base, _robust(7))
    rows = [
        r.model_copy(update={"status": "diverged", "metrics": dict.fromkeys(r.metrics)}) if r.index == 0 else r
        for r in result.rows
    ]
    s = robust_summary(rows, _robust(7))["SOFNN-SMC"]
    kept = [r.metrics["effort"] for r in rows if r.lane == "SOFNN-SMC" and r.index != 0]
    assert s["share_diverged"] == 0.25 and s["metrics"]["effort"]["mean"] == pytest.approx(np.mean(kept))


def test_robustness_refuses_a_lane_named_twice(base):
    """Comparing lane 0 with itself is refused before any work (the rows would not tell them apart)."""
    with pytest.raises(ConfigError, match="twice"):
        run_robust(base, _robust(1).model_copy(update={"lanes": [0, 0]}))
