"""The sweep driver's failure modes (issue 3, item 5), with the real run_trial at a tiny budget.

Also holds the helpers the other sweep tests import (tiny configs, reading records back, the
CLI, fault-injecting trial functions importable by worker processes).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from vqe.config import RunConfig
from vqe.records.paths import RecordPaths
from vqe.records.schema import RUN_CONTEXT_NAMES, STATUS_FAILED, STATUS_OK, STATUS_REFUSED
from vqe.seeding import trial_seed
from vqe.sweep import Point, run_sweep
from vqe.trial import run_trial

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
PARENT_PID = os.environ.setdefault("VQE_TEST_PARENT_PID", str(os.getpid()))


# ---- helpers shared by the sweep tests -------------------------------------------------
def tiny(results_dir, trials: int = 2, **dotted) -> RunConfig:
    """A Model II lattice config of 3 episodes x 2000 turns (milliseconds a trial)."""
    cfg = RunConfig(experiment="tiny", trials=trials, results_dir=str(results_dir))
    cfg.budget.episodes, cfg.budget.turns = 3, 2000
    cfg.launcher.backend, cfg.launcher.progress, cfg.launcher.tracking = "serial", False, False
    for key, value in dotted.items():
        obj = cfg
        *parents, leaf = key.split("__")
        for p in parents:
            obj = getattr(obj, p)
        setattr(obj, leaf, value)
    return cfg


def grid(results_dir, ns=(4, 6, 8), trials: int = 2, **dotted) -> list[Point]:
    return [Point(tiny(results_dir, trials, store__n=n, **dotted), (f"store.n={n}",))
            for n in ns]


def records(results_dir) -> dict[str, list[dict]]:
    """Every point file's rows (the columns of when and where it ran dropped), by file name."""
    out = {}
    for f in sorted(Path(results_dir, "runs").glob("*/*.parquet")):
        rows = pq.read_table(f).drop_columns(list(RUN_CONTEXT_NAMES)).to_pylist()
        out[f"{f.parent.name}/{f.name}"] = sorted(rows, key=lambda r: (r["trial"],
                                                                      r["episode"] or 0))
    return out


def snapshots(results_dir) -> dict[str, bytes]:
    root = Path(results_dir, "snapshots")
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.npz"))}


def visible_files(results_dir) -> list[str]:
    """Files a dataset reader would see (no dot-prefixed part)."""
    root = Path(results_dir)
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")
                  if p.is_file() and not any(s.startswith(".") for s in p.relative_to(root).parts))


def cli(*args, cwd=None, env=None, timeout=240, **kw) -> subprocess.CompletedProcess:
    """``python -m vqe ARGS`` in a subprocess (tests/ importable for trial_fn overrides)."""
    full_env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(REPO)]),
                **(env or {})}
    return subprocess.run([sys.executable, "-m", "vqe", *map(str, args)], cwd=cwd or REPO,
                          env=full_env, capture_output=True, text=True, timeout=timeout, **kw)


def raising_trial(cfg: RunConfig, trial: int):
    """run_trial, except that trial 1 raises."""
    if trial == 1:
        raise ValueError(f"injected failure in trial {trial}")
    return run_trial(cfg, trial)


def dying_trial(cfg: RunConfig, trial: int):
    """run_trial, except that trial 1 kills its worker process (never the test process)."""
    if trial == 1 and str(os.getpid()) != PARENT_PID:
        os._exit(3)
    return run_trial(cfg, trial)


def short_trial(cfg: RunConfig, trial: int):
    """A result that breaks the contract: one episode fewer than asked."""
    result = run_trial(cfg, trial)
    result.episodes = {k: v[:-1] for k, v in result.episodes.items()}
    return result


# ---- tests -----------------------------------------------------------------------------
def test_records_hold_exactly_what_run_trial_returns(tmp_path):
    pts = grid(tmp_path, ns=(5,), trials=2)
    summary = run_sweep(pts)
    assert summary.success and summary.ok == 2 and summary.trials_run == 2
    rows = records(tmp_path)[f"tiny/{pts[0].run_key}.parquet"]
    for trial in range(2):
        want = run_trial(pts[0].cfg, trial)
        got = [r for r in rows if r["trial"] == trial]
        assert [r["rewards"] for r in got] == want.episodes["rewards"].tolist()
        assert [r["n_states"] for r in got] == want.episodes["n_states"].tolist()
        assert {r["seed"] for r in got} == {trial_seed(0, trial)}
        assert {r["status"] for r in got} == {STATUS_OK}
        snap = np.load(RecordPaths.of(tmp_path).snapshot("tiny", pts[0].run_key, trial))
        assert np.array_equal(snap["q"], want.snapshot.q)


def test_a_raising_trial_is_recorded_and_rerun_next_time(tmp_path):
    pts = grid(tmp_path, ns=(4, 6), trials=3)
    summary = run_sweep(pts, trial_fn=raising_trial)
    assert not summary.success
    assert summary.ok == 4 and summary.failed == 2 and summary.trials_run == 6
    assert {f.trial for f in summary.failures} == {1}
    assert "injected failure in trial 1" in summary.failures[0].message
    assert any("failed: tiny" in line for line in summary.lines())
    for rows in records(tmp_path).values():
        failed = [r for r in rows if r["trial"] == 1]
        assert len(failed) == 1 and failed[0]["status"] == STATUS_FAILED
        assert failed[0]["episode"] is None and "ValueError" in failed[0]["message"]
    again = run_sweep(pts)  # the real trial now: only the failed trials run
    assert again.success and again.trials_run == 2
    clean = tmp_path / "clean"
    run_sweep(grid(clean, ns=(4, 6), trials=3))
    assert records(tmp_path) == records(clean)
    assert snapshots(tmp_path) == snapshots(clean)


def test_cli_exits_non_zero_with_a_summary_of_failures(tmp_path):
    proc = cli("-m", f"results_dir={tmp_path}", "hydra.launcher.trial_fn=test_sweep_faults:"
               "raising_trial", "store.n=4,6", "trials=2", "budget.episodes=2",
               "budget.turns=500", "launcher.backend=serial", "launcher.tracking=false")
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("failed: adhoc") == 2
    assert "2 trials failed" in proc.stderr
    assert len(records(tmp_path)) == 2


def test_a_store_refusal_is_a_result_not_a_failure(tmp_path):
    # 10 dimensions, 10 cells each: a 10^10 x 3 Q-Table is over the 4 GiB budget.
    pt = Point(tiny(tmp_path, env__name="baitworld", env__n_actions=3, env__n_baits=5))
    summary = run_sweep([pt])
    assert summary.success and summary.refused == 2 and summary.ok == 0
    (rows,) = records(tmp_path).values()
    assert [r["status"] for r in rows] == [STATUS_REFUSED] * 2
    assert "GiB" in rows[0]["message"] and "store.memory_budget" in rows[0]["message"]
    assert run_sweep([pt]).trials_run == 0  # deterministic: never recomputed


def test_a_dead_worker_fails_its_trial_and_the_sweep_goes_on(tmp_path):
    pts = grid(tmp_path, ns=(4,), trials=3)
    summary = run_sweep(pts, trial_fn=dying_trial, backend="loky", n_jobs=2)
    assert summary.failed == 1 and summary.ok == 2  # the bystanders reran alone and passed
    assert summary.failures[0].trial == 1 and "worker lost" in summary.failures[0].message
    assert run_sweep(pts, backend="loky", n_jobs=2).trials_run == 1


def test_a_result_breaking_the_contract_is_a_failure(tmp_path):
    summary = run_sweep(grid(tmp_path, ns=(4,)), trial_fn=short_trial)
    assert summary.failed == 2
    assert "bad TrialResult: episode columns are not 3 long" in summary.failures[0].message


def test_corrupt_and_truncated_files_are_recomputed(tmp_path):
    pts = grid(tmp_path, ns=(4, 6, 8))
    run_sweep(pts)
    clean = records(tmp_path)
    paths = RecordPaths.of(tmp_path)
    truncated, flipped, intact = (paths.point("tiny", p.run_key) for p in pts)
    data = truncated.read_bytes()
    truncated.write_bytes(data[: len(data) // 3])
    meta = pq.ParquetFile(flipped).metadata.row_group(0).column(5)  # rewards
    raw = bytearray(flipped.read_bytes())
    raw[meta.data_page_offset + meta.total_compressed_size // 2] ^= 0xFF
    flipped.write_bytes(bytes(raw))
    summary = run_sweep(pts)
    assert summary.trials_run == 4 and len(summary.corrupt) == 2
    assert records(tmp_path) == clean
    assert sorted(p.name for p in paths.corrupt("tiny").iterdir()) == sorted(
        f"{p.stem}.0.parquet" for p in (truncated, flipped))
    assert intact.exists()


def test_a_missing_snapshot_reruns_only_its_trial(tmp_path):
    pts = grid(tmp_path, ns=(4,), trials=3)
    run_sweep(pts)
    before = snapshots(tmp_path)
    RecordPaths.of(tmp_path).snapshot("tiny", pts[0].run_key, 2).unlink()
    assert run_sweep(pts).trials_run == 1
    assert snapshots(tmp_path) == before


def test_more_trials_extend_a_point(tmp_path):
    run_sweep(grid(tmp_path, ns=(4,), trials=2))
    summary = run_sweep(grid(tmp_path, ns=(4,), trials=3))
    assert summary.trials_run == 1
    clean = tmp_path / "clean"
    run_sweep(grid(clean, ns=(4,), trials=3))
    assert records(tmp_path) == records(clean)
    assert run_sweep(grid(tmp_path, ns=(4,), trials=1)).trials_run == 0


@pytest.mark.parametrize("backend", ["serial", "loky"])
def test_backends_give_the_same_records(tmp_path, backend):
    run_sweep(grid(tmp_path / "a", ns=(4, 6)), backend="serial")
    run_sweep(grid(tmp_path / "b", ns=(4, 6)), backend=backend, n_jobs=2)
    assert records(tmp_path / "a") == records(tmp_path / "b")
    assert snapshots(tmp_path / "a") == snapshots(tmp_path / "b")


def _thread_vars() -> dict[str, str | None]:
    from vqe.sweep.backends import THREAD_VARS

    return {var: os.environ.get(var) for var in THREAD_VARS}


def test_loky_workers_share_the_cores_between_their_thread_pools(monkeypatch):
    """Each of n loky workers gets cores // n threads for BLAS, OpenMP and the like (joblib's
    rule), and a variable the user set is passed on as it is."""
    import joblib

    from vqe.sweep.backends import THREAD_VARS, make_pool

    for var in THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    pool = make_pool("loky", n_jobs=2)
    try:
        pool.submit(0, _thread_vars)
        ((task, seen),) = pool.collect(timeout=120)
    finally:
        pool.close()
    share = str(max(joblib.cpu_count() // 2, 1))
    assert task == 0 and seen["MKL_NUM_THREADS"] == "3"
    assert all(v == share for k, v in seen.items() if k != "MKL_NUM_THREADS"), seen
