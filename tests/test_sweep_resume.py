"""Resume after SIGKILL, and two sweeps at once on one results_dir (real processes, real
run_trial): both end with exactly the records of one uninterrupted sweep, Parquet and MLflow."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep_faults import REPO, TESTS, cli, records, snapshots, visible_files

# 8 points x 2 trials of 4 episodes x 250k turns: a few seconds of compute on 2 cores.
SWEEP = ("-m", "store.n=4,5,6,7,8,9,10,11", "trials=2", "budget.episodes=4",
         "budget.turns=250000", "launcher.n_jobs=2", "launcher.progress=false")
N_POINTS, N_TRIALS = 8, 16


def mlflow_view(results_dir) -> dict:
    """The active MLflow runs of the default store: parent(s) and children by run_key."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{Path(results_dir).resolve()}/mlflow.db")
    exp = client.get_experiment_by_name("adhoc")
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    parents = [r for r in runs if r.data.tags.get("vqe.role") == "sweep"]
    children = {}
    for r in runs:
        if r.data.tags.get("vqe.role") == "point":
            key = r.data.tags["vqe.run_key"]
            assert key not in children, f"duplicate child for {key}"
            history = client.get_metric_history(r.info.run_id, "reward_mean")
            children[key] = (r.info.status, dict(r.data.params),
                             sorted((m.step, m.value) for m in history))
    return {"parents": len(parents), "children": children}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted sweep."""
    out = tmp_path_factory.mktemp("reference")
    proc = cli(*SWEEP, f"results_dir={out}")
    assert proc.returncode == 0, proc.stderr
    assert f"{N_TRIALS} trials run: {N_TRIALS} ok" in proc.stderr
    return out


def start(results_dir, log: Path) -> subprocess.Popen:
    """The sweep in a subprocess; output to a file (its loky workers may outlive a SIGKILL of
    the driver for a moment, holding pipes open; they never write records)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(REPO)])}
    with open(log, "w") as out:
        return subprocess.Popen([sys.executable, "-m", "vqe", *SWEEP,
                                 f"results_dir={results_dir}"],
                                cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT)


def wait_for_files(results_dir, n: int, proc: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    runs = Path(results_dir, "runs")
    while len(list(runs.glob("*/*.parquet"))) < n:
        assert proc.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline, "no records appeared"
        time.sleep(0.02)


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_uninterrupted_records(tmp_path, reference):
    target = tmp_path / "killed"
    for n_files in (1, 4):  # kill early, resume, kill again later
        proc = start(target, tmp_path / f"kill{n_files}.log")
        wait_for_files(target, n_files, proc)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=60) == -signal.SIGKILL
    partial = records(target)
    assert 1 <= len(partial) < N_POINTS
    done = cli(*SWEEP, f"results_dir={target}")
    assert done.returncode == 0, done.stderr
    ran = int(re.search(r"(\d+) trials run", done.stderr).group(1))
    assert ran < N_TRIALS  # only what was missing
    assert records(target) == records(reference)
    assert snapshots(target) == snapshots(reference)
    assert visible_files(target.joinpath("runs")) == visible_files(reference.joinpath("runs"))
    view, want = mlflow_view(target), mlflow_view(reference)
    assert view["parents"] == 1 and len(view["children"]) == N_POINTS
    assert view == want


@pytest.mark.slow
def test_two_sweeps_at_once_share_the_work_and_lose_nothing(tmp_path, reference):
    target = tmp_path / "shared"
    logs = [tmp_path / "a.log", tmp_path / "b.log"]
    procs = [start(target, log) for log in logs]
    for proc, log in zip(procs, logs, strict=True):
        assert proc.wait(timeout=300) == 0, log.read_text()
    ran = [int(re.search(r"(\d+) trials run", log.read_text()).group(1)) for log in logs]
    assert sum(ran) == N_TRIALS, ran  # every trial computed once, by one of the two
    assert records(target) == records(reference)
    assert snapshots(target) == snapshots(reference)
    view = mlflow_view(target)
    assert view["parents"] == 1 and view == mlflow_view(reference)
