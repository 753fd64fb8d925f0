"""omr_core.tuning on a Dask LocalCluster of two worker processes: the same rows as the local threads."""

from __future__ import annotations

import gc
import warnings
from urllib.parse import urlparse

import dask
import distributed
import pytest

from omr_core.tuning import Axis, DaskRunner, Objective, Range, StudySpec, SweepSpec, ThreadRunner, run_study, run_sweep

from .helpers import preset


@pytest.fixture(scope="module")
def client():
    # worker processes import omr_core and load the kernels: on a busy shared machine that outlasts the 30 s default
    with (
        dask.config.set({"distributed.comm.timeouts.connect": "180s"}),
        # the dashboard cannot be turned off (dashboard_address=None means the fixed 0.0.0.0:8787, which another
        # xdist worker or program may hold): a free port on the loopback, as every other test server
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0"
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c
    # distributed leaves the sockets of comms it closed to the collector; collected at an arbitrary later point,
    # their "unclosed socket" ResourceWarning failed whichever test ran then (test_mcapfile in CI): collect here
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        gc.collect()


@pytest.fixture(scope="module")
def base():
    return preset("fig8_figure_eight", horizon=0.3)


def test_cluster_takes_no_fixed_port(client):
    """The cluster's dashboard listens on a free loopback port, not on 8787 of every interface."""
    url = urlparse(client.dashboard_link)
    assert url.hostname == "127.0.0.1" and url.port != 8787, client.dashboard_link


def test_sweep_on_dask_equals_the_local_run(client, base):
    """A 2-D sweep in batches on two worker processes gives the local rows, point for point."""
    spec = SweepSpec(
        lane=1,
        axes=[
            Axis(name="lane.k1", low=1.0, high=9.0, steps=3),
            Axis(name="lane.H", low=5.0, high=5000.0, steps=3, scale="log"),
        ],
    )
    remote = run_sweep(base, spec, DaskRunner(client, batch=2))
    assert {r.status for r in remote.rows} == {"finished", "diverged"}
    assert remote.rows == run_sweep(base, spec, ThreadRunner(2)).rows


def test_study_on_dask_equals_the_local_run(client, base, tmp_path):
    """A short TPE study on Dask asks and tells the same trials as the local run (same seed and batch)."""
    spec = StudySpec(
        lane=1,
        params=[Range(name="lane.k1", low=1.0, high=20.0), Range(name="lane.H", low=5.0, high=60.0, scale="log")],
        objectives=[Objective(metric="rms_e_p")],
        n_trials=6,
        batch=3,
        seed=11,
    )
    remote = run_study(base, spec, tmp_path / "dask.journal", runner=DaskRunner(client))
    local = run_study(base, spec, tmp_path / "local.journal", runner=ThreadRunner(2))
    assert len(remote.rows) == 6 and remote.rows == local.rows
