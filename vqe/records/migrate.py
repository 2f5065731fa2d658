"""Re-key a results dir written by an older key rule: ``python -m vqe.records.migrate DIR``.

Records keyed by rule 1 (every leaf of the configuration, defaults included: :func:`legacy_key`)
are not found by a sweep of rule 2 (vqe.records.keys), which would run them again. This command
rewrites them as the driver writes them now, in place:

- every point file of ``runs/experiment=<id>/`` without ``vqe.key_version`` 2 metadata, also a
  file holding many points (the old shipped layout ``records.parquet``), is read; each point's
  configuration is rebuilt from its parameter columns (a key the file lacks, added to the schema
  later, takes its default) and checked against the point's old key, which must come out again;
- each point is keyed by rule 2 with the trial function and budget rows of its experiment file
  (conf/experiment/<id>.yaml: ``hydra.launcher.trial_fn``, ``budgets``; the label rule of
  vqe.budgets), and written to ``<new key>.parquet`` (atomically) with the columns and metadata
  of today's driver; its snapshots move to ``snapshots/experiment=<id>/<new key>/``;
- old keys that map to one new key (they differed only in keys the trial does not read) are
  merged: a trial recorded under both must agree in status, seed, rewards, wall hits and states
  (store_bytes and seconds may differ between code versions), and is kept once; a disagreement
  stops the migration before anything is written. An existing rule-2 file of the new key is
  merged the same way (its trials win);
- the old files are deleted only after every new file is written, so a migration stopped at any
  point is finished by running it again (it is idempotent: a migrated dir has nothing to do).

A trial whose snapshot is not on disk is marked ``snapshot=kept`` (lost: the next sweep reruns
it), or ``none`` with ``--snapshots-not-kept`` (records shipped without their snapshots, like
results/thesis: they count as recorded). Run it while no sweep writes to the directory. The
MLflow store, which names the old keys, is then rebuilt from the records (the old one is moved
aside; ``--no-tracking`` leaves it alone).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from vqe.budgets import relabel
from vqe.config import ConfigError, RunConfig
from vqe.records.keys import (
    KEY_VERSION,
    canonical_json,
    config_from_params,
    leaf_params,
    param_types,
)
from vqe.records.parquet import CorruptRecord, merge, read_point, split_trials, write_point
from vqe.records.paths import RecordPaths
from vqe.records.schema import (
    DONE_STATUSES,
    META_KEY_VERSION,
    META_RUN_KEY,
    META_SWEPT,
    SNAPSHOT_KEPT,
    SNAPSHOT_NONE,
    STATUS_OK,
    param_column,
    trial_table,
)
from vqe.records.snapshots import is_readable
from vqe.result import EPISODE_COLUMNS

LEGACY_VERSION = 1
# What two records of one trial must agree in to be the same result (store_bytes and seconds
# changed between code versions without changing the learning).
SAME_TRIAL = ("status", "seed", "episode", "rewards", "wall_hits", "n_states")


class MigrationError(Exception):
    """The directory cannot be migrated as it is; ``str(err)`` says which file and why."""


def legacy_key(cfg: RunConfig) -> str:
    """The run_key of rule 1: SHA-256 of the canonical JSON of every leaf (but the execution
    keys and trials), defaults included, first 16 hex digits."""
    return _legacy_key_of(leaf_params(cfg))


def _legacy_key_of(params: dict) -> str:
    return hashlib.sha256(canonical_json(params).encode("utf-8")).hexdigest()[:16]


def key_version(path: str | os.PathLike) -> int:
    """The key rule of a point file (its ``vqe.key_version`` metadata; none: rule 1)."""
    meta = pq.read_schema(path).metadata or {}
    return int(meta.get(META_KEY_VERSION, str(LEGACY_VERSION).encode()))


def legacy_files(runs_dir: str | os.PathLike, skip=()) -> list[Path]:
    """Point files in ``runs_dir`` made by an older key rule (names in ``skip`` are not read:
    the current points' own files)."""
    folder = Path(runs_dir)
    if not folder.is_dir():
        return []
    out = []
    for f in sorted(folder.glob("*.parquet")):
        if f.stem in skip or f.name.startswith("."):
            continue
        try:
            if key_version(f) < KEY_VERSION:
                out.append(f)
        except (OSError, ValueError, pa.ArrowException):
            continue  # unreadable: not ours to judge here (the driver quarantines its own)
    return out


@dataclass
class Experiment:
    """What the experiment file says about its points (conf/experiment/<id>.yaml)."""

    trial_fn: str | None = None
    budgets: dict = field(default_factory=dict)
    swept: tuple[str, ...] = ()

    @classmethod
    def of(cls, experiment: str) -> Experiment:
        from omegaconf import OmegaConf

        from vqe.app import CONF_DIR
        from vqe.sweep.points import override_key

        main = OmegaConf.to_container(OmegaConf.load(Path(CONF_DIR, "config.yaml")))
        file = Path(CONF_DIR, "experiment", f"{experiment}.yaml")
        if not file.is_file():
            return cls(budgets=dict(main.get("budgets", {})))
        exp = OmegaConf.to_container(OmegaConf.load(file))
        hydra = exp.get("hydra", {})
        params = (hydra.get("sweeper") or {}).get("params") or {}
        return cls(trial_fn=(hydra.get("launcher") or {}).get("trial_fn"),
                   budgets=dict(exp.get("budgets", main.get("budgets", {}))),
                   swept=tuple(override_key(f"{k}=") for k in params))


@dataclass
class Target:
    """One point under the new rule: its configuration and trials, gathered from old files."""

    experiment: str
    point: object  # vqe.sweep.points.Point
    trials: dict[int, tuple[pa.Table, str]] = field(default_factory=dict)  # rows, old key
    swept: set[str] = field(default_factory=set)
    existing: pa.Table | None = None  # the rule-2 file of the key, if one is there
    dropped: list[tuple[str, int]] = field(default_factory=list)  # (old key, trial) kept once


@dataclass
class Report:
    files: int = 0
    old_points: int = 0
    new_points: int = 0
    trials: int = 0  # trials read from the old files
    duplicates: int = 0  # trials recorded twice (the same result) or superseded: kept once
    snapshots_moved: int = 0

    def lines(self) -> list[str]:
        return [f"migrate: {self.files} files, {self.old_points} points of rule "
                f"{LEGACY_VERSION} -> {self.new_points} points of rule {KEY_VERSION}; "
                f"{self.trials} trials ({self.duplicates} recorded twice, kept once); "
                f"{self.snapshots_moved} snapshots moved"]


def _slices(values: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of equal consecutive values."""
    if len(values) == 0:
        return []
    cut = np.flatnonzero(values[1:] != values[:-1]) + 1
    edges = [0, *cut.tolist(), len(values)]
    return list(zip(edges[:-1], edges[1:], strict=True))


def _old_points(path: Path, experiment: str):
    """(old key, leaf parameters, {trial: rows}, swept keys) of each point in a rule-1 file."""
    try:
        table = pq.read_table(path, page_checksum_verification=True)
    except (pa.ArrowException, OSError) as err:
        raise MigrationError(f"{path}: unreadable ({err}); move it aside and migrate") from err
    meta = table.schema.metadata or {}
    columns = {param_column(k): k for k in param_types() if k != "experiment"}
    unknown = [c for c in table.column_names if "." in c and not c.startswith("extra.")
               and c not in columns]
    if unknown:
        raise MigrationError(f"{path}: column {unknown[0]} is not a configuration key of this "
                             f"version; migrate with the version that wrote it")
    table = table.sort_by([("run_key", "ascending"), ("trial", "ascending"),
                           ("episode", "ascending")])
    keys = table["run_key"].to_numpy(zero_copy_only=False)
    trials = table["trial"].to_numpy()
    present = [c for c in columns if c in table.column_names]
    for start, stop in _slices(keys):
        key = str(keys[start])
        params = {"experiment": experiment}
        params.update({columns[c]: table[c][start].as_py() for c in present})
        if _legacy_key_of(params) != key:
            raise MigrationError(f"{path}: the parameter columns of run_key {key} do not hash "
                                 f"to it by rule {LEGACY_VERSION}; not a vqe record")
        by_trial = {int(trials[start + a]): table.slice(start + a, b - a)
                    for a, b in _slices(trials[start:stop])}
        swept = []
        if meta.get(META_RUN_KEY, b"").decode() == key and META_SWEPT in meta:
            swept = json.loads(meta[META_SWEPT])
        yield key, params, by_trial, swept


def _same(a: pa.Table, b: pa.Table) -> bool:
    """Two records of one trial agree in every column of SAME_TRIAL."""
    def cols(t):
        t = t.sort_by("episode") if t.num_rows > 1 else t
        return [t[c].to_pylist() for c in SAME_TRIAL]

    return cols(a) == cols(b)


def _kept(a: pa.Table, b: pa.Table) -> int | None:
    """Which of two records of one trial to keep: 0 (a) or 1 (b); a done trial supersedes a
    failed one; two done ones must be the same result (None: they are not)."""
    done = [t["status"][0].as_py() in DONE_STATUSES for t in (a, b)]
    if done[0] and done[1]:
        return 0 if _same(a, b) else None
    return 1 if done[1] and not done[0] else 0


def _converted(rows: pa.Table, target: Target, snapshot: str) -> pa.Table:
    """One old trial's rows (sorted by episode) as the driver writes them now (columns,
    types, key)."""
    p = target.point
    status = rows["status"][0].as_py()
    episodes = extra = None
    if status == STATUS_OK:
        episodes = {c: np.asarray(rows[c].to_numpy(zero_copy_only=False)).astype(t)
                    for c, t in EPISODE_COLUMNS.items()}
        extra = {c[len("extra."):]: rows[c].to_numpy(zero_copy_only=False)
                 for c in rows.column_names
                 if c.startswith("extra.") and rows[c].null_count < rows.num_rows}
    return trial_table(experiment=target.experiment, run_key=p.run_key, params=p.params,
                       trial=rows["trial"][0].as_py(), seed=rows["seed"][0].as_py(),
                       status=status, message=rows["message"][0].as_py() or "",
                       episodes=episodes, extra=extra, snapshot=snapshot)


def gather(paths: RecordPaths, trial_fn: str | None = None) -> tuple[dict, list[Path], Report]:
    """Read every rule-1 file under ``paths``: the new points, the files to remove, counts.
    Raises MigrationError (before anything is written) for a conflict."""
    from vqe.sweep.points import Point

    targets: dict[tuple[str, str], Target] = {}
    sources: list[Path] = []
    report = Report()
    for folder in sorted((paths.root / "runs").glob("experiment=*")):
        experiment = folder.name.split("=", 1)[1]
        files = legacy_files(folder)
        if not files:
            continue
        settings = Experiment.of(experiment)
        for f in files:
            sources.append(f)
            report.files += 1
            for old_key, params, by_trial, swept in _old_points(f, experiment):
                report.old_points += 1
                try:
                    cfg = config_from_params(params)
                    cfg.budgets = settings.budgets
                    point = Point(relabel(cfg), (), trial_fn or settings.trial_fn)
                except (ConfigError, ValueError, TypeError) as err:
                    raise MigrationError(f"{f}: run_key {old_key}: {err}") from err
                t = targets.get((experiment, point.run_key))
                if t is None:
                    t = targets[(experiment, point.run_key)] = Target(experiment, point)
                    t.existing = _existing(paths, experiment, point.run_key)
                t.swept |= set(swept or settings.swept) & set(point.params)
                for trial, trows in by_trial.items():
                    report.trials += 1
                    seen = t.trials.get(trial)
                    if seen is not None:
                        keep = _kept(seen[0], trows)
                        if keep is None:
                            raise MigrationError(
                                f"{experiment}: run_keys {seen[1]} and {old_key} become "
                                f"{point.run_key} (they differ only in keys the trial does "
                                f"not read) but their trial {trial} differs; keep one of them")
                        report.duplicates += 1
                        if keep == 0:
                            t.dropped.append((old_key, trial))
                            continue
                        t.dropped.append((seen[1], trial))
                    t.trials[trial] = (trows, old_key)
    for t in targets.values():
        _against_existing(paths, t, report)
    return targets, sources, report


def _against_existing(paths: RecordPaths, t: Target, report: Report) -> None:
    """Drop the old trials that the key's rule-2 file already holds as the same result."""
    for trial, rows in split_trials(t.existing).items():
        if trial not in t.trials:
            continue
        old_rows, old_key = t.trials[trial]
        keep = _kept(rows, old_rows)
        if keep is None:
            raise MigrationError(f"{paths.point(t.experiment, t.point.run_key)}: trial {trial} "
                                 f"differs from run_key {old_key}'s; keep one of them")
        if keep == 0:
            report.duplicates += 1
            t.dropped.append((old_key, trial))
            del t.trials[trial]


def _existing(paths: RecordPaths, experiment: str, run_key: str) -> pa.Table | None:
    try:
        return read_point(paths.point(experiment, run_key), run_key)
    except FileNotFoundError:
        return None
    except CorruptRecord as err:
        raise MigrationError(f"{err}: move it aside and migrate again") from err


def _write(paths: RecordPaths, t: Target, snapshots_kept: bool, report: Report) -> None:
    p, exp = t.point, t.experiment
    new = {}
    for trial, (rows, old_key) in sorted(t.trials.items()):
        dst = paths.snapshot(exp, p.run_key, trial)
        # its snapshot, or that of the same trial recorded under another old key
        for key in [old_key, *(k for k, tr in t.dropped if tr == trial)]:
            src = paths.snapshot(exp, key, trial)
            if src.is_file() and not dst.exists():
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dst)
                report.snapshots_moved += 1
        kept = is_readable(dst) or snapshots_kept
        new[trial] = _converted(rows, t, SNAPSHOT_KEPT if kept else SNAPSHOT_NONE)
    write_point(paths.point(exp, p.run_key), merge(t.existing, new), run_key=p.run_key,
                config_json=p.config_json, swept=sorted(t.swept), key_json=p.key_json)


def migrate(results_dir: str | os.PathLike, *, snapshots_kept: bool = True,
            trial_fn: str | None = None) -> Report:
    """Re-key every rule-1 record under ``results_dir`` (see the module docstring)."""
    paths = RecordPaths.of(results_dir)
    targets, sources, report = gather(paths, trial_fn)
    for t in targets.values():  # every conflict was found before this first write
        _write(paths, t, snapshots_kept, report)
    report.new_points = len(targets)
    for f in sources:  # only now: a migration stopped before this line is run again
        f.unlink()
    old_dirs = set()
    for t in targets.values():
        old_dirs |= {(t.experiment, k) for _, k in t.trials.values()}
        for old_key, trial in t.dropped:  # the snapshot of a trial recorded twice, kept once
            paths.snapshot(t.experiment, old_key, trial).unlink(missing_ok=True)
            old_dirs.add((t.experiment, old_key))
    for old in old_dirs:
        folder = paths.snapshots(*old)
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vqe.records.migrate",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("results_dir")
    ap.add_argument("--snapshots-not-kept", action="store_true",
                    help="records shipped without snapshots: their trials count as recorded")
    ap.add_argument("--trial-fn", default=None,
                    help="module:function that made every record (default: each experiment "
                         "file's hydra.launcher.trial_fn, else vqe.trial:run_trial)")
    ap.add_argument("--no-tracking", action="store_true",
                    help="leave the MLflow store alone (default: rebuild it from the records, "
                         "python -m vqe.records.rebuild --fresh)")
    args = ap.parse_args(argv)
    try:
        report = migrate(args.results_dir, snapshots_kept=not args.snapshots_not_kept,
                         trial_fn=args.trial_fn)
    except MigrationError as err:
        print(f"migrate: error: {err}", file=sys.stderr)
        return 2
    for line in report.lines():
        print(line)
    store = RecordPaths.of(args.results_dir).mlflow_db
    if report.files and not args.no_tracking and store.exists():
        from vqe.records.rebuild import rebuild_tracking

        done = rebuild_tracking(args.results_dir, fresh=True)  # the old keys' runs go aside
        for line in done.errors:
            print(f"migrate: MLflow: {line} (the records are migrated; run python -m "
                  f"vqe.records.rebuild {args.results_dir} --fresh to try again)", file=sys.stderr)
        if not done.errors:
            print(f"migrate: MLflow store rebuilt from the records ({done.points} points; the "
                  f"old store is in {done.moved_to})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
