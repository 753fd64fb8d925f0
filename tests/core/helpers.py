"""Shared helpers for the scenario tests: run presets with overrides, read the recorded columns."""

from __future__ import annotations

import numpy as np

from omr_core.config import RunConfig
from omr_core.engine import Simulation
from omr_core.kinematics import jacobian_pinv
from omr_core.scenarios import get_preset


def preset(name: str, lanes: list[int] | None = None, **scenario: object) -> RunConfig:
    """A preset with scenario fields overridden and optionally a subset of its lanes."""
    cfg = get_preset(name)
    sc = cfg.scenario.model_copy(update=scenario)
    chosen = cfg.lanes if lanes is None else [cfg.lanes[j] for j in lanes]
    return RunConfig.model_validate(
        {**cfg.model_dump(), "scenario": sc.model_dump(), "lanes": [lane.model_dump() for lane in chosen]}
    )


def run(cfg: RunConfig) -> Simulation:
    """Run a configuration to its horizon."""
    sim = Simulation(cfg)
    sim.run_to_end()
    return sim


def wheel(cols: dict, lane: int, name: str) -> np.ndarray:
    """Stack the four wheel columns ``name1..name4`` of a lane, shape (n, 4)."""
    return np.column_stack([cols[f"L{lane}.{name}{i}"] for i in range(1, 5)])


def world_velocity(sim: Simulation, cols: dict, lane: int) -> np.ndarray:
    """The robot's world velocity from the recorded wheel speeds, eq. (2) and method.md §2, shape (n, 2)."""
    r = sim.config.scenario.robot
    v = wheel(cols, lane, "omega") @ jacobian_pinv(r.R, r.lx, r.ly).T
    th = cols[f"L{lane}.theta"]
    c, s = np.cos(th), np.sin(th)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])
