"""Hydra as its users use it (issue 16, item 4): every experiment under Hydra's basic sweeper and
hydra-optuna-sweeper, jobs arriving in batches through the vqe launcher (recorded, resumable),
each job's ``.hydra/config.yaml``, and ``experiment=<id>`` as well as ``+experiment=<id>``."""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
import yaml
from omegaconf import OmegaConf
from test_configs import EXPERIMENTS, sweep_points

from vqe.config import to_dict

SWEEPERS = {  # hydra/sweeper choice: the class Hydra instantiates
    "vqe": "hydra_plugins.vqe_sweep.vqe_sweep.VQESweeper",
    "basic": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper",
    "optuna": "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper",
}
# a quick experiment at a tiny budget: one point is well under a second
TINY = ("experiment=ch5_m2_noise", "budget=quick", "budget.episodes=2", "budget.turns=3000",
        "trials=1", "store.n=10", "launcher.backend=serial")


def test_every_experiment_gives_other_sweepers_its_grid():
    """The grid is the standard ``hydra.sweeper.params`` (the selected budget's
    ``budgets.<name>.grid``, which the vqe sweeper reads too: tests/test_configs.py), so Hydra's
    basic sweeper and Optuna's compose every experiment and see that grid."""
    from hydra import compose, initialize_config_dir

    from vqe.app import CONF_DIR, register

    register()
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        for name in EXPERIMENTS:
            main = "full" if name.startswith("beyond_") else "thesis"  # beyond_*: no thesis
            for sweeper, budget in (("basic", main), ("optuna", "quick")):
                cfg = compose("config", return_hydra_config=True, overrides=[
                    f"hydra/sweeper={sweeper}", f"budget={budget}", f"experiment={name}"])
                assert cfg.hydra.sweeper._target_ == SWEEPERS[sweeper]
                params = OmegaConf.to_container(cfg.hydra.sweeper.params, resolve=True)
                row = OmegaConf.to_container(cfg.budgets, resolve=True)[budget]["grid"]
                assert params == row and row, (name, budget)


def run(tmp_path, monkeypatch, *args) -> int:
    """``vqe -m ARGS`` in this process (vqe.app.main), from tmp_path."""
    from vqe.app import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["vqe"])
    return main(["-m", *args, f"results_dir={tmp_path / 'results'}"])


def point_files(results: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in sorted(results.glob("runs/*/*.parquet"))}


def sweep_dirs(results: Path) -> list[Path]:
    return sorted((results / "hydra" / "multirun").iterdir())


def test_the_basic_sweeper_in_batches_resumes_what_the_vqe_sweeper_recorded(
        tmp_path, monkeypatch, capsys):
    results = tmp_path / "results"
    args = (*TINY, "store.noise=0,1,2", "launcher.tracking=false")
    assert run(tmp_path, monkeypatch, *args) == 0
    first = point_files(results)
    expected = sweep_points(*args, f"results_dir={results}")
    assert sorted(first) == sorted(f"{p.run_key}.parquet" for p in expected)
    capsys.readouterr()
    assert run(tmp_path, monkeypatch, *args, "hydra/sweeper=basic",
               "hydra.sweeper.max_batch_size=2") == 0
    err = capsys.readouterr().err
    assert err.count("sweep: every point is recorded: nothing to run") == 2, err  # 2 batches
    assert point_files(results) == first
    # each job's folder keeps its configuration, as Hydra's own launchers do
    for sweep in sweep_dirs(results):
        tsv = [line.split("\t") for line in (sweep / "points.tsv").read_text().splitlines()]
        assert [num for num, _, _ in tsv] == ["0", "1", "2"]
        for (num, run_key, overrides), point in zip(tsv, expected, strict=True):
            assert run_key == point.run_key
            job = sweep / num / ".hydra"
            assert yaml.safe_load((job / "config.yaml").read_text()) == to_dict(point.cfg)
            assert yaml.safe_load((job / "overrides.yaml").read_text()) == overrides.split()


def mlflow_run_keys(results: Path) -> set[str]:
    """The run keys of the MLflow child runs in ``results/mlflow.db``."""
    from mlflow import MlflowClient

    client = MlflowClient(f"sqlite:///{results / 'mlflow.db'}")
    exp = client.get_experiment_by_name("ch5_m2_noise")
    runs = client.search_runs([exp.experiment_id], "tags.`vqe.run_key` != ''")
    return {r.data.tags["vqe.run_key"] for r in runs}


def objectives(results: Path) -> dict[float, float]:
    """``{learner.alpha: mean reward per episode}`` of every point, from its records."""
    out = {}
    for f in sorted(results.glob("runs/ch5_m2_noise/*.parquet")):
        t = pq.read_table(f)
        out[t.column("learner_alpha")[0].as_py()] = pc.mean(t.column("rewards")).as_py()
    return out


@pytest.mark.slow
def test_an_optuna_study_records_every_trial_and_resumes_from_the_records(
        tmp_path, monkeypatch, capsys):
    """A seeded Optuna study over learner.alpha (3 trials, batches of 2), run twice: the second
    run proposes the same points (same sampler seed, same values read back from the records)
    and computes nothing. Optuna's own storage (RDB) does not work with the SQLAlchemy 2 that
    MLflow needs (optuna < 3, which hydra-optuna-sweeper 1.3 requires): docs/sweeps.md."""
    results = tmp_path / "results"
    study = (*TINY, "store.noise=0", "hydra/sweeper=optuna", "hydra/sweeper/sampler=random",
             "hydra.sweeper.sampler.seed=7", "hydra.sweeper.n_trials=3", "hydra.sweeper.n_jobs=2",
             "hydra.sweeper.direction=maximize", "learner.alpha=interval(0.05,0.5)")
    assert run(tmp_path, monkeypatch, *study) == 0
    first = point_files(results)
    values = objectives(results)
    assert len(first) == len(values) == 3
    assert all(0.05 <= a <= 0.5 for a in values)
    (sweep,) = sweep_dirs(results)
    best = yaml.safe_load((sweep / "optimization_results.yaml").read_text())
    assert best["best_value"] == max(values.values())
    assert best["best_params"]["learner.alpha"] in values
    assert sorted(p.name for p in sweep.iterdir() if p.name.isdigit()) == ["0", "1", "2"]
    assert (sweep / "2" / ".hydra" / "config.yaml").is_file()
    assert mlflow_run_keys(results) == {f.removesuffix(".parquet") for f in first}
    capsys.readouterr()
    assert run(tmp_path, monkeypatch, *study) == 0
    err = capsys.readouterr().err
    assert err.count("sweep: every point is recorded: nothing to run") == 2, err
    assert "trials run: 0 ok" in err and ", 1 trials run" not in err
    assert point_files(results) == first
    again = yaml.safe_load((sweep_dirs(results)[-1] / "optimization_results.yaml").read_text())
    assert again == best


def test_experiment_with_and_without_the_plus_are_one_configuration(tmp_path, monkeypatch,
                                                                      capsys):
    from vqe.app import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["vqe"])
    shown = []
    for spelling in ("experiment=ch4_lattice", "+experiment=ch4_lattice"):
        assert main([spelling, "budget=quick", "--cfg", "job", "--resolve"]) == 0
        shown.append(capsys.readouterr().out)
    assert shown[0] == shown[1] and "experiment: ch4_lattice" in shown[0]
    assert "n_baits: 2" in shown[0]  # the experiment's own values
    assert list(tmp_path.iterdir()) == []


def test_the_dask_backend_without_dask_says_which_extra_to_install(tmp_path, monkeypatch,
                                                                     capsys):
    from vqe.app import main

    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["vqe"])
    for flags in ([], ["-m"]):
        assert main([*flags, "launcher.backend=dask", "launcher.address=tcp://127.0.0.1:8786",
                     f"results_dir={tmp_path / 'results'}"]) == 3
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines == ["vqe: error: launcher.backend=dask: Dask's distributed package is not "
                         "installed here: pip install 'vqe[dask]' (nothing was computed)"]
    assert list(tmp_path.iterdir()) == []
