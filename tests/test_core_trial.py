"""A trial is a pure function of (configuration, seed); stores count what they hold."""

import functools
import subprocess
import sys

import numpy as np
import pytest

import vqe.trial
from vqe.config import BudgetConfig, ConfigError, EnvConfig, RunConfig, StoreConfig
from vqe.result import ORIGIN_RADIUS
from vqe.stores import MemoryBudgetError, lattice_bytes, radius_store
from vqe.stores.index import brute_nearest
from vqe.trial import TrialRunner, run_trial
from vqe.validation import validate


def cfg(env="model2", store="vqe", seed=0, **store_kw):
    n_actions = 4 if env == "model2" else 3
    return RunConfig(env=EnvConfig(name=env, n_actions=n_actions, n_baits=2),
                     store=StoreConfig(name=store, **store_kw),
                     budget=BudgetConfig(episodes=3, turns=4000), seed=seed)


@pytest.mark.parametrize("env, store", [("model2", "vqe"), ("model1", "lattice"),
                                        ("baitworld", "radius"), ("baitworld", "qblock")])
def test_same_seed_same_bytes_different_seed_different_tables(env, store):
    a, b = run_trial(cfg(env, store), 0), run_trial(cfg(env, store), 0)
    assert a.equals(b)
    assert not a.equals(run_trial(cfg(env, store, seed=1), 0))
    assert not a.equals(run_trial(cfg(env, store), 1))  # another trial, another stream


def test_same_bytes_in_another_process():
    code = ("from vqe.config import *; from vqe.trial import run_trial; import sys, numpy as np;"
            "c = RunConfig(env=EnvConfig(name='baitworld', n_actions=3, n_baits=2),"
            " store=StoreConfig(name='radius'), budget=BudgetConfig(episodes=3, turns=4000));"
            "r = run_trial(c, 0); sys.stdout.buffer.write(r.snapshot.q.tobytes()"
            " + r.episodes['rewards'].tobytes())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout
    here = run_trial(cfg("baitworld", "radius"), 0)
    assert out == here.snapshot.q.tobytes() + here.episodes["rewards"].tobytes()


def test_episode_table_columns():
    r = run_trial(cfg("model2", "lattice"), 0)
    assert list(r.episodes) == ["episode", "rewards", "wall_hits", "n_states", "store_bytes",
                                "seconds"]
    assert r.episodes["episode"].tolist() == [0, 1, 2]
    assert (r.episodes["n_states"] == 100).all()
    assert (r.episodes["store_bytes"] >= 100 * 4 * 8).all()


def test_q_table_refuses_above_its_memory_budget_with_the_memory_it_needs():
    c = cfg("baitworld", "lattice", n=10)
    c.env.n_baits = 5  # 10 dimensions: 1e10 cells
    need = lattice_bytes(10, 10, 3)
    with pytest.raises(MemoryBudgetError) as err:
        run_trial(c, 0)
    assert err.value.needed_bytes == need == 10**10 * 32
    msg = str(err.value)
    assert "\n" not in msg and "298 GiB" in msg and "store.memory_budget" in msg
    assert isinstance(err.value, ConfigError)
    c.env.n_baits = 2
    c.store.memory_budget = lattice_bytes(10, 4, 3)  # exactly enough
    assert run_trial(c, 0).episodes["n_states"][0] == 10**4


def test_qblock_holds_exactly_the_cells_visited():
    r = TrialRunner(cfg("baitworld", "qblock", n=10), 0)
    obs, nxt = np.zeros((5000, 4)), np.zeros((5000, 4))
    trace = (obs, nxt, np.zeros(5000, np.int64), np.zeros(5000, np.int8), np.zeros(5000, np.int64))
    r.run(5000, trace)
    cells = {tuple(np.clip((o * 10).astype(int), 0, 9)) for o in np.vstack([obs, nxt])}
    assert r.store.count[0] == len(cells)


def test_radius_store_creates_a_site_only_beyond_the_radius():
    r = TrialRunner(cfg("baitworld", "radius", radius=0.06), 0)
    n = 6000
    trace = (np.zeros((n, 4)), np.zeros((n, 4)), np.zeros(n, np.int64), np.zeros(n, np.int8),
             np.zeros(n, np.int64))
    r.run(n, trace)
    count = int(r.store.count[0])
    sites = r.store.sites[:count]
    assert (r.store.origin[:count] == ORIGIN_RADIUS).all()
    # every site was created farther than r from all earlier ones
    for i in range(1, count):
        assert np.min(np.sum((sites[:i] - sites[i]) ** 2, axis=1)) > 0.06**2
    # the row used at each turn is the nearest site among those that existed (ties: lowest)
    obs, rows = trace[0], trace[4]
    for k in range(0, n, 97):
        assert brute_nearest(sites[: rows[k] + 1], obs[k : k + 1])[0] == rows[k]
        assert np.sum((sites[rows[k]] - obs[k]) ** 2) <= 0.06**2


@pytest.mark.parametrize("key, value, fragment", [
    ("epsilon", 1.5, "learner.epsilon=1.5"), ("alpha", 0.0, "learner.alpha=0.0"),
    ("gamma", 1.0, "learner.gamma=1.0"),
])
def test_out_of_range_values_are_named(key, value, fragment):
    c = cfg()
    setattr(c.learner, key, value)
    with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")):
        validate(c)


def test_radius_store_growing_from_tiny_capacity_changes_nothing(monkeypatch):
    """A radius store that starts with room for 4 sites (so the loop stops for room, and the
    store grows and compacts its lists, again and again) gives the same trial as one that
    starts with the default room."""
    c = cfg("baitworld", "radius", radius=0.05)
    a = TrialRunner(c, 0)
    a.run(8000)
    monkeypatch.setattr(vqe.trial, "radius_store", functools.partial(radius_store, capacity=4))
    b = TrialRunner(c, 0)
    assert b.store.q.shape[0] == 4
    b.run(8000)
    count = int(a.store.count[0])
    assert count > 300 and b.store.q.shape[0] > 256
    assert int(b.store.count[0]) == count
    for field in ("q", "visits", "sites"):
        np.testing.assert_array_equal(getattr(a.store, field)[:count],
                                      getattr(b.store, field)[:count])
