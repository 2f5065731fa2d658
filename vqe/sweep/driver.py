"""The sweep driver: expand points x trials, skip what is recorded, fan out, record.

The driver is the only process that writes records. For each point it takes the point's lock,
re-reads the point's Parquet file (a corrupt one is moved aside), submits the trials the file
does not hold as done, writes each trial's snapshot as it arrives and the point's file (merged,
atomically) when its last trial arrives, or every ``flush_seconds`` while a long point is still
running. So a sweep killed at any moment, started again, computes only what is missing and ends
with the same records as an uninterrupted one; two drivers on one ``results_dir`` split the
points between them. A trial that raises is recorded as ``failed`` (and rerun next time), a
value store's refusal to allocate as ``refused`` (a deterministic result); the sweep goes on.
"""

from __future__ import annotations

import datetime
import logging
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa

from vqe.records import atomic
from vqe.records.locks import Claim
from vqe.records.migrate import legacy_files
from vqe.records.parquet import (
    CorruptRecord,
    merge,
    quarantine,
    read_point,
    snapshot_kept,
    trial_statuses,
    write_point,
)
from vqe.records.paths import RecordPaths
from vqe.records.provenance import git_state
from vqe.records.schema import (
    DONE_STATUSES,
    STATUS_FAILED,
    STATUS_OK,
    STATUS_REFUSED,
    trial_table,
)
from vqe.records.snapshots import is_readable, snapshot_problem, write_snapshot
from vqe.result import EPISODE_COLUMNS
from vqe.seeding import trial_seed
from vqe.sweep.backends import Pool, make_pool
from vqe.sweep.points import Point, dedupe
from vqe.sweep.preflight import check_results_dir, check_tracking_uri
from vqe.sweep.progress import Progress
from vqe.sweep.work import DEFAULT_TRIAL_FN, Outcome, TrialFn, execute, one_line, resolve
from vqe.validation import validate_sweep

log = logging.getLogger(__name__)

FLUSH_SECONDS = 30.0  # a long point's finished trials reach disk at least this often
RETRY_SECONDS = 0.25  # how often points locked by another driver are tried again


class SweepFailed(Exception):
    """Some trials failed; ``summary`` says which. Raised by the entry points, not run_sweep."""

    def __init__(self, summary: SweepSummary) -> None:
        super().__init__(summary.headline())
        self.summary = summary


@dataclass
class Failure:
    experiment: str
    run_key: str
    trial: int
    message: str


@dataclass
class SweepSummary:
    """What one call of :func:`run_sweep` did. Seconds are wall-clock."""

    points: int = 0
    points_before: int = 0  # points whose every trial was already recorded as done
    trials_run: int = 0
    ok: int = 0
    refused: int = 0
    refusals: list[Failure] = field(default_factory=list)  # the first few, for the summary
    failures: list[Failure] = field(default_factory=list)
    corrupt: list[str] = field(default_factory=list)  # point files moved aside and recomputed
    turns: int = 0  # turns (an episodic task's steps) computed by this run's ok trials
    compute_seconds: float = 0.0  # sum over trials of the trial call's wall time
    cpu_seconds: float = 0.0  # sum over trials of the worker's CPU time during the call
    wall_seconds: float = 0.0
    workers: int = 1
    results_dir: str = ""
    tracking_uri: str = ""
    tracking_errors: list[str] = field(default_factory=list)  # MLflow problems (records are safe)
    interrupted: bool = False  # stopped by Ctrl-C or SIGTERM (finished trials are recorded)
    stopped: str = ""  # the error that stopped the sweep early, one line ("" if none)
    legacy: list[str] = field(default_factory=list)  # point files of an older schema or key rule

    @property
    def failed(self) -> int:
        return len(self.failures)

    @property
    def success(self) -> bool:
        """No failed trial and every point logged: what a zero exit status promises."""
        return not self.failures and not self.tracking_errors

    def headline(self) -> str:
        return (
            f"{self.points} points ({self.points_before} already recorded), "
            f"{self.trials_run} trials run: {self.ok} ok, {self.refused} refused, "
            f"{self.failed} failed; {self.wall_seconds:.1f} s wall, "
            f"{self.compute_seconds:.1f} s compute on {self.workers} workers"
        )

    def lines(self, max_failures: int = 10) -> list[str]:
        out = [f"sweep: {self.headline()}"]
        if self.points and self.points_before == self.points:
            out.append("sweep: every point is recorded: nothing to run")
        if self.legacy:
            out.append(f"records: {len(self.legacy)} point files under {self.results_dir}/runs "
                       f"are of an older schema and not reused (e.g. {self.legacy[0]}); "
                       f"`python -m vqe.records.migrate {self.results_dir}` upgrades them")
        for f in self.failures[:max_failures]:
            out.append(f"failed: {f.experiment} {f.run_key} trial {f.trial}: {f.message}")
        if self.failed > max_failures:
            out.append(f"failed: ... and {self.failed - max_failures} more (status column)")
        for f in self.refusals:
            out.append(f"refused: {f.experiment} {f.run_key} trial {f.trial}: {f.message}")
        if self.refused > len(self.refusals):
            out.append(f"refused: ... and {self.refused - len(self.refusals)} more")
        for c in self.corrupt:
            out.append(f"recomputed corrupt record: {c}")
        out.append(f"records: {self.results_dir}/runs (Parquet), {self.results_dir}/snapshots")
        if self.tracking_uri:
            out.append(f"mlflow: {self.tracking_uri}")
        out += [f"mlflow error: {e}" for e in self.tracking_errors[:max_failures]]
        return out


@dataclass
class _Open:
    """A claimed point with trials in flight."""

    point: Point
    claim: Claim
    table: pa.Table | None  # its records as last written
    outstanding: int
    new: dict[int, pa.Table] = field(default_factory=dict)  # trials not yet written
    last_flush: float = field(default_factory=time.monotonic)


def _check_result(outcome: Outcome, point: Point, trial: int) -> Outcome:
    """Turn a TrialResult that breaks the run_trial contract into a failed outcome."""
    if outcome.status != STATUS_OK:
        return outcome
    r, episodes = outcome.result, point.cfg.budget.episodes
    problem = ""
    if r is None or r.trial != trial:
        problem = f"result is for trial {getattr(r, 'trial', None)}"
    elif set(EPISODE_COLUMNS) - set(r.episodes):
        problem = f"episode columns missing: {sorted(set(EPISODE_COLUMNS) - set(r.episodes))}"
    elif any(len(r.episodes[c]) != episodes for c in EPISODE_COLUMNS):
        problem = f"episode columns are not {episodes} long"
    elif not np.array_equal(r.episodes["episode"], np.arange(episodes)):
        problem = "episode column is not 0..episodes-1"
    if problem:
        return Outcome(STATUS_FAILED, None, f"bad TrialResult: {problem}", outcome.seconds)
    return outcome


def steps_run(point: Point, result) -> int:
    """Turns a finished trial computed: an episodic task's real steps (its ``steps`` extra:
    episodes end at termination or the time limit, docs/model.md §13), else the budget's
    episodes x turns."""
    steps = result.extra.get("steps")
    return point.turns if steps is None else int(np.sum(steps))


def _done(paths: RecordPaths, point: Point, table: pa.Table | None) -> set[int]:
    """Trials recorded as done whose snapshot is there too, if one was kept (ok trials): a
    kept snapshot that is missing or unreadable is lost, and its trial is run again."""
    kept = snapshot_kept(table)
    return {t for t, s in trial_statuses(table).items() if s in DONE_STATUSES and (
        s != STATUS_OK or not kept[t]
        or is_readable(paths.snapshot(point.experiment, point.run_key, t)))}


def _set_aside_bad_snapshots(paths: RecordPaths, point: Point, statuses: dict[int, str],
                             done: set[int]) -> list[str]:
    """Move the damaged snapshots of ok trials that are not ``done`` to the experiment's
    ``.corrupt/`` folder (their trials are recomputed); one line per file moved."""
    moved = []
    for t, status in sorted(statuses.items()):
        if status != STATUS_OK or t in done:
            continue
        file = paths.snapshot(point.experiment, point.run_key, t)
        problem = snapshot_problem(file)
        if problem and problem != "missing":
            dest = quarantine(file, paths.corrupt(point.experiment), f"{point.run_key}.")
            log.warning("damaged snapshot %s (%s) moved to %s; recomputing its trial",
                        file, problem, dest)
            moved.append(f"{file} ({problem})")
    return moved


def _recorded(paths: RecordPaths, point: Point) -> set[int]:
    """Trials of ``point`` done on disk (unlocked read; a corrupt file counts as none)."""
    try:
        table = read_point(paths.point(point.experiment, point.run_key), point.run_key,
                           point.params)
    except (FileNotFoundError, CorruptRecord):
        return set()
    return _done(paths, point, table)


def plan(points: Sequence[Point]) -> dict[str, list[int]]:
    """``{run_key: trials a sweep of these points would run}`` from what ``results_dir``
    holds (points deduplicated; unlocked reads, so another driver may take some first)."""
    points = dedupe(points)
    if not points:
        return {}
    paths = RecordPaths.of(points[0].cfg.results_dir)
    return {p.run_key: [t for t in range(p.cfg.trials) if t not in _recorded(paths, p)]
            for p in points}


def _note_stop(summary: SweepSummary, err: BaseException) -> None:
    """Record in ``summary`` why the sweep stops early (read by the MLflow parent run)."""
    summary.interrupted = isinstance(err, KeyboardInterrupt)
    summary.stopped = one_line(err) if not summary.interrupted else type(err).__name__


def run_sweep(
    points: Sequence[Point],
    *,
    trial_fn: str | TrialFn = DEFAULT_TRIAL_FN,
    backend: str | None = None,
    n_jobs: int | None = None,
    address: str | None = None,
    progress: bool | None = None,
    tracking: bool | None = None,
    flush_seconds: float = FLUSH_SECONDS,
    pool: Pool | None = None,
) -> SweepSummary:
    """Run every missing trial of ``points`` and record it; return what happened.

    Launcher settings default to the first point's ``launcher`` group; ``trial_fn`` is a
    callable or ``"module:function"`` with run_trial's contract. Never raises for a failed
    trial: inspect ``summary.failures`` (the entry points turn them into a non-zero exit).
    """
    start = time.monotonic()
    points = dedupe(points)
    summary = SweepSummary(points=len(points))
    if not points:
        return summary
    launcher = points[0].cfg.launcher
    backend = launcher.backend if backend is None else backend
    n_jobs = launcher.n_jobs if n_jobs is None else n_jobs
    address = launcher.address if address is None else address
    progress = launcher.progress if progress is None else progress
    tracking = launcher.tracking if tracking is None else tracking
    validate_sweep([p.cfg for p in points])  # composition did too; hand-built points
    paths = RecordPaths.of(points[0].cfg.results_dir)
    summary.results_dir = str(paths.root)
    resolve(trial_fn)  # fail before anything runs if it cannot be imported
    check_results_dir(paths.root)  # EnvironmentFault (one line) before anything runs
    if tracking:
        check_tracking_uri(points[0].cfg.mlflow_uri)

    atomic.remove_stale_temps(paths.temp)
    summary.legacy = [str(f) for f in legacy_files(paths, {p.experiment for p in points})]
    done_before = {p.run_key: _recorded(paths, p) for p in points}
    complete = [p for p in points if set(range(p.cfg.trials)) <= done_before[p.run_key]]
    summary.points_before = len(complete)
    complete_keys = {p.run_key for p in complete}
    waiting = deque(p for p in points if p.run_key not in complete_keys)

    pool = pool or make_pool(backend, n_jobs, address)
    summary.workers = pool.workers
    tracker = None
    if tracking:
        from vqe.records.tracking import Tracker

        tracker = Tracker(paths, points[0].cfg.mlflow_uri, points)
        summary.tracking_uri = tracker.uri
        for p in complete:
            tracker.point_done(p, None)
    bar = Progress(len(points), len(complete), progress, desc=points[0].experiment)

    tasks: deque[tuple[_Open, int]] = deque()  # (point, trial) ready to submit
    suspects: deque[tuple[_Open, int]] = deque()  # in flight when a worker died: rerun alone
    in_flight: dict[int, tuple[_Open, int, bool]] = {}  # id -> (point, trial, running alone)
    opened: list[_Open] = []
    deferred: list[Point] = []
    counter = {"next_id": 0, "solo": False, "last_retry": 0.0}

    def finish(point: Point, table: pa.Table | None) -> None:
        bar.point_done()
        if tracker is not None:
            tracker.point_done(point, table)

    def open_point(point: Point) -> None:
        claim = Claim(paths.lock(point.experiment, point.run_key))
        if not claim.try_acquire():
            deferred.append(point)
            return
        file = paths.point(point.experiment, point.run_key)
        table = None
        try:
            table = read_point(file, point.run_key, point.params)
        except FileNotFoundError:
            pass
        except CorruptRecord as err:
            moved = quarantine(file, paths.corrupt(point.experiment))
            log.warning("corrupt record %s moved to %s; recomputing its trials", err, moved)
            summary.corrupt.append(f"{file} ({err})")
        atomic.remove_stale_temps(paths.snapshots(point.experiment, point.run_key))
        statuses = trial_statuses(table)
        done = _done(paths, point, table)
        summary.corrupt += _set_aside_bad_snapshots(paths, point, statuses, done)
        todo = [t for t in range(point.cfg.trials) if t not in done]
        if not todo:
            claim.release()
            finish(point, table)
            return
        state = _Open(point, claim, table, outstanding=len(todo))
        opened.append(state)
        tasks.extend((state, t) for t in todo)

    def flush(state: _Open) -> None:
        p = state.point
        merged = merge(state.table, state.new)
        write_point(paths.point(p.experiment, p.run_key), merged, run_key=p.run_key,
                    config_json=p.config_json, swept=list(p.swept), key_json=p.key_json,
                    temp_dir=paths.temp)
        state.table, state.new, state.last_flush = merged, {}, time.monotonic()

    def record(state: _Open, trial: int, outcome: Outcome) -> None:
        p = state.point
        outcome = _check_result(outcome, p, trial)
        seed = trial_seed(p.cfg.seed, trial)
        common = dict(experiment=p.experiment, run_key=p.run_key, params=p.params, trial=trial,
                      finished_at=datetime.datetime.now(datetime.UTC), **git_state())
        if outcome.status == STATUS_OK:
            r = outcome.result
            write_snapshot(paths.snapshot(p.experiment, p.run_key, trial), r.snapshot)
            rows = trial_table(**common, seed=r.seed, status=STATUS_OK,
                               episodes=r.episodes, extra=r.extra)
            summary.ok += 1
            done = steps_run(p, r)
            summary.turns += done
            bar.trial_done(done)
        else:
            rows = trial_table(**common, seed=seed, status=outcome.status,
                               message=outcome.message)
            if outcome.status == STATUS_REFUSED:
                summary.refused += 1
                if len(summary.refusals) < 3:
                    summary.refusals.append(Failure(p.experiment, p.run_key, trial,
                                                    outcome.message))
            else:
                summary.failures.append(Failure(p.experiment, p.run_key, trial, outcome.message))
        summary.trials_run += 1
        summary.compute_seconds += outcome.seconds
        summary.cpu_seconds += outcome.cpu_seconds
        state.new[trial] = rows
        state.outstanding -= 1
        if state.outstanding == 0:
            flush(state)
            state.claim.release()
            opened.remove(state)
            finish(p, state.table)
        elif time.monotonic() - state.last_flush > flush_seconds:
            flush(state)

    def submit(state: _Open, trial: int, alone: bool) -> None:
        task_id = counter["next_id"]
        counter["next_id"] += 1
        in_flight[task_id] = (state, trial, alone)
        counter["solo"] = alone
        pool.submit(task_id, execute, trial_fn, state.point.cfg, trial)

    def fill() -> None:
        while not counter["solo"] and len(in_flight) < pool.capacity:
            if suspects:  # after a worker death: drain the pool, then one suspect at a time
                if not in_flight:
                    submit(*suspects.popleft(), alone=True)
                return
            if (not tasks and not waiting and deferred
                    and time.monotonic() - counter["last_retry"] > RETRY_SECONDS):
                waiting.extend(deferred)
                deferred.clear()
                counter["last_retry"] = time.monotonic()
            if tasks:
                submit(*tasks.popleft(), alone=False)
            elif waiting:
                open_point(waiting.popleft())
            else:
                return

    try:
        while True:
            fill()
            if not in_flight:
                if not (tasks or waiting or deferred or suspects):
                    break
                time.sleep(RETRY_SECONDS)  # every remaining point is held by another driver
                continue
            for task_id, value in pool.collect(timeout=1.0):
                state, trial, alone = in_flight.pop(task_id)
                counter["solo"] = counter["solo"] and not alone
                if isinstance(value, BaseException):
                    if not (alone or pool.isolates_failures):
                        suspects.append((state, trial))  # maybe an innocent bystander
                        continue
                    value = Outcome(STATUS_FAILED, None, f"worker lost: {one_line(value)}", 0.0)
                record(state, trial, value)
    except BaseException as err:
        _note_stop(summary, err)
        raise
    finally:
        for state in opened:  # interrupted: keep what finished, release the points
            written = True
            if state.new:
                try:
                    flush(state)
                except OSError as err:  # a full disk: these trials run again next time
                    log.warning("could not write %s: %s", state.point.run_key, err)
                    written = False
            state.claim.release()
            if written and state.outstanding == 0 and tracker is not None:
                tracker.point_done(state.point, state.table)  # complete on disk: the
                # interrupt came between its last flush and finish()
        pool.close()
        bar.close()
        summary.wall_seconds = time.monotonic() - start
        if tracker is not None:
            tracker.close(summary)
    return summary
