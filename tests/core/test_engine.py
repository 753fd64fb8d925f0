"""The simulation engine: determinism, chunking, live changes, divergence, recording (design.md §2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from omr_core import _kernel as K
from omr_core.checks import wheel_columns as wheel
from omr_core.config import ConfigError
from omr_core.engine import Simulation
from omr_core.metrics import CATALOGUE
from omr_core.recorder import Recorder

from .helpers import preset, run


def short(name="fig8_figure_eight", **kw):
    kw.setdefault("horizon", 0.5)
    return preset(name, **kw)


def test_same_config_same_digest():
    """design.md §2: the same config gives a bit-identical digest."""
    assert run(short()).digest() == run(short()).digest()


def test_chunking_does_not_change_the_run():
    """Chunked stepping (as the server does it) gives the same digest and samples as one call."""
    a = run(short())
    b = Simulation(short())
    for n in (1, 7, 333, 50, 4609):
        b.advance(n)
    b.run_to_end()
    assert a.digest() == b.digest()
    np.testing.assert_array_equal(a.recorder.rows, b.recorder.rows)


def test_digest_covers_every_step_of_every_lane():
    """The digest is SHA-256 over the full-rate (q, ω) of every lane in step order."""
    import hashlib

    sim = Simulation(short(horizon=0.002))
    states = []
    for _ in range(sim.total_steps):
        sim.advance(1)
        states.append(np.stack([lane.state.copy() for lane in sim.lanes]))
    expected = hashlib.sha256(np.ascontiguousarray(np.array(states), dtype="<f8").tobytes()).hexdigest()
    assert sim.digest() == expected


def test_horizon_and_status():
    """At the horizon the run ends with status finished and advance does nothing more."""
    sim = run(short(horizon=0.01))
    assert sim.step_index == 100 and sim.finished
    assert [lane.status for lane in sim.lanes] == ["finished", "finished"]
    assert sim.advance(10) == 0


def test_live_gain_change_is_an_event_and_changes_the_run():
    """A live change applies at the chunk boundary, is recorded, and changes what follows."""
    sim = Simulation(short())
    sim.advance(1000)
    ev = sim.set(1, "k1", 6.0)
    assert (ev.step, ev.scope, ev.path, ev.old, ev.new) == (1000, "1", "k1", 3.0, 6.0)
    assert sim.lanes[1].lp[K.LP_K1] == 6.0
    sim.run_to_end()
    assert sim.digest() != run(short()).digest()


def test_resetting_and_bad_changes_refused():
    """Resetting parameters and out-of-range values are refused with the field named; nothing changes."""
    sim = Simulation(short())
    with pytest.raises(ConfigError, match="resets"):
        sim.set("scenario", "dt", 2e-4)
    with pytest.raises(ConfigError) as exc:
        sim.set(1, "Mt1", 0.9)
    assert "Mt" in str(exc.value)
    with pytest.raises(ConfigError):
        sim.set(7, "k1", 1.0)
    assert sim.events == [] and sim.config == sim.initial_config


def test_trajectory_change_replans_preview_lane():
    """method.md §7.5: a trajectory change re-plans a PS lane from the robot; the lane without PS follows Pd."""
    sim = Simulation(preset("fig15_line_preview", horizon=4.0))
    sim.advance(20_000)
    n_plans = len(sim.lanes[0].plans)
    sim.set("scenario", "trajectory.centre_y", 3.0)
    assert len(sim.lanes[0].plans) == n_plans + 1
    plan = sim.lanes[0].plans[-1]
    assert plan.t_start == pytest.approx(2.0)
    assert plan.p0 == pytest.approx(tuple(sim.lanes[0].state[:2]))
    assert sim.lanes[1].plan[0] == 0  # no plan: Pd(t)
    sim.set(0, "preview", False)
    assert sim.lanes[0].plan[0] == 0 and sim.lanes[0].plan[9] == 0.0


def test_unstable_inner_gain_diverges_with_reason_others_go_on():
    """method.md §10: dt·h/Iw > 2 is not an input error; the lane diverges naming the ratio, the other runs on."""
    sim = Simulation(short())
    sim.set(1, "H", 150.0)  # dt·h/Iw = 3
    sim.run_to_end()
    assert sim.lanes[1].status == "diverged"
    assert "dt·λmax(M⁻¹H)" in sim.lanes[1].reason
    assert "reset the run" in sim.lanes[1].reason  # lowering H alone does not bring a diverged lane back
    t_div = sim.lanes[1].diverged_at
    assert t_div is not None and 0 < t_div < sim.time and f"at t = {t_div:.4f} s" in sim.lanes[1].reason
    assert sim.lanes[0].status == "finished" and sim.lanes[0].diverged_at is None
    assert all(np.all(np.isfinite(v)) for v in sim.samples().values())


def test_unstable_adaptation_diverges_naming_its_ratio():
    """method.md §10: dt·γ/h > 1 diverges while the inner ratio is harmless, and the reason says so."""
    sim = Simulation(short(horizon=3.0))
    sim.set(1, "Gamma_r", 2e-6)  # dt·γ/h = 2.5
    sim.run_to_end()
    assert sim.lanes[1].status == "diverged"
    assert "adaptation ratio" in sim.lanes[1].reason


def test_rule_capacity_status():
    """method.md §5: at capacity growth stops, the status says so and the lane runs on without NaN."""
    cfg = short("fig14_rule_growth", horizon=3.0)
    cfg = cfg.model_copy(update={"lanes": [cfg.lanes[0].model_copy(update={"rule_capacity": 3})]})
    sim = run(cfg)
    assert sim.lanes[0].status == "rule capacity reached"
    assert "capacity" in sim.lanes[0].reason
    assert all(len(rb["id"]) == 3 for rb in sim.rule_bases(0))


def test_recorder_memory_is_bounded_and_keeps_recent_history():
    """design.md §2: the sample buffer never grows past its cap; the newest samples stay at full rate."""
    cfg = short(horizon=20.0, sample_cap=1000)
    sim = run(cfg)
    rows = sim.recorder.rows
    assert len(rows) <= 1000 and sim.recorder.data.shape[0] == 1000
    t = rows[:, 0]
    assert np.all(np.diff(t) > 0) and t[0] == 0.0
    assert np.allclose(np.diff(t[-200:]), 1 / 200)
    assert np.diff(t[:10]).min() > 1 / 200  # old history thinned


def test_recorder_thinning_keeps_window_maxima():
    """Thinning folds 'maximum since the previous row' columns into the kept row."""
    rec = Recorder(2, 8, [1])
    rec.append(np.column_stack([np.arange(9.0), [0, 5, 1, 1, 1, 1, 1, 1, 1]]))
    assert rec.n < 8 and rec.rows[:, 1].max() == 5
    assert rec.since(7)[0][:, 0].tolist() == [7.0, 8.0]


@given(st.lists(st.integers(1, 13), min_size=1, max_size=30), st.integers(0, 200))
def test_recorder_since_matches_a_search_of_the_sequence_numbers(blocks: list[int], seq: int) -> None:
    """``since`` (its index found from the newest row's number when it can) equals a search of all numbers."""
    rec = Recorder(1, 8, [])
    for m in blocks:
        rec.append(np.arange(rec.appended, rec.appended + m, dtype=float)[:, None])
    rows, nxt = rec.since(seq)
    kept = rec.seq[: rec.n]
    assert nxt == rec.appended
    assert rows[:, 0].tolist() == kept[kept >= seq].astype(float).tolist()


def test_metrics_match_full_rate_samples():
    """Window metrics from the kernel's accumulators equal sums over the full-rate samples."""
    sim = run(short(horizon=0.3, record_rate=1e4))
    cols = sim.samples()
    t, ex, ey = cols["t"], cols["L1.e_x"], cols["L1.e_y"]
    w = (t >= 0.1 - 1e-12) & (t < 0.2 - 1e-12)
    m = sim.metrics(1, 0.1, 0.2)
    assert m["rms_e_x"] == pytest.approx(np.sqrt(np.mean(ex[w] ** 2)), rel=1e-9)
    assert m["iae_e_y"] == pytest.approx(np.sum(np.abs(ey[w])) * sim.dt, rel=1e-9)
    assert m["max_e_p"] == pytest.approx(np.max(np.hypot(ex[w], ey[w])), rel=1e-12)
    tau = wheel(cols, 1, "tau")
    assert m["effort"] == pytest.approx(np.sum(tau[w] ** 2) * sim.dt, rel=1e-9)
    assert m["chattering"] == pytest.approx(
        np.sum(np.abs(np.diff(tau[np.flatnonzero(w)[0] - 1 :][: w.sum() + 1], axis=0))), rel=1e-9
    )
    whole = sim.metrics(1)
    assert whole["t0"] == 0.0 and whole["t1"] == pytest.approx(0.3)


def test_samples_are_named_and_consistent():
    """Recorded columns: errors are P_ref − q rotated; SMC has no rules; F̂ follows F for SOFNN-SMC."""
    sim = run(short(horizon=0.2))
    c = sim.samples()
    assert np.allclose(c["L1.EX"], c["L1.Xref"] - c["L1.X"])
    assert np.allclose(c["L0.Xd"], c["L0.Xref"])  # no preview: P_ref = Pd
    assert np.all(wheel(c, 0, "R") == 0) and np.all(wheel(c, 0, "F_hat") == 0)
    assert np.all(wheel(c, 1, "R") >= 1)


def test_one_compiled_kernel_loop_for_every_lane_count():
    """One or two lanes, recorded or not, and the look-ahead pass the checked kernel loop the same argument
    types and layouts, so numba compiles it once (each further signature is another cold compile)."""
    from omr_core.margin import advance_checked

    cfg = short(horizon=0.01)
    for lanes in (cfg.lanes, cfg.lanes[:1]):
        for record in (True, False):
            sim = Simulation(cfg.model_copy(update={"lanes": lanes}), record=record)
            sim.advance(5)
            sim.dry_run(5)
    assert len(advance_checked.signatures) == 1, advance_checked.signatures


def test_wildly_unstable_settings_stay_finite_and_exportable():
    """The most unstable settings the bounds allow still give finite samples, metrics and a valid run file."""
    import json

    from omr_core.runs import dumps, export_run

    sim = Simulation(short(horizon=1.0, dt=1e-2, record_rate=100.0))
    sim.set(1, "H", 1e5)
    sim.set(1, "Gamma_r", 1e-9)
    sim.set(0, "k1", 1000.0)
    sim.run_to_end()
    assert sim.lanes[1].status == "diverged"
    doc = json.loads(dumps(export_run(sim)))  # allow_nan=False: raises on any NaN or inf
    assert doc["lanes"][1]["status"] == "diverged"


def test_without_recording_same_run_and_whole_run_metrics():
    """record=False: same digest and end state, no samples, and whole-run metrics equal to the recorded ones (those
    read from the samples are 0: there are none)."""
    cfg = short("fig12_large_figure_eight", horizon=2.1)  # crosses a chunk boundary
    a = run(cfg)
    b = Simulation(cfg, record=False)
    b.run_to_end()
    assert b.digest() == a.digest()
    for la, lb in zip(a.lanes, b.lanes, strict=True):
        np.testing.assert_array_equal(la.state, lb.state)
        for name, arr in la.rules.items():
            np.testing.assert_array_equal(arr, lb.rules[name])
    assert len(b.recorder.rows) == 0 and all(len(c) == 0 for c in b.samples().values())
    for j in range(len(a.lanes)):
        ma, mb = a.metrics(j), b.metrics(j)
        ma.pop("time_per_step_us"), mb.pop("time_per_step_us")
        sampled = [m.name for m in CATALOGUE if m.sampled]
        assert all(mb.pop(name) == 0.0 and ma.pop(name) > 0 for name in sampled)
        assert mb == ma
    with pytest.raises(ValueError, match="only the whole run"):
        b.metrics(0, t0=1.0)


def test_time_per_step_leaves_out_the_first_kernel_call():
    """The first call of a lane (dispatch, possibly compilation) does not count once later calls exist."""
    from types import SimpleNamespace

    from omr_core.metrics import time_per_step_us

    def lane(seconds, steps, first_seconds, first_steps):
        return SimpleNamespace(
            kernel_seconds=seconds, kernel_steps=steps, first_call_seconds=first_seconds, first_call_steps=first_steps
        )

    assert time_per_step_us(lane(0.0, 0, 0.0, 0)) == 0.0
    assert time_per_step_us(lane(1.0, 100, 1.0, 100)) == pytest.approx(1e4)  # the only call: it is all there is
    assert time_per_step_us(lane(1.002, 300, 1.0, 100)) == pytest.approx(10.0)  # 2 ms over the 200 later steps
    sim = Simulation(short(horizon=0.05))
    sim.advance(100)
    sim.advance(100)
    first = sim.lanes[0]
    # the margin checks split a chunk (step 0 alone first, then up to each check): the first call is that one
    assert first.first_call_steps == 1 and 0 < first.first_call_seconds < first.kernel_seconds
    assert first.kernel_steps == 200


def test_a_sweep_point_does_not_hash_its_run(monkeypatch):
    """A sweep point's rows carry no digest, so its run skips the SHA-256 of (q, ω); the run is the same."""
    import hashlib
    from types import SimpleNamespace

    from omr_core import engine
    from omr_core.tuning.evaluate import Window, evaluate

    cfg = preset("fig8_figure_eight", horizon=0.2)
    updates, sha256 = [], hashlib.sha256

    class Counting:
        def __init__(self) -> None:
            self.h = sha256()

        def update(self, data) -> None:
            updates.append(len(data))
            self.h.update(data)

        def copy(self):
            return self.h.copy()

    monkeypatch.setattr(engine, "hashlib", SimpleNamespace(sha256=Counting))  # the engine's hashing only
    point = evaluate(cfg, Window(t0=0.1), ["rms_e_p"])
    assert not updates
    direct = run(cfg)
    assert updates and [o.metrics["rms_e_p"] for o in point] == [direct.metrics(j, 0.1)["rms_e_p"] for j in (0, 1)]
    with pytest.raises(RuntimeError, match="no digest"):
        Simulation(cfg, digest=False).digest()
