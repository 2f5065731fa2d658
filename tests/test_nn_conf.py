"""conf/experiment/ch3_nn.yaml composes against the proposed NNConfig and runs one quick point."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import field

import pytest
from omegaconf import OmegaConf

from vqe.config import RunConfig
from vqe.nn.bench import COLUMNS, run_point
from vqe.nn.config import NNConfig

CONF = os.path.join(os.path.dirname(__file__), os.pardir, "conf")


@dataclasses.dataclass
class _RunConfigNN(RunConfig):
    nn: NNConfig = field(default_factory=NNConfig)


@pytest.fixture
def nn_schema():
    """Register RunConfig + nn as Hydra's ``schema`` for one test (until the lead wires
    NNConfig into vqe.config), then put the project's own schema back."""
    from hydra.core.config_store import ConfigStore

    from vqe.app import register

    if "nn" in {f.name for f in dataclasses.fields(RunConfig)}:
        register()  # already wired: test the real thing
        yield
        return
    ConfigStore.instance().store(name="schema", node=_RunConfigNN)
    try:
        yield
    finally:
        register()


def _compose(overrides):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=os.path.abspath(CONF), version_base=None):
        return compose("config", overrides=overrides, return_hydra_config=True)


def _resolved(cfg) -> dict:
    """The plain resolved mapping without the hydra node (as vqe.sweep.compose does)."""
    return OmegaConf.to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]),
                                  resolve=True)


def test_ch3_nn_composes_and_one_quick_point_runs(nn_schema):
    cfg = _compose(["+experiment=ch3_nn", "budget=quick", "nn.method=kdtree",
                    "nn.arrangement=radius", "nn.n_sites=100", "nn.dims=8"])
    params = OmegaConf.to_container(cfg.hydra.sweeper.params)
    assert params["nn.n_sites"] == "100,1000,10000,100000"
    assert params["nn.dims"] == "2,4,8,16,24,32,40"
    assert set(params["nn.method"].split(",")) == {"brute", "kdtree", "grid", "lsh", "ann"}
    data = _resolved(cfg)
    assert data["nn"]["queries"] == 200 and data["trials"] == 1
    df = run_point(data, trial=0)
    assert list(df.columns) == list(COLUMNS) and df.status[0] == "ok", df.message[0]
    assert df.recall[0] == 1.0 and df.n_queries[0] == 200


def test_ch3_nn_thesis_budget(nn_schema):
    cfg = _compose(["+experiment=ch3_nn"])
    data = _resolved(cfg)
    assert data["nn"]["queries"] == 1000 and data["nn"]["repeats"] == 5
    assert data["nn"]["rss_trials"] == 1 and data["trials"] == 3
