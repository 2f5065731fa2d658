"""Reading, checking, merging and atomically writing one sweep point's Parquet file.

A point file may hold fewer trials than a sweep asks for (the sweep was stopped, or asks for
more now) and is then completed by the next run; it is never read as complete unless every
trial it is asked for is in it. A file that cannot be read (truncated, a flipped byte: pages
carry CRC checksums that are verified on read) or whose rows contradict its own key and budget
raises :class:`CorruptRecord`; the driver moves it aside and recomputes its trials.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from vqe.records import atomic
from vqe.records.schema import (
    CORE_FIELDS,
    DONE_STATUSES,
    META_CONFIG,
    META_RUN_KEY,
    META_SWEPT,
    META_VERSION,
    SCHEMA_VERSION,
    STATUS_OK,
)


class CorruptRecord(Exception):
    """A point file that is unreadable or inconsistent; its trials must be recomputed."""


def read_point(path: str | os.PathLike, run_key: str) -> pa.Table:
    """The checked table of a point file (raises CorruptRecord, FileNotFoundError)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(path)
    try:
        table = pq.read_table(path, page_checksum_verification=True)
    except (pa.ArrowException, OSError, ValueError) as err:
        raise CorruptRecord(f"{path.name}: unreadable ({err})") from err
    check(table, run_key, path.name)
    return table


def check(table: pa.Table, run_key: str, name: str = "table") -> None:
    """Raise CorruptRecord unless ``table`` is a well-formed record of point ``run_key``."""
    meta = table.schema.metadata or {}
    if meta.get(META_RUN_KEY, b"").decode() != run_key:
        raise CorruptRecord(f"{name}: metadata run_key is not {run_key}")
    for f in CORE_FIELDS:
        if f.name not in table.column_names or table.schema.field(f.name).type != f.type:
            raise CorruptRecord(f"{name}: column {f.name} missing or not {f.type}")
    if table.num_rows == 0:
        raise CorruptRecord(f"{name}: no rows")
    if pc.any(pc.not_equal(table["run_key"], run_key)).as_py():
        raise CorruptRecord(f"{name}: rows of another run_key")
    episodes = int(table["budget.episodes"][0].as_py()) if "budget.episodes" in table.column_names \
        else None
    trial = table["trial"].to_numpy()
    status = table["status"].to_numpy(zero_copy_only=False)
    episode = table["episode"].to_numpy(zero_copy_only=False)
    for t in np.unique(trial):
        rows = trial == t
        st = set(status[rows])
        if len(st) != 1:
            raise CorruptRecord(f"{name}: trial {t} has mixed statuses {sorted(st)}")
        if st == {STATUS_OK}:
            got = np.asarray(episode[rows], dtype=float)
            want = np.arange(episodes if episodes is not None else len(got))
            if len(got) != len(want) or not np.array_equal(got, want):
                raise CorruptRecord(f"{name}: trial {t} does not hold episodes 0..{len(want) - 1}")
        elif rows.sum() != 1:
            raise CorruptRecord(f"{name}: non-ok trial {t} has {rows.sum()} rows")


def trial_statuses(table: pa.Table | None) -> dict[int, str]:
    """``{trial: status}`` of a checked table (empty for None)."""
    if table is None:
        return {}
    trial = table["trial"].to_numpy()
    status = table["status"].to_numpy(zero_copy_only=False)
    _, first = np.unique(trial, return_index=True)
    return {int(trial[i]): str(status[i]) for i in first}


def split_trials(table: pa.Table | None) -> dict[int, pa.Table]:
    """``{trial: its rows}`` of a table (rows kept in file order)."""
    if table is None:
        return {}
    trial = table["trial"]
    return {int(t): table.filter(pc.equal(trial, t)) for t in pc.unique(trial).to_pylist()}


def merge(existing: pa.Table | None, new: dict[int, pa.Table]) -> pa.Table:
    """Existing rows plus ``new`` trials: a new trial replaces an existing one only if the
    existing one is not done (failed); done trials are deterministic and kept as they are."""
    parts = split_trials(existing)
    for trial, rows in new.items():
        old = parts.get(trial)
        if old is None or old["status"][0].as_py() not in DONE_STATUSES:
            parts[trial] = rows
    tables = [parts[t] for t in sorted(parts)]
    merged = pa.concat_tables(
        [t.replace_schema_metadata(None) for t in tables], promote_options="default"
    )
    return merged.combine_chunks()


def write_point(
    path: str | os.PathLike, table: pa.Table, *, run_key: str, config_json: str, swept: list[str]
) -> None:
    """Atomically replace ``path`` by ``table`` (zstd, page checksums, key metadata)."""
    meta = {
        META_RUN_KEY: run_key.encode(),
        META_CONFIG: config_json.encode(),
        META_SWEPT: json.dumps(sorted(swept)).encode(),
        META_VERSION: SCHEMA_VERSION.encode(),
    }
    table = table.replace_schema_metadata(meta)
    with atomic.replacing(path) as tmp:
        pq.write_table(table, tmp, compression="zstd", write_page_checksum=True)


def quarantine(path: str | os.PathLike, corrupt_dir: str | os.PathLike, prefix: str = ""
               ) -> Path:
    """Move a corrupt file (a point file, a snapshot) into ``corrupt_dir`` as
    ``<prefix><stem>.<k><suffix>`` (kept for inspection); return its new path."""
    path, corrupt_dir = Path(path), Path(corrupt_dir)
    corrupt_dir.mkdir(parents=True, exist_ok=True)
    k = 0
    while (dest := corrupt_dir / f"{prefix}{path.stem}.{k}{path.suffix}").exists():
        k += 1
    shutil.move(path, dest)
    return dest
