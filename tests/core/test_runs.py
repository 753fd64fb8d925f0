"""The run record (design.md §3): export → import → replay, tamper detection, malformed files refused."""

from __future__ import annotations

import json

import pytest

from omr_core.engine import Simulation
from omr_core.runs import RunError, dumps, export_run, load_run, replay, samples_csv

from .helpers import preset


@pytest.fixture(scope="module")
def recorded():
    """A short race with two live changes, exported."""
    sim = Simulation(preset("fig8_figure_eight", horizon=0.6))
    sim.advance(1500)
    sim.set(1, "k2", 5.0)
    sim.advance(1500)
    sim.set("scenario", "uncertainty.scale", 0.5)
    sim.run_to_end()
    return sim, dumps(export_run(sim))


def test_round_trip_reproduces(recorded):
    """Export → import → replay gives identical samples and digest."""
    sim, text = recorded
    result = replay(load_run(text))
    assert result.matches and result.digest == sim.digest()
    assert result.simulation.samples().keys() == sim.samples().keys()
    for k, v in sim.samples().items():
        assert result.simulation.samples()[k].tolist() == v.tolist()
    assert [e.to_dict() for e in result.simulation.events] == [e.to_dict() for e in sim.events]


def test_file_has_no_nan_and_all_parts(recorded):
    """The record carries versions, config, events, plans, rule bases, metrics, samples and digest."""
    doc = json.loads(recorded[1])
    assert {"format", "version", "software", "config", "events", "lanes", "samples", "digest"} <= doc.keys()
    assert "NaN" not in recorded[1] and "Infinity" not in recorded[1]
    assert len(doc["lanes"][1]["rule_bases"]) == 4 and doc["lanes"][1]["metrics"]["rules"][0] >= 1


def test_edited_event_does_not_reproduce(recorded):
    """An edited event is flagged 'does not reproduce' with the likely cause."""
    doc = json.loads(recorded[1])
    doc["events"][0]["new"] = 5.5
    result = replay(load_run(json.dumps(doc)))
    assert not result.matches and "edited" in result.reason


def test_edited_config_does_not_reproduce(recorded):
    """An edited configuration is flagged, naming the edit as the likely cause."""
    doc = json.loads(recorded[1])
    doc["config"]["lanes"][0]["k1"] = 3.5
    result = replay(load_run(json.dumps(doc)))
    assert not result.matches and "configuration or events were edited" in result.reason


def test_other_versions_named_as_cause(recorded):
    """A record from other software versions names them when it does not reproduce."""
    doc = json.loads(recorded[1])
    doc["software"]["numba"] = "0.1"
    doc["digest"] = "0" * 64
    assert "numba 0.1" in replay(load_run(json.dumps(doc))).reason


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(version=2), "version"),
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.pop("config"), "config"),
        (lambda d: d["config"]["lanes"][0].update(Mt1=0.9), "config"),
        (lambda d: d.update(digest="xyz"), "digest"),
    ],
)
def test_malformed_files_refused(recorded, edit, field):
    """Wrong version or format, missing fields, broken config, bad digest: refused with the field named."""
    doc = json.loads(recorded[1])
    edit(doc)
    with pytest.raises(RunError) as exc:
        load_run(json.dumps(doc))
    assert exc.value.field.startswith(field)


def test_non_finite_and_oversized_and_not_json(recorded):
    """NaN in the file, an oversized file, and non-JSON are refused with their reason."""
    with pytest.raises(RunError, match="non-finite"):
        load_run(recorded[1].replace('"k1":3.0', '"k1":NaN', 1))
    with pytest.raises(RunError, match="at most 100 bytes"):
        load_run(recorded[1], max_bytes=100)
    with pytest.raises(RunError, match="not valid JSON"):
        load_run("{nope")


def test_csv_has_header_and_rows(recorded):
    """CSV of the samples: one header of column names, one row per sample."""
    sim = recorded[0]
    lines = samples_csv(sim).splitlines()
    assert lines[0].split(",")[:3] == ["t", "L0.X", "L0.Y"]
    assert len(lines) == 1 + len(sim.samples()["t"])


def test_import_limit_covers_every_export():
    """design.md §3: the upload limit is larger than the largest file the tool can export."""
    from omr_core.config import MAX_LANES, LaneConfig
    from omr_core.runs import MAX_BYTES, export_size_bound

    cap = LaneConfig.model_fields["rule_capacity"].metadata
    largest = max(m.le for m in cap if hasattr(m, "le"))
    assert export_size_bound(MAX_LANES, largest) < MAX_BYTES


def test_export_is_thinned_and_within_its_bound():
    """A record longer than EXPORT_MAX_ROWS is thinned uniformly (ends kept) and stays under its size bound."""
    from omr_core import runs

    sim = Simulation(preset("fig8_figure_eight", horizon=2.0, record_rate=1e4, sample_cap=30_000))
    sim.run_to_end()
    doc = export_run(sim)
    t = doc["samples"]["t"]
    assert len(t) == runs.EXPORT_MAX_ROWS and t[0] == 0.0 and t[-1] == sim.samples()["t"][-1]
    assert len(dumps(doc)) < runs.export_size_bound(2, 1024)
    assert replay(load_run(dumps(doc))).matches
