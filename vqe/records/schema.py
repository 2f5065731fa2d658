"""The Parquet schema of the run records: one row per (trial, episode) of one sweep point.

Columns, in order:

- core: ``experiment, run_key, trial, seed, episode, rewards, wall_hits, n_states, store_bytes,
  seconds, status, message, key_version, snapshot`` (``seed`` is the trial's derived 64-bit
  seed, see vqe.seeding; ``seconds`` is wall-clock per episode, the only non-deterministic
  column; ``key_version`` is the rule that made ``run_key``, :data:`vqe.records.keys.KEY_VERSION`
  (2: the keys the trial reads, defaults left out; files without the column are version 1);
  ``snapshot`` says whether the trial's final snapshot was kept (``kept``) or never written
  (``none``: a trial that did not run, or records shipped without their snapshots), so a kept
  snapshot that is missing or unreadable can be told from one that never existed);
- parameters: every key the point's trial reads (vqe.reads) as its dotted key (``store.n``,
  ``env.n_actions``, ``learner.epsilon``, ...), at default values too, so every swept parameter
  is a column. Two are renamed: the sweep's base seed (config ``seed``) is ``sweep_seed``
  (``seed`` is the trial's), and ``budget.name`` is ``budget`` (thesis | quick | custom);
- extras: ``extra.<name>`` for each per-episode array of ``TrialResult.extra`` (e.g. merges).

A trial that did not produce episodes (``status`` ``failed`` or ``refused``) is one row with a
null ``episode`` and null metrics; ``message`` holds the one-line error.

File metadata: ``vqe.run_key``; ``vqe.key_version``; ``vqe.key`` (canonical JSON of the hashed
parameters); ``vqe.config`` (canonical JSON of every leaf of the resolved configuration but the
execution keys and ``trials``: provenance); ``vqe.swept``; ``vqe.schema_version``.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import Any

import numpy as np
import pyarrow as pa

from vqe.records.keys import KEY_VERSION, param_types
from vqe.result import EPISODE_COLUMNS

STATUS_OK = "ok"  # the trial ran; one row per episode
STATUS_REFUSED = "refused"  # the value store refused to allocate (MemoryBudgetError): a result
STATUS_FAILED = "failed"  # the trial raised (or its worker died); recomputed by the next run
DONE_STATUSES = frozenset({STATUS_OK, STATUS_REFUSED})  # deterministic outcomes: never rerun

SNAPSHOT_KEPT = "kept"  # the trial's snapshot was written (a missing one is lost: rerun)
SNAPSHOT_NONE = "none"  # no snapshot was ever written for the trial (not an error)

SCHEMA_VERSION = "2"
META_RUN_KEY = b"vqe.run_key"
META_KEY_VERSION = b"vqe.key_version"  # the rule that made run_key (vqe.records.keys)
META_KEY = b"vqe.key"  # canonical JSON of the parameters run_key hashes
META_CONFIG = b"vqe.config"  # canonical JSON of every leaf of the resolved configuration
META_SWEPT = b"vqe.swept"  # JSON list of the dotted keys the sweep varied or set
META_VERSION = b"vqe.schema_version"

_ARROW = {int: pa.int64(), float: pa.float64(), str: pa.string(), bool: pa.bool_()}

CORE_FIELDS = [
    pa.field("experiment", pa.string(), nullable=False),
    pa.field("run_key", pa.string(), nullable=False),
    pa.field("trial", pa.int32(), nullable=False),
    pa.field("seed", pa.uint64(), nullable=False),
    pa.field("episode", pa.int32()),
    pa.field("rewards", pa.int64()),
    pa.field("wall_hits", pa.int64()),
    pa.field("n_states", pa.int64()),
    pa.field("store_bytes", pa.int64()),
    pa.field("seconds", pa.float64()),
    pa.field("status", pa.string(), nullable=False),
    pa.field("message", pa.string(), nullable=False),
    pa.field("key_version", pa.int32(), nullable=False),
    pa.field("snapshot", pa.string(), nullable=False),
]
CORE_NAMES = [f.name for f in CORE_FIELDS]
METRIC_NAMES = [n for n in EPISODE_COLUMNS if n != "episode"]


RENAMED = {"seed": "sweep_seed", "budget.name": "budget"}


def param_column(dotted: str) -> str:
    """The Parquet column of a hashed config key (see RENAMED)."""
    return RENAMED.get(dotted, dotted)


@functools.cache
def param_field(dotted: str) -> pa.Field:
    """The typed column of a config key (a leaf of vqe.records.keys.param_types)."""
    return pa.field(param_column(dotted), _ARROW[param_types()[dotted]], nullable=False)


def param_fields(keys: Iterable[str] | None = None) -> list[pa.Field]:
    """One typed field per config key of ``keys`` (default: every leaf), sorted by column name
    (``experiment`` is already a core column)."""
    keys = param_types() if keys is None else keys
    return sorted((param_field(k) for k in keys if k != "experiment"), key=lambda f: f.name)


def schema(extra: dict[str, np.dtype] | None = None, metadata: dict | None = None,
           params: Iterable[str] | None = None) -> pa.Schema:
    """Core + parameter (``params``' keys; default every leaf) + ``extra.<name>`` fields
    (extras sorted by name)."""
    fields = CORE_FIELDS + param_fields(params)
    for name in sorted(extra or {}):
        fields.append(pa.field(f"extra.{name}", pa.from_numpy_dtype(np.dtype(extra[name]))))
    return pa.schema(fields, metadata=metadata)


@functools.lru_cache(maxsize=16)  # the points in flight at once; a few MB at most
def _param_arrays(params: tuple[tuple[str, Any], ...], n: int) -> dict[str, pa.Array]:
    """The constant parameter columns of ``n`` rows (the same for every trial of a point, so
    built once per point: ~75 small arrays were most of the cost of a trial's rows)."""
    return {param_column(k): pa.array([v] * n, param_field(k).type)
            for k, v in params if k != "experiment"}


def trial_table(
    *,
    experiment: str,
    run_key: str,
    params: dict[str, Any],
    trial: int,
    seed: int,
    status: str,
    message: str = "",
    episodes: dict[str, np.ndarray] | None = None,
    extra: dict[str, np.ndarray] | None = None,
    snapshot: str | None = None,
) -> pa.Table:
    """The rows of one trial. ``episodes`` maps EPISODE_COLUMNS to equal-length arrays (ok);
    for a failed or refused trial it is None and the trial is one row with null metrics.
    ``params``: the point's parameter columns (vqe.records.keys.column_params); ``snapshot``:
    SNAPSHOT_KEPT | SNAPSHOT_NONE, by default kept for an ok trial, none for the others."""
    extra = extra or {}
    n = len(episodes["episode"]) if episodes is not None else 1
    if snapshot is None:
        snapshot = SNAPSHOT_KEPT if status == STATUS_OK else SNAPSHOT_NONE
    sch = schema({k: np.asarray(v).dtype for k, v in extra.items()}, params=params)
    cols: dict[str, pa.Array] = {
        "experiment": pa.array([experiment] * n, pa.string()),
        "run_key": pa.array([run_key] * n, pa.string()),
        "trial": pa.array(np.full(n, trial, np.int32)),
        "seed": pa.array(np.full(n, seed, np.uint64)),
        "status": pa.array([status] * n, pa.string()),
        "message": pa.array([message] * n, pa.string()),
        "key_version": pa.array(np.full(n, KEY_VERSION, np.int32)),
        "snapshot": pa.array([snapshot] * n, pa.string()),
    }
    for name in ["episode", *METRIC_NAMES]:
        typ = sch.field(name).type
        if episodes is None:
            cols[name] = pa.nulls(n, typ)
        else:
            values = np.asarray(episodes[name])
            if len(values) != n:
                raise ValueError(f"episode column {name} has {len(values)} rows, expected {n}")
            cols[name] = pa.array(values.astype(typ.to_pandas_dtype(), copy=False), typ)
    cols.update(_param_arrays(tuple(params.items()), n))
    for name, values in extra.items():
        typ = sch.field(f"extra.{name}").type
        cols[f"extra.{name}"] = (
            pa.nulls(n, typ) if episodes is None else pa.array(np.asarray(values), typ)
        )
    return pa.Table.from_arrays([cols[f.name] for f in sch], schema=sch)
