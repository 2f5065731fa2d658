"""Records: run_key, the Parquet schema, checked reads, merges, atomic writes, snapshots."""

from __future__ import annotations

import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from vqe.config import RunConfig
from vqe.reads import read_keys
from vqe.records import atomic
from vqe.records.keys import column_params, param_types, run_key
from vqe.records.parquet import CorruptRecord, merge, read_point, split_trials, write_point
from vqe.records.schema import (
    CORE_NAMES,
    EXTRA_TYPES,
    PROVENANCE_NAMES,
    STATUS_FAILED,
    STATUS_OK,
    column_name,
    config_keys,
    declared,
    param_fields,
    trial_table,
)
from vqe.records.snapshots import npz_bytes, read_snapshot, write_snapshot
from vqe.result import EPISODE_COLUMNS, Snapshot


def episodes(n: int, base: int = 0) -> dict[str, np.ndarray]:
    out = {k: np.zeros(n, dtype=t) for k, t in EPISODE_COLUMNS.items()}
    out["episode"][:] = np.arange(n)
    out["rewards"][:] = base + np.arange(n) * 3
    out["n_states"][:] = 100
    out["seconds"][:] = 0.5
    return out


def rows(cfg: RunConfig, trial: int, status: str = STATUS_OK, n: int = 3) -> pa.Table:
    key = run_key(cfg)
    params = column_params(cfg, read_keys(cfg))
    common = dict(experiment=cfg.experiment, run_key=key, params=params, trial=trial,
                  seed=12345678901234567890 + trial)
    if status == STATUS_OK:
        return trial_table(**common, status=status, episodes=episodes(n, 10 * trial))
    return trial_table(**common, status=status, message="ValueError: boom")


def test_schema_holds_core_columns_and_every_hashed_key():
    sch = declared()
    assert sch.names[: len(CORE_NAMES)] == CORE_NAMES
    assert sch.names[len(CORE_NAMES): len(CORE_NAMES) + 3] == PROVENANCE_NAMES
    cols = set(sch.names)
    for key in param_types():
        if key == "experiment":
            continue
        name = {"seed": "sweep_seed", "budget.name": "budget"}.get(key, key.replace(".", "_"))
        assert name in cols, key
        assert config_keys()[name] == key and column_name(key) == name
    assert sch.field("seed").type == pa.uint64()
    assert sch.field("store_n").type == pa.int64()
    assert sch.field("store_angle").type == pa.float64()
    assert sch.field("env_moving").type == pa.bool_()
    assert sch.field("store_adapt_ratio_by_actions").type == pa.string()  # a mapping: JSON
    assert sch.field("finished_at").type == pa.timestamp("us", tz="UTC")
    assert sch.field("extra_stage").type == pa.int16()
    assert len(param_fields()) == len(param_types()) - 1
    assert len(sch) == len(CORE_NAMES) + 3 + len(param_types()) - 1 + len(EXTRA_TYPES)
    assert all(n.isidentifier() for n in sch.names)


def test_a_point_has_every_column_and_nulls_for_the_keys_its_trial_does_not_read():
    cfg = RunConfig()
    t = rows(cfg, 0)
    assert t.schema.equals(declared())
    assert t["store_n"].to_pylist() == [cfg.store.n] * 3  # read (at its default too)
    assert t["env_n_actions"].to_pylist() == [cfg.env.n_actions] * 3
    for unread in ("nn_dims", "store_angle", "store_adapt_merge_target", "extra_merged"):
        assert t[unread].null_count == 3, unread
    assert t["key_version"].to_pylist() == [2] * 3 and t["snapshot"].to_pylist() == ["kept"] * 3
    assert t["finished_at"].null_count == 3  # not given: unknown
    assert rows(cfg, 1, STATUS_FAILED)["snapshot"].to_pylist() == ["none"]


def test_extras_are_declared_and_keep_their_values():
    cfg = RunConfig()
    common = dict(experiment="x", run_key=run_key(cfg), params=column_params(cfg, read_keys(cfg)),
                  trial=0, seed=1, status=STATUS_OK, episodes=episodes(3))
    t = trial_table(**common, extra={"merged": np.array([0, 2, 5]),
                                     "over_integration": np.array([np.nan, 0.25, 0.5]),
                                     "stage": np.array([1.0, 2.0, 2.0])})
    assert t["extra_merged"].to_pylist() == [0, 2, 5]
    assert t["extra_over_integration"].to_pylist() == [None, 0.25, 0.5]  # NaN: absent
    assert t["extra_stage"].to_pylist() == [1, 2, 2] and t["extra_added"].null_count == 3
    with pytest.raises(ValueError, match="'wobble' is not declared"):
        trial_table(**common, extra={"wobble": np.zeros(3)})
    with pytest.raises(ValueError, match="'stage'"):
        trial_table(**common, extra={"stage": np.array([1.5, 2.0, 2.0])})


def test_provenance_columns():
    import datetime

    cfg = RunConfig()
    when = datetime.datetime(2027, 1, 2, 3, 4, 5, 678901, tzinfo=datetime.UTC)
    common = dict(experiment="x", run_key=run_key(cfg), params=column_params(cfg, read_keys(cfg)),
                  trial=0, seed=1, status=STATUS_OK, episodes=episodes(2))
    t = trial_table(**common, finished_at=when, git_commit="ab" * 20, git_dirty=False)
    assert t["finished_at"].to_pylist() == [when] * 2
    assert t["git_commit"].to_pylist() == ["ab" * 20] * 2
    assert t["git_dirty"].to_pylist() == [False] * 2
    with pytest.raises(ValueError, match="timezone-aware"):
        trial_table(**common, finished_at=when.replace(tzinfo=None))


def test_trial_table_values():
    cfg = RunConfig()
    cfg.store.n = 12
    t = rows(cfg, 2)
    assert t.num_rows == 3
    assert t["rewards"].to_pylist() == [20, 23, 26]
    assert t["episode"].to_pylist() == [0, 1, 2]
    assert t["store_n"].to_pylist() == [12, 12, 12]
    assert t["budget"].to_pylist() == ["thesis"] * 3
    assert t["seed"].to_pylist() == [12345678901234567892] * 3
    f = rows(cfg, 1, STATUS_FAILED)
    assert f.num_rows == 1 and f["episode"].to_pylist() == [None]
    assert f["message"].to_pylist() == ["ValueError: boom"]


def write(path, cfg, tables):
    table = merge(None, {int(t["trial"][0].as_py()): t for t in tables})
    write_point(path, table, run_key=run_key(cfg), config_json="{}", swept=["store.n"],
                key_json="{}")
    return table


def test_write_read_round_trip_and_metadata(tmp_path):
    cfg = RunConfig()
    cfg.budget.episodes = 3
    path = tmp_path / "p.parquet"
    table = write(path, cfg, [rows(cfg, 1), rows(cfg, 0)])
    back = read_point(path, run_key(cfg))
    assert back.drop_columns([]).equals(table.replace_schema_metadata(back.schema.metadata))
    assert back["trial"].to_pylist() == [0, 0, 0, 1, 1, 1]
    assert json.loads(back.schema.metadata[b"vqe.swept"]) == ["store.n"]
    assert [p.name for p in tmp_path.iterdir()] == ["p.parquet"]  # no temp file left


def test_write_point_uses_the_temp_folder_and_refuses_another_schema(tmp_path):
    cfg = RunConfig()
    cfg.budget.episodes = 3
    table = merge(None, {0: rows(cfg, 0)})
    args = dict(run_key=run_key(cfg), config_json="{}", swept=[], key_json="{}")
    write_point(tmp_path / "runs" / "x" / "p.parquet", table, temp_dir=tmp_path / ".tmp", **args)
    assert [p.name for p in (tmp_path / "runs" / "x").iterdir()] == ["p.parquet"]
    assert list((tmp_path / ".tmp").iterdir()) == []
    with pytest.raises(ValueError, match="column store_n"):
        write_point(tmp_path / "q.parquet", table.drop_columns(["store_n"]), **args)
    assert not (tmp_path / "q.parquet").exists()
    renamed = table.rename_columns([c.replace("store_n", "store.n") for c in table.column_names])
    pq.write_table(renamed.replace_schema_metadata({b"vqe.run_key": args["run_key"].encode()}),
                   tmp_path / "old.parquet")
    with pytest.raises(CorruptRecord, match="schema version 3"):
        read_point(tmp_path / "old.parquet", args["run_key"])


@pytest.mark.parametrize("damage", ["truncate", "flip", "garbage", "empty", "other_key",
                                    "missing_episode"])
def test_damaged_files_are_detected(tmp_path, damage):
    cfg = RunConfig()
    cfg.budget.episodes = 3
    path = tmp_path / "p.parquet"
    key = run_key(cfg)
    write(path, cfg, [rows(cfg, 0), rows(cfg, 1)])
    data = bytearray(path.read_bytes())
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        meta = pq.ParquetFile(path).metadata
        col = meta.row_group(0).column(CORE_NAMES.index("rewards"))
        start = col.data_page_offset
        data[start + col.total_compressed_size // 2] ^= 0x5A  # a byte inside a data page
        path.write_bytes(bytes(data))
    elif damage == "garbage":
        path.write_bytes(os.urandom(len(data)))
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "other_key":
        key = "0" * 16
    elif damage == "missing_episode":
        table = pq.read_table(path)
        pq.write_table(table.slice(0, 5).replace_schema_metadata(table.schema.metadata), path)
    with pytest.raises(CorruptRecord):
        read_point(path, key)


def test_merge_keeps_done_trials_and_replaces_failed_ones():
    cfg = RunConfig()
    old = merge(None, {0: rows(cfg, 0), 1: rows(cfg, 1, STATUS_FAILED)})
    new = merge(old, {1: rows(cfg, 1), 2: rows(cfg, 2)})
    parts = split_trials(new)
    assert sorted(parts) == [0, 1, 2]
    assert parts[1]["status"].to_pylist() == [STATUS_OK] * 3
    again = merge(new, {1: rows(cfg, 1, STATUS_FAILED)})  # a later failure never erases data
    assert split_trials(again)[1]["status"].to_pylist() == [STATUS_OK] * 3
    assert again.num_rows == 9


def test_atomic_replace_and_stale_temps(tmp_path):
    target = tmp_path / "x.bin"
    atomic.write_bytes(target, b"one")
    with pytest.raises(RuntimeError), atomic.replacing(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("writer dies before the rename")
    assert target.read_bytes() == b"one"
    assert [p.name for p in tmp_path.iterdir()] == ["x.bin"]
    dead = tmp_path / ".x.bin.tmp-999999999-abcd1234"  # no such pid
    live = tmp_path / f".x.bin.tmp-{os.getpid()}-abcd1234"
    dead.write_bytes(b"")
    live.write_bytes(b"")
    assert atomic.remove_stale_temps(tmp_path) == 1
    assert live.exists() and not dead.exists()


def test_snapshot_files_are_deterministic_and_loadable(tmp_path):
    rng = np.random.default_rng(0)
    snap = Snapshot(sites=rng.random((5, 2)), q=rng.random((5, 4)), visits=np.arange(5),
                    origin=np.zeros(5, np.int8), stage=np.ones(5, np.int16),
                    obs_low=np.zeros(2), obs_high=np.ones(2))
    write_snapshot(tmp_path / "a.npz", snap)
    write_snapshot(tmp_path / "b.npz", snap)
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    assert (tmp_path / "a.npz").read_bytes() == npz_bytes(snap.arrays())
    back = read_snapshot(tmp_path / "a.npz")
    for k, v in snap.arrays().items():
        assert back[k].dtype == v.dtype and np.array_equal(back[k], v)
