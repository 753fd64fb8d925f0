"""Presets' default metrics windows: leaving the start transient out shows the figure's headline early."""

from __future__ import annotations

import pytest

from omr_core import Simulation, get_preset
from omr_core.scenarios import PRESETS


@pytest.mark.parametrize("name", [n for n, p in PRESETS.items() if p.transient is not None])
def test_window_after_transient_shows_the_headline_before_half_time(name):
    """At t = 10 s (before T/2) the window [transient, t] gives SOFNN-SMC ≤ 0.2 × SMC (check T1's bar),
    while the whole run so far does not: the transient is what hid it."""
    p = PRESETS[name]
    assert 0 < p.transient < p.config.scenario.horizon / 2
    sim = Simulation(get_preset(name))
    sim.advance(int(round(10.0 / sim.dt)))
    lanes = {lane.config.controller: j for j, lane in enumerate(sim.lanes)}
    after = {c: sim.metrics(j, p.transient)["rms_e_p"] for c, j in lanes.items()}
    whole = {c: sim.metrics(j, 0.0)["rms_e_p"] for c, j in lanes.items()}
    assert after["sofnn_smc"] <= 0.2 * after["smc"]
    assert whole["sofnn_smc"] > 0.2 * whole["smc"]
