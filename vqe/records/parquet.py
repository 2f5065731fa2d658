"""Reading, checking, merging and atomically writing one sweep point's Parquet file.

A point file may hold fewer trials than a sweep asks for (the sweep was stopped, or asks for
more now) and is then completed by the next run; it is never read as complete unless every
trial it is asked for is in it. A file that cannot be read (truncated, a flipped byte: pages
carry CRC checksums that are verified on read) or whose rows contradict its own key and budget
raises :class:`CorruptRecord`; the driver moves it aside and recomputes its trials. So does a
file whose columns are not those of the declared schema (vqe.records.schema.declared): every
file of a results dir has that one schema, which is what lets every reader read the folder.

One difference is not corruption: a file written before a configuration key or an extra was
added to the schema lacks that key's column (and only such columns). :func:`read_point`
completes it in memory (:func:`completed`): the new parameter column holds the point's value
where the caller gives the point's parameters (the driver does: a new key the trial reads holds
its default, which is the behaviour the old trial had), null otherwise; a new extra column is
null. The file itself is rewritten only when the driver writes that point anyway (new trials),
so adding a field never rewrites shipped records (results/thesis) and never reruns anything;
``python -m vqe.records.migrate DIR`` completes a whole dir on disk, for readers that read a
folder of files written before and after a new column (docs/sweeps.md, "Records").
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from vqe.records import atomic
from vqe.records.keys import KEY_VERSION
from vqe.records.schema import (
    DONE_STATUSES,
    META_CONFIG,
    META_KEY,
    META_KEY_VERSION,
    META_RUN_KEY,
    META_SWEPT,
    META_VERSION,
    SCHEMA_VERSION,
    SNAPSHOT_KEPT,
    STATUS_OK,
    config_keys,
    declared,
    extra_fields,
)


class CorruptRecord(Exception):
    """A point file that is unreadable or inconsistent; its trials must be recomputed."""


def read_point(path: str | os.PathLike, run_key: str, params: dict[str, Any] | None = None
               ) -> pa.Table:
    """The checked table of a point file, in the declared schema (raises CorruptRecord,
    FileNotFoundError). A file lacking only columns declared after it was written is completed
    (:func:`completed`, with ``params``: the point's ``{dotted key: value}`` parameter columns,
    vqe.sweep.points.Point.params)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(path)
    try:
        table = pq.read_table(path, page_checksum_verification=True)
    except (pa.ArrowException, OSError, ValueError) as err:
        raise CorruptRecord(f"{path.name}: unreadable ({err})") from err
    table = completed(table, params)
    check(table, run_key, path.name)
    return table


def later_columns() -> frozenset[str]:
    """The columns a schema-3 file may lack because they were declared after it was written:
    the parameter and extra columns (core and provenance columns are in every schema-3 file)."""
    return frozenset(config_keys()) | {f.name for f in extra_fields()}


def completed(table: pa.Table, params: dict[str, Any] | None = None) -> pa.Table:
    """``table`` with the declared columns it lacks added, if it lacks only
    :func:`later_columns` and every column it has is declared, with its type, in the declared
    order (else ``table`` unchanged, for :func:`check` to refuse). A missing parameter column
    holds ``params[key]`` for every row when ``params`` has the key (the point's value: the old
    trial behaved as the key's default, which is what a key added later must default to), else
    null; a missing extra column is null. The file's metadata is kept."""
    want = declared()
    have = table.schema
    if have.equals(want, check_metadata=False):
        return table
    names = set(have.names)
    missing = [f for f in want if f.name not in names]
    if not missing or any(f.name not in later_columns() for f in missing):
        return table
    kept = [f for f in want if f.name in names]
    if len(kept) != len(have) or any(not have.field(i).equals(f) for i, f in enumerate(kept)):
        return table
    keys = config_keys()
    n = table.num_rows
    cols = {name: table[name] for name in have.names}
    for f in missing:
        key = keys.get(f.name)
        if params is not None and key in params and params[key] is not None:
            cols[f.name] = pa.array([params[key]] * n, f.type)
        else:
            cols[f.name] = pa.nulls(n, f.type)
    out = pa.Table.from_arrays([cols[f.name] for f in want], schema=want)
    return out.replace_schema_metadata(have.metadata)


def check(table: pa.Table, run_key: str, name: str = "table") -> None:
    """Raise CorruptRecord unless ``table`` is a well-formed record of point ``run_key``."""
    meta = table.schema.metadata or {}
    if meta.get(META_RUN_KEY, b"").decode() != run_key:
        raise CorruptRecord(f"{name}: metadata run_key is not {run_key}")
    problem = schema_problem(table.schema)
    if problem:
        raise CorruptRecord(f"{name}: {problem}")
    if table.num_rows == 0:
        raise CorruptRecord(f"{name}: no rows")
    if pc.any(pc.not_equal(table["run_key"], run_key)).as_py():
        raise CorruptRecord(f"{name}: rows of another run_key")
    episodes = table["budget_episodes"][0].as_py()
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


def schema_problem(schema: pa.Schema) -> str:
    """What keeps ``schema`` from being the declared one ("" if nothing): the first column
    missing, extra, out of place or of another type."""
    want = declared()
    if schema.equals(want, check_metadata=False):
        return ""
    for i, f in enumerate(want):
        if i >= len(schema) or schema.field(i).name != f.name:
            return (f"column {f.name} missing or out of place: not schema version "
                    f"{SCHEMA_VERSION} (python -m vqe.records.migrate upgrades older ones)")
        if not schema.field(i).equals(f):
            return f"column {f.name} is {schema.field(i)}, not {f}"
    return f"column {schema.field(len(want)).name} is not in schema version {SCHEMA_VERSION}"


def _per_trial(table: pa.Table | None, column: str) -> dict[int, str]:
    """``{trial: value of column in the trial's first row}`` (empty for None)."""
    if table is None:
        return {}
    trial = table["trial"].to_numpy()
    values = table[column].to_numpy(zero_copy_only=False)
    _, first = np.unique(trial, return_index=True)
    return {int(trial[i]): str(values[i]) for i in first}


def trial_statuses(table: pa.Table | None) -> dict[int, str]:
    """``{trial: status}`` of a checked table (empty for None)."""
    return _per_trial(table, "status")


def snapshot_kept(table: pa.Table | None) -> dict[int, bool]:
    """``{trial: whether its snapshot was kept}`` of a checked table (empty for None)."""
    return {t: v == SNAPSHOT_KEPT for t, v in _per_trial(table, "snapshot").items()}


def split_trials(table: pa.Table | None) -> dict[int, pa.Table]:
    """``{trial: its rows}`` of a table (rows kept in file order)."""
    if table is None:
        return {}
    trial = table["trial"]
    return {int(t): table.filter(pc.equal(trial, t)) for t in pc.unique(trial).to_pylist()}


def merge(existing: pa.Table | None, new: dict[int, pa.Table]) -> pa.Table:
    """Existing rows plus ``new`` trials: a new trial replaces an existing one only if the
    existing one is not done (failed); done trials are deterministic and kept as they are.
    Every table has the declared schema (vqe.records.schema.trial_table)."""
    parts = split_trials(existing)
    for trial, rows in new.items():
        old = parts.get(trial)
        if old is None or old["status"][0].as_py() not in DONE_STATUSES:
            parts[trial] = rows
    tables = [parts[t] for t in sorted(parts)]
    merged = pa.concat_tables([t.replace_schema_metadata(None) for t in tables])
    return merged.combine_chunks()


def write_point(
    path: str | os.PathLike, table: pa.Table, *, run_key: str, config_json: str, swept: list[str],
    key_json: str, temp_dir: str | os.PathLike | None = None,
) -> None:
    """Atomically replace ``path`` by ``table`` (zstd, page checksums, key metadata:
    ``config_json`` every leaf of the configuration, ``key_json`` what run_key hashes), written
    first in ``temp_dir`` (RecordPaths.temp; default: beside ``path``). ValueError, before
    anything is written, if ``table`` does not have the declared schema."""
    meta = {
        META_RUN_KEY: run_key.encode(),
        META_KEY_VERSION: str(KEY_VERSION).encode(),
        META_KEY: key_json.encode(),
        META_CONFIG: config_json.encode(),
        META_SWEPT: json.dumps(sorted(swept)).encode(),
        META_VERSION: SCHEMA_VERSION.encode(),
    }
    table = table.replace_schema_metadata(None)
    problem = schema_problem(table.schema)
    if problem:
        raise ValueError(f"{Path(path).name}: {problem}")
    with atomic.replacing(path, temp_dir) as tmp:
        # no statistics, dictionaries or embedded Arrow schema (Parquet's own types give the
        # same Arrow types back): a point's file is small and read whole, and these were 60 %
        # of a 200-row file
        with pq.ParquetWriter(tmp, table.schema, compression="zstd", write_page_checksum=True,
                              store_schema=False, write_statistics=False,
                              use_dictionary=False) as writer:
            writer.write_table(table)
            writer.add_key_value_metadata({k.decode(): v.decode() for k, v in meta.items()})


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
