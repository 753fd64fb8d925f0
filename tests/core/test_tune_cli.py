"""omr-sim sweep, tune, robust and rerun."""

from __future__ import annotations

import json

from omr_core.cli import main

from .helpers import preset


def _config(tmp_path):
    path = tmp_path / "cfg.json"
    path.write_text(preset("fig8_figure_eight", horizon=0.2).model_dump_json())
    return str(path)


def test_sweep_writes_json_and_csv_and_a_row_reruns(tmp_path, capsys):
    """omr-sim sweep writes the result and its CSV; omr-sim rerun reproduces a row's metrics."""
    out = tmp_path / "s.json"
    argv = ["sweep", "--config", _config(tmp_path), "--lane", "1", "--axis", "lane.k1:1:9:3", "--out", str(out)]
    assert main([*argv, "--axis", "lane.Gamma_r:1e-5:1e-3:2:log", "--quiet"]) == 0
    assert "sweep complete: 6 rows" in capsys.readouterr().out
    assert len(json.loads(out.read_text())["rows"]) == 6 and len(out.with_suffix(".csv").read_text().splitlines()) == 7
    assert main(["rerun", str(out), "4"]) == 0
    assert "same metrics" in capsys.readouterr().out


def test_tune_resumes_in_the_data_directory(tmp_path, capsys):
    """omr-sim tune keeps its journal in the data directory; a second call with more trials continues it."""
    argv = ["tune", "--config", _config(tmp_path), "--param", "lane.k1:1:20", "--data-dir", str(tmp_path), "--quiet"]
    assert main([*argv, "--trials", "2", "--batch", "2"]) == 0
    assert main([*argv, "--trials", "3", "--batch", "2"]) == 0
    out = capsys.readouterr().out
    assert "study complete: 3 rows" in out and (tmp_path / "tune" / "study.journal").exists()


def test_robust_prints_quantiles_per_lane(tmp_path, capsys):
    """omr-sim robust runs every lane on the same draws and prints their quantiles."""
    argv = ["robust", "--config", _config(tmp_path), "--samples", "2", "--out", str(tmp_path / "r.json"), "--quiet"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "SMC: rms_e_p q0.05" in out and "SOFNN-SMC: rms_e_p" in out


def test_bad_axis_names_the_bounds(tmp_path, capsys):
    """An axis beyond the schema bounds exits 2 with the allowed range."""
    assert main(["sweep", "--config", _config(tmp_path), "--axis", "lane.k1:1:3000:3", "--quiet"]) == 2
    assert "[0, 1000]" in capsys.readouterr().err
    assert main(["sweep", "--axis", "lane.k1:1", "--quiet"]) == 2
    assert "NAME:LOW:HIGH:STEPS" in capsys.readouterr().err
