"""Read the records (docs/design.md, "Record layout") into one tidy pandas frame.

The tidy frame has one row per (experiment, run_key, trial, episode) and these columns:

- keys: ``experiment, run_key, trial, seed, episode``;
- metrics: ``rewards, wall_hits, n_states, store_bytes, seconds`` (vqe.result.EPISODE_COLUMNS);
- bookkeeping: ``status`` ("ok" for a trial that ran; anything else is a failure whose reason is
  in ``message``, e.g. the Q-Table's memory refusal), ``message``, ``budget`` (thesis | quick);
- every swept parameter under its dotted key (``store.n``, ``env.n_actions``, ...).

Chapter 3 (nearest-neighbour search) rows carry their own columns (``method, n_sites, dims,
build_s, query_s, bytes, recall``); they go through the same loader. Files of different sweeps
hold different parameter columns, so the dataset's schema is the permissive union of the
files' schemas (a column absent from a file reads as null).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

KEYS = ("experiment", "run_key", "trial", "seed", "episode")
METRICS = ("rewards", "wall_hits", "n_states", "store_bytes", "seconds")
BOOKKEEPING = ("status", "message", "budget")
NN_COLUMNS = ("method", "n_sites", "dims", "build_s", "query_s", "bytes", "recall")
OK = "ok"  # vqe.records.schema.STATUS_OK
REFUSED = "refused"  # the value store refused to allocate (a result, not a failure)
BUDGET_ORDER = ("thesis", "quick")  # preferred first when an experiment holds both


def runs_dir(results: str | Path) -> Path:
    """The Parquet dataset root ``<results>/runs``."""
    return Path(results) / "runs"


def _experiment_dirs(results: str | Path) -> list[Path]:
    root = runs_dir(results)
    if not root.is_dir():
        return []
    return sorted(p for p in root.glob("experiment=*") if p.is_dir())


def experiments(results: str | Path) -> list[str]:
    """Experiment ids that have at least one record file."""
    return [p.name.split("=", 1)[1] for p in _experiment_dirs(results) if any(p.glob("*.parquet"))]


def load_records(results: str | Path, experiment: str | list[str] | None = None) -> pd.DataFrame:
    """Load the records under ``results`` (or only ``experiment``) as the tidy frame.

    A missing results directory or experiment gives an empty frame with the key columns, so a
    pipeline can report "not run" instead of failing.
    """
    wanted = [experiment] if isinstance(experiment, str) else experiment
    dirs = _experiment_dirs(results)
    if wanted is not None:
        dirs = [d for d in dirs if d.name.split("=", 1)[1] in wanted]
    files = sorted(str(f) for d in dirs for f in d.glob("*.parquet"))
    if not files:
        return empty_frame()
    schema = pa.unify_schemas([pq.read_schema(f) for f in files], promote_options="permissive")
    if "experiment" not in schema.names:
        schema = schema.append(pa.field("experiment", pa.string()))
    dataset = ds.dataset(files, format="parquet", schema=schema,
                         partitioning=ds.partitioning(pa.schema([("experiment", pa.string())]),
                                                      flavor="hive"),
                         partition_base_dir=str(runs_dir(results)))
    return tidy(dataset.to_table().to_pandas())


def empty_frame() -> pd.DataFrame:
    """A tidy frame with no rows."""
    cols = list(KEYS) + list(METRICS) + list(BOOKKEEPING)
    return pd.DataFrame({c: pd.Series(dtype=object) for c in cols})


def tidy(df: pd.DataFrame) -> pd.DataFrame:
    """Normalise dtypes of a records frame (from disk or built in memory) to the tidy schema."""
    df = df.copy()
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
        if "." in col and df[col].dtype == object:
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
    keep = {"experiment", "budget"}
    return {k: row[k] for k in rows.columns
            if (k in keep or "." in k) and not (isinstance(row[k], float) and np.isnan(row[k]))}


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
