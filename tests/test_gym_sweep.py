"""The episodic tasks on the command line (issue 15, item 3): ``env=gym env.id=...`` writes
the thesis sweeps' records with the per-episode extras, and a bad task is one line and exit
status 2 (on loky and Dask workers alike: tests/test_sweep_dask.py)."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest
from test_sweep_faults import cli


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
