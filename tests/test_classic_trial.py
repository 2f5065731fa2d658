"""The compiled episodic loop (vqe.kernels.episodic, vqe.classic_trial) against the generic
path (vqe.agent.run_task_trial) on Gymnasium's own environments: the same episode records,
extras and final store, bit for bit; and numpy's SeedSequence / PCG64 compiled
(vqe.kernels.pcg) against numpy.

Each loop is compiled once per (store kind, world): the matrix tested is every world with the
Q-Table, every store kind on MountainCar, VQE with radius on CartPole (4-D), tile coding on
Acrobot (6-D) and a VQE lattice on CartPole (the loop's shortcut), with stores small enough
that the radius store grows in the middle of an episode and the tile table fills; and the
adaptive stores (one loop call per episode, the controller between) on MountainCar, CartPole
and Acrobot."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vqe  # noqa: F401 - registers vqe/Pendulum-v1
from vqe.agent import run_task_trial
from vqe.classic_trial import ClassicRunner, run_classic_trial
from vqe.config import (
    AdaptConfig,
    BudgetConfig,
    EnvConfig,
    LearnerConfig,
    RunConfig,
    StoreConfig,
)
from vqe.kernels import pcg
from vqe.seeding import STREAM_ENV, episode_seed, trial_seed
from vqe.tasks import task_of
from vqe.worlds.classic import pendulum


class DiscreteTorque(gym.ActionWrapper):
    """Gymnasium's own Pendulum-v1 with action k = the float32 torque ``pendulum.torque``."""

    def __init__(self, env, n_actions: int):
        super().__init__(env)
        self.p = pendulum.params(n_actions=n_actions)
        self.action_space = gym.spaces.Discrete(n_actions)

    def action(self, action):
        return np.array([pendulum.torque(self.p, int(action))], dtype=np.float32)


def gymnasium_env(name: str, task):
    """Gymnasium's own env of a classic task (not the compiled twin), with the task's limit."""
    if name == "pendulum":
        return DiscreteTorque(gym.make("Pendulum-v1", max_episode_steps=task.max_steps,
                                       disable_env_checker=True), task.n_actions)
    ids = {"mountaincar": "MountainCar-v0", "cartpole": "CartPole-v1", "acrobot": "Acrobot-v1"}
    return gym.make(ids[name], max_episode_steps=task.max_steps, disable_env_checker=True)


STORES = {
    "lattice": StoreConfig(name="lattice", n=5),
    "qblock": StoreConfig(name="qblock", n=9),
    "vqe": StoreConfig(name="vqe", n=7, angle=20.0, noise=0.01),
    "radius": StoreConfig(name="radius", radius=0.002),  # grows in episode 5 on MountainCar
    "radius-4d": StoreConfig(name="radius", radius=0.05),
    "tiles": StoreConfig(name="tiles", n=4, tilings=4, table_size=24),
    # a VQE set that forms a lattice: the loop's shortcut (the cell when clear of its faces)
    "vqe-lattice": StoreConfig(name="vqe", n=3),
}
CASES = [(w, "lattice") for w in ("mountaincar", "cartpole", "acrobot", "pendulum")]
CASES += [("mountaincar", k) for k in ("qblock", "vqe", "radius", "tiles")]
CASES += [("cartpole", "radius-4d"), ("acrobot", "tiles"), ("cartpole", "vqe-lattice")]


def config(world: str, store: StoreConfig, episodes: int, **env) -> RunConfig:
    return RunConfig(env=EnvConfig(name=world, **env), store=store, trials=1, seed=3,
                     budget=BudgetConfig(episodes=episodes),
                     learner=LearnerConfig(alpha=0.2, gamma=0.97, epsilon=0.2, q_init=0.3))


def assert_same(a, b):
    for col in a.episodes:
        if col != "seconds":
            np.testing.assert_array_equal(a.episodes[col], b.episodes[col], err_msg=col)
    assert set(a.extra) == set(b.extra)
    for col in b.extra:
        assert a.extra[col].dtype == b.extra[col].dtype, col
        np.testing.assert_array_equal(a.extra[col], b.extra[col], err_msg=col)
    sa, sb = a.snapshot.arrays(), b.snapshot.arrays()
    for k in sb:
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=k)
    assert a.seed == b.seed


@pytest.mark.slow
@pytest.mark.parametrize(("world", "kind"), CASES)
def test_compiled_equals_generic_on_gymnasium(world, kind):
    episodes = 6
    cfg = config(world, STORES[kind], episodes, max_steps=150 if world == "acrobot" else 0)
    task = task_of(cfg.env)
    compiled = run_classic_trial(cfg, 1)
    generic = run_task_trial(cfg, 1, env=gymnasium_env(world, task))
    assert_same(compiled, generic)
    assert compiled.extra["steps"].sum() > 0
    if kind == "radius":  # the store grew (in the middle of an episode)
        assert compiled.episodes["store_bytes"][0] < compiled.episodes["store_bytes"][-1]
    if kind == "tiles":  # the table filled: later tiles collide
        assert int(compiled.episodes["n_states"][-1]) == STORES["tiles"].table_size


# the adaptive stores (vqe.adapt.episodic): trials that add (and merge) VQEs within a few
# hundred episodes, on 2-D, 4-D and 6-D tasks, by LBG and by block counting
ADAPTIVE = {
    "lbg": StoreConfig(name="addition", adapt=AdaptConfig(
        temp_n=3, stv_batch=60, target=14, first_scope="path", ratio=0.3)),
    "blocks": StoreConfig(name="addition", adapt=AdaptConfig(
        temp_n=6, stv_batch=200, target=20, first_scope="path", ratio=0.3,
        grouping="blocks", blocks=5)),
    "integration": StoreConfig(name="integration", adapt=AdaptConfig(
        temp_n=3, stv_batch=60, merge_min_added=16, merge_target=8, first_scope="path",
        ratio=0.3, merge_every=600, merge_stable_turns=200)),
}
ADAPTIVE_CASES = [("cartpole", "lbg", 150), ("cartpole", "integration", 250),
                  ("mountaincar", "blocks", 40), ("acrobot", "lbg", 12)]


@pytest.mark.slow
@pytest.mark.parametrize(("world", "kind", "episodes"), ADAPTIVE_CASES)
def test_compiled_equals_generic_with_the_adaptive_stores(world, kind, episodes):
    cfg = config(world, ADAPTIVE[kind], episodes, max_steps=150 if world == "acrobot" else 0)
    compiled = run_classic_trial(cfg, 1)
    generic = run_task_trial(cfg, 1, env=gymnasium_env(world, task_of(cfg.env)))
    assert_same(compiled, generic)
    assert compiled.extra["stage"][-1] >= 2 and compiled.extra["added"].sum() > 2
    if kind == "integration":
        assert compiled.extra["merged"].sum() > 0


def test_run_trial_sends_classic_tasks_to_the_compiled_loop(monkeypatch):
    import vqe.classic_trial
    from vqe.trial import run_trial

    seen = []
    monkeypatch.setattr(vqe.classic_trial, "run_classic_trial",
                        lambda cfg, trial: seen.append((cfg.env.name, trial)) or "done")
    assert run_trial(config("cartpole", STORES["lattice"], 1), 2) == "done"
    assert seen == [("cartpole", 2)]


def test_resumed_runs_equal_one_run():
    """Episodes run in several calls (and a store grown between them) give one run's result."""
    cfg = config("mountaincar", STORES["lattice"], 5)
    whole = run_classic_trial(cfg, 0)
    runner = ClassicRunner(cfg, 0)
    for end in (1, 2, 5):
        runner.run(end)
    np.testing.assert_array_equal(runner.out["episode_return"], whole.extra["episode_return"])
    np.testing.assert_array_equal(runner.out["steps"], whole.extra["steps"])
    np.testing.assert_array_equal(runner.store.q, whole.snapshot.q)


def test_reset_draws_are_gymnasiums():
    """vqe.kernels.pcg.reset_draws = Generator(PCG64(SeedSequence(episode_seed(s, e))))'s
    first doubles, for seeds of one and two 32-bit words and episodes from 0 to 2^40."""
    rng = np.random.default_rng(5)
    scratch = np.zeros(16, dtype=np.uint64)
    seeds = [0, 1, 2**32 - 1, 2**32, 2**64 - 1, trial_seed(0, 0), trial_seed(7, 3)]
    seeds += [int(v) for v in rng.integers(0, 2**63, size=40)]
    for k, s in enumerate(seeds):
        for e in (0, 1, k, 2**32 + k, 2**40 + 3):
            n = 1 + (k + e) % 4
            want = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
                episode_seed(s, e)))).random(n)
            got = np.zeros(n)
            pcg.reset_draws(np.uint64(s), np.uint64(STREAM_ENV), np.uint64(e), got, scratch)
            np.testing.assert_array_equal(got, want, err_msg=f"seed {s} episode {e}")


def test_sequence_and_pcg64_are_numpys():
    """SeedSequence.generate_state (uint64) of lists of up to three ints, and PCG64's doubles
    from the state it seeds, against numpy."""
    rng = np.random.default_rng(9)
    for k in range(200):
        ints = [int(v) for v in rng.integers(0, 2**64, size=1 + k % 3, dtype=np.uint64)]
        ints = [v >> (k % 64) for v in ints]  # words of every length
        out = np.zeros(4, dtype=np.uint64)
        pcg.sequence_u64(np.array(ints, dtype=np.uint64), 4, out)
        ss = np.random.SeedSequence(ints)
        np.testing.assert_array_equal(out, ss.generate_state(4, np.uint64))
        state = np.zeros(4, dtype=np.uint64)
        pcg.pcg64_seed(out, state)
        bits = np.random.PCG64(ss).state["state"]
        assert (int(state[0]) << 64 | int(state[1])) == bits["state"]
        assert (int(state[2]) << 64 | int(state[3])) == bits["inc"]
        got = np.zeros(5)
        pcg.pcg64_doubles(state, got)
        np.testing.assert_array_equal(got, np.random.Generator(np.random.PCG64(ss)).random(5))
