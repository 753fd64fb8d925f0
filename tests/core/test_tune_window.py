"""Tune's metrics window: the preset's by default (after the start transient), recorded in every job."""

from __future__ import annotations

import json

import pytest

from omr_core.cli import main
from omr_core.config import ConfigError
from omr_core.scenarios import PRESETS
from omr_core.tuning import Axis, SweepSpec
from omr_core.tuning.specs import preset_window, with_window

from .helpers import preset


def _spec(**kw) -> SweepSpec:
    return SweepSpec(lane=1, axes=[Axis(name="lane.k1", low=2.0, high=4.0, steps=2)], **kw)


def test_a_job_without_a_window_scores_the_presets_window():
    """Fig. 8 (start transient 3 s): t ≥ 3 s; a given window is kept; no transient or a short horizon: all."""
    fig8 = preset("fig8_figure_eight")
    assert PRESETS["fig8_figure_eight"].transient == 3.0
    assert with_window(_spec(), fig8).window.model_dump() == {"t0": 3.0, "t1": None, "band": 1e-3}
    assert with_window(_spec(window={"t0": 0.0}), fig8).window.t0 == 0.0
    assert preset_window(preset("fig8_figure_eight", horizon=2.0)).t0 == 0.0
    assert preset_window(fig8.model_copy(update={"preset": None})).t0 == 0.0
    no_transient = next(name for name, p in PRESETS.items() if p.transient is None)
    assert preset_window(preset(no_transient)).t0 == 0.0


def test_a_window_after_the_horizon_is_refused_with_what_is_allowed():
    with pytest.raises(ConfigError) as err:
        with_window(_spec(window={"t0": 5.0}), preset("fig8_figure_eight", horizon=4.0))
    assert err.value.field == "window" and "t0 < 4 s" in str(err.value.allowed)


def _config(tmp_path, horizon: float) -> str:
    path = tmp_path / "cfg.json"
    path.write_text(preset("fig8_figure_eight", horizon=horizon).model_dump_json())
    return str(path)


@pytest.mark.parametrize(
    ("flag", "window"),
    [
        ([], {"t0": 3.0, "t1": None}),
        (["--window", "1"], {"t0": 1.0, "t1": None}),
        (["--window", "0.5", "3.5"], {"t0": 0.5, "t1": 3.5}),
    ],
)
def test_cli_sweep_records_the_window_it_scored(tmp_path, capsys, flag, window):
    """omr-sim sweep: no --window is the preset's; --window T0 [T1]; the result file and the printout say it."""
    out = tmp_path / "s.json"
    argv = ["sweep", "--config", _config(tmp_path, 4.0), "--lane", "1", "--axis", "lane.k1:2:2:1", "--out", str(out)]
    assert main([*argv, *flag, "--quiet"]) == 0
    assert json.loads(out.read_text())["spec"]["window"] == {**window, "band": 1e-3}
    end = "the horizon" if window["t1"] is None else f"{window['t1']:g}"
    assert f"metrics over t ∈ [{window['t0']:g}, {end}] s" in capsys.readouterr().out


def test_cli_refuses_three_window_numbers_and_a_late_window(tmp_path, capsys):
    argv = ["sweep", "--config", _config(tmp_path, 2.0), "--axis", "lane.k1:2:2:1", "--quiet"]
    assert main([*argv, "--window", "1", "2", "3"]) == 2
    assert "T0 or T0 T1" in capsys.readouterr().err
    assert main([*argv, "--window", "2.5"]) == 2
    assert "t0 < 2 s" in capsys.readouterr().err


def test_cli_band_sets_the_settling_band_and_keeps_the_presets_window(tmp_path):
    out = tmp_path / "s.json"
    argv = ["sweep", "--config", _config(tmp_path, 4.0), "--lane", "1", "--axis", "lane.k1:2:2:1", "--out", str(out)]
    assert main([*argv, "--band", "0.0005", "--metrics", "settling_e_p,overshoot_e_x", "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["spec"]["window"] == {"t0": 3.0, "t1": None, "band": 0.0005}
    assert 0.0 <= data["rows"][0]["metrics"]["settling_e_p"] <= 1.0
    assert main([*argv, "--band", "-1", "--quiet"]) == 2
