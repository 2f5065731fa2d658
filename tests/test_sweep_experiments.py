"""Every experiment config runs end to end (``python -m vqe -m +experiment=<id>``) at a tiny
budget: its quick grid, 2 episodes of 300 turns (ch3_nn: its own one-episode budget), 1 trial;
records and MLflow runs per point."""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from test_configs import EXPERIMENTS, sweep_points

from vqe.sweep.points import dedupe

TINY = ("budget=quick", "budget.episodes=2", "budget.turns=300", "trials=1",
        "launcher.backend=serial", "launcher.progress=false")
NO_TURNS = frozenset({"ch3_nn"})  # its trial is a search benchmark of one episode; turns are unused


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return tmp_path_factory.mktemp("experiments")  # one results_dir, as users have


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_runs_at_a_tiny_budget(name, results, monkeypatch):
    from mlflow.tracking import MlflowClient

    from vqe.app import main

    monkeypatch.setattr(sys, "argv", ["vqe"])
    tiny = [a for a in TINY if name not in NO_TURNS or not a.startswith("budget.")]
    assert main(["-m", f"+experiment={name}", f"results_dir={results}", *tiny]) == 0
    # an adaptive store of beyond_* ignores store.n: its repeated points run once (dedupe)
    points = dedupe(sweep_points(f"+experiment={name}", f"results_dir={results}", *tiny))
    episodes = points[0].cfg.budget.episodes
    files = sorted(Path(results, "runs", name).glob("*.parquet"))
    assert sorted(f.stem for f in files) == sorted(p.run_key for p in points)
    for f in files:
        table = pq.read_table(f)
        status = set(table["status"].to_pylist())
        assert status <= {"ok", "refused"}, (f, status)
        if status == {"ok"}:
            assert table["episode"].to_pylist() == list(range(episodes))
    client = MlflowClient(f"sqlite:///{results}/mlflow.db")
    exp = client.get_experiment_by_name(name)
    children = client.search_runs([exp.experiment_id], "tags.`vqe.role` = 'point'",
                                  max_results=1000)
    assert sorted(r.data.tags["vqe.run_key"] for r in children) == sorted(
        p.run_key for p in points)
