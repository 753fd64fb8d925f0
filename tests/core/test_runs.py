"""The run record (design.md §3): export → import → replay, tamper detection, malformed files refused."""

from __future__ import annotations

import json
import re

import pytest

from omr_core.engine import Simulation
from omr_core.runs import RunError, cpu_class, dumps, export_run, load_run, replay, samples_csv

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
    assert not result.matches and "configuration, events or disturbances were edited" in result.reason


def test_other_versions_named_as_cause(recorded):
    """A record from other software versions names them when it does not reproduce."""
    doc = json.loads(recorded[1])
    doc["software"]["numba"] = "0.1"
    doc["digest"] = "0" * 64
    assert "numba 0.1" in replay(load_run(json.dumps(doc))).reason


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(version=True), "version"),
        (lambda d: d.update(version=1.0), "version"),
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


# --- replay compares every recorded section -----------------------------------------------------------


def _lane0(d):
    return d["lanes"][0]


@pytest.mark.parametrize(
    ("section", "edit"),
    [
        ("samples", lambda d: d["samples"]["L0.X"].__setitem__(7, d["samples"]["L0.X"][7] + 1.0)),
        ("samples", lambda d: d["samples"]["L1.tau3"].__setitem__(-1, d["samples"]["L1.tau3"][-1] * (1 + 2**-52))),
        ("metrics", lambda d: _lane0(d)["metrics"].update(rms_e_p=_lane0(d)["metrics"]["rms_e_p"] * 0.5)),
        ("rule bases", lambda d: d["lanes"][1]["rule_bases"][2]["width"].__setitem__(0, 0.123)),
        ("plans", lambda d: _lane0(d)["plans"].append({"t_start": 0.1})),
        ("lane status", lambda d: _lane0(d).update(status="diverged")),
        ("events", lambda d: d["events"][0].update(old=1.25)),
    ],
)
def test_replay_compares_every_section(recorded, section, edit):
    """An edit of one recorded section (even one bit of one sample) is named; the others still match."""
    doc = json.loads(recorded[1])
    edit(doc)
    result = replay(load_run(json.dumps(doc)))
    assert not result.matches
    assert {name for name, same in result.sections.items() if not same} == {section}
    assert result.reason.startswith(f"does not reproduce: {section} differ")
    assert "digest" in result.reason and "edited after export" in result.reason
    assert "digest or samples were edited" not in result.reason


def _as_if_from(doc: dict, cpu: str | None) -> dict:
    """``doc`` as another machine would have written it: other last bits in one sample and in the digest, its CPU
    class in ``software`` (None: a file from before the CPU class was recorded)."""
    col = doc["samples"]["L1.e_x"]
    col[5] = col[5] * (1 + 2**-52)
    doc["digest"] = "0" * 64
    doc["software"].pop("cpu")
    if cpu is not None:
        doc["software"]["cpu"] = cpu
    return doc


def test_replay_on_another_cpu_class_names_the_machine_and_the_rounding(recorded):
    """Same inputs and versions, other CPU class: the verdict names the CPU, not an edit, and says the samples
    differ by rounding (the largest relative difference is the one changed sample's, one unit in the last place)."""
    doc = _as_if_from(json.loads(recorded[1]), "Intel Xeon; AVX512F AVX2 FMA3")
    result = replay(load_run(json.dumps(doc)))
    assert not result.matches and {n for n, same in result.sections.items() if not same} == {"digest", "samples"}
    m = re.search(r"largest relative difference of any sample ([0-9.e+-]+) \(L1\.e_x at row 5\)", result.reason)
    assert m and 0.0 < float(m.group(1)) <= 2**-52  # one unit in the last place
    assert f"cpu Intel Xeon; AVX512F AVX2 FMA3 → {cpu_class()}" in result.reason
    assert "edited" not in result.reason.split("Likely cause:")[1]
    old = replay(load_run(json.dumps(_as_if_from(json.loads(recorded[1]), None))))
    assert f"other software versions, platform or CPU class (cpu not recorded → {cpu_class()})" in old.reason


def test_replay_with_the_same_machine_class_calls_a_changed_digest_an_edit(recorded):
    """Same inputs, versions and CPU class, another digest: the digest was edited."""
    doc = json.loads(recorded[1])
    doc["digest"] = "0" * 64
    result = replay(load_run(json.dumps(doc)))
    assert result.reason.endswith(
        "same inputs, versions and CPU class, yet the re-simulation differs: the digest was edited after export"
    )
    assert json.loads(recorded[1])["software"]["cpu"] == cpu_class()


def test_replay_verdict_names_what_was_checked(recorded):
    """A faithful file: the verdict lists every compared section, all matching."""
    result = replay(load_run(recorded[1]))
    assert result.matches and all(result.sections.values())
    assert result.reason == (
        "reproduces: digest, samples, metrics, rule bases, plans, lane status, events and disturbances all match the "
        "re-simulation (metrics without the machine's time per step)"
    )


def test_samples_are_exact_in_the_file(recorded):
    """The file holds every float64 bit of the samples (shortest round-trip repr), so the comparison is exact."""
    sim, text = recorded
    record = load_run(text)
    for name, values in sim.samples().items():
        assert record.samples[name].tobytes() == values.tobytes()


# --- client faults in a run file: refused with the field named --------------------------------------------


def _deep(n: int) -> str:
    return "[" * n + "]" * n


@pytest.mark.parametrize(
    ("edit", "field", "kind"),
    [
        (lambda t: t.replace('"events":[', '"events":[' + _deep(100_000) + ",", 1), "file", "invalid_run"),
        (lambda t: t.replace('"software":{', '"software":{"x":' + _deep(40) + ",", 1), "software", "invalid_run"),
        (lambda t: t.replace('"path":"k2"', '"path":"__class__"', 1), "events[0].path", "invalid_run"),
        (lambda t: t.replace('"path":"k2"', '"path":"k2.real"', 1), "events[0].path", "invalid_run"),
        (lambda t: t.replace('"path":"k2"', '"path":"rule_capacity"', 1), "events[0].path", "invalid_run"),
        (lambda t: t.replace('"scope":"1"', '"scope":"7"', 1), "events[0].scope", "invalid_run"),
        (lambda t: t.replace('"scope":"1"', '"scope":"-1"', 1), "events[0].scope", "invalid_run"),
        (lambda t: t.replace('"scope":"1"', '"scope":"\\u0661"', 1), "events[0].scope", "invalid_run"),
        (lambda t: t.replace('"scope":"1"', '"scope":1', 1), "events[0].scope", "invalid_run"),
        (lambda t: t.replace('"step":1500', '"step":true', 1), "events[0].step", "invalid_run"),
        (lambda t: t.replace('"step":1500', '"step":99999', 1), "events[0].step", "invalid_run"),
        (lambda t: t.replace('"new":5.0', '"new":1e999', 1), "events", "not_finite"),
        (lambda t: t.replace('"new":5.0', '"new":NaN', 1), "file", "not_finite"),
        (lambda t: t.replace('"steps":6000', '"steps":"6000"', 1), "steps", "invalid_run"),
        (lambda t: t.replace('"steps":6000', '"steps":9000', 1), "steps", "invalid_run"),
        (lambda t: t.replace('"samples":{"t":[', '"samples":{"t":[true,', 1), "samples.t", "invalid_run"),
        (lambda t: t.replace('"samples":{"t":[', '"samples":{"t":["0",', 1), "samples.t", "invalid_run"),
        (lambda t: t.replace('"samples":{"t":[', '"samples":{"t":[1e400,', 1), "samples.t", "not_finite"),
        (lambda t: t.replace('"samples":{"t":[', '"samples":{"t":[0.5,', 1), "samples.L0.X", "invalid_run"),
        (lambda t: t.replace('"samples":{', '"samples":{"L5.X":[],', 1), "samples.L5.X", "invalid_run"),
        (lambda t: t.replace('"reason":""', '"reason":"","extra":1', 1), "lanes[0].extra", "invalid_run"),
        (lambda t: t.replace('"format":"omr-run"', '"bogus":1,"format":"omr-run"', 1), "bogus", "invalid_run"),
        (lambda t: "[" + t + "]", "file", "invalid_run"),
    ],
)
def test_client_faults_are_named(recorded, edit, field, kind):
    """Deep nesting, non-parameter or resetting event paths, lanes out of range, wrong types, non-finite numbers."""
    text = edit(recorded[1])
    assert text != recorded[1]
    with pytest.raises(RunError) as exc:
        load_run(text)
    assert exc.value.field.startswith(field) and exc.value.kind == kind, exc.value


def test_event_value_refused_by_the_config_is_named(recorded):
    """An event value out of its range is found when the replay applies it, and named."""
    record = load_run(recorded[1].replace('"new":5.0', '"new":-3.0', 1))
    with pytest.raises(RunError) as exc:
        replay(record)
    assert exc.value.field == "events[0].new" and "k2" in exc.value.message


# --- cost bounded before the work ---------------------------------------------------------------------------


def test_replay_budget_refuses_before_stepping(recorded, monkeypatch):
    """A record costlier than the budget is refused with its cost and the limit, before any simulation."""
    from omr_core import runs

    record = load_run(recorded[1])
    monkeypatch.setattr(runs, "Simulation", None)  # building one would fail: the refusal comes first
    with pytest.raises(RunError) as exc:
        replay(record, budget=11_999)
    assert exc.value.kind == "limit" and exc.value.field == "steps"
    assert "12000 lane-steps (6000 steps × 2 lanes)" in exc.value.message and exc.value.allowed.max == 11999


def test_replay_memory_refused_before_stepping(recorded, monkeypatch):
    """A record whose replay would fill more sample buffer than allowed is refused with the figures."""
    from omr_core import runs

    record = load_run(recorded[1])
    need = runs.replay_memory(record)
    assert need >= 8 * len(recorded[0].samples()["t"]) * 95  # rows × (1 + 2 lanes × 47 signals) at least
    monkeypatch.setattr(runs, "Simulation", None)
    with pytest.raises(RunError) as exc:
        replay(record, max_memory=need - 1)
    assert exc.value.kind == "limit" and exc.value.field == "config.scenario.sample_cap"
    assert f"fills {need} bytes" in exc.value.message and exc.value.allowed.max_bytes == need - 1


def test_replay_stops_when_cancelled(recorded):
    """A set cancel flag stops the replay at the next chunk."""
    import threading

    from omr_core.runs import ReplayCancelled

    cancel = threading.Event()
    cancel.set()
    with pytest.raises(ReplayCancelled, match="at step 0 of 1500"):
        replay(load_run(recorded[1]), cancel=cancel)


def test_large_file_peak_memory_is_a_small_multiple(tmp_path):
    """load_run's peak Python allocation stays under the file's size (a 2-lane, full sample-cap export; the README
    says about half: samples are decoded column by column into arrays)."""
    import tracemalloc

    sim = Simulation(preset("fig8_figure_eight", horizon=4.0, record_rate=4096.0, sample_cap=16_384))
    sim.run_to_end()
    data = dumps(export_run(sim)).encode()
    assert len(data) > 20_000_000
    tracemalloc.start()
    try:
        load_run(data)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < len(data), f"peak {peak / len(data):.2f} × the file's {len(data)} bytes"
