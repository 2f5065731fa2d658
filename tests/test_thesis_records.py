"""results/thesis is an ordinary results dir (issue 14 item 2, issue 16 item 2): the driver's
layout and schema, rule-2 keys, records without snapshots that count as recorded. Rerunning a
thesis experiment at the thesis budget against it runs nothing; asking for 12 trials runs only
the two new ones."""

from __future__ import annotations

import shutil
from pathlib import Path

import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from test_configs import EXPERIMENTS, sweep_points

from vqe.records.keys import KEY_VERSION
from vqe.records.parquet import completed, read_point
from vqe.records.paths import RecordPaths
from vqe.records.schema import declared
from vqe.sweep import run_sweep
from vqe.sweep.driver import plan

THESIS = Path(__file__).resolve().parents[1] / "results" / "thesis"
THESIS_EXPERIMENTS = tuple(e for e in EXPERIMENTS if e.startswith("ch"))  # the thesis's own
# Experiments whose thesis row changed after results/thesis was made, until they are rerun
# there: the overrides that give the row the shipped records were made with (none now).
SHIPPED_ROWS: dict[str, tuple[str, ...]] = {}


def fail_if_called(cfg, trial):
    raise AssertionError(f"trial {trial} ran: results/thesis should have it")


@pytest.fixture(params=["ch6_m1_addition", "ch5_m2_noise"])
def copied(request, tmp_path):
    """One shipped experiment's records, copied into a fresh results dir."""
    name = request.param
    shutil.copytree(THESIS / "runs" / name, tmp_path / "runs" / name)
    return name, tmp_path


def test_a_thesis_experiment_rerun_against_its_records_runs_nothing(copied):
    name, root = copied
    points = sweep_points(f"+experiment={name}", "budget=thesis", f"results_dir={root}",
                          "launcher.tracking=false", "launcher.progress=false",
                          "launcher.backend=serial")
    assert plan(points) == {p.run_key: [] for p in points}
    summary = run_sweep(points, trial_fn=fail_if_called)
    assert summary.trials_run == 0 and summary.points_before == len(points)
    assert "sweep: every point is recorded: nothing to run" in summary.lines()
    assert not (root / "snapshots").exists()  # never kept, and nothing was recomputed
    more = sweep_points(f"+experiment={name}", "budget=thesis", f"results_dir={root}",
                        "trials=12")
    assert plan(more) == {p.run_key: [10, 11] for p in more}


def test_results_thesis_holds_one_rule_2_file_per_point():
    paths = RecordPaths.of(THESIS)
    assert sorted(p.name for p in paths.runs_root.iterdir()) == sorted(THESIS_EXPERIMENTS)
    assert not paths.legacy_runs()
    schemas = set()
    for name in THESIS_EXPERIMENTS:
        files = sorted(paths.runs(name).glob("*.parquet"))
        keys = {p.run_key for p in sweep_points(f"+experiment={name}", "budget=thesis",
                                                *SHIPPED_ROWS.get(name, ()))}
        assert {f.stem for f in files} == keys, name  # every point of the sweep, no other
        for f in files:  # the declared schema, or one that lacks only columns declared later
            schema = pq.read_schema(f)
            schemas.add(schema.remove_metadata())
            done = completed(schema.empty_table().replace_schema_metadata(schema.metadata))
            assert done.schema.equals(declared(), check_metadata=False), f
        sample = read_point(files[0], files[0].stem)
        assert sample.schema.metadata[b"vqe.schema_version"] == b"3"
        assert set(sample["key_version"].to_pylist()) == {KEY_VERSION}
        assert set(sample["budget"].to_pylist()) == {"thesis"}
        ok = sample.filter(pc.equal(sample["status"], "ok"))
        assert set(ok["snapshot"].to_pylist()) <= {"none"}  # the snapshots are not shipped
    assert len(schemas) == 1  # one schema in every file: every reader reads the folder whole
    assert not (THESIS / "snapshots").exists()


def test_results_thesis_ships_the_timings_of_the_one_run_that_made_its_records():
    """timings.json (vqe.records.timings) of the `make thesis` run behind results/thesis: every
    thesis experiment's wall seconds, their sum as total_s, under the hour of issue 17; the
    commit it names (short) is the one every shipped record names (in full)."""
    import json

    timings = json.loads((THESIS / "timings.json").read_text())
    assert timings["budget"] == "thesis"
    assert set(timings["experiments"]) == set(THESIS_EXPERIMENTS)
    assert timings["total_s"] == pytest.approx(sum(timings["experiments"].values()), abs=0.05)
    assert 0 < timings["total_s"] < 3600
    commits = set()
    for name in THESIS_EXPERIMENTS:
        for f in RecordPaths.of(THESIS).runs(name).glob("*.parquet"):
            commits |= set(pq.read_table(f, columns=["git_commit"])["git_commit"].to_pylist())
    assert len(commits) == 1 and commits.pop().startswith(timings["commit"])
