"""Migration of older records (vqe.records.migrate), snapshot markers, regeneration.

A results dir is written the way the rule-1 driver wrote it (every leaf a column and in the
key, one file per point, snapshots by old key, schema 1's layout ``runs/experiment=<id>/``),
with two old points that rule 2 makes one; the migration must keep every row under the new
keys, move the snapshots, and leave nothing for a resumed sweep to run. Files of schema 2
(rule 2, the layout and dotted names of issue 14) keep their keys and rows and take today's
columns; a copy of shipped schema-2 records (tests/data/records_v2) must come out as the
files results/thesis ships.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from vqe.config import RunConfig
from vqe.records.keys import KEY_VERSION, canonical_json, default_params, leaf_params
from vqe.records.migrate import MigrationError, legacy_files, legacy_key, main, migrate
from vqe.records.parquet import read_point
from vqe.records.paths import RecordPaths
from vqe.records.regenerate import RegenerateError, command, regenerate
from vqe.records.schema import (
    META_CONFIG,
    META_KEY,
    META_KEY_VERSION,
    META_RUN_KEY,
    META_SWEPT,
    META_VERSION,
    PROVENANCE_NAMES,
    config_keys,
    declared,
    trial_table,
)
from vqe.records.snapshots import npz_bytes, read_snapshot, write_snapshot
from vqe.sweep import Point, run_sweep
from vqe.sweep.driver import plan
from vqe.trial import run_trial

DETERMINISTIC = ["trial", "seed", "episode", "rewards", "wall_hits", "n_states",
                 "store_bytes", "status"]
# what a rerun of a trial gives again (not its seconds, provenance, or the store's own bytes)
REPRODUCED = ["trial", "seed", "episode", "rewards", "wall_hits", "n_states", "status"]
V2_RECORDS = Path(__file__).parent / "data" / "records_v2"
THESIS = Path(__file__).resolve().parents[1] / "results" / "thesis"


def old_point(root: Path, experiment: str, key: str) -> Path:
    """Where schema versions 1 and 2 kept a point file."""
    return Path(root) / "runs" / f"experiment={experiment}" / f"{key}.parquet"


def old_columns(table: pa.Table) -> pa.Table:
    """A table of today's schema as schema 2 wrote it: dotted names, only the columns with
    values (the keys the trial reads, the extras it returned), no provenance columns."""
    table = table.drop_columns(PROVENANCE_NAMES)
    keys = config_keys()
    table = table.select([c for c in table.column_names
                          if (c not in keys and not c.startswith("extra_"))
                          or table[c].null_count < table.num_rows])
    return table.rename_columns([
        keys[c] if c in keys and c not in ("budget", "sweep_seed")
        else c.replace("extra_", "extra.", 1) if c.startswith("extra_") else c
        for c in table.column_names])


def tiny(n: int = 4, angle: float = 0.0, turns: int = 5000, trials: int = 2,
         results_dir="results") -> RunConfig:
    """A Model II Q-Table at the quick row's sizes of conf/config.yaml (so its label stays)."""
    cfg = RunConfig(experiment="tiny", trials=trials, results_dir=str(results_dir))
    cfg.budget.name, cfg.budget.episodes, cfg.budget.turns = "quick", 3, turns
    cfg.store.n, cfg.store.angle = n, angle
    cfg.launcher.backend, cfg.launcher.progress, cfg.launcher.tracking = "serial", False, False
    return cfg


def write_rule1(root: Path, cfg: RunConfig, trials=(0, 1), snapshots=True) -> str:
    """The point file and snapshots the rule-1 driver wrote for ``cfg``; returns its key."""
    paths = RecordPaths.of(root)
    key, params = legacy_key(cfg), leaf_params(cfg)
    parts = []
    for t in trials:
        r = run_trial(cfg, t)
        parts.append(old_columns(trial_table(experiment=cfg.experiment, run_key=key,
                                             params=params, trial=t, seed=r.seed, status="ok",
                                             episodes=r.episodes))
                     .drop_columns(["key_version", "snapshot"]))
        if snapshots:
            write_snapshot(paths.snapshot(cfg.experiment, key, t), r.snapshot)
    meta = {META_RUN_KEY: key.encode(), META_CONFIG: canonical_json(params).encode(),
            META_SWEPT: b'["store.n"]', META_VERSION: b"1"}
    table = pa.concat_tables(parts).replace_schema_metadata(meta)
    path = old_point(root, cfg.experiment, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd")
    return key


def write_rule2(root: Path, cfg: RunConfig, trials=(0, 1)) -> Point:
    """The point file and snapshots the driver of schema 2 (issue 14) wrote for ``cfg``."""
    paths, point = RecordPaths.of(root), Point(cfg)
    parts = []
    for t in trials:
        r = run_trial(cfg, t)
        parts.append(old_columns(trial_table(experiment=cfg.experiment, run_key=point.run_key,
                                             params=point.params, trial=t, seed=r.seed,
                                             status="ok", episodes=r.episodes)))
        write_snapshot(paths.snapshot(cfg.experiment, point.run_key, t), r.snapshot)
    meta = {META_RUN_KEY: point.run_key.encode(), META_KEY_VERSION: b"2",
            META_KEY: point.key_json.encode(), META_CONFIG: point.config_json.encode(),
            META_SWEPT: b'["store.n"]', META_VERSION: b"2"}
    path = old_point(root, cfg.experiment, point.run_key)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.concat_tables(parts).replace_schema_metadata(meta), path)
    return point


def rows_by_trial(root: Path) -> dict[tuple, list]:
    """{(store.n, trial): deterministic rows} over every point file under ``root`` (either
    layout)."""
    out = {}
    for f in sorted(Path(root, "runs").glob("*/*.parquet")):
        t = pq.read_table(f)
        n = "store_n" if "store_n" in t.column_names else "store.n"
        for trial in pc.unique(t["trial"]).to_pylist():
            part = t.filter(pc.equal(t["trial"], trial)).sort_by("episode")
            out[(part[n][0].as_py(), trial)] = part.select(DETERMINISTIC).to_pylist()
    return out


def fail_if_called(cfg, trial):
    raise AssertionError(f"trial {trial} ran: the records should have been reused")


@pytest.fixture
def old_dir(tmp_path):
    root = tmp_path / "results"
    keys = {write_rule1(root, tiny(4, results_dir=root)),
            write_rule1(root, tiny(4, angle=35.0, results_dir=root), trials=(1, 2)),
            write_rule1(root, tiny(5, results_dir=root)),
            write_rule1(root, tiny(6, turns=2000, results_dir=root), trials=(0,))}
    assert len(keys) == 4  # rule 1 hashed store.angle, which a Q-Table never reads
    return root


def test_migration_keeps_every_row_under_the_new_keys(old_dir, capsys):
    before = rows_by_trial(old_dir)
    paths = RecordPaths.of(old_dir)
    assert len(legacy_files(paths)) == 4
    assert main([str(old_dir)]) == 0
    assert "4 points of rule 1 -> 3 points of rule 2" in capsys.readouterr().out
    assert rows_by_trial(old_dir) == before  # every trial, once (trial 1 of n=4 was twice)
    files = sorted(Path(old_dir, "runs", "tiny").glob("*.parquet"))
    assert len(files) == 3 and not legacy_files(paths)
    assert sorted(p.name for p in (old_dir / "runs").iterdir()) == ["tiny"]  # old folder gone
    for f in files:
        t = read_point(f, f.stem)
        meta = t.schema.metadata
        cfg_json = json.loads(meta[META_CONFIG])
        assert len(cfg_json) == len(leaf_params(RunConfig()))  # provenance: every leaf
        assert set(t["key_version"].to_pylist()) == {KEY_VERSION}
        assert set(t["snapshot"].to_pylist()) == {"kept"}
        assert t.schema.equals(declared(), check_metadata=False)
        assert t["nn_method"].null_count == t.num_rows and t["store_n"].null_count == 0
        for trial in set(t["trial"].to_pylist()):  # snapshots moved with their trials
            assert paths.snapshot("tiny", f.stem, trial).is_file()
    assert not [p for p in (old_dir / "snapshots" / "experiment=tiny").iterdir()
                if p.name not in {f.stem for f in files}]
    labels = {pq.read_table(f)["budget"][0].as_py() for f in files}
    assert labels == {"quick", "custom"}  # turns=2000 is not the quick row's 5000
    assert migrate(old_dir).files == 0  # idempotent


def test_a_resumed_sweep_after_migration_runs_nothing(old_dir):
    migrate(old_dir)
    points = [Point(tiny(4, trials=3, results_dir=old_dir)),
              Point(tiny(5, results_dir=old_dir))]
    assert plan(points) == {points[0].run_key: [], points[1].run_key: []}
    summary = run_sweep(points, trial_fn=fail_if_called)
    assert summary.trials_run == 0 and summary.points_before == 2
    assert "sweep: every point is recorded: nothing to run" in summary.lines()
    assert not summary.legacy


def test_the_driver_points_at_the_migration_for_rule_1_files(old_dir):
    summary = run_sweep([Point(tiny(7, trials=1, results_dir=old_dir))])
    assert len(summary.legacy) == 4
    assert any("python -m vqe.records.migrate" in line for line in summary.lines())


def test_conflicting_trials_stop_the_migration_before_any_write(old_dir):
    f = old_point(old_dir, "tiny", legacy_key(tiny(4, angle=35.0)))
    t = pq.read_table(f)
    bumped = pc.add(t["rewards"], pa.scalar(1, pa.int64()))
    pq.write_table(t.set_column(t.schema.get_field_index("rewards"), "rewards", bumped), f)
    snapshot_files = sorted(Path(old_dir).rglob("*.npz"))
    with pytest.raises(MigrationError, match="trial 1 differs"):
        migrate(old_dir)
    assert len(legacy_files(RecordPaths.of(old_dir))) == 4
    assert not (old_dir / "runs" / "tiny").exists()
    assert sorted(Path(old_dir).rglob("*.npz")) == snapshot_files


def test_a_file_that_is_not_a_vqe_record_is_refused(old_dir):
    f = old_point(old_dir, "tiny", legacy_key(tiny(5)))
    t = pq.read_table(f)
    pq.write_table(t.set_column(t.schema.get_field_index("store.n"), "store.n",
                                pa.array([9] * t.num_rows)), f)
    with pytest.raises(MigrationError, match="do not hash to it"):
        migrate(old_dir)


def test_snapshots_not_kept_count_as_recorded_and_can_be_regenerated(tmp_path):
    root = tmp_path / "results"
    cfg = tiny(5, results_dir=root)
    write_rule1(root, cfg, snapshots=False)
    migrate(root, snapshots_kept=False)
    (point,) = [Point(cfg)]
    assert plan([point]) == {point.run_key: []}  # no snapshot, never kept: recorded
    paths = RecordPaths.of(root)
    snap = regenerate(root, point.run_key, 1)
    assert snap == paths.snapshot("tiny", point.run_key, 1)
    assert npz_bytes(read_snapshot(snap)) == npz_bytes(run_trial(cfg, 1).snapshot.arrays())
    table = pq.read_table(paths.point("tiny", point.run_key))
    kept = dict(zip(table["trial"].to_pylist(), table["snapshot"].to_pylist(), strict=True))
    assert kept == {0: "none", 1: "kept"}
    snap.unlink()  # now a kept snapshot is lost: its trial is recomputed, the other is not
    assert plan([point]) == {point.run_key: [1]}
    assert command(root, point.run_key, 1) == (
        f"python -m vqe.records.regenerate {root} {point.run_key} --trial 1")


def test_regeneration_refuses_a_rerun_that_disagrees_with_the_record(tmp_path):
    root = tmp_path / "results"
    cfg = tiny(5, results_dir=root)
    write_rule1(root, cfg, snapshots=False)
    migrate(root, snapshots_kept=False)
    f = RecordPaths.of(root).point("tiny", Point(cfg).run_key)
    t = pq.read_table(f)
    meta = t.schema.metadata
    wrong = pc.add(t["rewards"], pa.scalar(1, pa.int64()))
    t = t.set_column(t.schema.get_field_index("rewards"), "rewards", wrong)
    pq.write_table(t.replace_schema_metadata(meta), f)
    with pytest.raises(RegenerateError, match="other rewards"):
        regenerate(root, Point(cfg).run_key, 0)
    assert not list(Path(root).rglob("*.npz"))
    assert np.all(pq.read_table(f)["snapshot"].to_numpy(zero_copy_only=False) == "none")


def test_schema_2_files_keep_their_keys_rows_and_markers_and_take_todays_columns(tmp_path):
    root = tmp_path / "results"
    cfg = tiny(5, results_dir=root)
    point = write_rule2(root, cfg)
    old = old_point(root, "tiny", point.run_key)
    before = pq.read_table(old)
    (old.parent / ".locks").mkdir()
    (old.parent / ".locks" / f"{point.run_key}.lock").write_text("")
    (old.parent / ".corrupt").mkdir()
    (old.parent / ".corrupt" / "bad.0.parquet").write_bytes(b"junk")
    report = migrate(root)
    assert (report.files, report.upgraded, report.old_points) == (1, 1, 0)
    paths = RecordPaths.of(root)
    new = read_point(paths.point("tiny", point.run_key), point.run_key)
    assert new.schema.equals(declared(), check_metadata=False)
    assert new.schema.metadata[META_CONFIG] == before.schema.metadata[META_CONFIG]
    assert new.schema.metadata[META_VERSION] == b"3"
    assert new.select(DETERMINISTIC + ["snapshot"]).to_pylist() == \
        before.select(DETERMINISTIC + ["snapshot"]).to_pylist()
    assert new["store_n"].to_pylist() == before["store.n"].to_pylist()
    for col in ("store_angle", "extra_merged", *PROVENANCE_NAMES):
        assert new[col].null_count == new.num_rows, col
    assert sorted(p.name for p in (root / "runs").iterdir()) == ["tiny"]
    assert (paths.corrupt("tiny") / "bad.0.parquet").read_bytes() == b"junk"
    assert paths.snapshot("tiny", point.run_key, 1).is_file()  # same key: not moved
    data = paths.point("tiny", point.run_key).read_bytes()
    assert migrate(root).files == 0 and paths.point("tiny", point.run_key).read_bytes() == data
    assert plan([point]) == {point.run_key: []}


def test_a_stopped_schema_migration_is_finished_by_running_it_again(tmp_path):
    root = tmp_path / "results"
    point = write_rule2(root, tiny(5, results_dir=root))
    paths = RecordPaths.of(root)
    migrate(root)
    done = paths.point("tiny", point.run_key).read_bytes()
    shutil.rmtree(root)  # again, stopped after the new file was written, before the old went
    write_rule2(root, tiny(5, results_dir=root))
    (root / "runs" / "tiny").mkdir(parents=True)
    paths.point("tiny", point.run_key).write_bytes(done)
    report = migrate(root)
    assert report.files == 1 and not legacy_files(paths)
    assert paths.point("tiny", point.run_key).read_bytes() == done


def test_shipped_schema_2_records_become_the_shipped_thesis_files(tmp_path):
    """A copy of records as results/thesis shipped them before schema 3 (one ch3_nn point,
    the three ch7_integration points: floats in integer extras, NaN extras) comes out as the
    declared schema holding what a fresh run records: results/thesis now ships one `make
    thesis` run (at c59af4d), whose trials equal these in every value a rerun reproduces
    (``store_bytes`` aside: the adaptive stores' index changed since)."""
    root = tmp_path / "results"
    shutil.copytree(V2_RECORDS, root)
    before = {f.stem: pq.read_table(f) for f in root.glob("runs/*/*.parquet")}
    report = migrate(root)
    assert (report.files, report.upgraded) == (4, 4)
    paths = RecordPaths.of(root)
    assert len(paths.point_files()) == 4
    for experiment, f in paths.point_files():
        shipped = THESIS / "runs" / experiment / f.name
        if not shipped.exists():  # ch3_nn's thesis row was rerun under another protocol
            assert experiment == "ch3_nn", f  # (new keys): this point has no shipped twin
        elif pq.read_schema(shipped).remove_metadata() == declared():
            got, ran = read_point(f, f.stem), read_point(shipped, f.stem)
            assert got.schema.equals(ran.schema, check_metadata=False), f
            for col in REPRODUCED + [c for c in got.column_names if c.startswith("extra_")]:
                assert got[col].to_pylist() == ran[col].to_pylist(), (f, col)
        else:  # shipped before columns declared since: the same table once completed, a
            # key the point reads (nn.protocol of ch3_nn) holding its default, as migrate fills
            got, keys = read_point(f, f.stem), config_keys()
            later = set(declared().names) - set(pq.read_schema(shipped).names)
            params = {keys[c]: got[c][0].as_py() for c in later if c in keys}
            defaults = default_params(RunConfig())
            assert all(v is None or v == defaults[k] for k, v in params.items()), params
            assert got.equals(read_point(shipped, f.stem, params)), f
        old, new = before[f.stem], read_point(f, f.stem)
        assert new.num_rows == old.num_rows
        for col in old.column_names:  # every value kept, under today's name
            name = col.replace(".", "_")
            if col.startswith("extra."):
                assert absent_as_none(new[name]) == absent_as_none(old[col]), col
            else:
                assert new[name].to_pylist() == old[col].to_pylist(), col


def absent_as_none(column: pa.ChunkedArray) -> list:
    """The values as floats, NaN and null both None (schema 2 wrote an absent extra as NaN)."""
    return [None if v is None or v != v else float(v) for v in column.to_pylist()]


def test_a_run_shipped_without_its_snapshots_counts_as_recorded(tmp_path, capsys):
    """``--snapshots-not-kept`` on today's layout (how results/thesis ships a run): a trial
    whose snapshot file is gone is marked ``none`` and is not rerun; a trial whose snapshot is
    still on disk keeps ``kept``; every other value and the key metadata stay; an unreadable
    file is left alone; a second call changes nothing."""
    root = tmp_path / "results"
    point = Point(tiny(5, results_dir=root))
    run_sweep([point])
    paths = RecordPaths.of(root)
    file = paths.point("tiny", point.run_key)
    before = pq.read_table(file)
    assert set(before["snapshot"].to_pylist()) == {"kept"}
    paths.snapshot("tiny", point.run_key, 0).unlink()
    assert plan([point]) == {point.run_key: [0]}  # a kept snapshot that is gone: rerun
    junk = file.parent / "0123456789abcdef.parquet"
    junk.write_bytes(b"junk")  # an unreadable file is left for the sweep to quarantine
    assert main([str(root), "--snapshots-not-kept", "--no-tracking"]) == 0
    assert junk.read_bytes() == b"junk"
    assert "1 point files: trials without their snapshot on disk marked snapshot=none" in \
        capsys.readouterr().out
    after = pq.read_table(file)
    marks = dict(zip(after["trial"].to_pylist(), after["snapshot"].to_pylist(), strict=True))
    assert marks == {0: "none", 1: "kept"}
    assert after.drop_columns(["snapshot"]).equals(before.drop_columns(["snapshot"]))
    assert after.schema.metadata == before.schema.metadata
    assert plan([point]) == {point.run_key: []}
    assert run_sweep([point], trial_fn=fail_if_called).trials_run == 0
    data = file.read_bytes()
    assert main([str(root), "--snapshots-not-kept", "--no-tracking"]) == 0
    assert file.read_bytes() == data
