"""store=addition | integration through vqe.trial: deterministic, origins and stages recorded."""

import numpy as np
import pytest

from vqe.config import BudgetConfig, ConfigError, EnvConfig, RunConfig, StoreConfig
from vqe.result import ORIGIN_ADDED, ORIGIN_MERGED, ORIGIN_TEMPORARY
from vqe.trial import run_trial


def _cfg(env, store, episodes=3, turns=20000, **adapt):
    cfg = RunConfig(env=EnvConfig(name=env, n_actions=4 if env == "model2" else 3),
                    store=StoreConfig(name=store), budget=BudgetConfig(episodes=episodes,
                                                                       turns=turns))
    for k, v in adapt.items():
        setattr(cfg.store.adapt, k, v)
    return cfg


def _same(a, b):
    extra = all(np.array_equal(x, y, equal_nan=True)
                for x, y in zip(a.extra.values(), b.extra.values(), strict=True))
    return a.equals(b) and extra


@pytest.mark.parametrize("env", ["model2", "model1"])
def test_addition_trial_is_deterministic(env):
    cfg = _cfg(env, "addition", episodes=3, turns=50000 if env == "model2" else 20000,
               target=169)  # Model II: the first stage needs 1000 rewards
    a, b = run_trial(cfg, 0), run_trial(cfg, 0)
    assert _same(a, b)
    assert not _same(a, run_trial(cfg, 1))
    snap = a.snapshot
    assert a.extra["added"].sum() == np.count_nonzero(snap.origin == ORIGIN_ADDED) > 0
    assert not np.any(snap.origin == ORIGIN_TEMPORARY)  # deleted at the first stage
    assert snap.stage.min() >= 1 and snap.stage.max() == a.extra["stage"][-1]
    assert a.episodes["n_states"][-1] == len(snap.sites) <= 169


def test_integration_trial_merges_down_to_target():
    cfg = _cfg("model1", "integration", episodes=4, merge_min_added=60, merge_target=40,
               merge_every=5000, merge_stable_turns=5000)
    a = run_trial(cfg, 0)
    assert _same(a, run_trial(cfg, 0))
    assert a.extra["merged"].sum() > 0
    assert a.episodes["n_states"][-1] == 40 == a.extra["added"].sum() - a.extra["merged"].sum()
    assert np.any(a.snapshot.origin == ORIGIN_MERGED)
    over = a.extra["over_integration"]
    assert np.all((over[~np.isnan(over)] >= 0) & (over[~np.isnan(over)] <= 1))


def test_bad_adapt_value_is_a_config_error():
    with pytest.raises(ConfigError, match="store.adapt.next_scope"):
        run_trial(_cfg("model2", "addition", next_scope="every"), 0)
