"""Read the records (docs/design.md, "Record layout") into one tidy pandas frame.

The tidy frame has one row per (experiment, run_key, trial, episode) and the columns of the
records (vqe.records.schema, version 3; the same names any Parquet reader sees):

- keys: ``experiment, run_key, trial, seed, episode``;
- metrics: ``rewards, wall_hits, n_states, store_bytes, seconds`` (vqe.result.EPISODE_COLUMNS);
- bookkeeping: ``status`` ("ok" for a trial that ran; anything else is a failure whose reason is
  in ``message``, e.g. the Q-Table's memory refusal), ``message``, ``budget`` (thesis | quick |
  custom), ``key_version``, ``snapshot``, and the provenance ``finished_at, git_commit,
  git_dirty``;
- every configuration key as its column (``store_n``, ``env_n_actions``, ...:
  vqe.records.schema.column_name; null where the point's trial does not read it) and the
  per-episode extras ``extra_<name>``.

Chapter 3 (nearest-neighbour search) rows carry their measurements as extras (pipelines.ch3
reads them under bare names: ``method, n_sites, dims, build_s, query_s, bytes, recall``). The
frame equals what pandas, polars, pyarrow, dask or DuckDB read from ``<results>/runs`` (rows
sorted, dtypes normalised by :func:`tidy`). A results dir not migrated yet (folders
``runs/experiment=<id>/``, schema versions 1 and 2, dotted column names) is read too, with its
columns renamed to today's names and a warning that ``python -m vqe.records.migrate`` upgrades
it; a frame built in memory with dotted names (``store.n``) is renamed the same way by tidy.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from vqe.records.paths import LEGACY_PREFIX, RecordPaths
from vqe.records.schema import RENAMED, config_keys, declared

KEYS = ("experiment", "run_key", "trial", "seed", "episode")
METRICS = ("rewards", "wall_hits", "n_states", "store_bytes", "seconds")
BOOKKEEPING = ("status", "message", "budget")
NN_COLUMNS = ("method", "n_sites", "dims", "build_s", "query_s", "bytes", "recall")
OK = "ok"  # vqe.records.schema.STATUS_OK
REFUSED = "refused"  # the value store refused to allocate (a result, not a failure)
BUDGET_ORDER = ("thesis", "full", "quick")  # preferred first (full: the beyond_* experiments)


def runs_dir(results: str | Path) -> Path:
    """The Parquet dataset root ``<results>/runs``."""
    return RecordPaths.of(results).runs_root


def _point_files(results: str | Path) -> list[tuple[str, Path]]:
    """(experiment, file) of every point file, today's layout and the old one."""
    paths = RecordPaths.of(results)
    old = [(d.name[len(LEGACY_PREFIX):], f) for d in paths.legacy_runs()
           for f in sorted(d.glob("*.parquet"))]
    if old:
        warnings.warn(f"{paths.root}: {len(old)} point files of an older schema (runs/"
                      f"experiment=<id>/); python -m vqe.records.migrate {paths.root} upgrades "
                      f"them", stacklevel=3)
    return sorted(paths.point_files() + old)


def experiments(results: str | Path) -> list[str]:
    """Experiment ids that have at least one record file."""
    return sorted({e for e, _ in _point_files(results)})


def load_records(results: str | Path, experiment: str | list[str] | None = None) -> pd.DataFrame:
    """Load the records under ``results`` (or only ``experiment``) as the tidy frame.

    A missing results directory or experiment gives an empty frame with the key columns, so a
    pipeline can report "not run" instead of failing.
    """
    wanted = [experiment] if isinstance(experiment, str) else experiment
    files = [str(f) for e, f in _point_files(results) if wanted is None or e in wanted]
    if not files:
        return empty_frame()
    schemas = [pq.read_schema(f) for f in files]
    want = declared()
    if all(s.equals(want, check_metadata=False) for s in schemas):
        schema = want
    else:  # older files: the permissive union of their schemas (tidy renames their columns)
        schema = pa.unify_schemas(schemas, promote_options="permissive")
    table = ds.dataset(files, format="parquet", schema=schema).to_table()
    return tidy(table.to_pandas())


def empty_frame() -> pd.DataFrame:
    """A tidy frame with no rows."""
    cols = list(KEYS) + list(METRICS) + list(BOOKKEEPING)
    return pd.DataFrame({c: pd.Series(dtype=object) for c in cols})


def query_name(column: str) -> str:
    """Today's name of a column of an older record or a frame built with dotted names:
    ``store.n`` -> ``store_n``, ``extra.merged`` -> ``extra_merged`` (vqe.records.schema)."""
    return column.replace(".", "_")


def param_columns(df: pd.DataFrame) -> list[str]:
    """The configuration-key columns of ``df`` but the two renamed ones (``budget``,
    ``sweep_seed``): the parameters a sweep point is told apart by."""
    keys = config_keys()
    return [c for c in df.columns if c in keys and c not in RENAMED.values()]


def _renamed(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with dotted column names replaced by today's (filling a column both name)."""
    dotted = [c for c in df.columns if "." in c]
    for col in dotted:
        new = query_name(col)
        df[new] = df[new].combine_first(df[col]) if new in df else df[col]
    return df.drop(columns=dotted)


def tidy(df: pd.DataFrame) -> pd.DataFrame:
    """Normalise a records frame (from disk or built in memory) to the tidy schema: today's
    column names, dtypes, rows sorted by experiment, run_key, trial, episode."""
    df = _renamed(df.copy())
    for col in ("experiment", "run_key", "status", "message", "budget"):
        if col not in df:
            df[col] = OK if col == "status" else ""
        df[col] = df[col].astype(object).where(df[col].notna(), "").astype(str)
    for col in ("trial", "seed", "episode"):
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce")
    for col in METRICS:
        if col not in df:
            df[col] = np.nan
        df[col] = pd.to_numeric(df[col], errors="coerce").astype(float)
    for col in df.columns:
        if (col in config_keys() or col.startswith("extra_")) and df[col].dtype == object:
            if any(isinstance(v, bool | np.bool_) for v in df[col].dropna()):
                continue
            converted = pd.to_numeric(df[col], errors="coerce")
            if converted.notna().sum() == df[col].notna().sum():
                df[col] = converted
    sort = [c for c in ("experiment", "run_key", "trial", "episode") if c in df]
    return df.sort_values(sort, kind="stable").reset_index(drop=True)


def experiment_frame(df: pd.DataFrame, experiment: str, budget: str | None = None
                     ) -> tuple[pd.DataFrame, str]:
    """Rows of one experiment at one budget, with all-null columns dropped.

    ``budget=None`` picks the first of BUDGET_ORDER present (thesis before quick). Returns the
    frame and the budget used ("" when the experiment has no rows).
    """
    if df.empty or "experiment" not in df:
        return df.iloc[0:0], ""
    sub = df[df["experiment"] == experiment]
    if sub.empty:
        return sub, ""
    present = list(dict.fromkeys(sub["budget"]))
    if budget is None:
        budget = next((b for b in BUDGET_ORDER if b in present), present[0])
    sub = sub[sub["budget"] == budget]
    return sub.dropna(axis=1, how="all").reset_index(drop=True), budget


def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Rows of trials that ran (status "ok") and carry an episode index."""
    mask = df["status"] == OK
    if "episode" in df:
        mask &= df["episode"].notna() & (df["episode"] >= 0)
    return df[mask]


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (experiment, budget): run points, trials, episodes, refused / failed trials."""
    cols = ["experiment", "budget", "runs", "trials", "episodes", "refused", "failed"]
    if df.empty:
        return pd.DataFrame(columns=cols)
    trials = (df.groupby(["experiment", "budget", "run_key", "trial"], dropna=False)
              .agg(status=("status", "first"), episodes=("episode", "nunique")).reset_index())
    out = trials.groupby(["experiment", "budget"]).agg(
        runs=("run_key", "nunique"), trials=("trial", "size"), episodes=("episodes", "max"),
        refused=("status", lambda s: int((s == REFUSED).sum())),
        failed=("status", lambda s: int(((s != OK) & (s != REFUSED)).sum())))
    return out.reset_index()[cols]


def snapshot_path(results: str | Path, experiment: str, run_key: str, trial: int) -> Path:
    """Where the final snapshot of one trial lives (docs/design.md)."""
    return (Path(results) / "snapshots" / f"experiment={experiment}" / run_key
            / f"trial-{int(trial)}.npz")


def find_snapshots(results: str | Path, run_key: str | None = None) -> pd.DataFrame:
    """Every snapshot file as rows (experiment, run_key, trial, path), optionally for one run."""
    root = Path(results) / "snapshots"
    rows = []
    pattern = f"experiment=*/{run_key}/trial-*.npz" if run_key else "experiment=*/*/trial-*.npz"
    for path in sorted(root.glob(pattern)):
        rows.append({"experiment": path.parent.parent.name.split("=", 1)[1],
                     "run_key": path.parent.name,
                     "trial": int(path.stem.split("-", 1)[1]), "path": path})
    return pd.DataFrame(rows, columns=["experiment", "run_key", "trial", "path"])


def load_snapshot(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a snapshot file (keys of vqe.result.Snapshot.arrays())."""
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def run_params(df: pd.DataFrame, run_key: str) -> dict:
    """The experiment, budget and swept parameters of one run point (first row of the run)."""
    rows = df[df["run_key"] == run_key]
    if rows.empty:
        return {}
    row = rows.iloc[0]
    keep = {"experiment", "budget", *param_columns(rows)}
    return {k: row[k] for k in rows.columns if k in keep and not _missing(row[k])}


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and np.isnan(value))


def load_mlflow_runs(results: str | Path) -> pd.DataFrame:
    """The MLflow runs of ``<results>/mlflow.db`` as a frame; empty if there is no store."""
    db = Path(results) / "mlflow.db"
    if not db.is_file():
        return pd.DataFrame()
    import mlflow  # slow import: only when asked for

    previous = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(f"sqlite:///{db.resolve()}")
    try:
        return mlflow.search_runs(search_all_experiments=True)
    finally:
        mlflow.set_tracking_uri(previous)
