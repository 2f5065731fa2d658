"""The Dask path: a sweep on a distributed.LocalCluster with worker processes writes the same
records, byte for byte in every deterministic column and snapshot, as the local loky run."""

from __future__ import annotations

import pytest
from test_sweep_faults import cli, grid, records, snapshots

from vqe.sweep import run_sweep

SWEEP = ("-m", "store.n=4,6,9", "trials=2", "budget.episodes=3", "budget.turns=3000",
         "launcher.progress=false", "launcher.tracking=false")


@pytest.fixture(scope="module")
def cluster():
    import distributed  # a dependency of the project: missing is a failure, not a skip

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, host="127.0.0.1") as c:
        yield c


@pytest.mark.slow
def test_cli_on_a_dask_cluster_matches_the_local_run(tmp_path, cluster):
    local = cli(*SWEEP, f"results_dir={tmp_path / 'local'}", "launcher.n_jobs=2")
    assert local.returncode == 0, local.stderr
    remote = cli(*SWEEP, f"results_dir={tmp_path / 'dask'}", "launcher.backend=dask",
                 f"launcher.address={cluster.scheduler_address}")
    assert remote.returncode == 0, remote.stderr
    assert "on 2 workers" in remote.stderr
    assert len(records(tmp_path / "dask")) == 3
    assert records(tmp_path / "dask") == records(tmp_path / "local")
    assert snapshots(tmp_path / "dask") == snapshots(tmp_path / "local")


@pytest.mark.slow
def test_dask_failures_are_recorded_like_local_ones(tmp_path, cluster):
    pts = grid(tmp_path, ns=(4,), trials=3)
    summary = run_sweep(pts, trial_fn="test_sweep_faults:raising_trial", backend="dask",
                        address=cluster.scheduler_address)
    assert summary.failed == 1 and summary.ok == 2
    assert "injected failure in trial 1" in summary.failures[0].message
