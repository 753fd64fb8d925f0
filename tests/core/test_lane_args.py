"""One structure for a lane in compiled code (``_kernel.LaneArgs``): the kernel, the margin and the benchmarks'
hand-written twin take it the same way (issue 20)."""

from __future__ import annotations

import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from omr_core import _kernel as K
from omr_core import margin as mg
from omr_core.engine import Simulation, _lane_copy
from omr_core.fuzzy import RULE_ARRAYS, RuleBase

from .helpers import preset

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def sim() -> Simulation:
    """A Fig. 8 run 0.3 s in: both controllers, rules grown."""
    s = Simulation(preset("fig8_figure_eight", horizon=1.0))
    s.advance(3000)
    return s


def test_lane_args_are_the_engines_arrays(sim):
    """Simulation.lane_args hands the engine's own arrays (the kernel advances them in place), rules as RuleBase."""
    lane = sim.lanes[1]
    args = sim.lane_args(lane)
    assert args.state is lane.state and args.lp is lane.lp and args.acc is lane.acc and args.dt == sim.dt
    assert isinstance(args.rules, RuleBase) and RULE_ARRAYS == RuleBase._fields
    assert all(getattr(args.rules, name) is lane.rules[name] for name in RULE_ARRAYS)


@pytest.mark.parametrize("cut", [True, False])
def test_a_deferred_copy_has_the_live_type_and_owns_its_arrays(sim, cut):
    """_lane_copy (a deferred check's inputs) keeps the numba type and shares no array with the lane."""
    args = sim.lane_args(sim.lanes[1])
    copy = _lane_copy(args, cut=cut)
    assert numba.typeof(copy) == numba.typeof(args)
    live = [a for a in (*args[:-1], *args.rules) if isinstance(a, np.ndarray)]
    assert not any(np.shares_memory(a, b) for a in live for b in (*copy[:-1], *copy.rules) if isinstance(b, np.ndarray))
    used = int(args.rules.n_rules.max())
    assert copy.rules.centres.shape[1] == (used if cut else args.rules.centres.shape[1])
    assert mg.margin_check(sim.time, copy) == mg.margin_check(sim.time, args)


@pytest.mark.parametrize("lane", [0, 1])
def test_the_benchmarks_hand_kernel_steps_a_lane_as_the_kernel_does(sim, lane, monkeypatch):
    """benchmarks/_reference_kernel.py (a flat rewrite) and _kernel.advance_lane, given copies of one LaneArgs,
    leave the same state, rules, samples and full-rate (q, ω) after 500 steps: an independent check of both."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    from _reference_kernel import reference_advance_lane

    out = []
    for kernel in (K.advance_lane, reference_advance_lane):
        args = _lane_copy(sim.lane_args(sim.lanes[lane]), cut=False)
        qw, rows = np.empty((500, 7)), np.empty((500 // sim.decim + 1, K.N_COL))
        done, n_samp, bits = kernel(sim.step_index, 500, sim.decim, args, np.empty((0, 7)), qw, rows)
        out.append((done, n_samp, bits, qw, rows[:n_samp], args.state, args.acc, *args.rules))
    assert out[0][:3] == out[1][:3] == (500, out[0][1], 0)
    for a, b in zip(out[0][3:], out[1][3:], strict=True):
        np.testing.assert_array_equal(a, b)
    sys.modules.pop("_reference_kernel", None)
