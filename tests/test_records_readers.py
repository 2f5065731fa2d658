"""Every reader reads a results dir whole with its one-line default (issue 16 item 2).

A demo-sized results dir is written by the real command line (``python -m vqe -m``) in a tmp
dir: a few tiny points of ch2_qblock (bait world, Q-Table and Q-Block; the 10-D Q-Table is
refused: rows with a null episode), ch6_m1_addition (Model I, the addition method's extras,
and its lattice) and ch3_nn (the search benchmark's extras), plus a trial that fails (the
driver records it as one row of null metrics). pandas, polars, pyarrow's dataset, dask and
DuckDB each read ``runs/`` with the line docs/sweeps.md gives, and each must give what
``pipelines.load.load_records`` gives: the same rows, the same columns in the declared order,
the same values, nulls where a row has no value.
"""

from __future__ import annotations

import datetime
import math
import numbers
import sys

import dask.dataframe as dd
import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow.dataset as ds
import pytest

from pipelines.load import load_records
from vqe.config import RunConfig
from vqe.records.provenance import git_state
from vqe.records.schema import EXTRA_TYPES, config_keys, declared
from vqe.sweep import Point, run_sweep

TINY = ("budget=quick", "budget.episodes=2", "budget.turns=300", "trials=1",
        "launcher.backend=serial", "launcher.progress=false", "launcher.tracking=false")
SWEEPS = {
    "ch2_qblock": ("env.n_baits=1,5", *TINY),  # 10-D Q-Table: refused
    "ch6_m1_addition": ("env.moving=false", *TINY),
    "ch3_nn": ("nn.arrangement=lattice", "nn.n_sites=100", "nn.dims=2", "nn.query_kind=uniform",
               "nn.method=brute,lsh", "budget=quick", *TINY[3:]),  # one-episode budget
}
ORDER = ["experiment", "run_key", "trial", "episode"]


def fails(cfg, trial):
    raise ValueError(f"trial {trial} breaks on purpose")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    from vqe.app import main

    root = tmp_path_factory.mktemp("demo")
    argv, sys.argv = sys.argv, ["vqe"]
    start = datetime.datetime.now(datetime.UTC)
    try:
        for name, args in SWEEPS.items():
            assert main(["-m", f"+experiment={name}", f"results_dir={root}", *args]) == 0, name
    finally:
        sys.argv = argv
    cfg = RunConfig(experiment="faulty", trials=2, results_dir=str(root))
    cfg.budget.episodes, cfg.budget.turns = 2, 300
    cfg.launcher.backend, cfg.launcher.progress, cfg.launcher.tracking = "serial", False, False
    summary = run_sweep([Point(cfg, (), fails)], trial_fn=fails)
    assert summary.failed == 2
    return root, (start, datetime.datetime.now(datetime.UTC))


def cell(value):
    """One value, reader-neutral: None for every kind of missing, ints as int, instants in
    UTC."""
    if value is None or value is pd.NaT or value is pd.NA:
        return None
    if isinstance(value, float | np.floating) and math.isnan(value):
        return None
    if isinstance(value, datetime.datetime):
        return pd.Timestamp(value).tz_convert("UTC")
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return int(value) if float(value).is_integer() else float(value)
    return str(value)


def normalised(df: pd.DataFrame) -> dict[str, list]:
    df = df.sort_values(ORDER, na_position="first", kind="stable").reset_index(drop=True)
    return {c: [cell(v) for v in df[c].astype(object)] for c in df.columns}


READERS = {  # the one-line defaults of docs/sweeps.md, "Reading the records"
    "pandas": lambda runs: pd.read_parquet(runs),
    "polars": lambda runs: pl.read_parquet(runs).to_pandas(),
    "pyarrow": lambda runs: ds.dataset(runs).to_table().to_pandas(),
    "dask": lambda runs: dd.read_parquet(runs).compute(),
    "duckdb": lambda runs: duckdb.sql(f"FROM '{runs}/*/*.parquet'").df(),
}


@pytest.fixture
def reference(results):
    """The loader's frame, read anew for each test (a fraction of a second)."""
    root, _ = results
    return load_records(root)


def test_the_demo_dir_holds_every_kind_of_row(reference):
    df = reference
    assert sorted(df["experiment"].unique()) == ["ch2_qblock", "ch3_nn", "ch6_m1_addition",
                                                 "faulty"]
    assert set(df["status"]) == {"ok", "refused", "failed"}
    assert df.loc[df["status"] != "ok", "episode"].isna().all()
    add = df[df["store_name"] == "addition"]
    lattice = df[(df["experiment"] == "ch6_m1_addition") & (df["store_name"] == "lattice")]
    nn = df[df["experiment"] == "ch3_nn"]
    assert add["extra_added"].notna().all() and add["extra_stage"].notna().all()
    assert lattice["extra_added"].isna().all() and lattice["store_n"].eq(13).all()
    assert nn["extra_query_s"].notna().all() and nn["extra_added"].isna().all()
    assert sorted(nn["nn_method"]) == ["brute", "lsh"]
    assert nn["store_n"].isna().all() and df.loc[df["experiment"] == "ch6_m1_addition",
                                                 "nn_dims"].isna().all()
    assert list(df.columns) == declared().names


def test_provenance_of_every_row(results, reference):
    _, (start, end) = results
    df = reference
    when = pd.to_datetime(df["finished_at"], utc=True)
    assert when.between(pd.Timestamp(start), pd.Timestamp(end)).all()
    state = git_state()
    assert set(df["git_commit"].astype(object).where(df["git_commit"].notna(), None)) == {
        state["git_commit"]}


@pytest.mark.parametrize("reader", sorted(READERS))
def test_each_reader_reads_every_row_and_column_as_the_loader_does(results, reference, reader):
    root, _ = results
    got = READERS[reader](str(root / "runs"))
    assert list(got.columns) == declared().names, reader
    assert len(got) == len(reference)
    want, have = normalised(reference), normalised(got)
    for col in declared().names:
        assert have[col] == want[col], f"{reader}: column {col}"


def test_column_names_are_usable_unquoted_in_sql_and_df_query(results, reference):
    root, _ = results
    names = ", ".join(declared().names)
    con = duckdb.connect()
    rows = con.sql(f"SELECT {names} FROM '{root}/runs/*/*.parquet'").df()
    assert len(rows) == len(reference)  # .fetchall() would need pytz for finished_at
    ((mean,),) = con.sql(f"SELECT avg(rewards) FROM '{root}/runs/*/*.parquet' WHERE "
                         f"store_name = 'lattice' AND env_n_baits = 1 AND status = 'ok'"
                         ).fetchall()
    sub = reference.query("store_name == 'lattice' and env_n_baits == 1 and status == 'ok'")
    assert len(sub) == 2 and mean == pytest.approx(sub["rewards"].mean())
    assert len(pl.read_parquet(root / "runs").filter(pl.col("extra_merged").is_not_null())) == 2
    assert sorted(config_keys()[c] for c in ("store_n", "env_n_baits")) == ["env.n_baits",
                                                                          "store.n"]


def test_the_trials_extras_are_the_declared_ones():
    """The extras the producers return, with their dtypes, are EXTRA_TYPES (trial_table
    refuses an undeclared one; this catches a changed dtype)."""
    from vqe.nn.bench import COLUMNS, EXTRA_COLUMNS
    from vqe.trial import run_trial

    cfg = RunConfig()
    cfg.env.name, cfg.env.n_actions = "model1", 3
    cfg.store.name, cfg.store.adapt.target = "addition", 20
    cfg.budget.episodes, cfg.budget.turns = 1, 300
    adaptive = {k: v.dtype for k, v in run_trial(cfg, 0).extra.items()}
    bench = {k: np.dtype(COLUMNS[k]) for k in EXTRA_COLUMNS}
    task_cfg = RunConfig()
    task_cfg.env.name, task_cfg.budget.episodes = "mountaincar", 1
    task = {k: v.dtype for k, v in run_trial(task_cfg, 0).extra.items()}
    task_cfg.store.name = "addition"  # the adaptive stores on a task add `voted`
    task.update({k: v.dtype for k, v in run_trial(task_cfg, 0).extra.items()})
    assert adaptive.keys() | bench.keys() | task.keys() == EXTRA_TYPES.keys()
    assert {**adaptive, **bench, **task} == EXTRA_TYPES
