"""MLflow records of a sweep, written by the driver from one background thread, in batches.

- one MLflow experiment per thesis experiment (``cfg.experiment``);
- one parent run per sweep, found again by its ``vqe.sweep_key`` (a hash of the sweep's run_keys
  and trial count), so a resumed sweep continues its parent instead of starting another;
- one child run per sweep point (name and tag ``vqe.run_key``) with its parameters
  (:data:`CHILD_PARAMS` and its swept keys), the per-episode metrics ``reward_mean``,
  ``reward_sd`` (sample SD over ok trials, when >= 2), ``n_states`` and ``wall_hits_mean`` at
  ``step = episode``, provenance tags (``git.commit``, ``git.dirty``, ``versions``, ``budget``)
  and two artifacts: the point's Parquet file and ``learning_curve.png``.

A child is kept only when FINISHED or FAILED with every requested trial attempted; leftovers of
a killed driver (still RUNNING, tag ``vqe.driver`` = host:pid of a dead process) are deleted and
logged again, so the active runs after a resume are those of an uninterrupted sweep. A child
whose trial counts (tags ``vqe.trials_ok/refused/failed``) no longer match the point's records
(a failed trial that succeeded on a rerun) is deleted and logged again from the records. The
parent ends FINISHED, FAILED (trials failed, or the sweep stopped on an error) or KILLED
(interrupted: Ctrl-C, SIGTERM).

A local SQLite store is created, migrated or found broken by :mod:`vqe.records.mlflow_store`
before MLflow opens it; a store that cannot be used is one error line (with the command that
rebuilds it from the records), and the sweep's records are written as ever. Writes to
a local SQLite store hold a file lock, so that two drivers on one store never race (nor run its
schema migration twice). With such a store a batch of children is inserted in one
transaction (:mod:`vqe.records.mlflow_sql`): they appear finished and complete, or not at all;
a tracking server gets the client calls, run by run. The default store is
``sqlite:///<abs results_dir>/mlflow.db`` with artifacts under ``<results_dir>/mlartifacts``.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import queue
import socket
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow as pa

from vqe.records import provenance
from vqe.records.atomic import pid_alive
from vqe.records.curves import learning_curve_png
from vqe.records.locks import locked
from vqe.records.mlflow_sql import (
    ChildRun,
    artifact_uri,
    insert_runs,
    is_sql_store,
    write_artifacts,
)
from vqe.records.mlflow_store import StoreUnusable, ensure_store, rebuild_hint
from vqe.records.parquet import CorruptRecord, read_point
from vqe.records.paths import RecordPaths
from vqe.records.schema import STATUS_FAILED, STATUS_OK, STATUS_REFUSED

log = logging.getLogger(__name__)

BATCH_POINTS = 64  # children logged per locked batch at most
BATCH_SECONDS = 2.0  # a batch is written at least this often while points arrive
PAGE = 1000  # search_runs page size


def sweep_key(run_keys: Sequence[str], trials: Sequence[int]) -> str:
    """Stable id of a sweep: its points and their trial counts (order-free)."""
    text = ",".join(sorted(f"{k}:{t}" for k, t in zip(run_keys, trials, strict=True)))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def point_metrics(table: pa.Table, trials: int) -> dict:
    """Per-episode means / SDs over the ok trials among the first ``trials`` of ``table``
    (numpy, not pandas: this runs once per point of sweeps of thousands)."""
    trial = table["trial"].to_numpy()
    status = table["status"].to_numpy(zero_copy_only=False)
    first = {}
    for t, st in zip(trial.tolist(), status.tolist(), strict=True):
        if t < trials:
            first.setdefault(t, st)
    counts = list(first.values())
    out = {"ok": counts.count(STATUS_OK), "refused": counts.count(STATUS_REFUSED),
           "failed": counts.count(STATUS_FAILED) + trials - len(first),
           "episode": np.array([], dtype=int)}
    rows = (status == STATUS_OK) & (trial < trials)
    if not rows.any():
        return out
    episode = table["episode"].to_numpy(zero_copy_only=False)[rows].astype(int)
    order = np.lexsort((episode, trial[rows]))
    n_ok, n_ep = out["ok"], int(episode.max()) + 1

    def grid(name: str) -> np.ndarray:  # (ok trials, episodes)
        values = table[name].to_numpy(zero_copy_only=False)[rows][order]
        return values.astype(float).reshape(n_ok, n_ep)

    rewards = grid("rewards")
    out["episode"] = np.arange(n_ep)
    out["reward_mean"] = rewards.mean(axis=0)
    out["n_states"] = grid("n_states").mean(axis=0)
    out["wall_hits_mean"] = grid("wall_hits").mean(axis=0)
    if n_ok >= 2:
        out["reward_sd"] = rewards.std(axis=0, ddof=1)
    return out


def parent_status(summary) -> str:
    """KILLED if the sweep was interrupted, FAILED if it stopped on an error or trials failed,
    else FINISHED (``summary``: a SweepSummary, or None)."""
    if summary is None:
        return "FINISHED"
    if summary.interrupted:
        return "KILLED"
    return "FAILED" if summary.failed or summary.stopped else "FINISHED"


def one_line_text(err: BaseException) -> str:
    """The first line of an error's message."""
    text = str(err).strip().splitlines()
    return text[0] if text else ""


DRIVER = f"{socket.gethostname()}:{os.getpid()}"  # tag of the runs this process logs
ABANDON_SECONDS = 3600.0  # an unfinished run of another host is taken as abandoned after this


def _abandoned(run) -> bool:
    """An unfinished child run whose driver is gone (killed mid-log): delete and log again.
    With a local SQLite store every check runs under the store's lock, so a live driver is
    never mid-log here; with a server, a run of a live driver is left alone."""
    if run.info.status in ("FINISHED", "FAILED"):
        return True  # terminal but incomplete (some trials not attempted)
    host, _, pid = run.data.tags.get("vqe.driver", ":").rpartition(":")
    if host == socket.gethostname() and pid.isdigit():
        return int(pid) != os.getpid() and not pid_alive(int(pid))
    return time.time() - run.info.start_time / 1000 > ABANDON_SECONDS


# Parameters every child run carries (the public keys of `python -m vqe`), plus its swept
# keys. The full configuration is in the point's Parquet artifact (columns and metadata);
# logging all ~70 keys would double the SQL work per point for constants.
CHILD_PARAMS = ("env.name", "env.n_actions", "env.action_angle", "env.n_baits", "store.name",
                "store.n", "store.angle", "store.noise", "store.radius", "learner.alpha",
                "learner.gamma", "learner.epsilon", "learner.policy", "budget.name",
                "budget.episodes", "budget.turns", "seed")


def child_params(point) -> list[str]:
    """The keys logged as a child run's parameters (those the point's trial reads)."""
    return list(dict.fromkeys([*CHILD_PARAMS, *point.swept]))


def sqlite_fast_commits(db: Path) -> None:
    """WAL journal with synchronous=NORMAL for MLflow's connections to ``db``: one write per
    commit instead of several fsyncs (about half the wall time per logged point). A process
    kill loses nothing; a power cut may lose the last commits, never consistency, and resume
    logs whatever MLflow lacks. Readers (``make ui``) no longer block the writer."""
    import sqlite3

    from sqlalchemy import event
    from sqlalchemy.engine import Engine

    target = str(db.resolve())
    if target in _FAST_DBS:
        return
    _FAST_DBS.add(target)
    if len(_FAST_DBS) > 1:
        return  # the listener is registered once and serves every registered db

    @event.listens_for(Engine, "connect")
    def _on_connect(dbapi_conn, _record) -> None:
        if not isinstance(dbapi_conn, sqlite3.Connection):
            return
        files = {row[2] for row in dbapi_conn.execute("PRAGMA database_list")}
        if files & _FAST_DBS:
            dbapi_conn.execute("PRAGMA journal_mode=WAL")
            dbapi_conn.execute("PRAGMA synchronous=NORMAL")


_FAST_DBS: set[str] = set()


class Logged(NamedTuple):
    """A child run found in the store: its id, status and trial counts (ok, refused, failed)."""

    run_id: str
    status: str
    counts: tuple[int, int, int] | None  # None: a run another live driver is logging


def trial_counts(table: pa.Table, trials: int) -> tuple[int, int, int]:
    """(ok, refused, failed) among the first ``trials`` trials of a point's records."""
    m = point_metrics(table, trials)
    return m["ok"], m["refused"], m["failed"]


def _counts_of(tags: dict) -> tuple[int, int, int] | None:
    """The trial counts a child run's tags record (None if it has none)."""
    try:
        return tuple(int(tags[f"vqe.trials_{k}"]) for k in ("ok", "refused", "failed"))
    except (KeyError, ValueError):
        return None


class Tracker:
    """Logs a sweep's points to MLflow as they complete (see the module docstring)."""

    def __init__(self, paths: RecordPaths, uri: str, points: Sequence) -> None:
        self.paths = paths
        self.uri = uri or paths.default_tracking_uri()
        self.errors: list[str] = []
        self.logged = 0  # child runs logged (or logged again) by this tracker
        self._lock = None
        self._db: Path | None = None
        if self.uri.startswith("sqlite:///"):
            db = self._db = Path(self.uri[len("sqlite:///"):])
            self._lock = paths.mlflow_lock if db == paths.mlflow_db else db.with_name(
                f".{db.name}.lock")
            self._artifacts = db.parent / "mlartifacts"
        by_exp: dict[str, list] = {}
        for p in points:
            by_exp.setdefault(p.experiment, []).append(p)
        self._by_exp = by_exp
        self._keys = {exp: sweep_key([p.run_key for p in ps], [p.cfg.trials for p in ps])
                      for exp, ps in by_exp.items()}
        self._queue: queue.Queue = queue.Queue()
        self._summary = None
        self._thread = threading.Thread(target=self._run, name="vqe-mlflow", daemon=True)
        self._thread.start()

    # ---- driver side -------------------------------------------------------------------
    def point_done(self, point, table: pa.Table | None) -> None:
        """Queue a complete point (``table``: its records, or None to read them from disk)."""
        self._queue.put((point, table))

    def close(self, summary) -> None:
        """Log what is queued, close the parent runs, and report errors into ``summary``."""
        self._summary = summary
        self._queue.put(None)
        self._thread.join()
        summary.tracking_errors = list(self.errors)

    # ---- MLflow thread -----------------------------------------------------------------
    def _guard(self):
        return locked(self._lock) if self._lock is not None else contextlib.nullcontext()

    def _run(self) -> None:
        try:
            self._connect()
        except Exception as err:  # noqa: BLE001 - reported, records on disk are unaffected
            self.errors.append(self._connect_error(err))
            log.warning("%s", self.errors[-1])
            while self._queue.get() is not None:
                pass
            return
        closing = False
        while not closing:
            batch, first = [], None
            while len(batch) < BATCH_POINTS:
                timeout = None if first is None else max(0.0, BATCH_SECONDS - (
                    time.monotonic() - first))
                try:
                    item = self._queue.get(timeout=timeout)
                except queue.Empty:
                    break
                if item is None:
                    closing = True
                    break
                batch.append(item)
                first = first or time.monotonic()
            try:
                if batch:
                    self._log_batch(batch)
                if closing:
                    self._finish()
            except Exception as err:  # noqa: BLE001
                self.errors.append(f"mlflow {self.uri}: {type(err).__name__}: {err}")
                log.warning("MLflow logging failed: %s", err)

    def _connect(self) -> None:
        os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")  # no usage reports sent out
        from mlflow.tracking import MlflowClient

        for name in ("alembic", "mlflow"):  # after the import, which sets mlflow's to INFO
            logging.getLogger(name).setLevel(logging.WARNING)

        with self._guard():
            if self._db is not None:
                repaired = ensure_store(self._db)  # before MLflow opens (or creates) it
                if repaired:
                    log.warning("%s", repaired)
                self._artifacts.mkdir(parents=True, exist_ok=True)
                sqlite_fast_commits(self._db)
            self.client = MlflowClient(tracking_uri=self.uri)
            # children in one transaction per batch: local SQL stores, under our lock
            self._bulk = self._lock is not None and is_sql_store(self.client)
            self._exp_ids, self._parents, self._known, self._since = {}, {}, {}, {}
            self._locations = {}
            for exp in self._by_exp:
                self._exp_ids[exp] = self._experiment(exp)
                self._locations[exp] = self.client.get_experiment(
                    self._exp_ids[exp]).artifact_location
                self._parents[exp] = self._parent(exp)

    def _connect_error(self, err: Exception) -> str:
        """One line: what is wrong with the store, and how to get MLflow back."""
        if self._db is None:
            return f"mlflow {self.uri}: {type(err).__name__}: {one_line_text(err)}"
        if isinstance(err, OSError) or "disk is full" in str(err):  # SQLite's SQLITE_FULL
            what = (f"cannot create or open the store {self._db}: "
                    f"{getattr(err, 'strerror', None) or one_line_text(err)}")
            return (f"mlflow: {what}; fix that, then run the same command (it logs every "
                    "recorded point)")
        what = str(err) if isinstance(err, StoreUnusable) else (
            f"{self._db} cannot be used ({type(err).__name__}: {one_line_text(err)})")
        return (f"mlflow: {what}; the Parquet records are unaffected: rebuild the store from "
                f"them with `{rebuild_hint(self.paths.root)}`")

    def _experiment(self, name: str) -> str:
        from mlflow.exceptions import MlflowException

        found = self.client.get_experiment_by_name(name)
        if found is not None:
            return found.experiment_id
        location = (self._artifacts / name).as_uri() if self._lock is not None else None
        try:
            return self.client.create_experiment(name, artifact_location=location)
        except MlflowException:  # created meanwhile by another driver (server stores)
            return self.client.get_experiment_by_name(name).experiment_id

    def _parent(self, exp: str) -> str:
        key = self._keys[exp]
        runs = self.client.search_runs(
            [self._exp_ids[exp]],
            filter_string=f"tags.`vqe.sweep_key` = '{key}' and tags.`vqe.role` = 'sweep'",
            max_results=1,
        )
        if runs:
            self.client.update_run(runs[0].info.run_id, status="RUNNING")
            return runs[0].info.run_id
        points = self._by_exp[exp]
        swept = sorted({k for p in points for k in p.swept})
        tags = {"vqe.role": "sweep", "vqe.sweep_key": key, "vqe.experiment": exp,
                "budget": points[0].cfg.budget.name, **provenance.tags()}
        run = self.client.create_run(self._exp_ids[exp], run_name=f"{exp}-sweep-{key[:8]}",
                                     tags=tags)
        from mlflow.entities import Param

        params = [Param("sweep.points", str(len(points))),
                  Param("sweep.swept", ",".join(swept) or "-"),
                  Param("trials", str(max(p.cfg.trials for p in points)))]
        self.client.log_batch(run.info.run_id, params=params)
        return run.info.run_id

    def _children(self, exp: str) -> dict[str, Logged]:
        """``{run_key: Logged}`` of the parent's children logged so far.

        The first call reads them all; later calls read only runs other drivers started since
        the last call (minus a minute of slack for clocks), so a sweep of thousands of points
        does not reread its whole parent, nor what it logged itself, every batch. Leftovers of
        a killed driver are deleted (see _abandoned)."""
        known = self._known.setdefault(exp, {})
        since = self._since.get(exp)
        query = f"tags.mlflow.parentRunId = '{self._parents[exp]}'"
        if since is not None:
            query += (f" and attributes.start_time >= {since - 60_000}"
                      f" and tags.`vqe.driver` != '{DRIVER}'")
        self._since[exp] = int(time.time() * 1000)
        token = None
        while True:
            page = self.client.search_runs([self._exp_ids[exp]], filter_string=query,
                                           max_results=PAGE, page_token=token)
            for run in page:
                key = run.data.tags.get("vqe.run_key", "")
                mine = key in known and known[key].run_id == run.info.run_id
                complete = run.data.tags.get("vqe.complete") == "true"
                if mine:
                    continue
                if run.info.status in ("FINISHED", "FAILED") and complete and key not in known:
                    known[key] = Logged(run.info.run_id, run.info.status,
                                        _counts_of(run.data.tags))
                elif _abandoned(run):
                    self.client.delete_run(run.info.run_id)
                elif key not in known:  # another live driver is logging it (server stores)
                    known[key] = Logged(run.info.run_id, run.info.status, None)
            token = page.token
            if not token:
                return known

    def _log_batch(self, batch: list) -> None:
        with self._guard():
            known = {exp: self._children(exp) for exp in {p.experiment for p, _ in batch}}
            children = []
            for point, table in batch:
                logged = known[point.experiment].get(point.run_key)
                if logged is not None and (logged.counts is None or (
                        table is None and logged.counts[2] == 0)):
                    continue  # logged by a live driver, or complete then and now (done trials
                    # never change; ``table is None``: the point was complete at sweep start)
                if table is None:
                    try:
                        table = read_point(self.paths.point(point.experiment, point.run_key),
                                           point.run_key, point.params)
                    except (FileNotFoundError, CorruptRecord) as err:
                        self.errors.append(f"mlflow: no records for {point.run_key}: {err}")
                        continue
                if logged is not None:
                    if logged.counts == trial_counts(table, point.cfg.trials):
                        continue
                    self.client.delete_run(logged.run_id)  # out of date: log it again
                child, files = self._child(point, table)
                if self._bulk:  # artifacts first: a run is never visible without them
                    child.artifact_uri = artifact_uri(self._locations[point.experiment],
                                                      child.run_id)
                    write_artifacts(child.artifact_uri, files, self.uri)
                    children.append(child)
                else:
                    self._log_child(child, files)
                known[point.experiment][point.run_key] = Logged(child.run_id, child.status,
                                                                _counts_of(child.tags))
                self.logged += 1
            if children:
                insert_runs(self.client, children)  # one transaction for the whole batch

    def _child(self, point, table: pa.Table) -> tuple[ChildRun, dict]:
        """The child run of a complete point, and its artifacts (name -> bytes or file)."""
        exp, cfg = point.experiment, point.cfg
        m = point_metrics(table, cfg.trials)
        status = "ok" if m["failed"] == 0 and m["refused"] == 0 else (
            "failed" if m["failed"] else "refused")
        tags = {
            "mlflow.parentRunId": self._parents[exp], "vqe.role": "point",
            "vqe.run_key": point.run_key, "vqe.sweep_key": self._keys[exp],
            "vqe.experiment": exp, "vqe.status": status, "vqe.complete": "true",
            "vqe.trials_ok": str(m["ok"]), "vqe.trials_refused": str(m["refused"]),
            "vqe.trials_failed": str(m["failed"]), "vqe.swept": ",".join(point.swept) or "-",
            "vqe.driver": DRIVER,
            "budget": cfg.budget.name, **provenance.short_tags(),
        }
        params = {k: str(point.params[k]) for k in child_params(point) if k in point.params}
        params["trials"] = str(cfg.trials)
        metrics = []
        for name in ("reward_mean", "reward_sd", "n_states", "wall_hits_mean"):
            if name in m:
                metrics += [(name, float(v), int(e))
                            for e, v in zip(m["episode"], m[name], strict=True)]
        now = int(time.time() * 1000)
        child = ChildRun(self._exp_ids[exp], point.run_key,
                         "FAILED" if m["failed"] else "FINISHED", now, now, tags, params,
                         metrics)
        files: dict = {f"{point.run_key}.parquet": self.paths.point(exp, point.run_key)}
        if "reward_mean" in m:
            files["learning_curve.png"] = learning_curve_png(
                m["episode"], m["reward_mean"], m.get("reward_sd"),
                f"{exp} {point.run_key} ({m['ok']} trials)")
        return child, files

    def _log_child(self, child: ChildRun, files: dict) -> None:
        """Log ``child`` through the client, call by call (tracking servers)."""
        from mlflow.entities import Metric, Param

        run = self.client.create_run(child.experiment_id, run_name=child.name,
                                     start_time=child.start_ms, tags=child.tags)
        child.run_id = run.info.run_id
        self.client.log_batch(
            child.run_id, params=[Param(k, v) for k, v in child.params.items()],
            metrics=[Metric(k, v, child.end_ms, step) for k, v, step in child.metrics])
        write_artifacts(run.info.artifact_uri, files, self.uri)
        self.client.set_terminated(child.run_id, child.status)

    def _finish(self) -> None:
        s = self._summary
        with self._guard():
            for exp, parent in self._parents.items():
                from mlflow.entities import RunTag

                tags = [RunTag("vqe.points", str(len(self._by_exp[exp])))]
                if s is not None:
                    tags += [RunTag("vqe.failed", str(s.failed)),
                             RunTag("vqe.wall_seconds", f"{s.wall_seconds:.1f}")]
                if s is not None and s.stopped:
                    tags.append(RunTag("vqe.stopped", s.stopped[:500]))
                self.client.log_batch(parent, tags=tags)
                self.client.set_terminated(parent, parent_status(s))
