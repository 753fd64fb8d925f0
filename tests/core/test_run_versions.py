"""Run files across versions (issue 20 item 1): files written by earlier versions load, migrate and replay;
replay compares what both versions define; a new parameter or metric never reads as an edit.

The fixtures in tests/fixtures/runs/ were exported by earlier versions of this tool (see their README) and are
replayed here from now on: never re-export them, add new ones beside them.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from pydantic.fields import FieldInfo

from omr_core import metrics, runs
from omr_core.config import LaneConfig, RunConfig, ScenarioConfig
from omr_core.disturbances import Kick, MassStep
from omr_core.engine import Simulation
from omr_core.metrics import Metric
from omr_core.runs import (
    MIGRATIONS,
    VERSION,
    DisturbanceRecord,
    canonical,
    dumps,
    export_run,
    inputs_digest,
    load_run,
    migrate,
    replay,
)

from .helpers import preset

FIXTURES = Path(__file__).parents[1] / "fixtures" / "runs"
FILES = sorted(FIXTURES.glob("v*_*.json"))


def _text(path: Path) -> str:
    return path.read_text()


def assert_reproduces(result: runs.ReplayResult, doc: dict[str, Any]) -> None:
    """Reproduced; or, on other software or another CPU class than the file's, that difference is named."""
    cause = result.reason.split("Likely cause:")[-1]
    assert "edited" not in cause, result.reason
    if result.matches:
        assert result.reason.startswith("reproduces:")
        return
    here = runs.software_versions()
    changed = [k for k, v in here.items() if doc["software"].get(k) != v]
    assert changed, result.reason  # same software and machine class: it must reproduce
    assert "other software versions, platform or CPU class" in cause
    assert all(f"{k} {doc['software'][k]} → {here[k]}" in cause for k in changed)


def test_there_are_fixtures_of_every_earlier_version():
    """At least one file of each version this tool reads, including a preview lane, a live change and a kick."""
    docs = [json.loads(_text(f)) for f in FILES]
    assert {d["version"] for d in docs} >= set(MIGRATIONS)
    assert any(lane["preview"] for d in docs for lane in d["config"]["lanes"])
    assert any(d["events"] for d in docs) and any(d["disturbances"] for d in docs)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_earlier_files_load_and_replay(path):
    """Every fixture loads (migrated to this version) and replays: reproduced, or the software difference named."""
    doc = json.loads(_text(path))
    record = load_run(_text(path))
    assert record.version == VERSION
    assert_reproduces(replay(record), doc)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_an_edit_of_an_earlier_file_is_still_found(path):
    """Migrating a file keeps an edit of its inputs visible: an edited gain reads as edited, not as software."""
    doc = json.loads(_text(path))
    doc["config"]["lanes"][0]["k1"] += 0.5
    result = replay(load_run(json.dumps(doc)))
    assert not result.matches
    assert result.reason.endswith("the configuration, events or disturbances were edited after export")


def test_migrations_step_through_every_version():
    """One migration step per earlier version, each to the next; the chain ends at VERSION."""
    assert sorted(MIGRATIONS) == list(range(1, VERSION))
    for version, step in MIGRATIONS.items():
        doc = json.loads(_text(next(f for f in FILES if f.name.startswith(f"v{version}_"))))
        doc.pop("samples")
        assert step(doc)["version"] == version + 1
    assert migrate({"version": 1, "format": "omr-run"})["version"] == VERSION


ADDED = {LaneConfig: ("torque_limit", float, 1e9), ScenarioConfig: ("rolling_model", str, "none")}


@pytest.fixture
def later_version():
    """This version as a later one would be: a lane and a scenario parameter added to the models, each with its
    default (the models are rebuilt in place, and restored after the test)."""
    holders = (LaneConfig, ScenarioConfig, RunConfig, runs.RunRecord)
    for model, (name, kind, default) in ADDED.items():
        model.model_fields[name] = FieldInfo.from_annotated_attribute(kind, default)
    for model in holders:
        model.model_rebuild(force=True)
    yield
    for model, (name, _, _) in ADDED.items():
        del model.model_fields[name]
    for model in holders:
        model.model_rebuild(force=True)


def _with_metrics(monkeypatch: pytest.MonkeyPatch, add: tuple[Metric, ...], drop: tuple[str, ...] = ()) -> None:
    """This version's catalogue with metrics added and some dropped (as a later version's could be)."""
    kept = tuple(m for m in metrics.CATALOGUE if m.name not in drop)
    monkeypatch.setattr(metrics, "CATALOGUE", kept + add)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_held_out_a_new_parameter_and_metric_leave_old_files_reproducing(path, monkeypatch, later_version):
    """The promise, held out: add a parameter with its default (a lane's and the scenario's) and a metric, drop a
    metric; every earlier file still replays as reproduced (or names the software), never as edited; the new
    metric is "not recorded", the dropped one "no longer computed"."""
    doc = json.loads(_text(path))
    settling = Metric("settling_e_p", "settling e_p", "m", "max", "e_p", "a metric added later")
    _with_metrics(monkeypatch, (settling,), drop=("itae_e_x",))
    record = load_run(_text(path))
    assert record.config.lanes[0].torque_limit == 1e9
    result = replay(record)
    assert_reproduces(result, doc)
    missing = sorted({m.name for m in metrics.CATALOGUE} - set(doc["lanes"][0]["metrics"]) - set(metrics.MACHINE))
    assert "settling_e_p" in missing and "itae_e_x" not in missing
    assert result.unchecked == {"not recorded": missing, "no longer computed": ["itae_e_x"]}
    assert f"not recorded: {', '.join(missing)}" in result.reason and "no longer computed: itae_e_x" in result.reason


def test_held_out_a_new_parameter_at_its_default_keeps_the_inputs_digest(request):
    """The inputs digest of the same inputs before and after a parameter is added with its default; the parameter
    at another value changes it."""
    data = preset("fig8_figure_eight", horizon=0.05).model_dump()
    before = inputs_digest(RunConfig.model_validate(data), [], 10, [])
    request.getfixturevalue("later_version")
    later = RunConfig.model_validate(data)
    assert later.lanes[0].torque_limit == 1e9 and later.scenario.rolling_model == "none"
    assert inputs_digest(later, [], 10, []) == before
    data["lanes"][0]["torque_limit"] = 50.0
    assert inputs_digest(RunConfig.model_validate(data), [], 10, []) != before


def test_the_digest_covers_every_input():
    """A change of any part of the inputs (a gain, the steps, an event, a disturbance) changes the digest; a union's
    tag is kept, so two disturbances at their defaults do not collide."""
    cfg = preset("fig8_figure_eight", horizon=0.05)
    base = inputs_digest(cfg, [], 10, [])
    other = cfg.model_copy(update={"lanes": [cfg.lanes[0].model_copy(update={"k1": 3.5}), cfg.lanes[1]]})
    event = runs.EventRecord(step=3, scope="0", path="k1", old=3.0, new=3.5)
    variants = [inputs_digest(other, [], 10, []), inputs_digest(cfg, [], 11, []), inputs_digest(cfg, [event], 10, [])]
    assert len({base, *variants}) == 4
    kick, mass = (DisturbanceRecord(step=1, lanes=[0], disturbance=d) for d in (Kick(), MassStep()))
    assert canonical(kick) != canonical(mass)
    assert inputs_digest(cfg, [], 10, [kick]) != inputs_digest(cfg, [], 10, [mass])


def test_an_export_of_this_version_replays_and_keeps_its_digest():
    """This version's own file: version VERSION, and its inputs digest is the one replay checks."""
    sim = Simulation(preset("fig8_figure_eight", horizon=0.05))
    sim.advance(200)
    sim.set(0, "k2", 5.0)
    sim.run_to_end()
    doc = export_run(sim)
    assert doc["version"] == VERSION
    record = load_run(dumps(doc))
    assert inputs_digest(record.config, record.events, record.steps, record.disturbances) == doc["inputs_digest"]
    assert replay(record).matches
