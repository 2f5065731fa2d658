"""The Parquet schema of the run records, version 3: one schema for every file of a results dir.

Every point file (``runs/<experiment>/<run_key>.parquet``, one row per (trial, episode) of one
sweep point) holds exactly the columns of :func:`declared`, in its order and with its types, and
a value a row does not have is a null. So every reader's one-line default (pandas, polars,
pyarrow's dataset, dask, DuckDB) reads every column of a whole ``runs/`` folder, and a file read
alone has them too. Column names are identifiers (letters, digits, ``_``): ``df.query`` and SQL
use them unquoted. Columns, in order:

- core: ``experiment, run_key, trial, seed, episode, rewards, wall_hits, n_states, store_bytes,
  seconds, status, message, key_version, snapshot`` (``seed`` is the trial's derived 64-bit
  seed, see vqe.seeding; ``seconds`` is wall-clock per episode; ``key_version`` is the rule that
  made ``run_key``, :data:`vqe.records.keys.KEY_VERSION`; ``snapshot`` says whether the trial's
  final snapshot was kept (``kept``) or never written (``none``: a trial that did not run, or
  records shipped without their snapshots), so a kept snapshot that is missing or unreadable can
  be told from one that never existed);
- provenance (:data:`PROVENANCE_NAMES`, null where unknown, e.g. records made before schema 3):
  ``finished_at`` (UTC, microseconds: when the driver received the trial's result),
  ``git_commit`` (the checkout's ``HEAD`` then) and ``git_dirty`` (it had uncommitted changes);
- parameters: one column per configuration key (every leaf of vqe.config but the execution keys
  and ``trials``: vqe.records.keys.param_types), named by :func:`column_name`: the dotted key
  with ``_`` for ``.`` (``store.n`` is ``store_n``, ``store.adapt.merge_min_added`` is
  ``store_adapt_merge_min_added``), except the sweep's base seed (config ``seed``), which is
  ``sweep_seed`` (``seed`` is the trial's), and ``budget.name``, which is ``budget`` (thesis |
  quick | custom). A key the point's trial reads (vqe.reads) holds its value, at its default
  too; a key it does not read is null (``nn_dims`` of a Q-Table run). Sorted by name;
- extras: ``extra_<name>`` for every per-episode extra a trial can return
  (:data:`EXTRA_TYPES`: the adaptive stores' and chapter 3's benchmark's), null where the trial
  returned none. Sorted by name.

A trial that did not produce episodes (``status`` ``failed`` or ``refused``) is one row with a
null ``episode`` and null metrics; ``message`` holds the one-line error.

File metadata: ``vqe.run_key``; ``vqe.key_version``; ``vqe.key`` (canonical JSON of the hashed
parameters); ``vqe.config`` (canonical JSON of every leaf of the resolved configuration but the
execution keys and ``trials``: provenance); ``vqe.swept``; ``vqe.schema_version``
(:data:`SCHEMA_VERSION`). Version 2 (files under ``runs/experiment=<id>/``, dotted column names,
only the read keys and the trial's own extras as columns) and 1 are upgraded in place by
``python -m vqe.records.migrate RESULTS_DIR``.
"""

from __future__ import annotations

import datetime
import functools
import keyword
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

SCHEMA_VERSION = "3"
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

TIMESTAMP = pa.timestamp("us", tz="UTC")
PROVENANCE_FIELDS = [
    pa.field("finished_at", TIMESTAMP),
    pa.field("git_commit", pa.string()),
    pa.field("git_dirty", pa.bool_()),
]
PROVENANCE_NAMES = [f.name for f in PROVENANCE_FIELDS]
# Columns that say when and where a trial ran, not what it computed: two runs of one
# configuration and seed agree in every other column but ``seconds``.
RUN_CONTEXT_NAMES = ("seconds", *PROVENANCE_NAMES)

# Every per-episode extra a trial can return (TrialResult.extra) and its type: the adaptive
# stores (vqe.adapt.runner.AdaptiveRun.extra), chapter 3's benchmark (vqe.nn.bench.run_trial,
# its EXTRA_COLUMNS with the dtypes of its COLUMNS) and the episodic tasks
# (vqe.episodes.EPISODE_EXTRAS). tests/test_records_readers.py checks the
# real trials against this list; an undeclared extra is refused by trial_table.
EXTRA_TYPES: dict[str, np.dtype] = {name: np.dtype(t) for name, t in {
    "added": np.int64,  # VQEs added during the episode
    "merged": np.int64,  # VQEs merged away during the episode
    "over_integration": np.float64,  # mean over-integration share of its merge rounds (null: none)
    "stage": np.int16,  # adaptation stage at the episode's end
    "voted": np.int8,  # an episodic task's adaptive store: 1 when the episode's STVs counted
    "build_s": np.float64,  # seconds to build the index (median of repeats)
    "query_s": np.float64,  # seconds per query
    "bytes": np.int64,  # bytes the index holds
    "recall": np.float64,  # share of queries answered with the exact nearest distance
    "index_agree": np.float64,  # share of queries answered with brute force's site
    "fallback_frac": np.float64,  # LSH: share of queries answered by the fallback scan
    "candidates": np.float64,  # LSH: mean candidates per query
    "rss_bytes": np.int64,  # resident bytes the build added (-1: not measured)
    "peak_rss_bytes": np.int64,  # peak resident bytes during the build (-1: not measured)
    "n_queries": np.int64,  # queries per timing
    "repeats": np.int64,  # timing repeats run
    # the episodic tasks (vqe.episodes; docs/gym.md)
    "episode_return": np.float64,  # sum of the episode's rewards
    "steps": np.int64,  # steps the episode took
    "terminated": np.int8,  # 1: it ended in a terminal state; 0: truncated (time limit)
    "clipped": np.int64,  # observations clipped to the observation box
}.items()}

RENAMED = {"seed": "sweep_seed", "budget.name": "budget"}
EXTRA_PREFIX = "extra_"


def column_name(dotted: str) -> str:
    """The Parquet column of a configuration key: ``store.n`` -> ``store_n`` (see RENAMED)."""
    return RENAMED.get(dotted, dotted.replace(".", "_"))


def extra_column(name: str) -> str:
    """The Parquet column of a per-episode extra: ``merged`` -> ``extra_merged``."""
    return f"{EXTRA_PREFIX}{name}"


@functools.cache
def config_keys() -> dict[str, str]:
    """``{column: dotted configuration key}`` of every parameter column (the inverse of
    :func:`column_name`)."""
    return {column_name(k): k for k in param_types() if k != "experiment"}


@functools.cache
def param_field(dotted: str) -> pa.Field:
    """The typed, nullable column of a configuration key (a leaf of param_types)."""
    return pa.field(column_name(dotted), _ARROW[param_types()[dotted]])


def param_fields() -> list[pa.Field]:
    """One typed field per configuration key, sorted by column name (``experiment`` is a core
    column)."""
    return sorted((param_field(k) for k in config_keys().values()), key=lambda f: f.name)


def extra_fields() -> list[pa.Field]:
    """One typed field per declared extra, sorted by column name."""
    return [pa.field(extra_column(n), pa.from_numpy_dtype(EXTRA_TYPES[n]))
            for n in sorted(EXTRA_TYPES)]


@functools.cache
def declared() -> pa.Schema:
    """The schema of every point file of :data:`SCHEMA_VERSION` (no metadata)."""
    sch = pa.schema(CORE_FIELDS + PROVENANCE_FIELDS + param_fields() + extra_fields())
    bad = [n for n in sch.names if not n.isidentifier() or keyword.iskeyword(n)]
    if bad or len(set(sch.names)) != len(sch.names):
        raise AssertionError(f"column names must be distinct identifiers: {bad}")
    return sch


@functools.lru_cache(maxsize=16)  # the points in flight at once; a few MB at most
def _param_arrays(params: tuple[tuple[str, Any], ...], n: int) -> dict[str, pa.Array]:
    """The parameter columns of ``n`` rows, nulls for the keys not in ``params`` (the same for
    every trial of a point, so built once per point)."""
    values = dict(params)
    return {f.name: pa.array([values[k]] * n, f.type) if k in values else pa.nulls(n, f.type)
            for k, f in ((k, param_field(k)) for k in config_keys().values())}


def _provenance(n: int, finished_at: datetime.datetime | None, git_commit: str | None,
                git_dirty: bool | None) -> dict[str, pa.Array]:
    if finished_at is not None and finished_at.tzinfo is None:
        raise ValueError("finished_at must be timezone-aware (UTC)")
    return {"finished_at": pa.array([finished_at] * n, TIMESTAMP),
            "git_commit": pa.array([git_commit] * n, pa.string()),
            "git_dirty": pa.array([git_dirty] * n, pa.bool_())}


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
    finished_at: datetime.datetime | None = None,
    git_commit: str | None = None,
    git_dirty: bool | None = None,
) -> pa.Table:
    """The rows of one trial, in the :func:`declared` schema. ``episodes`` maps
    EPISODE_COLUMNS to equal-length arrays (ok); for a failed or refused trial it is None and
    the trial is one row with null metrics. ``params``: the point's parameter columns as
    ``{dotted key: value}`` (vqe.records.keys.column_params; the other keys are null);
    ``extra``: ``{name: per-episode array}`` of EXTRA_TYPES names (ValueError for another name
    or a value its type cannot hold; a NaN is recorded as null, the absent value);
    ``snapshot``: SNAPSHOT_KEPT | SNAPSHOT_NONE, by default kept for an ok trial, none for the
    others; the provenance columns are null when not given."""
    extra = extra or {}
    unknown = sorted(set(extra) - set(EXTRA_TYPES))
    if unknown:
        raise ValueError(f"extra {unknown[0]!r} is not declared in vqe.records.schema.EXTRA_TYPES")
    n = len(episodes["episode"]) if episodes is not None else 1
    if snapshot is None:
        snapshot = SNAPSHOT_KEPT if status == STATUS_OK else SNAPSHOT_NONE
    sch = declared()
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
    cols.update(_provenance(n, finished_at, git_commit, git_dirty))
    cols.update(_param_arrays(tuple((k, v) for k, v in params.items() if k != "experiment"), n))
    for name in EXTRA_TYPES:
        typ = sch.field(extra_column(name)).type
        values = extra.get(name) if episodes is not None else None
        cols[extra_column(name)] = (pa.nulls(n, typ) if values is None
                                    else _exact_array(np.asarray(values), typ, name))
    return pa.Table.from_arrays([cols[f.name] for f in sch], schema=sch)


def _exact_array(values: np.ndarray, typ: pa.DataType, name: str) -> pa.Array:
    """``values`` as an array of ``typ`` (NaN as null); ValueError if the cast would change a
    value."""
    arr = pa.array(values, from_pandas=True)
    try:
        return arr.cast(typ, safe=True)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as err:
        raise ValueError(f"extra {name!r}: its values do not fit {typ} ({err})") from err

