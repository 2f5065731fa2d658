"""The launcher's fast composition (group choices composed once, value overrides written into
the resolved mapping) gives exactly the configuration of Hydra's own per-job composition."""

from __future__ import annotations

import random

import pytest
from test_configs import EXPERIMENTS, hydra_compose

from vqe.config import ConfigError, to_dict
from vqe.sweep.compose import Composer, to_run_config
from vqe.sweep.hydra_launch import job_overrides

EXTRA = (  # per-job value overrides that must keep Hydra's meaning
    ("store.n=12", "learner.epsilon=0.2"),
    ("env.n_actions=6", "store.angle=35", "seed=3"),
    ("trials=1", "budget.turns=77"),
    ("budgets.quick.turns=91", "budget=quick"),  # an interpolation target: Hydra's path
    ("budget=quick", "learner.policy=softmax", "learner.temperature=0.5"),
    ("store=vqe", "store.noise=1", "store.arrangement=random"),
    ("launcher.n_jobs=1", "results_dir=/tmp/x", "env.moving=true"),
)


def composed_both_ways(name: str, k: int = 6):
    main = ["budget=full"] if name.startswith("beyond_") else []  # no thesis budget there
    with hydra_compose([f"+experiment={name}", *main]) as (cfg, loader):
        jobs = job_overrides(loader, dict(cfg.hydra.sweeper.params or {}),
                             [f"experiment={name}", *main])
        rng = random.Random(name)
        sample = [[*rng.choice(jobs), *rng.choice(EXTRA)] for _ in range(k)]
        composer = Composer(loader, cfg)
        for job in sample:
            yield job, outcome(lambda j=job: to_dict(composer.point(j).cfg)), outcome(
                lambda j=job: to_dict(to_run_config(loader.load_sweep_config(cfg, list(j)),
                                                    list(j))))


def outcome(fn):
    """The configuration, or the one-line error (an extra override may be out of range)."""
    try:
        return fn()
    except ConfigError as err:
        return f"ConfigError: {err}"


@pytest.mark.parametrize("name", [e for e in EXPERIMENTS if e != "ch3_nn"])
def test_fast_composition_equals_hydra(name):
    seen = 0
    for job, fast, full in composed_both_ways(name):
        assert fast == full, job
        seen += isinstance(fast, dict)
    assert seen >= 3


def test_the_fast_path_is_taken_for_plain_values_only():
    with hydra_compose(["+experiment=ch5_m2_noise"]) as (cfg, loader):
        composer = Composer(loader, cfg)
        _, resolved, interps = composer._base(("experiment=ch5_m2_noise",))
        parse = composer._parse
        assert composer._fast(resolved, interps, [parse("store.noise=3")]) is not None
        assert composer._fast(resolved, interps, [parse("budgets.quick.turns=9")]) is None
        assert composer._fast(resolved, interps, [parse("budget.name=quick")]) is None
        assert composer._fast(resolved, interps, [parse("store.n=abc")]) is None
