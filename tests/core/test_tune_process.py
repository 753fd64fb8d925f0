"""omr_core.tuning in worker processes at a lower priority (what the server runs): the same rows as threads."""

from __future__ import annotations

import os
import threading

from omr_core.tuning import Axis, ProcessRunner, SweepSpec, ThreadRunner, run_sweep
from omr_core.tuning.runner import Work, _worker_start

from .helpers import preset


def test_sweep_in_worker_processes_equals_the_threads():
    """A 2-D sweep over finishing and diverging points gives the threads' rows point for point."""
    base = preset("fig8_figure_eight", horizon=0.3)
    spec = SweepSpec(
        lane=1,
        axes=[
            Axis(name="lane.k1", low=1.0, high=9.0, steps=2),
            Axis(name="lane.H", low=5.0, high=5000.0, steps=2, scale="log"),
        ],
    )
    procs = run_sweep(base, spec, ProcessRunner(2, nice=5))
    assert {r.status for r in procs.rows} == {"finished", "diverged"}
    assert procs.rows == run_sweep(base, spec, ThreadRunner(2)).rows


def test_a_cancelled_process_run_submits_nothing_more():
    """With the cancel flag set before the start, no point runs and the pool closes."""
    base = preset("fig8_figure_eight", horizon=0.3)
    cancel = threading.Event()
    cancel.set()
    seen = []
    ProcessRunner(1).run(
        Work([base] * 3, SweepSpec(axes=[Axis(name="lane.k1", low=1, high=2, steps=2)]).window, ["rms_e_p"]),
        lambda i, o: seen.append(i),
        cancel,
    )
    assert seen == []


def test_workers_lower_their_priority():
    """The worker start-up adds ``nice`` to the process's niceness (checked in a child, not in pytest)."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1, initializer=_worker_start, initargs=(7, os.getpid())) as pool:
        child = pool.apply(os.nice, (0,))
    assert child == os.nice(0) + 7
