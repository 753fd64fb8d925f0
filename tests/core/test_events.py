"""Recorded events (design.md §3): one event per drag (merge rule, drag flag), lane restarts, replay bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from omr_core.config import ConfigError
from omr_core.engine import Simulation
from omr_core.runs import RunError, dumps, export_run, inputs_digest, load_run, replay

from .helpers import preset


def short(horizon: float = 0.6) -> Simulation:
    return Simulation(preset("fig8_figure_eight", horizon=horizon))


def test_changes_at_one_step_merge_into_one_event():
    """A paused drag (many values at one step) leaves one event: old from the first, new from the last."""
    sim = short()
    sim.advance(1000)
    for v in (3.5, 4.0, 4.5):
        sim.set(1, "k1", v, drag=True)
    sim.set(1, "k1", 5.0)
    assert [e.to_dict() for e in sim.events] == [{"step": 1000, "scope": "1", "path": "k1", "old": 3.0, "new": 5.0}]
    sim.set(1, "k1", 3.0)  # back to where the drag started: nothing acted, nothing is recorded
    assert sim.events == [] and sim.config.lanes[1].k1 == 3.0


def test_only_the_same_step_scope_and_path_merge():
    """Another step, another lane or another path is another event (each acted, or is a different change)."""
    sim = short()
    sim.set(1, "k1", 4.0)
    sim.set(0, "k1", 4.0)
    sim.set(0, "k2", 4.0)
    sim.advance(1)
    sim.set(0, "k2", 5.0)
    assert [(e.step, e.scope, e.path) for e in sim.events] == [
        (0, "1", "k1"),
        (0, "0", "k1"),
        (0, "0", "k2"),
        (1, "0", "k2"),
    ]


def test_a_drag_ending_on_its_last_value_closes_it():
    """The final value of a running drag, equal to what its last drag event set, adds no event: that event
    becomes the final one (no drag flag); a later change is an event of its own."""
    sim = short()
    sim.set(1, "k1", 4.0, drag=True)
    sim.advance(100)
    sim.set(1, "k1", 4.5, drag=True)
    sim.advance(100)
    closed = sim.set(1, "k1", 4.5)
    assert [e.to_dict() for e in sim.events] == [
        {"step": 0, "scope": "1", "path": "k1", "old": 3.0, "new": 4.0, "drag": True},
        {"step": 100, "scope": "1", "path": "k1", "old": 4.0, "new": 4.5},
    ]
    assert closed == sim.events[-1]
    sim.advance(100)
    sim.set(1, "k1", 4.5)  # not after a drag: recorded as asked
    assert len(sim.events) == 3
    sim.run_to_end()
    result = replay(load_run(dumps(export_run(sim))))
    assert result.matches and result.digest == sim.digest()


def test_a_change_that_replans_does_not_merge():
    """A change of a re-planning path appended a plan, so a second one at the same step is its own event."""
    sim = Simulation(preset("fig15_line_preview", horizon=2.0))
    sim.advance(5000)
    sim.set(0, "kappa", 0.6)
    sim.set(0, "kappa", 0.7)
    assert [e.new for e in sim.events] == [0.6, 0.7]


def test_merged_events_run_as_the_unmerged_changes():
    """The merge is exact: values set and replaced at one step give the same run as the last value alone."""
    a, b = short(), short()
    for sim in (a, b):
        sim.advance(2000)
    for v in (1.0, 9.0, 6.0):
        a.set(1, "H", v, drag=True)
    b.set(1, "H", 6.0)
    for sim in (a, b):
        sim.run_to_end()
    assert a.digest() == b.digest()
    np.testing.assert_array_equal(a.recorder.rows, b.recorder.rows)


def dragged() -> Simulation:
    """A drag while running: intermediate values at different steps (each acted), then the final one."""
    sim = short()
    for k, v in enumerate((3.5, 4.0, 4.5)):
        sim.advance(400 + k)
        sim.set(1, "k1", v, drag=True)
    sim.advance(300)
    sim.set(1, "k1", 5.0)
    sim.run_to_end()
    return sim


def test_drag_events_are_kept_and_replay_bit_for_bit():
    """Every value of a running drag acted, so each is an event (marked drag), and the file replays exactly."""
    sim = dragged()
    doc = export_run(sim)
    assert [e.get("drag", False) for e in doc["events"]] == [True, True, True, False]
    assert "drag" not in doc["events"][-1]  # the final value: as any change
    result = replay(load_run(dumps(doc)))
    assert result.matches, result.reason
    assert result.digest == sim.digest()
    assert [e.to_dict() for e in result.simulation.events] == doc["events"]


def test_a_file_without_drag_or_kind_keys_loads_and_reproduces():
    """A run file written before events had ``drag`` and ``kind`` loads (defaults) and its inputs digest holds."""
    sim = short()
    sim.advance(1000)
    sim.set(1, "k2", 5.0)
    sim.run_to_end()
    doc = export_run(sim)
    assert set(doc["events"][0]) == {"step", "scope", "path", "old", "new"}  # the old format exactly
    record = load_run(dumps(doc))
    assert record.events[0].drag is False and record.events[0].kind == "set"
    assert replay(record).matches
    doc["samples"]["L1.X"][5] += 1e-9  # inputs untouched: the cause named is an edit of the results
    verdict = replay(load_run(dumps(doc))).reason
    assert "differing sections were edited" in verdict, verdict


def test_the_drag_flag_is_an_input_of_the_run():
    """The flag does not change the numbers, but it is part of the inputs digest (an edit of it is seen)."""
    doc = export_run(dragged())

    def digest() -> str:
        r = load_run(dumps(doc))
        return inputs_digest(r.config, r.events, r.steps, r.disturbances)

    assert digest() == doc["inputs_digest"]
    del doc["events"][0]["drag"]
    assert digest() != doc["inputs_digest"]


def diverged_then_restarted(restart_at: int = 4000) -> Simulation:
    """Lane 1 diverges at H = 150, gets its H back, and is restarted; lane 0 runs on."""
    sim = short(horizon=2.0)
    sim.set(1, "H", 150.0)
    sim.advance(restart_at)
    assert sim.lanes[1].status == "diverged"
    sim.set(1, "H", 20.0)
    sim.restart_lane(1)
    sim.run_to_end()
    return sim


def test_a_restarted_lane_starts_again_and_the_others_go_on():
    """A restart re-initialises the lane at the current step (initial pose, wheels at rest, no rules), it tracks
    again to the horizon, and the other lane's run is exactly as without the restart."""
    sim = short(horizon=2.0)
    sim.set(1, "H", 150.0)
    sim.advance(4000)
    sim.set(1, "H", 20.0)
    event = sim.restart_lane(1)
    lane, pose = sim.lanes[1], sim.config.scenario.initial_pose
    assert event.to_dict() == {"step": 4000, "scope": "1", "path": "", "old": None, "new": None, "kind": "restart"}
    assert lane.status == "running" and lane.diverged_at is None and lane.reason == ""
    assert lane.state.tolist() == [pose.X, pose.Y, pose.theta, 0.0, 0.0, 0.0, 0.0]
    assert lane.rules["n_rules"].tolist() == [0, 0, 0, 0]
    assert len(lane.down) == 1 and 0 < lane.down[0][0] < lane.down[0][1] == pytest.approx(0.4)  # its time down
    sim.run_to_end()
    assert lane.status == "finished"
    assert sim.metrics(1, 1.5)["max_e_p"] < 0.01  # tracking again: within a centimetre after 1 s
    alone = short(horizon=2.0)
    alone.set(1, "H", 150.0)
    alone.run_to_end()
    for name in ("X", "Y", "e_x", "tau1"):
        np.testing.assert_array_equal(sim.samples()[f"L0.{name}"], alone.samples()[f"L0.{name}"])


def test_a_restart_at_step_zero_changes_nothing():
    """A restart before the first step leaves the run bit for bit as it was (state, rules, ω_d, τ all initial)."""
    a, b = short(), short()
    b.restart_lane(1)
    a.run_to_end()
    b.run_to_end()
    assert a.digest() == b.digest()


def test_a_restart_has_no_kick():
    """The restart's previous ω_d is the outer loop's at the restart state, so ω̇_d = 0 at its first step: with the
    wheels at rest and no rules, eq. (13) gives τ = H s = H ω_d there, as at a start (not M ω_d/dt more)."""
    sim = short(horizon=2.0)
    sim.advance(5000)  # a sample step (decimation 50): the restart's first step is recorded
    sim.restart_lane(1)
    sim.advance(1)
    s, H = sim.samples(), sim.config.lanes[1].H
    tau = [s[f"L1.tau{i}"][-1] for i in range(1, 5)]
    omega_d = [s[f"L1.omega_d{i}"][-1] for i in range(1, 5)]
    assert tau == pytest.approx([h * w for h, w in zip(H, omega_d, strict=True)], rel=1e-12)


def test_a_restart_replays_bit_for_bit():
    """A restart is an event of the run file: the replay restarts the lane at the same step."""
    sim = diverged_then_restarted()
    doc = export_run(sim)
    assert doc["events"][-1]["kind"] == "restart"
    result = replay(load_run(dumps(doc)))
    assert result.matches, result.reason
    assert result.digest == sim.digest()


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        ({"scope": "scenario"}, "events[2]"),
        ({"path": "k1"}, "events[2]"),
        ({"new": 3.0}, "events[2]"),
        ({"kind": "jump"}, "events[2].kind"),
    ],
)
def test_malformed_restarts_are_refused(edit, field):
    """A restart names a lane and nothing else; an unknown kind is refused."""
    doc = export_run(diverged_then_restarted())
    doc["events"][2].update(edit)
    with pytest.raises(RunError) as err:
        load_run(dumps(doc))
    assert err.value.field == field


def test_restart_refused_for_no_lane_or_at_the_horizon():
    """No lane 5; nothing to restart once the run is at its horizon."""
    sim = short(horizon=0.01)
    with pytest.raises(ConfigError):
        sim.restart_lane(5)
    sim.run_to_end()
    with pytest.raises(ConfigError):
        sim.restart_lane(0)
