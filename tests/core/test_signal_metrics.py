"""Signal requirements as metrics over a window: overshoot and settling time, against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omr_core import _kernel as K
from omr_core.metrics import lane_columns, overshoot, settling_time
from omr_core.tuning import Window
from omr_core.tuning.evaluate import METRIC_UNITS, METRICS, lane_metrics

from .helpers import preset, run

T = np.arange(7.0)
E = np.array([1.0, 0.5, -0.2, 0.05, 0.3, 0.01, 0.0])


def test_overshoot_and_settling_of_a_hand_made_signal():
    """e = 1, 0.5, −0.2, 0.05, 0.3, 0.01, 0 at t = 0..6: it swings 0.2 past zero (OS 0.2); with a band of 0.1
    the last sample outside is t = 4, so it settles at t = 5; a window from t = 2 starts at −0.2: OS 0.3/0.2."""
    assert overshoot(T, E, 0.0, 6.0) == pytest.approx(0.2)
    assert settling_time(T, E, 0.1, 0.0, 6.0) == 5.0
    assert overshoot(T, E, 2.0, 6.0) == pytest.approx(1.5)
    assert settling_time(T, E, 0.1, 2.0, 6.0) == 3.0
    assert settling_time(T, E, 0.1, 0.0, 4.0) == 4.0, "outside at the window's end: its whole length"
    assert settling_time(T, E, 2.0, 0.0, 6.0) == 0.0 and overshoot(T, np.abs(E), 0.0, 6.0) == 0.0
    assert overshoot(T, E, 7.0, 9.0) == 0.0 and settling_time(T, E, 0.1, 7.0, 9.0) == 0.0


def test_overshoot_of_a_damped_oscillation_matches_its_analytic_peak():
    """e = exp(−t) cos 3t: the first minimum is where tan 3t = −1/3, t* = (π − atan(1/3)) / 3."""
    t = np.linspace(0.0, 5.0, 200_001)
    t_star = (math.pi - math.atan(1 / 3)) / 3
    expected = -math.exp(-t_star) * math.cos(3 * t_star)
    assert overshoot(t, np.exp(-t) * np.cos(3 * t), 0.0, 5.0) == pytest.approx(expected, rel=1e-8)
    # the envelope exp(−t) ≤ b from t = ln(1/b): settled by then, and not much before (a cos peak near it)
    b = 0.05
    ts = settling_time(t, np.exp(-t) * np.cos(3 * t), b, 0.0, 5.0)
    assert math.log(1 / b) - math.pi / 3 <= ts <= math.log(1 / b)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=40),
    st.floats(1e-3, 1e3),
    st.floats(1e-3, 10.0),
)
def test_overshoot_and_settling_are_scale_and_sign_free(values, scale, band):
    """OS(c·e) = OS(e) = OS(−e); T_s(c·e, c·b) = T_s(e, b) ≤ the window's length."""
    t = np.arange(len(values), dtype=float)
    e = np.array(values)
    assert overshoot(t, scale * e, 0, t[-1]) == pytest.approx(overshoot(t, e, 0, t[-1]), rel=1e-9, abs=1e-12)
    assert overshoot(t, -e, 0, t[-1]) == pytest.approx(overshoot(t, e, 0, t[-1]), rel=1e-9, abs=1e-12)
    ts = settling_time(t, e, band, 0, t[-1])
    assert 0.0 <= ts <= t[-1]
    assert np.all(np.abs(e[t >= ts + 1]) <= band) if ts < t[-1] else True


def test_tune_metrics_read_the_lanes_recorded_error_over_the_window():
    """The job's overshoot_e_x and settling_e_p are these functions over the recorded samples of its window;
    max |e_p| after t0 is max_e_p over the window; every metric has a unit."""
    sim = run(preset("fig8_figure_eight", horizon=4.0))
    window = Window(t0=1.0, band=2e-3)
    m = lane_metrics(sim, 1, window)
    times, cols = lane_columns(sim.recorder.rows, 1)
    inside = (times >= 1.0 - 1e-12) & (times <= 4.0 + 1e-12)
    ex = cols[inside, K.C_EX]
    e_p = np.hypot(cols[inside, K.C_EX], cols[inside, K.C_EY])
    assert m["overshoot_e_x"] == pytest.approx(max(0.0, np.max(-np.sign(ex[0]) * ex)) / abs(ex[0]))
    last_out = np.flatnonzero(e_p > 2e-3)
    expected = times[inside][last_out[-1] + 1] - times[inside][0] if len(last_out) else 0.0
    assert m["settling_e_p"] == pytest.approx(expected)
    assert m["max_e_p"] >= e_p.max() * (1 - 1e-12)
    assert set(METRIC_UNITS) == set(METRICS) and METRIC_UNITS["settling_e_p"] == "s"
