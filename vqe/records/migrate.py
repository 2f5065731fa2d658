"""Upgrade a results dir written by an older version: ``python -m vqe.records.migrate DIR``.

Every point file under ``runs/experiment=<id>/`` (the layout of schema versions 1 and 2) is
rewritten as today's driver writes it, in place: to ``runs/<id>/<run_key>.parquet`` with the
columns of schema version :data:`vqe.records.schema.SCHEMA_VERSION` (every column of the
declared schema, identifier names, nulls where absent). By the key rule that made it:

- **rule 2** (``vqe.key_version`` 2 metadata): the point keeps its key. Its configuration is
  rebuilt from its ``vqe.config`` metadata and must give that key again by today's rule (else
  nothing is written: a key of another rule would never be found by a sweep); its rows, their
  ``snapshot`` markers and its metadata are kept, its columns renamed (``store.n`` ->
  ``store_n``, ``extra.merged`` -> ``extra_merged``; vqe.records.schema.column_name) and
  completed with nulls (the keys the trial does not read, the extras it does not return, the
  provenance columns ``finished_at, git_commit, git_dirty``, which older records lack);
- **rule 1** (no such metadata; also a file holding many points, the old shipped layout
  ``records.parquet``): each point's configuration is rebuilt from its parameter columns (a
  key the file lacks, added to the schema later, takes its default) and checked against the
  point's old key, which must come out again. It is keyed by rule 2 with the trial function
  and budget rows of its experiment file (conf/experiment/<id>.yaml: ``hydra.launcher.trial_fn``,
  ``budgets``; the label rule of vqe.budgets); its snapshots move to
  ``snapshots/experiment=<id>/<new key>/``. Old keys that map to one new key (they differed
  only in keys the trial does not read) are merged: a trial recorded under both must agree in
  status, seed, rewards, wall hits and states (store_bytes and seconds may differ between code
  versions), and is kept once; a disagreement stops the migration before anything is written.

An extra recorded as floats (the shipped records) takes its declared type when every value
fits it, else nothing is written. A file of the new layout with the same key is merged (its
trials win). Each file is written atomically; the old files are deleted only after every new
file is written, and the old folders (with their ``.locks/``, ``.corrupt/`` moved to
``.corrupt/<id>/``) after that, so a migration stopped at any point is finished by running it
again (it is idempotent: a migrated dir has nothing to do).

A rule-1 trial whose snapshot is not on disk is marked ``snapshot=kept`` (lost: the next sweep
reruns it), or ``none`` with ``--snapshots-not-kept`` (records shipped without their snapshots,
like results/thesis: they count as recorded). With that flag, a trial of today's layout marked
``kept`` whose snapshot file is not on disk is marked ``none`` too
(:func:`unmark_missing_snapshots`): how a run's records are shipped without its snapshots.
Run it while no sweep writes to the directory. The MLflow store, which names the old files, is
then rebuilt from the records (the old one is moved aside; ``--no-tracking`` leaves it alone).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
from collections.abc import Iterable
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
from vqe.records.parquet import (
    CorruptRecord,
    completed,
    merge,
    read_point,
    split_trials,
    write_point,
)
from vqe.records.paths import LEGACY_PREFIX, RecordPaths
from vqe.records.schema import (
    DONE_STATUSES,
    META_CONFIG,
    META_KEY,
    META_KEY_VERSION,
    META_RUN_KEY,
    META_SWEPT,
    RENAMED,
    SCHEMA_VERSION,
    SNAPSHOT_KEPT,
    SNAPSHOT_NONE,
    STATUS_OK,
    declared,
    trial_table,
)
from vqe.records.snapshots import is_readable
from vqe.result import EPISODE_COLUMNS

LEGACY_VERSION = 1
OLD_EXTRA = "extra."  # the extras' column prefix of schema versions 1 and 2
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


def legacy_files(paths: RecordPaths, experiments: Iterable[str] | None = None) -> list[Path]:
    """The point files of the old layout (``runs/experiment=<id>/*.parquet``: schema versions
    1 and 2), of ``experiments`` only if given."""
    wanted = None if experiments is None else {f"{LEGACY_PREFIX}{e}" for e in experiments}
    return [f for d in paths.legacy_runs() if wanted is None or d.name in wanted
            for f in sorted(d.glob("*.parquet")) if not f.name.startswith(".")]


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
    """One point of today's rule: its configuration and trials, gathered from old files."""

    experiment: str
    point: object  # vqe.sweep.points.Point
    trials: dict[int, tuple[pa.Table, str]] = field(default_factory=dict)  # rows, old key
    swept: set[str] = field(default_factory=set)
    existing: pa.Table | None = None  # the new layout's file of the key, if one is there
    dropped: list[tuple[str, int]] = field(default_factory=list)  # (old key, trial) kept once
    meta: dict[bytes, bytes] | None = None  # a rule-2 file's own metadata (kept as it was)


@dataclass
class Report:
    files: int = 0
    old_points: int = 0  # points of rule 1 read
    rekeyed: int = 0  # points of rule 2 they became
    upgraded: int = 0  # points of rule 2 moved to today's schema with their key
    trials: int = 0  # trials read from the old files
    duplicates: int = 0  # trials recorded twice (the same result) or superseded: kept once
    snapshots_moved: int = 0
    left: list[str] = field(default_factory=list)  # old folders that still hold other files

    @property
    def new_points(self) -> int:
        return self.rekeyed + self.upgraded

    def lines(self) -> list[str]:
        out = [f"migrate: {self.files} files; {self.old_points} points of rule {LEGACY_VERSION} "
               f"-> {self.rekeyed} points of rule {KEY_VERSION}; {self.upgraded} points of rule "
               f"{KEY_VERSION} kept their keys; {self.trials} trials ({self.duplicates} recorded "
               f"twice, kept once); {self.snapshots_moved} snapshots moved; every point now in "
               f"runs/<experiment>/ with the columns of schema {SCHEMA_VERSION}"]
        out += [f"migrate: left {d}: it holds files that are not records" for d in self.left]
        return out


def _slices(values: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of equal consecutive values."""
    if len(values) == 0:
        return []
    cut = np.flatnonzero(values[1:] != values[:-1]) + 1
    edges = [0, *cut.tolist(), len(values)]
    return list(zip(edges[:-1], edges[1:], strict=True))


def _read(path: Path) -> pa.Table:
    try:
        return pq.read_table(path, page_checksum_verification=True)
    except (pa.ArrowException, OSError) as err:
        raise MigrationError(f"{path}: unreadable ({err}); move it aside and migrate") from err


def _old_points(path: Path, table: pa.Table, experiment: str):
    """(old key, leaf parameters, {trial: rows}, swept keys) of each point in a rule-1 file."""
    meta = table.schema.metadata or {}
    columns = {_old_column(k): k for k in param_types() if k != "experiment"}
    unknown = [c for c in table.column_names if "." in c and not c.startswith(OLD_EXTRA)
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


def _old_column(dotted: str) -> str:
    """A configuration key's column in schema versions 1 and 2 (the dotted key; two renamed)."""
    return RENAMED.get(dotted, dotted)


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


def _converted(rows: pa.Table, target: Target, snapshot: str, where: str) -> pa.Table:
    """One old trial's rows (sorted by episode) as the driver writes them now (columns, types,
    key); a rule-2 trial keeps its own ``snapshot`` marker."""
    p = target.point
    rows = rows.sort_by("episode") if rows.num_rows > 1 else rows
    status = rows["status"][0].as_py()
    if "snapshot" in rows.column_names:
        snapshot = rows["snapshot"][0].as_py()
    episodes = extra = None
    if status == STATUS_OK:
        episodes = {c: np.asarray(rows[c].to_numpy(zero_copy_only=False)).astype(t)
                    for c, t in EPISODE_COLUMNS.items()}
        extra = {c[len(OLD_EXTRA):]: rows[c].to_numpy(zero_copy_only=False)
                 for c in rows.column_names
                 if c.startswith(OLD_EXTRA) and rows[c].null_count < rows.num_rows}
    try:
        return trial_table(experiment=target.experiment, run_key=p.run_key, params=p.params,
                           trial=rows["trial"][0].as_py(), seed=rows["seed"][0].as_py(),
                           status=status, message=rows["message"][0].as_py() or "",
                           episodes=episodes, extra=extra, snapshot=snapshot)
    except ValueError as err:
        raise MigrationError(f"{where}: trial {rows['trial'][0].as_py()}: {err}") from err


def _point(paths: RecordPaths, targets: dict, experiment: str, cfg: RunConfig,
           trial_fn: str | None, where: str) -> Target:
    """The target of ``cfg``'s point under today's rule (made on first use)."""
    from vqe.sweep.points import Point

    try:
        point = Point(cfg, (), trial_fn)
    except (ConfigError, ValueError, TypeError) as err:
        raise MigrationError(f"{where}: {err}") from err
    t = targets.get((experiment, point.run_key))
    if t is None:
        t = targets[(experiment, point.run_key)] = Target(experiment, point)
        t.existing = _existing(paths, experiment, point.run_key)
    return t


def _add_trial(t: Target, trial: int, rows: pa.Table, old_key: str, report: Report) -> None:
    """Gather one old trial into ``t``, once (see the module docstring)."""
    report.trials += 1
    seen = t.trials.get(trial)
    if seen is not None:
        keep = _kept(seen[0], rows)
        if keep is None:
            raise MigrationError(
                f"{t.experiment}: run_keys {seen[1]} and {old_key} become {t.point.run_key} "
                f"(they differ only in keys the trial does not read) but their trial {trial} "
                f"differs; keep one of them")
        report.duplicates += 1
        if keep == 0:
            t.dropped.append((old_key, trial))
            return
        t.dropped.append((seen[1], trial))
    t.trials[trial] = (rows, old_key)


def _gather_rule1(paths, targets, f, table, experiment, settings, trial_fn, report) -> None:
    for old_key, params, by_trial, swept in _old_points(f, table, experiment):
        report.old_points += 1
        try:
            cfg = config_from_params(params)
        except (ConfigError, ValueError, TypeError) as err:
            raise MigrationError(f"{f}: run_key {old_key}: {err}") from err
        cfg.budgets = settings.budgets
        t = _point(paths, targets, experiment, relabel(cfg), trial_fn or settings.trial_fn,
                   f"{f}: run_key {old_key}")
        t.swept |= set(swept or settings.swept) & set(t.point.params)
        for trial, trows in by_trial.items():
            _add_trial(t, trial, trows, old_key, report)


def _gather_rule2(paths, targets, f, table, experiment, settings, trial_fn, report) -> None:
    meta = table.schema.metadata or {}
    key = meta.get(META_RUN_KEY, b"").decode()
    try:
        cfg = config_from_params(json.loads(meta[META_CONFIG]))
    except (KeyError, ConfigError, ValueError, TypeError) as err:
        raise MigrationError(f"{f}: no usable vqe.config metadata ({err})") from err
    t = _point(paths, targets, experiment, cfg, trial_fn or settings.trial_fn, str(f))
    if t.point.run_key != key:
        raise MigrationError(f"{f}: its vqe.config gives run_key {t.point.run_key} by today's "
                             f"rule, not {key}; migrate with the version that wrote it")
    if t.meta is not None:
        raise MigrationError(f"{f}: a second file of run_key {key}; keep one of them")
    t.meta = meta
    report.upgraded += 1
    for trial, trows in split_trials(table).items():
        _add_trial(t, trial, trows, key, report)


def gather(paths: RecordPaths, trial_fn: str | None = None) -> tuple[dict, list[Path], Report]:
    """Read every point file of the old layout under ``paths``: the new points, the files to
    remove, counts. Raises MigrationError (before anything is written) for a conflict."""
    targets: dict[tuple[str, str], Target] = {}
    sources = legacy_files(paths)
    report = Report(files=len(sources))
    settings_of: dict[str, Experiment] = {}
    for f in sources:
        experiment = f.parent.name[len(LEGACY_PREFIX):]
        if experiment not in settings_of:
            settings_of[experiment] = Experiment.of(experiment)
        settings = settings_of[experiment]
        table = _read(f)
        gather_file = _gather_rule1 if key_version(f) < KEY_VERSION else _gather_rule2
        gather_file(paths, targets, f, table, experiment, settings, trial_fn, report)
    report.rekeyed = sum(1 for t in targets.values() if t.meta is None)
    for t in targets.values():
        _against_existing(paths, t, report)
    return targets, sources, report


def _against_existing(paths: RecordPaths, t: Target, report: Report) -> None:
    """Drop the old trials that the key's new-layout file already holds as the same result."""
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


def _converted_trials(paths: RecordPaths, t: Target, snapshots_kept: bool, report: Report
                      ) -> dict[int, pa.Table]:
    """Every gathered trial of ``t`` in today's schema; rule-1 trials' snapshots moved to the
    new key."""
    p, exp = t.point, t.experiment
    new = {}
    for trial, (rows, old_key) in sorted(t.trials.items()):
        dst = paths.snapshot(exp, p.run_key, trial)
        # its snapshot, or that of the same trial recorded under another old key
        for key in [old_key, *(k for k, tr in t.dropped if tr == trial)]:
            src = paths.snapshot(exp, key, trial)
            if src != dst and src.is_file() and not dst.exists():
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dst)
                report.snapshots_moved += 1
        kept = is_readable(dst) or snapshots_kept
        new[trial] = _converted(rows, t, SNAPSHOT_KEPT if kept else SNAPSHOT_NONE,
                                f"{exp} {old_key}")
    return new


def _write(paths: RecordPaths, t: Target, new: dict[int, pa.Table]) -> None:
    p = t.point
    if t.meta is not None:  # a rule-2 file: its own provenance, as it was
        config_json, key_json = t.meta[META_CONFIG].decode(), t.meta[META_KEY].decode()
        swept = json.loads(t.meta.get(META_SWEPT, b"[]"))
    else:
        config_json, key_json, swept = p.config_json, p.key_json, sorted(t.swept)
    write_point(paths.point(t.experiment, p.run_key), merge(t.existing, new), run_key=p.run_key,
                config_json=config_json, swept=swept, key_json=key_json, temp_dir=paths.temp)


def _remove_old_folders(paths: RecordPaths, report: Report) -> None:
    """Each old-layout folder once its point files are gone: locks deleted, quarantined files
    moved to ``.corrupt/<id>/``, leftover temporary files deleted."""
    for folder in paths.legacy_runs():
        experiment = folder.name[len(LEGACY_PREFIX):]
        corrupt = folder / ".corrupt"
        if corrupt.is_dir():
            dest = paths.corrupt(experiment)
            dest.mkdir(parents=True, exist_ok=True)
            for f in sorted(corrupt.iterdir()):
                target = dest / f.name
                k = 0
                while target.exists():
                    target, k = dest / f"{f.stem}.old{k}{f.suffix}", k + 1
                os.replace(f, target)
        shutil.rmtree(folder / ".locks", ignore_errors=True)
        for f in list(folder.iterdir()):
            if f.is_file() and f.name.startswith(".") and ".tmp-" in f.name:
                f.unlink()
        for sub in (corrupt, folder):
            try:
                sub.rmdir()
            except FileNotFoundError:
                pass
            except OSError:
                report.left.append(str(sub))
                break


def migrate(results_dir: str | os.PathLike, *, snapshots_kept: bool = True,
            trial_fn: str | None = None) -> Report:
    """Upgrade every point file of an older schema under ``results_dir`` (see the module
    docstring)."""
    paths = RecordPaths.of(results_dir)
    targets, sources, report = gather(paths, trial_fn)
    converted = {k: _converted_trials(paths, t, snapshots_kept, report)  # conflicts found:
                 for k, t in targets.items()}  # every conversion error is raised before writing
    for k, t in targets.items():
        _write(paths, t, converted[k])
    for f in sources:  # only now: a migration stopped before this line is run again
        f.unlink()
    old_dirs = set()
    for t in targets.values():
        old_dirs |= {(t.experiment, k) for _, k in t.trials.values()}
        for old_key, trial in t.dropped:  # the snapshot of a trial recorded twice, kept once
            if old_key != t.point.run_key:
                paths.snapshot(t.experiment, old_key, trial).unlink(missing_ok=True)
            old_dirs.add((t.experiment, old_key))
    for old in old_dirs:
        folder = paths.snapshots(*old)
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
    _remove_old_folders(paths, report)
    return report


def complete_files(results_dir: str | os.PathLike, trial_fn: str | None = None) -> int:
    """Rewrite, atomically and in place, every point file of today's layout that lacks columns
    declared after it was written (vqe.records.parquet.completed: a new key the point's trial
    reads holds its value, a key it does not read and a new extra are null), so a folder of
    files written before and after a new column reads whole with any reader. Returns the number
    of files rewritten; a file that is complete, or not completable, is left alone (the sweep
    quarantines the latter)."""
    from vqe.sweep.points import Point

    paths = RecordPaths.of(results_dir)
    want = declared()
    done = 0
    for experiment, file, schema in _readable_points(paths, pq.read_schema):
        if schema.equals(want, check_metadata=False):
            continue
        meta = schema.metadata or {}
        try:
            cfg = config_from_params(json.loads(meta[META_CONFIG]))
            point = Point(cfg, trial_fn=trial_fn or Experiment.of(experiment).trial_fn)
        except (KeyError, ConfigError, ValueError, TypeError):
            continue
        table = completed(pq.read_table(file), point.params)
        if not table.schema.equals(want, check_metadata=False):
            continue
        _rewrite(paths, file, table, meta)
        done += 1
    return done


def _readable_points(paths: RecordPaths, read):
    """(experiment, file, ``read(file)``) for every point file of today's layout that can be
    read; an unreadable one is left alone (the sweep quarantines it)."""
    for experiment, file in paths.point_files():
        try:
            yield experiment, file, read(file)
        except (OSError, pa.ArrowException):
            continue


def _rewrite(paths: RecordPaths, file: Path, table: pa.Table, meta: dict) -> None:
    """Replace the point file ``file`` by ``table``, with the key metadata ``meta`` it had."""
    write_point(file, table, run_key=meta[META_RUN_KEY].decode(),
                config_json=meta[META_CONFIG].decode(), key_json=meta[META_KEY].decode(),
                swept=json.loads(meta.get(META_SWEPT, b"[]")), temp_dir=paths.temp)


def unmark_missing_snapshots(results_dir: str | os.PathLike) -> int:
    """Rewrite, atomically and in place, every point file of today's layout holding a trial
    marked ``snapshot=kept`` whose snapshot file is not on disk, with that trial marked
    ``none``: records shipped without their snapshots, whose trials then count as recorded
    instead of being rerun for the missing file. Everything else in the file, its metadata
    included, is kept; a trial whose snapshot is on disk keeps its mark; an unreadable file is
    left alone (the sweep quarantines it). Returns the number of files rewritten."""
    paths = RecordPaths.of(results_dir)
    done = 0
    for experiment, file, table in _readable_points(paths, pq.read_table):
        meta = table.schema.metadata or {}
        if not ({META_RUN_KEY, META_CONFIG, META_KEY} <= set(meta)
                and "snapshot" in table.schema.names):
            continue  # not a point file of today's driver
        run_key = meta[META_RUN_KEY].decode()
        trials, marks = table["trial"].to_pylist(), table["snapshot"].to_pylist()
        missing = {t: not paths.snapshot(experiment, run_key, t).is_file() for t in set(trials)}
        new = ["none" if m == "kept" and missing[t] else m
               for m, t in zip(marks, trials, strict=True)]
        if new == marks:
            continue
        i = table.schema.get_field_index("snapshot")
        _rewrite(paths, file, table.set_column(i, table.schema.field(i),
                                               pa.array(new, pa.string())), meta)
        done += 1
    return done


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
    filled = complete_files(args.results_dir, args.trial_fn)
    if filled:
        print(f"migrate: {filled} point files completed with the columns declared after them")
    if args.snapshots_not_kept:
        unmarked = unmark_missing_snapshots(args.results_dir)
        if unmarked:
            print(f"migrate: {unmarked} point files: trials without their snapshot on disk "
                  f"marked snapshot=none (they count as recorded)")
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
