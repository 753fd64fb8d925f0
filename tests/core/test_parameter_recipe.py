"""The recipe "Add a parameter" (docs/architecture.md §4): every parameter reaches every consumer.

One pydantic field in omr_core/config.py is the whole declaration; from it the parameter must reach the
page's schema, the validation of a change (REST and websocket go through ``apply_change``), the run file
(its configuration and its inputs digest), the tuner's axes and what the simulation reads. These tests take
every leaf of ``config.PARAMETERS``, change it to another allowed value, and look for it in each consumer;
a field added without one of the recipe's steps (for example a kernel slot without its packing line in
``engine.lane_parameters``) fails here by name.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from omr_core.config import PARAMETERS, RunConfig, apply_change, config_schema
from omr_core.engine import Simulation
from omr_core.errors import ConfigError
from omr_core.params import GROUPS, RULES
from omr_core.runs import dumps, export_run, inputs_digest, load_run
from omr_core.tuning.space import tunable_parameters, with_values

ROOT = Path(__file__).resolve().parents[2]
# The parameters the simulation's arrays do not hold, and the file that reads each (the attribute is read there).
READ_ELSEWHERE = {
    ("scenario", "speed"): "server/sessions/changes.py",  # the playback pace of a session
    ("lane", "name"): "server/sessions/session.py",  # the lane's label (hello, the log, the legend)
    ("lane", "colour"): "server/sessions/session.py",  # the lane's colour on the page and in the scene
    ("lane", "kappa"): "omr_core/engine.py",  # the plan's κ, read when a lane lags (plan_entry)
}
FRACTIONS = (0.37, 0.61, 0.13, 0.87, 0.5, 0.02, 0.001)
ALL = [(scope, path) for scope, table in PARAMETERS.items() for path in table]


def _base() -> RunConfig:
    """The default run with lane 0 previewing, so that the preview's parameters enter its plan."""
    return apply_change(RunConfig(), "lane", 0, "preview", True)


def _candidates(e: dict[str, Any]) -> list[Any]:
    """Values other than the default, in the parameter's own range (the first the rules allow is taken)."""
    if e["enum"] is not None:
        return [v for v in e["enum"] if v != e["default"]]
    if e["type"] == "boolean":
        return [not e["default"]]
    if e["type"] == "string":
        return ["#123456" if e["pattern"] else "other name"]
    lo, hi = e["span"]
    values = [lo + f * (hi - lo) for f in FRACTIONS]
    return [int(round(v)) for v in values] if e["type"] == "integer" else values


def _value(cfg: RunConfig, scope: str, path: str) -> Any:
    """The parameter's value in ``cfg`` (lane 0 for a lane parameter)."""
    node: Any = cfg.scenario if scope == "scenario" else cfg.lanes[0]
    for part in path.split("."):
        node = getattr(node, part)
    return node


def changed(scope: str, path: str, base: RunConfig | None = None) -> tuple[RunConfig, Any]:
    """``base`` (default: :func:`_base`) with the parameter at another allowed value, and that value."""
    base = base or _base()
    e = PARAMETERS[scope][path]
    for v in _candidates(e) + [e["default"]]:
        if v == _value(base, scope, path):
            continue
        try:
            return apply_change(base, scope, 0 if scope == "lane" else None, path, v), v
        except ConfigError:
            continue
    raise AssertionError(f"{scope}.{path}: no other allowed value among {_candidates(e)}")


def engine_inputs(sim: Simulation) -> list[Any]:
    """What the kernel and the engine's loop read of a new simulation: every array and count they are given."""
    out: list[Any] = [sim.dt, sim.total_steps, sim.decim, sim.margin_every, sim.recorder.data.shape]
    out += [sim.M, sim.M_inv, sim.D_omega, sim.J_plus, sim.scen, sim.traj]
    for lane in sim.lanes:
        out += [lane.state, lane.lp, lane.plan, *(a.shape for a in lane.rules.values())]
    return out


def _same(a: list[Any], b: list[Any]) -> bool:
    return len(a) == len(b) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def base_inputs() -> list[Any]:
    return engine_inputs(Simulation(_base()))


@pytest.mark.parametrize(("scope", "path"), ALL, ids=[f"{s}.{p}" for s, p in ALL])
def test_every_parameter_reaches_the_simulation(scope, path, base_inputs):
    """A changed value changes what the kernel is given (recipe: its slot and its packing line), or the
    parameter is one READ_ELSEWHERE names, and that file reads it."""
    cfg, _ = changed(scope, path)
    moved = not _same(engine_inputs(Simulation(cfg)), base_inputs)
    where = READ_ELSEWHERE.get((scope, path))
    if where is None:
        assert moved, (
            f"{scope}.{path} changes nothing the simulation is given: add its kernel slot (_kernel.LP_*/SC_*) and "
            "its line in engine.lane_parameters or scenario_scalars (docs/architecture.md §4), or name its reader"
        )
    else:
        assert not moved, f"{scope}.{path} reaches the simulation's arrays: drop it from READ_ELSEWHERE"
        leaf = path.rsplit(".", 1)[-1]
        assert re.search(rf"\.{leaf}\b", (ROOT / where).read_text()), f"{where} does not read .{leaf}"


def test_read_elsewhere_names_parameters():
    """No stale entry: every parameter READ_ELSEWHERE names exists."""
    assert set(READ_ELSEWHERE) <= set(ALL), set(READ_ELSEWHERE) - set(ALL)


@pytest.mark.parametrize(("scope", "path"), ALL, ids=[f"{s}.{p}" for s, p in ALL])
def test_every_parameter_reaches_the_run_file(scope, path):
    """The run file keeps the value (export, validated import) and its inputs digest tells it from the default."""
    cfg, value = changed(scope, path)
    node = _value(load_run(dumps(export_run(Simulation(cfg)))).config, scope, path)
    assert node == pytest.approx([value] * len(node) if isinstance(node, list) else value)
    assert inputs_digest(cfg, [], 10, []) != inputs_digest(_base(), [], 10, [])


def test_every_parameter_reaches_the_page_schema():
    """``GET /api/schema``'s ``x-parameters`` has one entry per parameter, with a group the page knows."""
    entries = {(e["scope"], e["path"]): e for e in config_schema()["x-parameters"]}
    assert set(entries) == set(ALL)
    for key, e in entries.items():
        assert e["group"] in GROUPS and e["label"] and e["title"] and e["description"], key


@pytest.mark.parametrize("p", tunable_parameters(), ids=lambda p: p["name"])
def test_every_numeric_parameter_is_a_tuner_axis(p):
    """The tuner sets every numeric parameter by its name, as the change would (``space.with_values``)."""
    want, value = changed(p["scope"], p["path"])
    got = with_values(_base(), 0, {p["name"]: value[0] if isinstance(value, list) else value})
    assert got == want
    assert {(q["scope"], q["path"]) for q in tunable_parameters()} == {
        (s, path) for s, path in ALL if PARAMETERS[s][path]["type"] in ("number", "integer", "array")
    }


def test_every_rule_kind_is_evaluated_by_the_page():
    """A cross-field rule's fields are parameters of its scope, and web/js/checks.js evaluates its kind."""
    checks = (ROOT / "web/js/checks.js").read_text()
    for rule in RULES:
        assert set(rule.fields) <= set(PARAMETERS[rule.scope]), rule.name
        assert re.search(rf"^\s*{rule.kind}: \{{", checks, re.M), f"checks.js's KINDS lack {rule.kind}"
