"""The staged warm-up (issue 18): runs defer their live checks while the checked loop compiles, and get the
same checks, in the same order, once it is compiled; the progress report counts what numba compiled."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from numba.core import event

from omr_core import _kernel as K
from omr_core import engine, warmup
from omr_core.disturbances import Noise, ScheduledDisturbance
from omr_core.engine import Simulation

from .helpers import preset


@pytest.fixture
def loop(monkeypatch) -> engine._CheckedLoop:
    """A fresh checked-loop state for this test (the module's own is shared by the process)."""
    fresh = engine._CheckedLoop()
    monkeypatch.setattr(engine, "_LOOP", fresh)
    return fresh


def _config(noise: bool = False):
    cfg = preset("fig8_figure_eight", horizon=0.6, margin_rate=50.0)
    if noise:
        cfg = cfg.model_copy(update={"disturbances": [ScheduledDisturbance(disturbance=Noise(seed=3))]})
    return cfg


def _types(sim: Simulation, lane: engine.Lane) -> numba.types.Type:
    """numba's type of the lane the checked loop passes to the check (``Simulation._advance_lane``)."""
    return numba.typeof(sim.lane_args(lane))


def _births(sim, lane):
    """The steps at which lane's rules were born."""
    return {b for wheel in sim.rule_bases(lane) for b in wheel["born"]}


@pytest.mark.parametrize("noise", [False, True])
def test_deferred_checks_are_the_live_checks(loop, noise):
    """Deferred for 0.25 s, then checked: the run, its digest and every check equal those of a checked run."""
    checked = Simulation(_config(noise))
    checked.run_to_end()
    engine.defer_checks()
    sim = Simulation(_config(noise))
    sim.advance(2500)
    assert all(lane.margin.n == 0 for lane in sim.lanes)
    for j, lane in enumerate(sim.lanes):  # checks before steps 1, 201, ..., 2401, and after every birth step
        assert [c.step for c in lane.deferred if not c.birth] == list(range(1, 2500, 200))
        assert [c.step for c in lane.deferred if c.birth] == sorted({b + 1 for b in _births(sim, j) if b < 2500})
    engine.warm_checks()
    assert loop.compiled.is_set() and not loop.deferring
    for lane in sim.lanes:  # the check compiled for the checked loop serves the deferred ones: no new signature
        assert numba.typeof(lane.deferred[0].lane) == _types(sim, lane)
    sim.run_to_end()  # computes the deferred checks first
    assert sim.digest() == checked.digest()
    assert np.array_equal(sim.recorder.rows, checked.recorder.rows)
    for j in range(len(sim.lanes)):
        got, want = sim.margins(j), checked.margins(j)
        assert all(np.array_equal(got[k], want[k]) for k in want) and got["t"].size >= 30
        assert not sim.lanes[j].deferred


def test_read_outs_settle_the_deferred_checks(loop):
    """``margins``, ``margin_summary`` and a divergence's reason see every check once the loop is compiled."""
    engine.defer_checks()
    sim = Simulation(_config())
    sim.advance(1000)
    loop.deferring = False
    loop.compiled.set()
    births = [len({b for b in _births(sim, j) if b < 1000}) for j in range(2)]
    assert sim.margin_summary(0)["max"] is not None and sim.lanes[0].margin.n == 5 + births[0]
    assert sim.margins(1)["t"].size == 5 + births[1] and not sim.lanes[1].deferred


def test_a_dry_run_keeps_its_checks_apart(loop):
    """Break look-ahead on copies of deferring lanes adds nothing to the lanes' own deferred checks."""
    engine.defer_checks()
    sim = Simulation(_config())
    sim.advance(500)
    n = [len(lane.deferred) for lane in sim.lanes]
    sim.dry_run(1000)
    assert [len(lane.deferred) for lane in sim.lanes] == n


def test_the_stages_reach_every_compiled_function_they_call():
    kernel, checks = (set(d.py_func.__name__ for d in s.work) for s in warmup.STAGES)
    assert {"advance_lane", "sofnn_output", "membership", "reference", "wheel_step", "segment"} <= kernel
    assert {"advance_checked", "jacobian_terms", "eigenvalues", "_hqr", "_contributions"} <= checks
    assert not kernel & checks and "advance_lane" not in checks  # each function counted in one stage


def test_progress_counts_the_compile_events_by_source_lines(loop):
    w = warmup.Warmup()
    assert w.status()["stage"] == "not started"
    w.stage, w.started = 0, 0.0
    work = warmup.STAGES[0].work
    w.on_end(event.Event("numba:compile", event.EventStatus.END, data={"dispatcher": K.advance_lane}))
    s = w.status()
    assert s["stage"] == "kernel" and s["functions_done"] == 1 and s["functions"] == len(work)
    assert s["fraction"] == pytest.approx(work[K.advance_lane] / sum(work.values()))
    assert s["remaining_s"] == pytest.approx(s["elapsed_s"] * (1 - s["fraction"]) / s["fraction"], rel=0.05)
    states = []
    w.run(lambda: states.append((w.status()["stage"], loop.deferring)))
    assert states == [("kernel", True)]  # ready after the kernel, checks still deferred
    assert w.status() == {"stage": "done", "failed": None} and not loop.deferring
