"""Shared helpers for the scenario tests: run presets with overrides, read the recorded columns."""

from __future__ import annotations

from omr_core.config import RunConfig
from omr_core.engine import Simulation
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
