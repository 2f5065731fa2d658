"""conf/experiment/ch3_nn.yaml composes against the project's schema (RunConfig.nn) and runs one
quick point."""

from __future__ import annotations

import os

from omegaconf import OmegaConf

from vqe.nn.bench import COLUMNS, run_point

CONF = os.path.join(os.path.dirname(__file__), os.pardir, "conf")


def _compose(overrides):
    from hydra import compose, initialize_config_dir

    from vqe.app import register

    register()  # the project's schema, RunConfig with its nn group
    with initialize_config_dir(config_dir=os.path.abspath(CONF), version_base=None):
        return compose("config", overrides=overrides, return_hydra_config=True)


def _resolved(cfg) -> dict:
    """The plain resolved mapping without the hydra node (as vqe.sweep.compose does)."""
    return OmegaConf.to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]),
                                  resolve=True)


def test_ch3_nn_composes_and_one_quick_point_runs():
    cfg = _compose(["experiment=ch3_nn", "budget=quick", "nn.method=kdtree",
                    "nn.arrangement=radius", "nn.n_sites=100", "nn.dims=8"])
    params = OmegaConf.to_container(cfg.hydra.sweeper.params, resolve=True)
    assert params["nn.n_sites"] == "100,1000"  # the quick grid (budget=quick)
    assert params["nn.dims"] == "2,8"
    assert set(params["nn.method"].split(",")) == {"brute", "kdtree", "grid", "lsh", "ann"}
    data = _resolved(cfg)
    assert data["nn"]["queries"] == 200 and data["trials"] == 1
    df = run_point(data, trial=0)
    assert list(df.columns) == list(COLUMNS) and df.status[0] == "ok", df.message[0]
    assert df.recall[0] == 1.0 and df.n_queries[0] == 200


def test_ch3_nn_thesis_budget():
    cfg = _compose(["experiment=ch3_nn"])
    params = OmegaConf.to_container(cfg.hydra.sweeper.params, resolve=True)
    assert params["nn.n_sites"] == "100,1000,10000,100000"
    assert params["nn.dims"] == "2,4,8,16,24,32,40"
    data = _resolved(cfg)
    assert data["nn"]["queries"] == 200 and data["nn"]["repeats"] == 5
    assert data["nn"]["rss_trials"] == 1 and data["trials"] == 3
    # the precision rule under the min protocol (docs/nn.md, "Timing protocol")
    assert data["nn"]["protocol"] == "min" and data["nn"]["precision"] == 0.05
    assert data["nn"]["time_budget"] == 0.25
