"""Tests of omr_core.scenarios: each preset's configuration matches its paper equation (method.md §9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omr_core.config import ConfigError, RunConfig, TrajectoryConfig
from omr_core.engine import Simulation
from omr_core.scenarios import (
    PALETTE,
    PRESETS,
    Preset,
    circle,
    figure_eight,
    get_preset,
    line_sine,
    trajectory_array,
)
from omr_core.trajectories import RADIUS, SIDE, SPEED, period, sample, trajectory_params

NAMES = [
    "fig8_figure_eight",
    "fig12_large_figure_eight",
    "fig13_approximation",
    "fig14_rule_growth",
    "fig15_line_preview",
    "fig16_circle_preview",
    "fig16_entry_sweep",
    "fig8_kick",
    "fig8_payload",
]
BEYOND = ["rounded_square_turn"]  # presets of no paper figure (a trajectory family the paper does not use)
OKABE_ITO = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000"}
T = np.linspace(0.0, 30.0, 3001)

# The paper's curves, written out (method.md §9).
EQUATIONS = {
    28: (lambda t: 0.1 * np.sin(0.5 * t), lambda t: 0.2 * np.sin(t)),
    30: (lambda t: 1.0 * np.sin(0.5 * t), lambda t: 2.0 * np.sin(t)),
    31: (lambda t: t, lambda t: 0.25 * np.sin(t) + 2.0),
    32: (lambda t: 0.3 * np.sin(t) - 0.2, lambda t: 0.3 * np.cos(t) - 0.1),
}
EXPECTED = {  # name: (equation, horizon, initial pose, controllers, preview flags)
    "fig8_figure_eight": (28, 8 * math.pi, (0.1, 0.2, 0.0), ["smc", "sofnn_smc"], [False, False]),
    "fig12_large_figure_eight": (30, 8 * math.pi, (0.1, 0.2, 0.0), ["smc", "sofnn_smc"], [False, False]),
    "fig13_approximation": (28, 8 * math.pi, (0.1, 0.2, 0.0), ["sofnn_smc"], [False]),
    "fig14_rule_growth": (30, 8 * math.pi, (0.1, 0.2, 0.0), ["sofnn_smc"], [False]),
    "fig15_line_preview": (31, 10.0, (1.0, 1.5, 0.0), ["sofnn_smc"] * 2, [True, False]),
    "fig16_circle_preview": (32, 4 * math.pi, (0.0, 0.0, 0.0), ["sofnn_smc"] * 2, [True, False]),
    "fig16_entry_sweep": (32, 4 * math.pi, (0.0, 0.0, 0.0), ["sofnn_smc"] * 4, [True] * 4),
    "fig8_kick": (28, 8 * math.pi, (0.1, 0.2, 0.0), ["smc", "sofnn_smc"], [False, False]),
    "fig8_payload": (28, 8 * math.pi, (0.1, 0.2, 0.0), ["smc", "sofnn_smc"], [False, False]),
}


def test_preset_names():
    """Exactly the figure presets of method.md §13, then the others."""
    assert list(PRESETS) == NAMES + BEYOND
    assert all(isinstance(p, Preset) and p.name == name for name, p in PRESETS.items())


@pytest.mark.parametrize("name", NAMES + BEYOND)
def test_preset_validates(name):
    """Every preset is a valid RunConfig that survives a JSON round trip and names itself."""
    config = get_preset(name)
    assert RunConfig.model_validate_json(config.model_dump_json()) == config
    assert config.preset == name


@pytest.mark.parametrize("name", NAMES)
def test_preset_matches_its_equation(name):
    """Eqs. (28), (30)-(32): the preset's reference equals the paper's curve at every sampled t."""
    eq, horizon, pose, controllers, previews = EXPECTED[name]
    config = get_preset(name)
    x, y, _, _ = sample(trajectory_array(config.scenario.trajectory), T)
    fx, fy = EQUATIONS[eq]
    np.testing.assert_allclose(x, fx(T), atol=1e-12)
    np.testing.assert_allclose(y, fy(T), atol=1e-12)
    assert config.scenario.trajectory.heading == 0.0
    assert config.scenario.horizon == pytest.approx(horizon, rel=1e-15)
    q0 = config.scenario.initial_pose
    assert (q0.X, q0.Y, q0.theta) == pose
    assert [lane.controller for lane in config.lanes] == controllers
    assert [lane.preview for lane in config.lanes] == previews


@pytest.mark.parametrize("name", NAMES + BEYOND)
def test_preset_uses_section_10_defaults(name):
    """Presets change only what their figure needs: reading A, dt = 1e-4, default gains and thresholds."""
    config = get_preset(name)
    assert config.scenario.uncertainty.reading == "A" and config.scenario.uncertainty.scale == 1.0
    assert config.scenario.dt == 1e-4 and config.scenario.robot == RunConfig().scenario.robot
    sim = Simulation(config)
    for j, lane in enumerate(config.lanes):
        assert (lane.k1, lane.k2, lane.k3, lane.H, lane.Gamma_r) == (3, 3, 3, [20.0] * 4, 2e-4)
        assert (lane.Mt, lane.Mt1, lane.rule_offset, lane.rule_width) == (0.5, 0.1, 0.5, 5.0)
        r = sim.stability(j)
        assert r["inner"] < r["inner_warn"] and r["adaptation"] < r["adaptation_warn"]


@pytest.mark.parametrize("name", NAMES + BEYOND)
def test_preset_presentation(name):
    """Titles, figure labels, a one- or two-sentence 'what to watch', distinct Okabe-Ito colours."""
    preset = PRESETS[name]
    assert preset.title and (preset.figure.startswith("Fig") or name in BEYOND)
    sentences = [s for s in preset.what_to_watch.replace("e.g.", "eg").split(". ") if s.strip()]
    assert 1 <= len(sentences) <= 2 and preset.what_to_watch.endswith(".")
    colours = [lane.colour for lane in preset.config.lanes]
    assert set(colours) <= OKABE_ITO and len(set(colours)) == len(colours)
    assert len({lane.name for lane in preset.config.lanes}) == len(colours)


def test_entry_sweep_pairs():
    """Check P4: (κ, D_min) = (1, 0.1), (2, 0.2), (4, 0.4), (6, 0.6), all with PS on."""
    lanes = get_preset("fig16_entry_sweep").lanes
    assert [(lane.kappa, lane.D_min) for lane in lanes] == [(1, 0.1), (2, 0.2), (4, 0.4), (6, 0.6)]


def test_get_preset_is_a_deep_copy():
    """Changing a returned config leaves the preset untouched; unknown names are refused."""
    config = get_preset("fig8_figure_eight")
    config.lanes[0].H[0] = 1.0
    config.scenario.robot.m = 99.0
    fresh = get_preset("fig8_figure_eight")
    assert fresh.lanes[0].H[0] == 20.0 and fresh.scenario.robot.m == 10.0
    with pytest.raises(ConfigError) as info:
        get_preset("fig99")
    assert "fig8_figure_eight" in info.value.allowed.text


def test_palette_is_okabe_ito():
    """Lane colours come from the Okabe-Ito palette, blue first."""
    assert set(PALETTE) == OKABE_ITO and PALETTE[0] == "#0072B2"


# --- shape helpers -------------------------------------------------------------------------------------


def test_figure_eight_helper():
    """figure_eight(ax, ay, w): x at w/2, y at w, period 4π/w."""
    traj = figure_eight(0.3, 0.4, 2.0)
    arr = trajectory_array(traj)
    x, y, _, _ = sample(arr, T)
    np.testing.assert_allclose(x, 0.3 * np.sin(T), atol=1e-12)
    np.testing.assert_allclose(y, 0.4 * np.sin(2 * T), atol=1e-12)
    assert period(arr) == pytest.approx(2 * math.pi)


def test_circle_helper():
    """circle(r, w, cx, cy): constant radius about the centre, clockwise for w > 0, starts at the top."""
    arr = trajectory_array(circle(0.5, 2.0, 1.0, -1.0))
    x, y, dx, dy = sample(arr, T)
    np.testing.assert_allclose(np.hypot(x - 1.0, y + 1.0), 0.5, atol=1e-12)
    assert np.all((x - 1.0) * dy - (y + 1.0) * dx < 0)  # clockwise
    assert (x[0], y[0]) == pytest.approx((1.0, -0.5))
    assert period(arr) == pytest.approx(math.pi)


def test_line_sine_helper():
    """line_sine(v, a, w, y0): x = v t, y = y0 + a sin(w t), open curve."""
    arr = trajectory_array(line_sine(0.5, 0.1, 3.0, -1.0))
    x, y, _, _ = sample(arr, T)
    np.testing.assert_allclose(x, 0.5 * T, atol=1e-12)
    np.testing.assert_allclose(y, -1.0 + 0.1 * np.sin(3 * T), atol=1e-12)
    assert period(arr) is None


def test_trajectory_array_is_trajectory_params():
    """trajectory_array packs every field at its slot of trajectories.SLOTS (the harmonic family: index 0)."""
    cfg = TrajectoryConfig(
        centre_x=1,
        speed_x=2,
        amp_x=3,
        freq_x=4,
        phase_x=0.5,
        centre_y=6,
        amp_y=7,
        freq_y=8,
        phase_y=0.9,
        heading=1.0,
    )
    expected = trajectory_params(
        centre_x=1, speed_x=2, amp_x=3, freq_x=4, phase_x=0.5, centre_y=6, amp_y=7, freq_y=8, phase_y=0.9, heading=1.0
    )
    expected[[SIDE, RADIUS, SPEED]] = 2.0, 0.4, 0.3  # the rounded square's fields at their defaults
    np.testing.assert_array_equal(trajectory_array(cfg), expected)
