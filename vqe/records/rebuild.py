"""``python -m vqe.records.rebuild RESULTS_DIR``: the MLflow store made again from the records.

The Parquet point files hold everything the MLflow runs show (vqe.records.tracking logs each
child run from its point's file), so a lost or broken store costs nothing but this command:

1. with the default SQLite store (or ``--mlflow-uri sqlite:///...``): a store that cannot be
   used (vqe.records.mlflow_store.check_store), or any store with ``--fresh``, is moved with its
   ``mlartifacts/`` folder into ``mlflow.aside-<k>/`` beside it (kept, never deleted), and a new
   store is built aside and renamed into place;
2. every readable point file under ``RESULTS_DIR/runs`` is logged as a sweep would log it: one
   parent run per experiment and budget (its sweep key is that of a sweep of all those points),
   one child per point with its metrics, tags and artifacts. Points the store already holds,
   with the same trial counts, are left as they are, so running it twice logs nothing the second
   time. Unreadable point files are listed and skipped (a sweep recomputes them).

Run it when no sweep is writing to RESULTS_DIR. Exit status 0 when every point is logged, 3 when
MLflow could not be used (the message says why), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from vqe.config import RunConfig
from vqe.records.locks import locked
from vqe.records.mlflow_store import check_store, move_aside
from vqe.records.parquet import CorruptRecord, read_point, trial_statuses
from vqe.records.paths import RecordPaths
from vqe.records.schema import META_CONFIG, META_SWEPT, STATUS_FAILED

EXIT_ENVIRONMENT = 3  # as vqe.app: MLflow (the machine) is not usable


@dataclass
class RecordedPoint:
    """A sweep point as its Parquet file describes it: what the Tracker reads of a Point.
    ``cfg`` carries only ``experiment``, ``trials`` and ``budget.name``; the full configuration
    is ``params`` (the hashed keys, from the file's metadata)."""

    experiment: str
    run_key: str
    params: dict
    swept: tuple[str, ...]
    cfg: RunConfig
    failed: list[int] = field(default_factory=list)  # trials recorded as failed
    config_json: str = "{}"  # the file's ``vqe.config`` (the run's config.yaml artifact)


@dataclass
class Rebuilt:
    """What :func:`rebuild_tracking` did."""

    uri: str = ""
    points: int = 0  # readable point files
    logged: int = 0  # child runs logged now (the others were in the store already)
    moved_to: str = ""  # folder the old store was moved into ("" if it was kept)
    reason: str = ""  # why it was moved
    skipped: list[str] = field(default_factory=list)  # unreadable point files
    errors: list[str] = field(default_factory=list)  # MLflow errors (exit status 3)


def recorded_points(paths: RecordPaths) -> tuple[list[RecordedPoint], list[str]]:
    """Every readable point file under ``paths.root/runs``, and a line per unreadable one."""
    points, skipped = [], []
    for experiment, file in paths.point_files():
        try:
            table = read_point(file, file.stem)
        except (CorruptRecord, OSError) as err:
            skipped.append(f"{file}: {err}")
            continue
        meta = table.schema.metadata or {}
        params = json.loads(meta.get(META_CONFIG, b"{}"))
        statuses = trial_statuses(table)
        cfg = RunConfig(experiment=experiment, trials=max(statuses) + 1)
        cfg.budget.name = str(params.get("budget.name", cfg.budget.name))
        points.append(RecordedPoint(
            experiment, file.stem, params, tuple(json.loads(meta.get(META_SWEPT, b"[]"))), cfg,
            [t for t, s in statuses.items() if s == STATUS_FAILED],
            meta.get(META_CONFIG, b"{}").decode()))
    return points, skipped


def _set_aside(paths: RecordPaths, uri: str, fresh: bool, done: Rebuilt) -> None:
    """Move an unusable (or, if ``fresh``, any) SQLite store aside, under its lock."""
    db = Path(uri[len("sqlite:///"):])
    lock = paths.mlflow_lock if db == paths.mlflow_db else db.with_name(f".{db.name}.lock")
    with locked(lock):
        if not db.exists():
            return
        found = check_store(db)
        if fresh or (found.problem and not found.outdated):  # outdated: migrated on opening
            done.reason = found.problem or "--fresh"
            done.moved_to = str(move_aside(db))


def rebuild_tracking(results_dir: str | os.PathLike, *, mlflow_uri: str = "",
                     fresh: bool = False) -> Rebuilt:
    """Make the MLflow store of ``results_dir`` hold every recorded point (module docstring).
    ``fresh``: start from an empty store even if the current one is usable (e.g. after run
    keys were rewritten). Never raises for MLflow problems: see ``Rebuilt.errors``."""
    from vqe.records.tracking import Tracker
    from vqe.sweep.driver import Failure, SweepSummary

    paths = RecordPaths.of(results_dir)
    uri = mlflow_uri or paths.default_tracking_uri()
    done = Rebuilt(uri=uri)
    if uri.startswith("sqlite:///"):
        _set_aside(paths, uri, fresh, done)
    elif fresh:
        done.errors.append(f"--fresh: {uri} is a tracking server; its store is not ours to move")
        return done
    points, done.skipped = recorded_points(paths)
    done.points = len(points)
    for budget in sorted({p.cfg.budget.name for p in points}):
        group = [p for p in points if p.cfg.budget.name == budget]
        start = time.monotonic()
        tracker = Tracker(paths, uri, group)
        for p in group:
            tracker.point_done(p, None)
        summary = SweepSummary(points=len(group), failures=[
            Failure(p.experiment, p.run_key, t, "recorded as failed") for p in group
            for t in p.failed])
        summary.wall_seconds = time.monotonic() - start
        tracker.close(summary)
        done.logged += tracker.logged
        done.errors += summary.tracking_errors
    return done


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m vqe.records.rebuild",
        description="Make the MLflow store of RESULTS_DIR again from its Parquet records.")
    parser.add_argument("results_dir", help="the results_dir of the sweeps (holds runs/)")
    parser.add_argument("--mlflow-uri", default="",
                        help="the store to fill (default: sqlite:///RESULTS_DIR/mlflow.db)")
    parser.add_argument("--fresh", action="store_true",
                        help="move even a usable SQLite store aside and start from an empty one")
    args = parser.parse_args(argv)
    if not Path(args.results_dir, "runs").is_dir():
        parser.error(f"{args.results_dir}: no runs/ folder (not a results_dir)")
    done = rebuild_tracking(args.results_dir, mlflow_uri=args.mlflow_uri, fresh=args.fresh)
    if done.moved_to:
        print(f"rebuild: the old store ({done.reason}) is now in {done.moved_to}")
    for line in done.skipped:
        print(f"rebuild: skipped unreadable {line}")
    for line in done.errors:
        print(f"rebuild: error: {line}", file=sys.stderr)
    if done.errors:
        return EXIT_ENVIRONMENT
    print(f"rebuild: {done.points} recorded points in {done.uri}: {done.logged} logged now, "
          f"{done.points - done.logged} were there already")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
