"""Finished MLflow child runs, written two ways: through MLflow's public client (every store,
every mlflow), or, the fast path, a whole batch in one plain ``sqlite3`` transaction on a local
SQLite store whose table layout it was tested against.

Through ``MlflowClient`` a child run is create_run, log_batch and set_terminated, each opening
a session, doing SQLAlchemy ORM work and committing: measured on 200 points of
ch5_m2_rotation's shape (80 metrics each) it takes several times the wall time of the bulk
insert (docs/interpretations.md, "MLflow child runs"), and at 2166 points minutes of a
sweep. So for a local SQLite store at the schema revision listed in :data:`FAST_PATH` for the
installed mlflow minor version, :func:`insert_runs` writes the rows the public calls would
(``runs``, ``tags``, ``params``, ``metrics``, ``latest_metrics``: the same columns, defaults,
metric sanitising and latest-metric rule) with the standard library's ``sqlite3``, no MLflow
module involved, one ``executemany`` per table in one transaction: a batch appears finished
and complete at once, or not at all. Any other mlflow, store revision or store (an HTTP
tracking server) takes :func:`log_run`, the public client. tests/test_records_mlflow.py logs
the same runs both ways and compares what the public client reads back.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import sqlite3
import tempfile
import uuid
from dataclasses import dataclass, field
from pathlib import Path

# mlflow minor version -> the store schema revision (alembic) whose tables insert_runs writes,
# tested with that mlflow. Add a line only after tests/test_records_mlflow.py passed there.
FAST_PATH = {"3.18": "f4a9b2c7d1e6"}

ARTIFACTS = "artifacts"  # the folder under a run's id that holds its artifacts (MLflow's)
PROXY = "mlflow-artifacts:/"  # artifact URIs served by `mlflow ui/server` from its destination

# MLflow's limits (mlflow.utils.validation): keys, tag and param values, one log_batch call
MAX_KEY, MAX_TAG_VALUE, MAX_PARAM_VALUE = 250, 8000, 6000
BATCH_ENTITIES, BATCH_PARAMS_TAGS = 1000, 100
DOUBLE_MAX = 1.7976931348623157e308  # what MLflow stores for +-inf (SQL has no infinity)


@dataclass
class ChildRun:
    """One terminated run and everything logged to it. Times in ms since the epoch (UTC);
    ``files``: artifact name -> bytes, or a local file to copy."""

    experiment_id: str
    name: str
    status: str  # FINISHED | FAILED
    start_ms: int
    end_ms: int
    tags: dict[str, str]
    params: dict[str, str]
    metrics: list[tuple[str, float, int]]  # (key, value, step), logged at end_ms
    files: dict[str, bytes | Path] = field(default_factory=dict)
    run_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    artifact_uri: str = ""


def mlflow_minor() -> str:
    """The installed mlflow's ``major.minor``."""
    from importlib.metadata import version

    return ".".join(version("mlflow").split(".")[:2])


def store_revision(db: Path) -> str | None:
    """The schema revision recorded in the SQLite store ``db`` (None if it has none)."""
    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True,
                                                timeout=30)) as conn:
            row = conn.execute("SELECT version_num FROM alembic_version").fetchone()
    except sqlite3.Error:
        return None
    return row[0] if row else None


def fast_path_ok(db: Path, minor: str | None = None) -> bool:
    """True if :func:`insert_runs` may write the store ``db``: the installed mlflow (or
    ``minor``) is one the fast path was tested with, and ``db`` is at that version's schema."""
    tested = FAST_PATH.get(minor or mlflow_minor())
    return tested is not None and store_revision(db) == tested


def use_wal(db: Path) -> None:
    """Put the store ``db`` in WAL mode (kept in the file): a reader (``make ui``) no longer
    blocks the writer, and a commit is one write instead of several fsyncs."""
    with contextlib.closing(sqlite3.connect(db, timeout=30)) as conn:
        conn.execute("PRAGMA journal_mode=WAL")


def artifact_uri(experiment_location: str, run_id: str) -> str:
    """A run's artifact URI as MLflow derives it from its experiment's location."""
    return f"{experiment_location.rstrip('/')}/{run_id}/{ARTIFACTS}"


def local_folder(uri: str, proxy_root: Path | None) -> Path | None:
    """The local folder behind an artifact ``uri``: ``mlflow-artifacts:/X`` is
    ``proxy_root/X`` (the destination `mlflow ui` serves), ``file:`` URIs and paths are
    themselves; None for anything else (a tracking server's store)."""
    if uri.startswith(PROXY):
        return None if proxy_root is None else proxy_root / uri[len(PROXY):].lstrip("/")
    if uri.startswith("file:"):
        from urllib.parse import unquote, urlparse

        return Path(unquote(urlparse(uri).path))
    if uri.startswith("/"):
        return Path(uri)
    return None


def put_files(folder: Path, files: dict[str, bytes | Path]) -> None:
    """Write ``files`` (name -> bytes, or a local file to copy; names may hold ``/``)."""
    for name, data in files.items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, Path):
            shutil.copyfile(data, target)
        else:
            target.write_bytes(data)


def write_artifacts(client, run_id: str, uri: str, files: dict[str, bytes | Path],
                    proxy_root: Path | None) -> None:
    """Put ``files`` into the run's artifacts: in place when ``uri`` is a local folder,
    else through the public client (``log_artifacts``, e.g. to a tracking server)."""
    if not files:
        return
    folder = local_folder(uri, proxy_root)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        put_files(folder, files)
        return
    with tempfile.TemporaryDirectory(prefix="vqe-artifacts-") as stage:
        put_files(Path(stage), files)
        client.log_artifacts(run_id, stage)


def _chunks(items: list, size: int):
    for i in range(0, len(items), size):
        yield items[i:i + size]


def log_run(client, run: ChildRun, proxy_root: Path | None) -> None:
    """Log ``run`` through MLflow's public client: create_run (its start time and tags),
    log_batch (params, then metrics, in MLflow's batch limits), its artifacts, and
    set_terminated (its status and end time). Sets ``run.run_id`` and ``run.artifact_uri``."""
    from mlflow.entities import Metric, Param

    created = client.create_run(run.experiment_id, start_time=run.start_ms, tags=run.tags,
                                run_name=run.name)
    run.run_id, run.artifact_uri = created.info.run_id, created.info.artifact_uri
    params = [Param(k, v) for k, v in run.params.items()]
    metrics = [Metric(k, v, run.end_ms, step) for k, v, step in run.metrics]
    if len(params) <= BATCH_PARAMS_TAGS and len(params) + len(metrics) <= BATCH_ENTITIES:
        client.log_batch(run.run_id, params=params, metrics=metrics)  # one call, the usual
    else:
        for part in _chunks(params, BATCH_PARAMS_TAGS):
            client.log_batch(run.run_id, params=part)
        for part in _chunks(metrics, BATCH_ENTITIES):
            client.log_batch(run.run_id, metrics=part)
    write_artifacts(client, run.run_id, run.artifact_uri, run.files, proxy_root)
    client.set_terminated(run.run_id, run.status, end_time=run.end_ms)


def _check(what: str, key: str, value: str, limit: int) -> None:
    """MLflow's limits, which the public client enforces: refuse what it would refuse."""
    if not key or len(key) > MAX_KEY:
        raise ValueError(f"{what} key {key[:40]!r}: empty or longer than {MAX_KEY}")
    if len(value) > limit:
        raise ValueError(f"{what} {key}: value longer than {limit} characters")


def sanitize(value: float) -> tuple[int, float]:
    """``(is_nan, value)`` as MLflow stores a metric value: NaN as 0 with is_nan, +-inf as
    the largest double."""
    if math.isnan(value):
        return 1, 0.0
    if math.isinf(value):
        return 0, DOUBLE_MAX if value > 0 else -DOUBLE_MAX
    return 0, value


def rows(runs: list[ChildRun]) -> dict[str, list[tuple]]:
    """The rows of each table that the public calls of :func:`log_run` make for ``runs``."""
    out: dict[str, list[tuple]] = {t: [] for t in ("runs", "tags", "params", "metrics",
                                                    "latest_metrics")}
    for r in runs:
        if r.tags.get("mlflow.runName", r.name) != r.name:
            raise ValueError(f"run {r.name!r}: its mlflow.runName tag differs")
        tags = {**r.tags, "mlflow.runName": r.name}
        for k, v in tags.items():
            _check("tag", k, v, MAX_TAG_VALUE)
        for k, v in r.params.items():
            _check("param", k, v, MAX_PARAM_VALUE)
        out["runs"].append((r.run_id, r.name, "UNKNOWN", "", "", tags.get("mlflow.user",
                            "unknown"), r.status, r.start_ms, r.end_ms, "", "active",
                            r.artifact_uri, int(r.experiment_id), None))
        out["tags"] += [(k, v, r.run_id) for k, v in tags.items()]
        out["params"] += [(k, v, r.run_id) for k, v in r.params.items()]
        latest: dict[str, tuple] = {}
        seen = set()
        for key, value, step in r.metrics:
            _check("metric", key, "", 0)
            is_nan, stored = sanitize(float(value))
            row = (key, stored, r.end_ms, r.run_id, int(step), is_nan)
            if row in seen:  # MLflow drops a metric logged twice with the same values
                continue
            seen.add(row)
            out["metrics"].append(row)
            old = latest.get(key)  # the latest by (step, timestamp, value), as MLflow's
            if old is None or (row[4], row[2], row[1]) > (old[4], old[2], old[1]):
                latest[key] = row
        out["latest_metrics"] += [(k, v, ts, step, nan, run) for k, v, ts, run, step, nan
                                  in latest.values()]
    return out


INSERTS = {
    "runs": "INSERT INTO runs (run_uuid, name, source_type, source_name, entry_point_name, "
            "user_id, status, start_time, end_time, source_version, lifecycle_stage, "
            "artifact_uri, experiment_id, deleted_time) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
    "tags": "INSERT INTO tags (key, value, run_uuid) VALUES (?,?,?)",
    "params": "INSERT INTO params (key, value, run_uuid) VALUES (?,?,?)",
    "metrics": "INSERT INTO metrics (key, value, timestamp, run_uuid, step, is_nan) "
               "VALUES (?,?,?,?,?,?)",
    "latest_metrics": "INSERT INTO latest_metrics (key, value, timestamp, step, is_nan, "
                      "run_uuid) VALUES (?,?,?,?,?,?)",
}


def insert_runs(db: Path, runs: list[ChildRun]) -> None:
    """Insert ``runs`` (tags, params, metrics; artifacts are written before) into the SQLite
    store ``db`` in one transaction. Only where :func:`fast_path_ok` holds."""
    table_rows = rows(runs)
    conn = sqlite3.connect(db, timeout=60, isolation_level=None)
    try:
        conn.execute("PRAGMA synchronous=NORMAL")  # WAL: a kill loses nothing committed
        conn.execute("PRAGMA foreign_keys=ON")
        conn.execute("BEGIN IMMEDIATE")
        try:
            for table, sql in INSERTS.items():
                if table_rows[table]:
                    conn.executemany(sql, table_rows[table])
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
    finally:
        conn.close()
