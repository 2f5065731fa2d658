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
    # the pipelines attach figures and the report to the latest sweep run of an experiment
    from mlflow.tracking import MlflowClient

    from vqe.records.tracking import attach_to_parents

    (tmp_path / "fig.png").write_bytes(b"png")
    (tmp_path / "report.md").write_text("# report")
    lines = attach_to_parents(results, {"tiny": {"figures/fig.png": tmp_path / "fig.png",
                                                 "report.md": tmp_path / "report.md"},
                                        "other": {"figures/fig.png": tmp_path / "fig.png"}})
    assert lines == ["mlflow: 2 files attached to tiny run 'tiny sweep: thesis, 2 points'"]
    assert attach_to_parents(results, {"tiny": {"a.png": tmp_path / "fig.png"}}, "quick") == [
        "mlflow: tiny: no sweep run to attach 1 files to"]  # only a thesis-budget sweep
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("tiny")
    (parent,) = client.search_runs([exp.experiment_id], "tags.`vqe.role` = 'sweep'")
    folder = results / "mlartifacts" / "tiny" / parent.info.run_id / "artifacts"
    assert (folder / "figures" / "fig.png").read_bytes() == b"png"
    assert (folder / "report.md").read_text() == "# report"
    assert attach_to_parents(tmp_path / "nothing", {"tiny": {}}) == []  # no store: none made
    assert not (tmp_path / "nothing").exists()


def test_the_pipelines_attach_each_chapters_figures_and_the_report(tmp_path, monkeypatch):
    from vqe.pipelines import __main__ as cli
    from vqe.pipelines.figures import Figure

    seen = {}
    monkeypatch.setattr("vqe.records.tracking.attach_to_parents",
                        lambda results, files, budget: seen.update(files) or ["done"])
    figs = [Figure("ch4", "lattice", Path("f/ch4/lattice.png"), Path("f/ch4/lattice.svg"), ""),
            Figure("ch5", "noise", Path("f/ch5/noise.png"), Path("f/ch5/noise.svg"), "")]
    report = (Path("r", "report.md"), Path("r", "report.html"))
    assert cli.attach(tmp_path, ("ch4",), figs, report, "quick") == ["done"]
    assert sorted(seen) == ["ch4_lattice", "ch4_radius"]
    assert seen["ch4_radius"] == {"figures/lattice.png": figs[0].png,
                                  "figures/lattice.svg": figs[0].svg,
                                  "report.md": report[0], "report.html": report[1]}
    seen.clear()
    cli.attach(tmp_path, (), figs, report, None)  # `report`: every chapter's experiments
    assert "ch7_integration" in seen and "figures/noise.png" in seen["ch5_m2_rotation"]
    assert set(seen["ch2_qblock"]) == {"report.md", "report.html"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until_up(url: str, proc, log: Path, seconds: float = 120) -> None:
    """Wait until the MLflow server ``proc`` answers at ``url``/health (fail with its log)."""
    deadline = time.monotonic() + seconds
    while True:
        try:
            with urllib.request.urlopen(f"{url}/health", timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline, f"the MLflow server at {url} did not come up"
        time.sleep(0.5)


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
    wait_until_up(url, proc, tmp_path / "server.log")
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


# ---- the fast path and the public client write the same runs -------------------------------
@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """One store as a sweep builds it, copied by the tests below (MLflow creating its tables
    takes seconds)."""
    from vqe.records.mlflow_store import ensure_store

    db = tmp_path_factory.mktemp("template") / "mlflow.db"
    ensure_store(db)
    return db


def store_from(template: Path, folder: Path) -> Path:
    import shutil

    folder.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copyfile(template, folder / "mlflow.db"))


def logged_view(uri: str, exp_id: str) -> list[dict]:
    """Everything the public client reads back of an experiment's runs (ids aside)."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    out = []
    for run in client.search_runs([exp_id], max_results=100, order_by=["attributes.run_name"]):
        i = run.info
        history = {k: sorted((m.step, m.timestamp, m.value if m.value == m.value else "nan")
                             for m in client.get_metric_history(i.run_id, k))
                   for k in run.data.metrics}
        out.append(dict(
            name=i.run_name, status=i.status, start=i.start_time, end=i.end_time,
            user=i.user_id, stage=i.lifecycle_stage,
            artifact_uri=i.artifact_uri.replace(i.run_id, "<id>"),
            tags=run.data.tags, params=run.data.params, history=history,
            latest={k: v if v == v else "nan" for k, v in run.data.metrics.items()}))
    return out


def sample_runs(exp_id: str):
    from vqe.records.mlflow_sql import ChildRun

    inf = float("inf")
    metrics = [("reward_mean", 1.5, 0), ("reward_mean", 2.5, 1), ("reward_mean", 0.5, 2),
               ("reward_sd", float("nan"), 0), ("reward_sd", 0.25, 1), ("edge", inf, 0),
               ("edge", -inf, 1), ("edge", 7.0, 1), ("dup", 3.0, 4), ("dup", 3.0, 4)]
    return [ChildRun(exp_id, f"tiny n={n}", status, 1_700_000_000_000 + n,
                     1_700_000_123_456 + n, {"vqe.role": "point", "mlflow.user": "someone"},
                     {"store.n": str(n), "trials": "3"}, metrics,
                     {"config.yaml": b"store:\n  n: 4\n", "sub/x.txt": b"x"})
            for n, status in ((4, "FINISHED"), (6, "FAILED"))]


def test_the_fast_path_writes_what_the_public_client_writes(tmp_path, template):
    from mlflow.tracking import MlflowClient

    from vqe.records.mlflow_sql import (
        artifact_uri,
        fast_path_ok,
        insert_runs,
        log_run,
        use_wal,
        write_artifacts,
    )
    views, folders = [], []
    for how in ("public", "fast"):
        db = store_from(template, tmp_path / how)
        use_wal(db)
        uri = f"sqlite:///{db}"
        client = MlflowClient(uri)
        exp = client.create_experiment("tiny", artifact_location="mlflow-artifacts:/tiny")
        runs = sample_runs(exp)
        root = db.parent / "mlartifacts"
        if how == "public":
            for r in runs:
                log_run(client, r, root)
        else:
            assert fast_path_ok(db)
            for r in runs:
                r.artifact_uri = artifact_uri("mlflow-artifacts:/tiny", r.run_id)
                write_artifacts(client, r.run_id, r.artifact_uri, r.files, root)
            insert_runs(db, runs)
        views.append(logged_view(uri, exp))
        folders.append(sorted(f.relative_to(root / "tiny" / r.run_id).parts for r in runs
                              for f in (root / "tiny" / r.run_id).rglob("*") if f.is_file()))
    public, fast = views
    assert [v["name"] for v in public] == ["tiny n=4", "tiny n=6"]
    assert public[0]["latest"]["edge"] == pytest.approx(7.0)  # inf stored as the largest double
    assert public[0]["history"]["reward_sd"][0][2] == "nan"
    assert fast == public
    assert folders[0] == folders[1] == sorted([("artifacts", "config.yaml"),
                                                ("artifacts", "sub", "x.txt")] * 2)


def test_the_fast_path_is_gated_by_mlflow_version_and_store_schema(tmp_path, monkeypatch,
                                                                   template):
    import sqlite3

    import vqe.records.mlflow_sql as sql

    db = store_from(template, tmp_path)
    tested = sql.FAST_PATH[sql.mlflow_minor()]  # the installed mlflow is a tested one
    assert sql.store_revision(db) == tested and sql.fast_path_ok(db)
    assert not sql.fast_path_ok(db, minor="3.0") and not sql.fast_path_ok(db, minor="4.0")
    with sqlite3.connect(db) as conn:  # a store another MLflow migrated
        conn.execute("UPDATE alembic_version SET version_num = 'abcdef012345'")
    assert not sql.fast_path_ok(db)
    assert not sql.fast_path_ok(tmp_path / "absent.db")
    # an untested mlflow: the sweep logs through the public client, with the same result
    monkeypatch.setattr(sql, "FAST_PATH", {})
    monkeypatch.setattr("vqe.records.tracking.insert_runs", None)  # never called
    results = tmp_path / "results"
    store_from(template, results)
    points = grid(results, ns=(4, 6), trials=3)
    summary = run_sweep(points, tracking=True)
    assert summary.success, summary.tracking_errors
    check_round_trip(f"sqlite:///{results}/mlflow.db", results, points)
