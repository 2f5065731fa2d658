"""Faults that must not cost a user their folder (issue 14 item 5), MLflow's part: the store built
aside, broken stores diagnosed and rebuilt from the records, a child run logged again when a
retried trial succeeds. Real SQLite stores, real run_trial, real processes killed."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep_faults import REPO, TESTS, cli, grid, records

from vqe.records.mlflow_store import StoreUnusable, check_store, ensure_store
from vqe.records.paths import RecordPaths
from vqe.records.rebuild import main as rebuild_main
from vqe.records.rebuild import rebuild_tracking
from vqe.sweep import run_sweep
from vqe.trial import run_trial

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


def mlflow_children(results_dir, experiment: str = "tiny") -> dict[str, dict]:
    """``{run_key: status, tags, metrics}`` of the active child runs (each key once), and the
    parents' statuses under ``"parents"``."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{Path(results_dir).resolve()}/mlflow.db")
    exp = client.get_experiment_by_name(experiment)
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    out: dict = {"parents": sorted(r.info.status for r in runs
                                   if r.data.tags.get("vqe.role") == "sweep")}
    for r in runs:
        if r.data.tags.get("vqe.role") == "point":
            key = r.data.tags["vqe.run_key"]
            assert key not in out, f"two active children for {key}"
            history = client.get_metric_history(r.info.run_id, "reward_mean")
            out[key] = {"status": r.info.status, "ok": r.data.tags["vqe.trials_ok"],
                        "failed": r.data.tags["vqe.trials_failed"],
                        "reward_mean": sorted((m.step, m.value) for m in history)}
    return out


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """One store built the way a sweep builds it (MLflow creating its tables takes seconds)."""
    db = tmp_path_factory.mktemp("template") / "mlflow.db"
    ensure_store(db)
    return db


def seed_store(template: Path, results_dir: Path) -> Path:
    """A copy of the template store as ``results_dir``'s store (the tests that are not about
    building one skip MLflow's table creation)."""
    results_dir.mkdir(parents=True, exist_ok=True)
    db = RecordPaths.of(results_dir).mlflow_db
    shutil.copyfile(template, db)
    return db


def half_create(db: Path) -> None:
    """What an interrupted MLflow schema migration leaves behind: its temporary table."""
    with sqlite3.connect(db) as conn:
        conn.execute("CREATE TABLE _alembic_tmp_experiments (experiment_id INTEGER)")


# ---- building the store ----------------------------------------------------------------
def test_a_new_store_is_built_aside_and_renamed_into_place(tmp_path, monkeypatch):
    import vqe.records.mlflow_store as store

    db = tmp_path / "mlflow.db"
    seen = []
    real = store._mlflow_creates
    monkeypatch.setattr(store, "_mlflow_creates",
                        lambda tmp: (seen.append((tmp, db.exists())), real(tmp)))
    assert ensure_store(db) == ""
    ((tmp, existed),) = seen
    assert tmp.parent == tmp_path and tmp.name.startswith(".mlflow.db.tmp-") and not existed
    assert check_store(db).problem == "" and check_store(db).runs == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mlflow.db"]  # no temp, no journal
    assert ensure_store(db) == ""  # a good store is left as it is


def test_a_failed_build_leaves_no_store(tmp_path, monkeypatch):
    import vqe.records.mlflow_store as store

    def full(tmp: Path) -> None:
        tmp.write_bytes(b"SQLite format 3\0" + b"\0" * 100)  # half-written, then the disk fills
        raise OSError(28, "No space left on device", str(tmp))

    monkeypatch.setattr(store, "_mlflow_creates", full)
    with pytest.raises(OSError):
        ensure_store(tmp_path / "mlflow.db")
    assert list(tmp_path.iterdir()) == []


def test_leftovers_of_a_killed_build_are_removed(tmp_path, template):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    for name in (f".mlflow.db.tmp-{dead}-0a1b2c3d", f".mlflow.db.tmp-{dead}-0a1b2c3d-journal"):
        (tmp_path / name).write_bytes(b"partial")
    mine = tmp_path / f".mlflow.db.tmp-{os.getpid()}-0a1b2c3d"  # a live builder's: kept
    mine.write_bytes(b"building")
    ensure_store(seed_store(template, tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["mlflow.db", mine.name])


def test_a_half_created_store_without_runs_is_replaced(tmp_path, template):
    """The folder an older version left after a kill during the first sweep's MLflow setup."""
    pts = grid(tmp_path, ns=(4,), trials=1)
    db = seed_store(template, tmp_path)
    half_create(db)
    assert "_alembic_tmp_experiments" in check_store(db).problem
    summary = run_sweep(pts, tracking=True)
    assert summary.success, summary.tracking_errors
    assert check_store(db).problem == ""
    aside = tmp_path / "mlflow.aside-0"
    assert "_alembic_tmp_experiments" in check_store(aside / "mlflow.db").problem
    assert mlflow_children(tmp_path)[pts[0].run_key]["status"] == "FINISHED"


def test_an_outdated_store_is_migrated_aside(tmp_path, template):
    from alembic import command
    from mlflow.store.db.utils import _get_alembic_config

    pts = grid(tmp_path, ns=(4,), trials=1)
    seed_store(template, tmp_path)
    assert run_sweep(pts, tracking=True).success
    db = RecordPaths.of(tmp_path).mlflow_db
    before = mlflow_children(tmp_path)
    try:  # an MLflow one schema revision older wrote it
        command.downgrade(_get_alembic_config(f"sqlite:///{db}"), "-1")
    except Exception as err:  # noqa: BLE001
        pytest.skip(f"the pinned MLflow's last migration cannot be undone on SQLite: {err}")
    assert check_store(db).outdated
    summary = run_sweep(pts, tracking=True)
    assert summary.success, summary.tracking_errors
    assert check_store(db).problem == ""
    assert check_store(tmp_path / "mlflow.aside-0" / "mlflow.db").outdated  # the original
    assert mlflow_children(tmp_path) == before


# ---- a broken store never blocks the records; the rebuild command ----------------------
def test_a_broken_store_with_runs_is_reported_and_rebuilt_from_the_records(tmp_path, capsys,
                                                                           template):
    first = grid(tmp_path, ns=(4, 6), trials=2)
    seed_store(template, tmp_path)
    assert run_sweep(first, tracking=True).success
    db = RecordPaths.of(tmp_path).mlflow_db
    half_create(db)  # a migration cut short in a store that holds runs
    pts = grid(tmp_path, ns=(4, 6, 8), trials=2)
    summary = run_sweep(pts, tracking=True)
    assert summary.ok == 2 and len(records(tmp_path)) == 3  # the records are written
    (error,) = summary.tracking_errors
    assert "_alembic_tmp_experiments" in error and "\n" not in error
    assert f"python -m vqe.records.rebuild {tmp_path}" in error
    assert "_alembic_tmp_experiments" in check_store(db).problem  # left as it was

    assert rebuild_main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"now in {tmp_path / 'mlflow.aside-0'}" in out and "3 logged now" in out
    children = mlflow_children(tmp_path)
    assert children["parents"] == ["FINISHED"]
    assert {k: (v["status"], v["ok"]) for k, v in children.items() if k != "parents"} == {
        p.run_key: ("FINISHED", "2") for p in pts}
    assert (tmp_path / "mlflow.aside-0" / "mlartifacts").is_dir()  # moved with the store
    # idempotent: the second time logs nothing and moves nothing
    again = rebuild_tracking(tmp_path)
    assert (again.points, again.logged, again.moved_to, again.errors) == (3, 0, "", [])
    assert mlflow_children(tmp_path) == children
    # the same sweep afterwards: nothing to compute, and MLflow matches an unbroken folder
    assert run_sweep(pts, tracking=True).success
    clean = tmp_path / "clean"
    seed_store(template, clean)
    run_sweep(grid(clean, ns=(4, 6, 8), trials=2), tracking=True)
    ref = mlflow_children(clean)
    assert {k: v for k, v in mlflow_children(tmp_path).items() if k != "parents"} == {
        k: v for k, v in ref.items() if k != "parents"}


def test_rebuild_fresh_starts_from_an_empty_store(tmp_path, template):
    pts = grid(tmp_path, ns=(4,), trials=1)
    seed_store(template, tmp_path)
    assert run_sweep(pts, tracking=True).success
    done = rebuild_tracking(tmp_path, fresh=True)
    assert (done.points, done.logged, done.reason) == (1, 1, "--fresh")
    assert check_store(Path(done.moved_to) / "mlflow.db").runs == 2  # parent + child, kept
    assert mlflow_children(tmp_path)[pts[0].run_key]["status"] == "FINISHED"


# ---- a kill during the first sweep's MLflow setup --------------------------------------
SETUP_SWEEP = ["budget.episodes=1", "budget.turns=100", "trials=1", "launcher.backend=serial",
               "launcher.progress=false"]


def store_files(results_dir: Path) -> list[Path]:
    """The store's file, or the temporary one it is being built in."""
    return [*results_dir.glob(".mlflow.db.tmp-*[0-9a-f]"), *results_dir.glob("mlflow.db")]


def mid_migration(results_dir: Path) -> bool:
    """True while a store file holds the temporary table of a schema migration in progress
    (the state a kill turned into ``table _alembic_tmp_experiments already exists``)."""
    for f in store_files(results_dir):
        try:
            with contextlib.closing(sqlite3.connect(f"file:{f}?mode=ro", uri=True,
                                                    timeout=0.05)) as conn:
                if conn.execute("SELECT 1 FROM sqlite_master "
                                "WHERE name GLOB '_alembic_tmp_*'").fetchone():
                    return True
        except sqlite3.Error:
            pass
    return False


@pytest.mark.slow
def test_kill_during_mlflow_setup_then_the_next_sweep_succeeds(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(REPO)])}
    moments = {"the store file appears": lambda: bool(store_files(tmp_path)),
               "a migration is half done": lambda: mid_migration(tmp_path)}
    for moment, reached in moments.items():
        proc = subprocess.Popen([sys.executable, "-m", "vqe", *SETUP_SWEEP,
                                 f"results_dir={tmp_path}"], cwd=REPO, env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 180
        while not reached():
            assert proc.poll() is None, f"the sweep ended before {moment}"
            assert time.monotonic() < deadline, f"never saw: {moment}"
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=60) == -signal.SIGKILL
        db = tmp_path / "mlflow.db"
        assert not db.exists() or check_store(db).problem == "", moment  # never half-made
    done = cli(*SETUP_SWEEP, f"results_dir={tmp_path}")
    assert done.returncode == 0, done.stderr
    assert len(records(tmp_path)) == 1
    children = mlflow_children(tmp_path, "adhoc")
    assert children["parents"] == ["FINISHED"] and len(children) == 2
    assert [v["status"] for k, v in children.items() if k != "parents"] == ["FINISHED"]
    assert not list(tmp_path.glob(".mlflow.db.tmp-*"))  # the killed builds' files are gone


# ---- a retried trial -------------------------------------------------------------------
def fails_once(cfg, trial: int):
    """run_trial, except that trial 1 fails the first time (marker file in results_dir)."""
    marker = Path(cfg.results_dir, f".failed-once-{trial}")
    if trial == 1 and not marker.exists():
        marker.touch()
        raise RuntimeError("injected first-attempt failure")
    return run_trial(cfg, trial)


def test_a_retried_trial_logs_its_child_again(tmp_path, template):
    pts = grid(tmp_path, ns=(4, 6), trials=3)
    seed_store(template, tmp_path)
    first = run_sweep(pts, trial_fn=fails_once, tracking=True)
    assert first.failed == 1 and not first.tracking_errors
    key = next(k for k, v in mlflow_children(tmp_path).items()
               if k != "parents" and v["status"] == "FAILED")
    assert mlflow_children(tmp_path)[key]["ok"] == "2"
    again = run_sweep(pts, trial_fn=fails_once, tracking=True)
    assert again.success and again.trials_run == 1
    children = mlflow_children(tmp_path)
    assert children["parents"] == ["FINISHED"]
    assert (children[key]["status"], children[key]["ok"], children[key]["failed"]) == (
        "FINISHED", "3", "0")
    clean = tmp_path / "clean"
    seed_store(template, clean)
    run_sweep(grid(clean, ns=(4, 6), trials=3), tracking=True)
    assert children == mlflow_children(clean)  # metrics of all three trials


def test_a_file_that_is_not_a_store_is_reported_and_left_alone(tmp_path):
    db = tmp_path / "mlflow.db"
    db.write_bytes(b"my notes, not a database" * 100)
    with pytest.raises(StoreUnusable, match="not a readable SQLite database"):
        ensure_store(db)
    assert db.read_bytes() == b"my notes, not a database" * 100
