"""Environment faults (issue 14 item 5): each is one line saying what to fix, exit status 3
(EXIT_ENVIRONMENT; Ctrl-C 130, SIGTERM 143), nothing lost, and the folder works afterwards.
Real filesystems (tmpfs mounts where this process may mount them), real subprocesses, a real
Dask scheduler and a real MLflow client."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_records_mlflow import free_port
from test_records_store import mlflow_children
from test_sweep_faults import REPO, TESTS, cli, grid, records, snapshots

from vqe.app import EXIT_ENVIRONMENT, EXIT_TERMINATED
from vqe.sweep import run_sweep
from vqe.sweep.preflight import EnvironmentFault

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
# 10 short points of 2 trials, serial: a few seconds, and many record files to write.
SMALL = ["-m", "store.n=4,5,6,7,8,9,10,11,12,13", "trials=2", "budget.episodes=3",
         "budget.turns=2000", "launcher.backend=serial", "launcher.progress=false"]


def error_lines(proc: subprocess.CompletedProcess) -> list[str]:
    """The lines of stderr that are not the summary of a sweep (the fault's own report)."""
    return [line for line in proc.stderr.strip().splitlines() if line.startswith("vqe: ")]


@contextlib.contextmanager
def tmpfs(where: Path, size: str = "2m"):
    """A small tmpfs mounted at ``where`` (skips the test if this process may not mount)."""
    where.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def fill(mount: Path, leave_kib: int) -> Path:
    """A ballast file that leaves about ``leave_kib`` KiB free on ``mount``."""
    st = os.statvfs(mount)
    ballast = mount / "ballast"
    with open(ballast, "wb") as f:
        f.write(b"\0" * max(st.f_bavail * st.f_frsize - leave_kib * 1024, 0))
    return ballast


# ---- results_dir ------------------------------------------------------------------------
def test_a_file_where_results_dir_should_be(tmp_path):
    target = tmp_path / "results"
    target.write_text("not a folder")
    for mode in ([], ["-m"]):
        proc = cli(*mode, f"results_dir={target}", "trials=1", "launcher.tracking=false")
        assert proc.returncode == EXIT_ENVIRONMENT, proc.stderr
        assert proc.stderr.strip().splitlines() == [
            f"vqe: error: results_dir={target} is a file, not a folder: move the file away or "
            "choose another results_dir"]
    assert target.read_text() == "not a folder"


def test_a_read_only_results_dir(tmp_path):
    with tmpfs(tmp_path / "ro") as mount:
        subprocess.run(["mount", "-o", "remount,ro", str(mount)], check=True)
        proc = cli(f"results_dir={mount / 'results'}", "trials=1", "launcher.tracking=false")
        assert proc.returncode == EXIT_ENVIRONMENT, proc.stderr
        assert proc.stderr.strip().splitlines() == [
            f"vqe: error: results_dir={mount / 'results'} cannot be written: the filesystem is "
            f"read-only: use a writable folder ({mount})"]
    with pytest.raises(EnvironmentFault, match="read-only"):  # the driver's own probe
        with tmpfs(tmp_path / "ro2") as mount:
            results = mount / "results"
            results.mkdir()
            subprocess.run(["mount", "-o", "remount,ro", str(mount)], check=True)
            run_sweep(grid(results, ns=(4,)))


@pytest.mark.slow
def test_a_disk_that_fills_up_mid_sweep(tmp_path):
    clean = cli(*SMALL, f"results_dir={tmp_path / 'clean'}", "launcher.tracking=false")
    assert clean.returncode == 0, clean.stderr
    with tmpfs(tmp_path / "full") as mount:
        # room for two or three points' files (records schema 3: ~45 KiB a point)
        ballast = fill(mount, leave_kib=160)
        target = mount / "results"
        proc = cli(*SMALL, f"results_dir={target}", "launcher.tracking=false")
        assert proc.returncode == EXIT_ENVIRONMENT, proc.stderr
        assert "Traceback" not in proc.stderr
        assert error_lines(proc) == ["vqe: error: no space left on the device: free some space; "
                                     "finished trials are recorded: run the same command to "
                                     "resume"]
        kept = records(target)
        assert 1 <= len(kept) < 10
        ballast.unlink()  # space is back
        again = cli(*SMALL, f"results_dir={target}", "launcher.tracking=false")
        assert again.returncode == 0, again.stderr
        assert f"10 points ({len(kept)} already recorded)" in again.stderr
        assert records(target) == records(tmp_path / "clean")
        assert snapshots(target) == snapshots(tmp_path / "clean")


def test_a_full_disk_during_mlflow_setup_leaves_the_folder_usable(tmp_path):
    with tmpfs(tmp_path / "full") as mount:
        target = mount / "results"
        pts = grid(target, ns=(4, 6), trials=1)
        ballast = fill(mount, leave_kib=320)  # the records fit, MLflow's ~1 MB store does not
        summary = run_sweep(pts, tracking=True)
        assert summary.ok == 2 and len(records(target)) == 2
        (error,) = summary.tracking_errors
        assert "disk is full" in error or "No space left" in error, error
        assert "run the same command" in error and "\n" not in error
        assert sorted(p.name for p in target.iterdir()) == [
            ".locks", ".mlflow.lock", ".tmp", "runs", "snapshots"]  # no store
        assert not list((target / ".tmp").iterdir())  # no temporary file left
        ballast.unlink()
        again = run_sweep(pts, tracking=True)
        assert again.success and again.trials_run == 0, again.tracking_errors
        children = mlflow_children(target)
        assert children["parents"] == ["FINISHED"]
        assert {k: v["status"] for k, v in children.items() if k != "parents"} == {
            p.run_key: "FINISHED" for p in pts}


# ---- the tracking server ----------------------------------------------------------------
def test_an_unreachable_tracking_server_stops_the_sweep_before_it_computes(tmp_path):
    uri = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    start = time.monotonic()
    with pytest.raises(EnvironmentFault, match="the tracking server does not answer"):
        run_sweep(grid(tmp_path, ns=(4,), mlflow_uri=uri), tracking=True)
    assert time.monotonic() - start < 30  # MLflow's own retries would take minutes
    proc = cli(f"results_dir={tmp_path}", f"mlflow_uri={uri}", "trials=1")
    assert proc.returncode == EXIT_ENVIRONMENT, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"vqe: error: mlflow_uri={uri}: the tracking server does not answer")
    assert "launcher.tracking=false" in line and "nothing was computed" in line
    assert not (tmp_path / "runs").exists()


# ---- the Dask scheduler -----------------------------------------------------------------
def test_a_dask_address_that_is_not_a_url_is_a_configuration_error(tmp_path):
    proc = cli(f"results_dir={tmp_path}", "launcher.backend=dask", "launcher.address=notaurl")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "vqe: error: launcher.address='notaurl' is out of range: allowed SCHEME://HOST:PORT "
        "with SCHEME tcp | tls | ws | wss | ucx (e.g. tcp://127.0.0.1:8786)"]
    assert not tmp_path.joinpath("runs").exists()


def test_a_dask_scheduler_that_does_not_answer(tmp_path):
    address = f"tcp://127.0.0.1:{free_port()}"
    start = time.monotonic()
    proc = cli(f"results_dir={tmp_path}", "launcher.backend=dask", f"launcher.address={address}",
               "launcher.tracking=false")
    assert proc.returncode == EXIT_ENVIRONMENT, proc.stderr
    assert error_lines(proc) == [
        f"vqe: error: launcher.address={address}: no Dask scheduler answers within 10 s: start "
        "one (docs/sweeps.md, 'Where the work runs') or correct the address; nothing was "
        "computed"]
    assert time.monotonic() - start < 60
    assert records(tmp_path) == {}


def recorded_trials(results_dir) -> tuple[int, int]:
    """(points with both trials recorded, trials recorded) under ``results_dir``."""
    trials = [len({r["trial"] for r in rows}) for rows in records(results_dir).values()]
    return sum(1 for n in trials if n == 2), sum(trials)


def _dask(*args: str, log: Path) -> subprocess.Popen:
    return subprocess.Popen([str(Path(sys.executable).with_name("dask")), *args],
                            cwd=REPO, stdout=open(log, "w"), stderr=subprocess.STDOUT,
                            start_new_session=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS),
                                                                               str(REPO)])})


LONG = ["-m", "store.n=4,5,6,7,8,9,10,11", "trials=2", "budget.episodes=4",
        "budget.turns=250000", "launcher.progress=false", "launcher.tracking=false"]


@pytest.mark.slow
def test_a_dask_scheduler_lost_mid_sweep(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port),
                      "--no-dashboard", log=tmp_path / "scheduler.log")
    worker = _dask("worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                   "--no-dashboard", log=tmp_path / "worker.log")
    target = tmp_path / "results"
    try:
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(REPO)])}
        sweep = subprocess.Popen([sys.executable, "-m", "vqe", *LONG, f"results_dir={target}",
                                  "launcher.backend=dask", f"launcher.address={address}"],
                                 cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 180
        while not list(target.glob("runs/*/*.parquet")):
            assert sweep.poll() is None, sweep.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.1)
        os.killpg(scheduler.pid, signal.SIGKILL)
        _, err = sweep.communicate(timeout=120)
    finally:
        for proc in (worker, scheduler):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
    assert sweep.returncode == EXIT_ENVIRONMENT, err
    assert "Traceback" not in err
    (line,) = [line for line in err.splitlines() if line.startswith("vqe: ")]
    assert line.startswith(f"vqe: error: launcher.address={address}: lost the Dask scheduler")
    assert line.endswith("run the same command to resume")
    complete, kept = recorded_trials(target)
    assert kept >= 1
    again = cli(*LONG, f"results_dir={target}", "launcher.n_jobs=2")  # resumed on this machine
    assert again.returncode == 0, again.stderr
    assert f"8 points ({complete} already recorded), {16 - kept} trials run" in again.stderr
    clean = cli(*LONG, f"results_dir={tmp_path / 'clean'}", "launcher.n_jobs=2")
    assert clean.returncode == 0, clean.stderr
    assert records(target) == records(tmp_path / "clean")


# ---- SIGTERM ----------------------------------------------------------------------------
@pytest.mark.slow
def test_sigterm_stops_like_ctrl_c_and_the_sweep_resumes(tmp_path):
    target = tmp_path / "results"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(REPO)])}
    args = [sys.executable, "-m", "vqe", *LONG[:-1], f"results_dir={target}", "launcher.n_jobs=2"]
    proc = subprocess.Popen(args, cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while not list(target.glob("runs/*/*.parquet")):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == EXIT_TERMINATED, err
    assert err.strip().splitlines()[-1] == ("vqe: terminated (SIGTERM); finished trials are "
                                            "recorded: run the same command to resume")
    view = mlflow_children(target, "adhoc")
    assert view["parents"] == ["KILLED"]
    complete, kept = recorded_trials(target)
    assert 1 <= complete < 8 and len(view) - 1 == complete  # every finished point is logged
    again = cli(*LONG[:-1], f"results_dir={target}", "launcher.n_jobs=2")
    assert again.returncode == 0, again.stderr
    assert f"8 points ({complete} already recorded), {16 - kept} trials run" in again.stderr
    assert mlflow_children(target, "adhoc")["parents"] == ["FINISHED"]
    clean = cli(*LONG[:-1], f"results_dir={tmp_path / 'clean'}", "launcher.n_jobs=2")
    assert clean.returncode == 0, clean.stderr
    assert records(target) == records(tmp_path / "clean")
    assert snapshots(target) == snapshots(tmp_path / "clean")
