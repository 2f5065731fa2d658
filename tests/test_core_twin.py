"""The compiled kernel and the plain-Python twin agree bit for bit (they share the stream)."""

import numpy as np
import pytest

from vqe.config import BudgetConfig, EnvConfig, LearnerConfig, RunConfig, StoreConfig
from vqe.trial import TrialRunner, run_trial
from vqe.twin import run_trial_twin

CASES = [
    ("model2", "lattice", {}, {}),
    ("model2", "vqe", {"n": 8, "angle": 30.0, "noise": 3.0},
     {"n_actions": 6, "action_angle": 15.0}),
    ("model2", "vqe", {"n": 6, "arrangement": "random"}, {"n_actions": 3}),
    ("model2", "qblock", {"n": 7}, {"terminal": True}),
    ("model1", "vqe", {"n": 7}, {"random_step": True, "moving": True}),
    ("model1", "lattice", {"n": 5}, {}),
    ("baitworld", "radius", {"radius": 0.1}, {"n_baits": 2}),
    ("baitworld", "radius", {"radius": 0.02}, {"n_baits": 1}),  # lists move, the store grows
    ("baitworld", "radius", {"radius": 0.2}, {"n_baits": 3}),  # 6-D: one bucket
    ("baitworld", "qblock", {"n": 4}, {"n_baits": 3}),
]


@pytest.mark.parametrize("policy", ["egreedy", "softmax", "roulette"])
@pytest.mark.parametrize("env, store, store_kw, env_kw", CASES)
def test_kernel_equals_twin(env, store, store_kw, env_kw, policy):
    n_actions = env_kw.pop("n_actions", 4) if env == "model2" else 3
    cfg = RunConfig(env=EnvConfig(name=env, n_actions=n_actions, **env_kw),
                    store=StoreConfig(name=store, **store_kw),
                    learner=LearnerConfig(policy=policy),
                    budget=BudgetConfig(episodes=2, turns=1500), seed=3)
    kernel = run_trial(cfg, 1)
    twin = run_trial_twin(cfg, 1)
    for col, values in [("rewards", twin.rewards), ("wall_hits", twin.wall_hits),
                        ("n_states", twin.n_states)]:
        np.testing.assert_array_equal(kernel.episodes[col], values)
    r = TrialRunner(cfg, 1)
    r.run(3000)
    count = int(r.store.count[0])
    np.testing.assert_array_equal(r.store.q[:count], twin.q)  # bit-identical Q values
    np.testing.assert_array_equal(r.store.visits[:count], twin.visits)
    if twin.sites is not None:
        np.testing.assert_array_equal(r.store.sites[:count], twin.sites)
    assert kernel.episodes["rewards"].sum() + kernel.episodes["wall_hits"].sum() > 0
