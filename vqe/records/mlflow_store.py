"""The SQLite MLflow store of a results_dir: built and migrated aside, checked before MLflow opens
it, moved aside when it cannot be used.

MLflow makes a new store by running its ~60 schema migrations on the file it is given. A process
killed (or a disk filling up) during that second or two leaves a file that every later open
trips over (``table _alembic_tmp_experiments already exists``), and MLflow opening a store whose
tables are incomplete tries to create them in place again. So here the store is never built or
migrated in place:

- a missing store is built under a temporary name in its own folder (MLflow's ``MlflowClient``
  creates and migrates the tables there), checked, switched out of WAL mode, fsynced and renamed
  into place: the store is whole or absent, never half-made;
- a store of an older MLflow schema is copied (SQLite's backup API), the copy migrated by
  ``mlflow db upgrade`` and renamed into place; the original goes to ``mlflow.aside-<k>/``;
- an existing store is checked with plain SQLite before MLflow touches it: it opens, it holds
  MLflow's tables and no leftover of an interrupted migration, its schema revision is one this
  MLflow knows. A broken store holding no runs (a creation cut short by a version before this
  module) is moved aside and built again; one holding runs is left as it is and reported
  (:class:`StoreUnusable`): the Parquet records are complete and
  ``python -m vqe.records.rebuild RESULTS_DIR`` (vqe.records.rebuild) makes a new store from them.

Callers hold the store's file lock (``RecordPaths.mlflow_lock``) around every call here.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import sqlite3
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from vqe.records import atomic

SIDECARS = ("-wal", "-shm", "-journal")  # SQLite's files beside a database, moved with it
ASIDE = "mlflow.aside-"  # folders of stores moved aside: <store folder>/mlflow.aside-<k>/


class StoreUnusable(Exception):
    """The tracking store cannot be used; the message says why and what to do (one line)."""


@dataclass(frozen=True)
class StoreCheck:
    """What a look at a store file found. ``problem``: empty if MLflow can use it as it is."""

    problem: str = ""
    runs: int | None = 0  # rows in its runs table (0 if there is none; None: unreadable)
    outdated: bool = False  # intact, at an older schema revision that `mlflow db upgrade` knows


def rebuild_hint(results_dir: str | os.PathLike) -> str:
    """The command that makes a new store from the Parquet records of ``results_dir``."""
    return f"python -m vqe.records.rebuild {results_dir}"


@functools.cache
def _schema() -> tuple[set[str], str, set[str]]:
    """MLflow's table names, its head schema revision and every revision it can migrate from."""
    import mlflow.store.db.utils as db_utils
    from alembic.script import ScriptDirectory
    from mlflow.store.db.base_sql_model import Base

    script = ScriptDirectory.from_config(db_utils._get_alembic_config(db_url=""))
    known = {rev.revision for rev in script.walk_revisions()}
    return set(Base.metadata.tables), db_utils._get_latest_schema_revision(), known


def check_store(db: Path) -> StoreCheck:
    """Look at an existing store file with SQLite alone: nothing is written to it, except that
    SQLite itself rolls back a transaction a killed writer left in its ``-journal``."""
    try:
        conn = sqlite3.connect(f"file:{db}?mode=rw", uri=True, timeout=30)
    except sqlite3.Error as err:
        return StoreCheck(f"cannot be opened ({err})", None)
    try:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        runs = conn.execute("SELECT count(*) FROM runs").fetchone()[0] if "runs" in tables else 0
        revision = None
        if "alembic_version" in tables:
            row = conn.execute("SELECT version_num FROM alembic_version").fetchone()
            revision = row[0] if row else None
    except sqlite3.Error as err:
        return StoreCheck(f"is not a readable SQLite database ({err})", None)
    finally:
        conn.close()
    expected, head, known = _schema()
    leftovers = sorted(t for t in tables if t.startswith("_alembic_tmp_"))
    if leftovers:
        return StoreCheck(f"holds {leftovers[0]}, left by an interrupted schema migration", runs)
    missing = sorted(expected - tables)
    if missing:
        return StoreCheck(f"lacks {len(missing)} of MLflow's tables ({', '.join(missing[:3])}"
                          f"{', ...' if len(missing) > 3 else ''}): its creation was cut short",
                          runs)
    if revision == head:
        return StoreCheck(runs=runs)
    if revision in known:
        return StoreCheck(f"is at MLflow schema {revision}, this MLflow needs {head}", runs,
                          outdated=True)
    return StoreCheck(f"is at MLflow schema {revision!r}, unknown to this MLflow (a newer "
                      f"MLflow wrote it?)", runs)


def ensure_store(db: Path) -> str:
    """Make ``db`` a store MLflow can open at once; return a line on what was repaired ("" if
    nothing was, or the store was simply created).

    Raises StoreUnusable for a broken store that holds runs, and OSError (a full disk, ...) or
    StoreUnusable if a new store cannot be built; either way ``db`` is then as it was."""
    db.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_builds(db)
    if not db.exists():
        for suffix in SIDECARS:  # a journal without its database belongs to nothing
            with contextlib.suppress(FileNotFoundError):
                os.unlink(f"{db}{suffix}")
        create_store(db)
        return ""
    found = check_store(db)
    if not found.problem:
        return ""
    if found.outdated:
        aside = migrate_store(db)
        return f"migrated the MLflow store {db} (it {found.problem}); the original is in {aside}"
    if found.runs == 0:
        aside = move_aside(db)
        create_store(db)
        return (f"replaced the MLflow store {db}: it {found.problem} and held no runs "
                f"(kept in {aside})")
    raise StoreUnusable(f"{db} {found.problem}")


def create_store(db: Path) -> None:
    """Build a new store at ``db`` (absent) aside, then rename it into place."""
    with _temporary(db) as tmp:
        _mlflow_creates(tmp)
        _install(tmp, db)


def migrate_store(db: Path) -> Path:
    """Migrate a copy of ``db`` to this MLflow's schema, move ``db`` aside and the copy into
    place; return the folder now holding the original."""
    with _temporary(db) as tmp:
        with contextlib.closing(sqlite3.connect(db, timeout=30)) as src, \
                contextlib.closing(sqlite3.connect(tmp)) as dst:
            src.backup(dst)  # a consistent copy, WAL included
        env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
        done = subprocess.run([sys.executable, "-m", "mlflow", "db", "upgrade",
                               f"sqlite:///{tmp}"], capture_output=True, text=True, env=env)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no message"])[-1]
            raise StoreUnusable(f"{db}: `mlflow db upgrade` failed on a copy ({last})")
        return _install(tmp, db, replace=True)


@contextlib.contextmanager
def _temporary(db: Path):
    """A fresh temporary path beside ``db``; it and its SQLite sidecars are removed after."""
    tmp = atomic.temp_path(db)
    try:
        yield tmp
    finally:
        for f in (tmp, *(Path(f"{tmp}{s}") for s in SIDECARS)):
            with contextlib.suppress(FileNotFoundError):
                f.unlink()


def _install(tmp: Path, db: Path, replace: bool = False) -> Path | None:
    """Check the store built at ``tmp``, leave WAL mode, fsync it and rename it to ``db``
    (moving an existing ``db`` aside first if ``replace``: return that folder)."""
    found = check_store(tmp)
    if found.problem:
        raise StoreUnusable(f"{db}: the store MLflow built {found.problem}")
    with contextlib.closing(sqlite3.connect(tmp)) as conn:
        conn.execute("PRAGMA journal_mode=DELETE")  # no -wal file to carry along
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    aside = move_aside(db, artifacts=False) if replace else None
    release_engines(db)
    os.replace(tmp, db)
    _fsync_dir(db.parent)
    return aside


def _mlflow_creates(tmp: Path) -> None:
    """MLflow's own client creates and migrates its tables in the empty file ``tmp``."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp}")
    client.search_experiments(max_results=1)  # the store exists and answers
    # close its connections: the file is renamed next (the engine of this URI is never reused)
    client._tracking_client.store.engine.dispose()


def move_aside(db: Path, artifacts: bool = True) -> Path:
    """Move ``db`` (with its SQLite sidecar files and, if ``artifacts``, the ``mlartifacts``
    folder beside it) into a new ``mlflow.aside-<k>/`` folder; return that folder."""
    release_engines(db)
    k = 0
    while (aside := db.parent / f"{ASIDE}{k}").exists():
        k += 1
    aside.mkdir()
    for suffix in ("", *SIDECARS):
        with contextlib.suppress(FileNotFoundError):
            os.replace(f"{db}{suffix}", aside / f"{db.name}{suffix}")
    if artifacts and (db.parent / "mlartifacts").exists():
        os.replace(db.parent / "mlartifacts", aside / "mlartifacts")
    _fsync_dir(db.parent)
    return aside


_ENGINE_MAPS = ("mlflow.store.tracking.sqlalchemy_store", "mlflow.store.model_registry."
                "sqlalchemy_store", "mlflow.store.jobs.sqlalchemy_store")


def release_engines(db: Path) -> None:
    """Close this process's pooled MLflow connections to ``db``, which is about to be moved or
    replaced: MLflow keeps one engine per URI for the life of the process, and its open
    connections would go on using the old file. The engines stay usable (they reconnect)."""
    target = os.path.abspath(db)
    for name in _ENGINE_MAPS:
        module = sys.modules.get(name)
        engines = getattr(getattr(module, "SqlAlchemyStore", None), "_engine_map", {})
        for engine in list(engines.values()):
            if engine.url.database and os.path.abspath(engine.url.database) == target:
                engine.dispose()


def remove_stale_builds(db: Path) -> int:
    """Delete temporary stores (and their journals) beside ``db`` whose builder is dead."""
    pattern = re.compile(rf"^\.{re.escape(db.name)}\.tmp-(\d+)-[0-9a-f]+(-wal|-shm|-journal)?$")
    removed = 0
    for entry in db.parent.glob(f".{db.name}.tmp-*"):
        m = pattern.match(entry.name)
        if m and not atomic.pid_alive(int(m.group(1))):
            with contextlib.suppress(FileNotFoundError):
                entry.unlink()
                removed += 1
    return removed


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
