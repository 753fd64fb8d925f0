"""Trajectory families as one registry (issue 20 item 3): fields, reference, period, what the page draws.

docs/architecture.md §4 "Add a trajectory family": these tests fail when a step is left out (a family the
config cannot choose, a field without a slot, a family without its branch of ``reference``, a period that does
not close the drawn path, a family no preset uses).
"""

from __future__ import annotations

import math
import typing

import numpy as np
import pytest

from omr_core.config import TrajectoryConfig
from omr_core.engine import Simulation
from omr_core.scenarios import PRESETS, get_preset, rounded_square, trajectory_array
from omr_core.trajectories import FAM, FAMILIES, SLOTS, path_span, period, reference, sample
from server.sessions.frames import reference_path

from .helpers import preset as short_preset


def _example(family: str) -> np.ndarray:
    """The reference of the first preset that uses the family."""
    name = next(n for n, p in PRESETS.items() if p.config.scenario.trajectory.family == family)
    return trajectory_array(get_preset(name).scenario.trajectory)


def _pose_and_rates(traj: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    out, pose, rates = np.empty(6), np.empty((len(t), 3)), np.empty((len(t), 3))
    for k, tk in enumerate(t):
        reference(float(tk), traj, out)
        pose[k], rates[k] = out[:3], out[3:]
    return pose, rates


def test_the_registry_the_config_and_the_slots_agree():
    """The config's family choices are the registry's; every field a family reads is a config field with a slot;
    every config field belongs to a family; each family packs its own index."""
    choices = typing.get_args(TrajectoryConfig.model_fields["family"].annotation)
    assert list(choices) == list(FAMILIES)
    fields = set(TrajectoryConfig.model_fields) - {"family"}
    read = {f for family in FAMILIES.values() for f in family.fields}
    assert read == fields and set(SLOTS) == fields
    assert len(set(SLOTS.values())) == len(SLOTS) and FAM not in SLOTS.values()
    assert sorted(f.index for f in FAMILIES.values()) == list(range(len(FAMILIES)))
    for family in FAMILIES.values():
        assert trajectory_array(TrajectoryConfig(family=family.name))[FAM] == family.index


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_family_is_a_preset_and_a_moving_closed_curve_with_consistent_rates(family):
    """A preset uses each family; its reference moves, closes after its period, and its rates are the derivative of
    its pose (central differences, away from the joints of a piecewise curve)."""
    traj = _example(family)
    T = period(traj)
    assert T is not None and T > 0
    t = np.linspace(0.0, T, 4001)
    pose, rates = _pose_and_rates(traj, t)
    assert np.ptp(pose[:, 0]) > 0.1 and np.ptp(pose[:, 1]) > 0.1
    np.testing.assert_allclose(pose[-1], pose[0], atol=1e-9)
    h = 1e-6
    ahead, _ = _pose_and_rates(traj, t + h)
    behind, _ = _pose_and_rates(traj, t - h)
    np.testing.assert_allclose((ahead - behind) / (2 * h), rates, atol=2e-4)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_the_page_draws_the_whole_curve(family):
    """The reference message spans one full period and closes (the page used to draw 69 % of a rounded square)."""
    traj = _example(family)
    body = reference_path(traj, horizon=1000.0)
    assert body["closed"] and body["span"] == path_span(traj, 1000.0) == period(traj)
    assert math.hypot(body["x"][-1] - body["x"][0], body["y"][-1] - body["y"][0]) < 1e-6


def test_rounded_square_against_its_definition():
    """Every point lies at distance r from the inner square of half-side L/2 − r, at speed v; the period is the
    perimeter 4(L − 2r) + 2πr over v; the heading swings θ0 + a sin(2πt/T)."""
    L, r, v, a, th0 = 2.0, 0.4, 0.3, 0.5, 0.25
    traj = trajectory_array(rounded_square(L, r, v, turn=a, heading=th0))
    T = (4 * (L - 2 * r) + 2 * math.pi * r) / v
    assert period(traj) == pytest.approx(T, rel=1e-15)
    t = np.linspace(0.0, 2 * T, 9001)
    pose, rates = _pose_and_rates(traj, t)
    h = L / 2 - r
    outside = np.hypot(np.maximum(np.abs(pose[:, 0]) - h, 0.0), np.maximum(np.abs(pose[:, 1]) - h, 0.0))
    np.testing.assert_allclose(outside, r, atol=1e-12)
    np.testing.assert_allclose(np.hypot(rates[:, 0], rates[:, 1]), v, rtol=1e-12)
    np.testing.assert_allclose(pose[:, 2], th0 + a * np.sin(2 * math.pi * t / T), atol=1e-12)
    assert (pose[0, 0], pose[0, 1]) == pytest.approx((-L / 2 + r, -L / 2))  # the start of the bottom edge
    corner = trajectory_array(rounded_square(1.0, 5.0, 1.0))  # a radius above L/2 is L/2: a circle
    pose, _ = _pose_and_rates(corner, np.linspace(0.0, period(corner), 50))
    np.testing.assert_allclose(np.hypot(pose[:, 0], pose[:, 1]), 0.5, atol=1e-12)


def test_the_kernel_tracks_the_family_and_its_turning_heading():
    """The kernel's recorded Pd is the rounded square's, heading included (it turns while the robot translates),
    and both controllers follow it."""
    sim = Simulation(short_preset("rounded_square_turn", horizon=8.0))
    sim.run_to_end()
    cols = sim.samples()
    traj = trajectory_array(sim.config.scenario.trajectory)
    pose, _ = _pose_and_rates(traj, cols["t"])
    for j in range(2):
        np.testing.assert_array_equal(np.c_[cols[f"L{j}.Xd"], cols[f"L{j}.Yd"], cols[f"L{j}.thetad"]], pose)
        assert sim.lanes[j].status == "finished"
        assert np.ptp(cols[f"L{j}.theta"]) > 0.5  # the robot turned
        assert sim.metrics(j, 4.0)["rms_e_p"] < 0.05
    x, y, _, _ = sample(traj, cols["t"])
    np.testing.assert_array_equal(x, cols["L0.Xd"])
