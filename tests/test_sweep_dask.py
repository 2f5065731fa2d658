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


TASK_SWEEP = ("-m", "env=mountaincar", "store=tiles,vqe", "store.n=4", "trials=2",
              "budget.episodes=2", "env.max_steps=40", "launcher.progress=false")


@pytest.mark.slow
def test_a_task_sweep_is_recorded_alike_on_loky_and_dask(tmp_path, cluster):
    """An episodic task (issue 15, item 3): the env is made on each worker from its id; the
    records carry the per-episode extras and an MLflow store."""
    local = cli(*TASK_SWEEP, f"results_dir={tmp_path / 'local'}", "launcher.n_jobs=2")
    assert local.returncode == 0, local.stderr
    remote = cli(*TASK_SWEEP, f"results_dir={tmp_path / 'dask'}", "launcher.backend=dask",
                 f"launcher.address={cluster.scheduler_address}", "launcher.tracking=false")
    assert remote.returncode == 0, remote.stderr
    got = records(tmp_path / "local")
    assert len(got) == 2 and got == records(tmp_path / "dask")
    assert snapshots(tmp_path / "local") == snapshots(tmp_path / "dask")
    rows = [r for rs in got.values() for r in rs]
    assert len(rows) == 2 * 2 * 2  # points x trials x episodes
    assert {r["extra_steps"] for r in rows} == {40}  # a random walk never tops the hill
    assert {r["extra_terminated"] for r in rows} == {0}
    assert {r["extra_episode_return"] for r in rows} == {-40.0}
    assert {r["env_name"] for r in rows} == {"mountaincar"}
    assert (tmp_path / "local" / "mlflow.db").exists()
