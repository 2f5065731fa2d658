"""MLflow round trip: what search_runs returns equals what the sweep logged, for the default
SQLite store and for an ``mlflow server`` on 127.0.0.1 started by the test."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from test_sweep_faults import grid

from vqe.records.paths import RecordPaths
from vqe.sweep import run_sweep

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


def run_artifacts(client, run, results_dir: Path, local: bool) -> dict[str, bytes]:
    """A run's artifacts by name: from ``mlartifacts/`` for the local store (its
    ``mlflow-artifacts:/`` URIs are served by `mlflow ui`, vqe.records.ui), else through the
    tracking server."""
    if local:
        exp = client.get_experiment(run.info.experiment_id)
        assert exp.artifact_location == f"mlflow-artifacts:/{exp.name}"
        rel = f"{exp.name}/{run.info.run_id}/artifacts"
        assert run.info.artifact_uri == f"mlflow-artifacts:/{rel}"
        folder = results_dir / "mlartifacts" / rel
        return {f.name: f.read_bytes() for f in folder.iterdir()}
    names = [a.path for a in client.list_artifacts(run.info.run_id)]
    folder = Path(client.download_artifacts(run.info.run_id, "", str(results_dir / "dl")))
    return {n: (folder / n).read_bytes() for n in names}


def expected_times(table) -> tuple[int, int]:
    """(start, end) ms of a point's run, computed from its records with pandas."""
    df = table.to_pandas()
    end = df.groupby("trial")["finished_at"].max().astype("int64") // 1000  # us -> ms
    length = (df.groupby("trial")["seconds"].sum() * 1000).round().astype("int64")
    return int((end - length).min()), int(end.max())


def check_round_trip(uri: str, results_dir: Path, points, local: bool = True) -> None:
    import numpy
    import yaml
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("tiny")
    runs = client.search_runs([exp.experiment_id], max_results=100)
    parents = [r for r in runs if r.data.tags.get("vqe.role") == "sweep"]
    children = [r for r in runs if r.data.tags.get("vqe.role") == "point"]
    assert len(parents) == 1 and len(children) == len(points)
    parent = parents[0]
    assert parent.info.status == "FINISHED"
    assert parent.info.run_name == f"tiny sweep: thesis, {len(points)} points"
    assert parent.info.start_time <= min(r.info.start_time for r in children)
    assert parent.info.end_time >= max(r.info.end_time for r in children)
    assert parent.data.tags["version.numpy"] == numpy.__version__
    assert parent.data.params["sweep.points"] == str(len(points))
    assert parent.data.params["sweep.swept"] == "store.n"
    by_key = {r.data.tags["vqe.run_key"]: r for r in children}
    for p in points:
        run = by_key[p.run_key]
        assert run.info.run_name == f"tiny n={p.cfg.store.n}" and run.info.status == "FINISHED"
        records = pq.read_table(RecordPaths.of(results_dir).point("tiny", p.run_key))
        start, end = expected_times(records)
        assert (run.info.start_time, run.info.end_time) == (start, end) and start < end
        tags, params = run.data.tags, run.data.params
        assert tags["mlflow.parentRunId"] == parent.info.run_id
        assert tags["budget"] == "thesis" and tags["vqe.trials_ok"] == str(p.cfg.trials)
        assert tags["git.dirty"] in ("true", "false") and len(tags["git.commit"]) in (7, 40)
        assert f"numpy={numpy.__version__}" in tags["versions"].split()
        assert params["store.n"] == str(p.cfg.store.n) and params["trials"] == str(p.cfg.trials)
        assert params["learner.epsilon"] == "0.3" and params["env.name"] == "model2"
        table = records.to_pandas()
        rewards = table.pivot(index="trial", columns="episode", values="rewards").to_numpy(float)
        states = table.pivot(index="trial", columns="episode", values="n_states").to_numpy(float)
        for name, want in (("reward_mean", rewards.mean(0)), ("reward_sd", rewards.std(0, ddof=1)),
                           ("n_states", states.mean(0))):
            hist = sorted((m.step, m.value) for m in client.get_metric_history(run.info.run_id,
                                                                               name))
            assert [s for s, _ in hist] == list(range(p.cfg.budget.episodes))
            np.testing.assert_allclose([v for _, v in hist], want, rtol=1e-12)
            assert run.data.metrics[name] == pytest.approx(want[-1], rel=1e-12)  # latest
        files = run_artifacts(client, run, results_dir, local)
        assert sorted(files) == sorted(["config.yaml", f"{p.run_key}.parquet",
                                        "learning_curve.png"])
        assert files["learning_curve.png"][:8] == b"\x89PNG\r\n\x1a\n"
        config = yaml.safe_load(files["config.yaml"])
        assert (config["store"]["n"], config["env"]["name"], config["trials"]) == (
            p.cfg.store.n, "model2", p.cfg.trials)
        assert config["learner"]["epsilon"] == p.cfg.learner.epsilon == 0.3


def test_sqlite_round_trip_and_resume_adds_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may appear in the current directory
    results = tmp_path / "results"
    points = grid(results, ns=(4, 6), trials=3)
    summary = run_sweep(points, tracking=True)
    assert summary.success, summary.tracking_errors
    uri = f"sqlite:///{results}/mlflow.db"
    assert summary.tracking_uri == uri
    check_round_trip(uri, results, points)
    again = run_sweep(points, tracking=True)  # nothing to compute, nothing to log
    assert again.trials_run == 0 and again.success
    check_round_trip(uri, results, points)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def mlflow_server(tmp_path):
    port = free_port()
    log = open(tmp_path / "server.log", "w")
    proc = subprocess.Popen(
        [str(Path(sys.executable).with_name("mlflow")), "server", "--host", "127.0.0.1",
         "--port", str(port), "--workers", "1",
         "--backend-store-uri", f"sqlite:///{tmp_path}/server.db",
         "--artifacts-destination", str(tmp_path / "server-artifacts")],
        cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        env={**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true",
             "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"})  # no job-runner processes
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while True:
        try:
            with urllib.request.urlopen(f"{url}/health", timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        assert proc.poll() is None, (tmp_path / "server.log").read_text()
        assert time.monotonic() < deadline, "mlflow server did not come up"
        time.sleep(0.5)
    yield url
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=30)
    log.close()


@pytest.mark.slow
def test_http_server_round_trip(tmp_path, mlflow_server):
    results = tmp_path / "results"
    points = grid(results, ns=(4, 6), trials=2, mlflow_uri=mlflow_server)
    summary = run_sweep(points, tracking=True)
    assert summary.success, summary.tracking_errors
    assert summary.tracking_uri == mlflow_server
    check_round_trip(mlflow_server, results, points, local=False)
    assert not (results / "mlflow.db").exists()
