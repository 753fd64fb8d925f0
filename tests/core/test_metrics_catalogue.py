"""The metric catalogue (issue 20 item 2): one list, read by every consumer; the recipe's steps are checked.

docs/architecture.md §4 "Add a metric": a new catalogue entry must reach the run file, the frames' metrics,
the CLI's table, the tuner's objectives and the page's schema; these tests fail when one is left out.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from omr_core import _kernel as K
from omr_core import metrics
from omr_core.cli import _metrics_table
from omr_core.engine import Simulation
from omr_core.metrics import CATALOGUE, MACHINE, Metric, lane_columns
from omr_core.runs import dumps, export_run
from omr_core.tuning.evaluate import _REQUIREMENTS, METRICS, Window, check_metrics, lane_metrics
from server.api.routes.schema import _payload

from .helpers import preset


@pytest.fixture(scope="module")
def sim():
    """The Fig. 15 pair, short: a preview lane (its e_pd differs from e_p) and one without."""
    s = Simulation(preset("fig15_line_preview", horizon=0.5))
    s.run_to_end()
    return s


def _consumers(sim: Simulation) -> dict[str, set[str]]:
    """The metric names each consumer shows or takes."""
    record = json.loads(dumps(export_run(sim)))
    table = _metrics_table(sim, None, None)
    return {
        "Simulation.metrics": set(sim.metrics(0)) - {"t0", "t1"},
        "run file": set(record["lanes"][0]["metrics"]) - {"t0", "t1"},
        "CLI table": {m.name for m in metrics.CATALOGUE if m.label in table},
        "tuner objectives": {m.name for m in metrics.CATALOGUE if m.objective in METRICS} | set(MACHINE),
        "page (GET /api/schema)": {m["name"] for m in _payload()["metrics"]},
    }


def test_every_entry_reaches_every_consumer(sim):
    """Each consumer holds exactly the catalogue's metrics (the tuner all but what measures the machine)."""
    names = {m.name for m in CATALOGUE}
    assert len(names) == len(CATALOGUE)
    for consumer, got in _consumers(sim).items():
        assert got == names, f"{consumer}: missing {sorted(names - got)}, extra {sorted(got - names)}"


def test_held_out_an_added_entry_reaches_every_consumer(sim, monkeypatch):
    """The recipe held out: one entry added to the catalogue (a rule and signal both evaluators know) shows in the
    metrics, the run file, the CLI table and the tuner, with no other edit."""
    extra = Metric("itae_e_pd_like", "late max e_p", "m", "max", "e_p", "a metric added by a test", "late_max_e_p")
    monkeypatch.setattr(metrics, "CATALOGUE", (*CATALOGUE, extra))
    got = _consumers(sim)
    for consumer in ("Simulation.metrics", "run file", "CLI table"):
        assert extra.name in got[consumer], consumer
    assert lane_metrics(sim, 0, Window())["late_max_e_p"] == sim.metrics(0)["max_e_p"]
    assert check_metrics(["late_max_e_p"]) == ["late_max_e_p"]


def test_an_entry_without_an_evaluator_is_refused(sim, monkeypatch):
    """A rule and signal that the server cannot evaluate fail loudly, naming the metric (no silent zero)."""
    monkeypatch.setattr(metrics, "CATALOGUE", (*CATALOGUE, Metric("iae_tau", "x", "N·m·s", "iae", "tau", "x")))
    with pytest.raises(ValueError, match="'iae_tau': no evaluator of rule 'iae' on signal 'tau'"):
        sim.metrics(0)


def test_tuner_names_are_the_catalogue_objectives():
    """The tuner's metric list is the catalogue's objectives, in order, then its signal requirements (overshoot,
    settling: they need the window's band); a per-wheel metric scores its largest wheel."""
    assert list(METRICS) == [m.objective for m in CATALOGUE if m.objective] + list(_REQUIREMENTS)
    assert {"rules_max", "firing_peak", "peak_tau", "rms_e_p"} <= set(METRICS)


def test_wire_form_names_each_attribute():
    """GET /api/schema sends every attribute of each entry, in catalogue order."""
    sent = _payload()["metrics"]
    assert [m["name"] for m in sent] == [m.name for m in CATALOGUE]
    assert set(sent[0]) == {"name", "label", "unit", "rule", "signal", "doc", "objective", "page"}
    pages = sorted(m.page for m in CATALOGUE if m.page is not None)
    assert pages == list(range(1, len(pages) + 1))  # one row each, no gaps


def test_sampled_metrics_against_their_definitions(sim):
    """rms_e_pd, max_e_pd and peak_tau over [t0, t1] from the recorded rows, computed here with numpy directly."""
    t0, t1 = 0.1, 0.4
    for j in range(len(sim.lanes)):
        m = sim.metrics(j, t0, t1)
        times, cols = lane_columns(sim.recorder.rows, j)
        inside = (times >= m["t0"] - 1e-12) & (times <= m["t1"] + 1e-12)
        t, c = times[inside], cols[inside]
        pd = np.hypot(c[1:, K.C_XD] - c[1:, K.C_X], c[1:, K.C_YD] - c[1:, K.C_Y])
        dt = np.diff(t)
        assert m["rms_e_pd"] == pytest.approx(np.sqrt(np.sum(pd**2 * dt) / np.sum(dt)), rel=1e-12)
        assert m["max_e_pd"] == pytest.approx(pd.max(), rel=1e-15)
        assert m["peak_tau"] == sim.peak_torque(j, m["t0"], m["t1"]) == np.abs(c[:, K.C_TAU : K.C_TAU + 4]).max()
    preview = [j for j, lane in enumerate(sim.config.lanes) if lane.preview][0]
    m = sim.metrics(preview, t0, t1)
    assert m["rms_e_pd"] > 10 * m["rms_e_p"]  # the re-plan's phase shift: far from Pd, close to its own P_ref


def test_a_simulation_without_recording_has_no_sampled_figures():
    """record=False keeps no rows: the sampled metrics are 0 (as the peak torque always was), the others full rate."""
    s = Simulation(preset("fig8_figure_eight", horizon=0.05), record=False)
    s.run_to_end()
    m = s.metrics(1)
    assert m["rms_e_pd"] == m["max_e_pd"] == m["peak_tau"] == 0.0 and m["rms_e_p"] > 0
