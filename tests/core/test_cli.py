"""The command-line tool ``omr-sim``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from omr_core.cli import main


def test_run_preset_writes_record_and_replays(tmp_path, capsys):
    """omr-sim run prints the metrics table and writes a run JSON that omr-sim replay verifies."""
    cfg = tmp_path / "cfg.json"
    from .helpers import preset

    cfg.write_text(preset("fig8_figure_eight", horizon=0.3).model_dump_json())
    out = tmp_path / "run.json"
    assert main(["run", "--config", str(cfg), "--out", str(out), "--csv", str(tmp_path / "s.csv"), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "SOFNN-SMC" in text and "RMS e_p" in text
    assert json.loads(out.read_text())["format"] == "omr-run"
    assert main(["replay", str(out)]) == 0
    assert "reproduces" in capsys.readouterr().out


def test_replay_names_the_sections_that_differ(tmp_path, capsys):
    """omr-sim replay of a file with one sample moved: exit 1, the verdict and a per-section table name it."""
    from .helpers import preset

    cfg = tmp_path / "cfg.json"
    cfg.write_text(preset("fig8_figure_eight", horizon=0.2).model_dump_json())
    out = tmp_path / "run.json"
    assert main(["run", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    doc["samples"]["L1.Y"][5] += 1.0
    out.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["replay", str(out)]) == 1
    text = capsys.readouterr().out
    assert text.startswith("does not reproduce: samples differ from the re-simulation (samples: L1.Y at row 5")
    table = {line[2:14].strip(): line[14:].strip() for line in text.splitlines()[1:8]}
    assert table == {
        "digest": "matches",
        "samples": "DIFFERS",
        "metrics": "matches",
        "rule bases": "matches",
        "plans": "matches",
        "lane status": "matches",
        "events": "matches",
    }


@pytest.mark.parametrize(
    ("argv", "needle"),
    [(["run", "no_such_preset"], "unknown preset"), (["replay", "/nonexistent.json"], "No such file")],
)
def test_bad_input_is_a_clear_error(argv, needle, capsys):
    """Bad presets and missing files give exit code 2 and a clear message."""
    assert main(argv) == 2
    assert needle in capsys.readouterr().err


def test_bad_config_names_the_field(tmp_path, capsys):
    """A config file with an out-of-range value names the field and the allowed range."""
    bad = tmp_path / "bad.json"
    from .helpers import preset

    doc = json.loads(preset("fig8_figure_eight").model_dump_json())
    doc["lanes"][0]["Mt1"] = 0.7
    bad.write_text(json.dumps(doc))
    assert main(["run", "--config", str(bad)]) == 2
    assert "Mt1" in capsys.readouterr().err


def test_console_script_installed():
    """The console script is installed and lists the presets."""
    res = subprocess.run([sys.executable, "-m", "omr_core.cli", "presets"], capture_output=True, text=True, check=True)
    assert "fig16_entry_sweep" in res.stdout


def test_run_above_the_memory_budget_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    """omr-sim run refuses what the cost model refuses (issue 19), before building the simulation."""
    import omr_core.cli as cli

    from .helpers import preset

    cfg = tmp_path / "cfg.json"
    cfg.write_text(preset("fig8_figure_eight", horizon=3600.0, record_rate=1e4, sample_cap=2**20).model_dump_json())
    monkeypatch.setattr(cli, "Simulation", None)  # building one would fail the test
    assert main(["run", "--config", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "scenario.sample_cap" in err and "512 MiB" in err and "sample_cap ≤ " in err
    with pytest.raises(TypeError, match="NoneType"):  # a larger budget gets past the check to the simulation
        main(["run", "--config", str(cfg), "--quiet", "--max-memory-mb", "2000"])


def test_a_sweep_above_the_memory_budget_is_refused_by_the_cli(capsys):
    """omr-sim sweep whose sample_cap axis reaches above the memory budget is refused (exit 2) before any point."""
    argv = ["sweep", "--axis", "scenario.sample_cap:1e6:1048576:3", "--axis", "lane.k1:1:9:2", "--quiet"]
    assert main([*argv, "--set", "scenario.horizon=200", "--set", "scenario.record_rate=10000"]) == 2
    assert "spec.scenario.sample_cap" in capsys.readouterr().err


def test_export_writes_mcap_that_reads_back(tmp_path, capsys):
    """omr-sim export run.json --mcap out.mcap: a file the mcap reader opens, each channel one message per sample."""
    import io

    from mcap.reader import make_reader

    from .helpers import preset

    cfg = tmp_path / "cfg.json"
    cfg.write_text(preset("fig8_figure_eight", horizon=0.2).model_dump_json())
    run, out = tmp_path / "run.json", tmp_path / "run.mcap"
    assert main(["run", "--config", str(cfg), "--out", str(run), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["export", str(run), "--mcap", str(out)]) == 0
    assert f"MCAP written to {out}" in capsys.readouterr().out
    doc = json.loads(run.read_text())
    reader = make_reader(io.BytesIO(out.read_bytes()))
    counts = reader.get_summary().statistics.channel_message_counts
    assert set(counts.values()) == {len(doc["samples"]["t"])} and len(counts) == 2 * 9
    assert {m.name: m.metadata for m in reader.iter_metadata()}["run"]["digest"] == doc["digest"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.json", "run.json", "run.mcap"]


def test_export_of_a_bad_run_file_leaves_no_file(tmp_path, capsys):
    """A run file that does not load (here: a sample column longer than the configuration records) is an error
    naming what is wrong; nothing is written."""
    from .helpers import preset

    cfg = tmp_path / "cfg.json"
    cfg.write_text(preset("fig8_figure_eight", horizon=0.2).model_dump_json())
    run, out = tmp_path / "run.json", tmp_path / "run.mcap"
    assert main(["run", "--config", str(cfg), "--out", str(run), "--quiet"]) == 0
    doc = json.loads(run.read_text())
    doc["samples"] = {k: v * 2 for k, v in doc["samples"].items()}
    run.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["export", str(run), "--mcap", str(out)]) == 2
    err = capsys.readouterr().err
    assert "samples" in err and f"at most {len(doc['samples']['t']) // 2}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.json", "run.json"]
