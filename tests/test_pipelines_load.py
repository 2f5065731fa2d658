"""The loader reads records back into the tidy frame: here the synthetic records, written in the
layout of schema 2 (``runs/experiment=<id>/``, dotted names, the union of the files' columns),
which the loader still reads, renamed to today's names (tests/test_records_readers.py reads a
results dir of today's schema written by the driver)."""

import numpy as np
import pandas as pd
import pytest
import synthetic

from pipelines import load

pytestmark = pytest.mark.filterwarnings("ignore:.*older schema:UserWarning")
EXPS = ("ch2_qblock", "ch4_lattice", "ch6_m1_addition", "ch7_integration")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    root = tmp_path_factory.mktemp("records")
    frame = synthetic.make_records(trials=3, episodes=4, experiments=EXPS)
    synthetic.write_records(frame, root)
    synthetic.write_snapshots(frame, root)
    return root, frame


def test_round_trip_keeps_every_row_and_value(written):
    root, frame = written
    df = load.load_records(root)
    assert len(df) == len(frame)
    assert sorted(df["experiment"].unique()) == sorted(EXPS)
    key = ["experiment", "run_key", "trial", "episode"]
    a = df.sort_values(key).reset_index(drop=True)
    b = load.tidy(frame).sort_values(key).reset_index(drop=True)
    for col in ("rewards", "n_states", "seconds", "store_n", "env_n_baits"):
        np.testing.assert_allclose(a[col].to_numpy(float), b[col].to_numpy(float))
    assert (a["run_key"] == b["run_key"]).all()


def test_columns_are_the_union_of_the_files_under_todays_names(written):
    root, _ = written
    with pytest.warns(UserWarning, match="older schema.*vqe.records.migrate"):
        df = load.load_records(root)
    assert {"store_n", "env_n_baits", "env_moving", "store_name"} <= set(df.columns)
    assert not [c for c in df.columns if "." in c]
    ch4 = df[df["experiment"] == "ch4_lattice"]
    assert ch4["env_n_baits"].isna().all() and ch4["store_n"].notna().all()


def test_tidy_renames_dotted_columns_and_fills_one_from_the_other():
    frame = pd.DataFrame({"experiment": ["a", "a"], "run_key": ["k", "k"], "trial": [0, 1],
                          "episode": [0, 0], "store.n": [3, None], "store_n": [None, 5.0],
                          "extra.merged": [1, 2]})
    df = load.tidy(frame)
    assert df["store_n"].tolist() == [3, 5] and df["extra_merged"].tolist() == [1, 2]
    assert "store.n" not in df and "extra.merged" not in df


def test_one_experiment_and_missing_ones(written, tmp_path):
    root, _ = written
    only = load.load_records(root, "ch4_lattice")
    assert set(only["experiment"]) == {"ch4_lattice"}
    assert load.load_records(root, "ch5_m1_noise").empty
    assert load.load_records(tmp_path / "nowhere").empty
    assert load.experiments(root) == sorted(EXPS)


def test_experiment_frame_prefers_thesis_budget():
    thesis = synthetic.make_records(trials=2, episodes=2, experiments=["ch4_lattice"])
    quick = synthetic.make_records(trials=2, episodes=2, experiments=["ch4_lattice"],
                                   budget="quick")
    both = load.tidy(pd.concat([quick, thesis]))
    sub, used = load.experiment_frame(both, "ch4_lattice")
    assert used == "thesis" and set(sub["budget"]) == {"thesis"}
    sub, used = load.experiment_frame(both, "ch4_lattice", "quick")
    assert used == "quick" and len(sub) == len(quick)
    assert load.experiment_frame(both, "ch7_integration")[1] == ""


def test_summary_counts_failed_trials(written):
    root, _ = written
    s = load.summary(load.load_records(root)).set_index("experiment")
    # synthetic Q-Table is refused at dims 10..40 (16 points) x 3 trials
    assert s.loc["ch2_qblock", "refused"] == 16 * 3 and s.loc["ch2_qblock", "failed"] == 0
    assert s.loc["ch4_lattice", "trials"] == 2 * 3
    assert s.loc["ch4_lattice", "episodes"] == 4


def test_snapshots_are_found_and_loaded(written):
    root, frame = written
    snaps = load.find_snapshots(root)
    assert set(snaps["experiment"]) == {"ch6_m1_addition", "ch7_integration"}
    row = snaps.iloc[0]
    assert row["path"] == load.snapshot_path(root, row["experiment"], row["run_key"],
                                             row["trial"])
    arrays = load.load_snapshot(row["path"])
    assert {"sites", "q", "visits", "origin", "stage", "obs_low", "obs_high"} <= set(arrays)
    params = load.run_params(load.load_records(root), row["run_key"])
    assert params["experiment"] == row["experiment"] and "store_name" in params


def test_mlflow_without_a_store_is_empty(tmp_path):
    assert load.load_mlflow_runs(tmp_path).empty


def test_synthetic_run_keys_are_the_project_s(written):
    """The fixture keys each point as a sweep does (vqe.records.keys, rule 2): a Q-Table point
    of ch4_lattice built by hand has the same key, and every point has its own."""
    from vqe.config import EnvConfig, RunConfig, StoreConfig
    from vqe.records.keys import run_key

    _, frame = written
    points = frame.groupby("run_key")[["experiment", "store.name", "store.n", "env.n_baits"]]
    assert points.nunique(dropna=False).max().max() == 1  # one point per key
    assert frame["run_key"].str.fullmatch("[0-9a-f]{16}").all()
    cfg = RunConfig(experiment="ch4_lattice", env=EnvConfig(name="baitworld", n_actions=3,
                                                            n_baits=2),
                    store=StoreConfig(name="lattice", n=15))
    ch4 = frame[(frame["experiment"] == "ch4_lattice") & (frame["store.n"] == 15)]
    assert set(ch4["run_key"]) == {run_key(cfg)}
