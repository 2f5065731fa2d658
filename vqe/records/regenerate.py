"""Recompute the snapshot of one recorded trial: ``python -m vqe.records.regenerate DIR KEY``.

Records may be kept without their snapshots (results/thesis ships its per-episode records, not
the 1.8 GB of value stores: ``snapshot=none``). This reruns one trial (``--trial K``, default 0)
of the point ``KEY`` from the configuration in its file's ``vqe.config`` metadata, checks that
the rerun gives the recorded rewards, wall hits and states of every episode (store_bytes and
seconds may differ between code versions), writes the snapshot where the driver would
(``snapshots/experiment=<id>/<KEY>/trial-<K>.npz``) and marks it kept in the point file. A
rerun that disagrees with the record writes nothing and says so.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.compute as pc

from vqe.records.keys import config_from_params
from vqe.records.locks import locked
from vqe.records.parquet import CorruptRecord, read_point, split_trials, write_point
from vqe.records.paths import RecordPaths
from vqe.records.schema import META_CONFIG, META_KEY, META_SWEPT, SNAPSHOT_KEPT, STATUS_OK
from vqe.records.snapshots import write_snapshot

CHECKED = ("rewards", "wall_hits", "n_states")


class RegenerateError(Exception):
    """The snapshot cannot be regenerated; ``str(err)`` says why."""


def command(results_dir: str | Path, run_key: str, trial: int = 0) -> str:
    """The shell command that regenerates one trial's snapshot (for messages)."""
    return f"python -m vqe.records.regenerate {results_dir} {run_key} --trial {int(trial)}"


def find(paths: RecordPaths, run_key: str) -> tuple[str, Path]:
    """(experiment, point file) of ``run_key`` under ``paths``."""
    for experiment, f in paths.point_files():
        if f.stem == run_key:
            return experiment, f
    raise RegenerateError(f"no point file {run_key}.parquet under {paths.root}/runs")


def regenerate(results_dir: str | Path, run_key: str, trial: int = 0,
               trial_fn: str | None = None) -> Path:
    """Rerun ``trial`` of point ``run_key``, check it against the record, write its snapshot
    (and mark it kept); returns the snapshot's path."""
    from vqe.records.migrate import Experiment
    from vqe.sweep.points import Point
    from vqe.sweep.work import resolve

    paths = RecordPaths.of(results_dir)
    experiment, file = find(paths, run_key)
    with locked(paths.lock(experiment, run_key)):
        try:
            table = read_point(file, run_key)
        except CorruptRecord as err:
            raise RegenerateError(str(err)) from err
        rows = split_trials(table).get(trial)
        if rows is None or rows["status"][0].as_py() != STATUS_OK:
            raise RegenerateError(f"{file.name}: no ok trial {trial} recorded")
        meta = table.schema.metadata
        cfg = config_from_params(json.loads(meta[META_CONFIG]))
        trial_fn = trial_fn or Experiment.of(experiment).trial_fn
        if Point(cfg, (), trial_fn).run_key != run_key:
            raise RegenerateError(f"{file.name}: its vqe.config does not give run_key {run_key}")
        result = resolve(trial_fn or "vqe.trial:run_trial")(cfg, trial)
        rows = rows.sort_by("episode")
        for col in CHECKED:
            if not np.array_equal(rows[col].to_numpy(), result.episodes[col]):
                raise RegenerateError(f"{file.name}: the rerun of trial {trial} gives other "
                                      f"{col} than the record (the code changed what it "
                                      f"computes); no snapshot written")
        snap = paths.snapshot(experiment, run_key, trial)
        write_snapshot(snap, result.snapshot)
        kept = pc.if_else(pc.equal(table["trial"], trial), SNAPSHOT_KEPT, table["snapshot"])
        table = table.set_column(table.schema.get_field_index("snapshot"),
                                 table.schema.field("snapshot"), kept)
        write_point(file, table, run_key=run_key, config_json=meta[META_CONFIG].decode(),
                    swept=json.loads(meta[META_SWEPT]), key_json=meta[META_KEY].decode(),
                    temp_dir=paths.temp)
    return snap


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vqe.records.regenerate",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("results_dir")
    ap.add_argument("run_key")
    ap.add_argument("--trial", type=int, default=0, help="trial index (default 0)")
    ap.add_argument("--trial-fn", default=None, help="module:function (default: the "
                    "experiment file's hydra.launcher.trial_fn, else vqe.trial:run_trial)")
    args = ap.parse_args(argv)
    try:
        path = regenerate(args.results_dir, args.run_key, args.trial, args.trial_fn)
    except RegenerateError as err:
        print(f"regenerate: error: {err}", file=sys.stderr)
        return 2
    print(f"regenerate: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
