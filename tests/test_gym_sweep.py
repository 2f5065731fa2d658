"""The episodic tasks through the sweep driver (issue 15, item 3): a command-line sweep on
``env=mountaincar`` and on ``env=gym env.id=...`` writes the thesis sweeps' records (Parquet
with the per-episode extras, snapshots, MLflow), the same bytes on loky and Dask workers (each
makes its env from the id), and a bad task is one line and exit status 2."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest
from test_sweep_dask import cluster  # noqa: F401 - the module's LocalCluster fixture
from test_sweep_faults import cli, records, snapshots

SWEEP = ("-m", "env=mountaincar", "store=tiles,vqe", "store.n=4", "trials=2",
         "budget.episodes=2", "env.max_steps=40", "launcher.progress=false")


@pytest.mark.slow
def test_a_task_sweep_is_recorded_alike_on_loky_and_dask(tmp_path, cluster):  # noqa: F811
    local = cli(*SWEEP, f"results_dir={tmp_path / 'local'}", "launcher.n_jobs=2")
    assert local.returncode == 0, local.stderr
    remote = cli(*SWEEP, f"results_dir={tmp_path / 'dask'}", "launcher.backend=dask",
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


@pytest.mark.slow
def test_a_gym_id_on_the_command_line(tmp_path):
    out = cli("env=gym", "env.id=CartPole-v1", "env.obs_low=[-2.4,-3,-0.21,-3.5]",
              "env.obs_high=[2.4,3,0.21,3.5]", "store=qblock", "store.n=5", "trials=1",
              "budget.episodes=3", f"results_dir={tmp_path}", "launcher.backend=serial",
              "launcher.tracking=false", "launcher.progress=false")
    assert out.returncode == 0, out.stderr
    (f,) = (tmp_path / "runs" / "adhoc").glob("*.parquet")
    table = pq.read_table(f).to_pydict()
    assert table["env_id"] == ["CartPole-v1"] * 3
    assert table["env_obs_low"] == ["[-2.4,-3.0,-0.21,-3.5]"] * 3
    # CartPole: reward 1 a step, so the return is the steps; a random policy falls early
    assert table["extra_episode_return"] == [float(s) for s in table["extra_steps"]]
    assert all(8 <= s < 100 for s in table["extra_steps"]) and table["extra_terminated"] == [1] * 3


@pytest.mark.slow
@pytest.mark.parametrize(("args", "message"), [
    (("env=gym", "env.id=CartPole-v1"), "env.obs_low: CartPole-v1's observation space is "
                                        "unbounded"),
    (("env=mountaincar", "env.id=MountainCar-v0"), "env.id: no point of this sweep reads it"),
])
def test_a_bad_task_is_one_line_and_exit_2(tmp_path, args, message):
    out = cli(*args, f"results_dir={tmp_path}")
    assert out.returncode == 2, out.stderr
    assert message in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())
