"""The episodic tasks (issue 15, items 2-4): the compiled agent equals the plain reference of
vqe.episodes bit for bit on every store and task; the semantics (no bootstrap from a terminal
state, bootstrap on truncation, clipping, the time limit) hold on hand-made envs; the agent
API's act / update equals its fast path; Gymnasium's own env gives the twin's records."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from vqe.agent import Agent, run_task_trial
from vqe.config import BudgetConfig, ConfigError, EnvConfig, LearnerConfig, RunConfig, StoreConfig
from vqe.episodes import EPISODE_EXTRAS, run_reference_trial
from vqe.kernels.packing import iview
from vqe.seeding import episode_seed
from vqe.tasks import task_of
from vqe.validation import validate

STORE_SETTINGS = {"lattice": {"n": 5}, "qblock": {"n": 7}, "vqe": {"n": 4},
                  "radius": {"radius": 0.15}, "tiles": {"n": 4, "tilings": 4,
                                                        "table_size": 300}}


def task_cfg(env: str, store: str, episodes: int = 3, max_steps: int = 80, **env_kw):
    return RunConfig(env=EnvConfig(name=env, max_steps=max_steps, **env_kw),
                     store=StoreConfig(name=store, **STORE_SETTINGS[store]),
                     learner=LearnerConfig(epsilon=0.2, gamma=0.95),
                     budget=BudgetConfig(episodes=episodes), seed=3)


def assert_equal_to_reference(cfg: RunConfig, trial: int = 1) -> None:
    got = run_task_trial(cfg, trial)
    ref = run_reference_trial(cfg, trial)
    for k in EPISODE_EXTRAS:
        assert np.array_equal(got.extra[k], ref["extra"][k]), k
    for k in ("episode", "rewards", "n_states"):
        assert np.array_equal(got.episodes[k], ref["episodes"][k]), k
    st = Agent.from_config(cfg, task_of(cfg.env), got.seed)  # a fresh agent for the shapes
    n = int(got.episodes["n_states"][-1])
    assert st.n_states <= n
    q = got.snapshot.q if cfg.store.name != "tiles" else got.snapshot.q / cfg.store.tilings
    if cfg.store.name == "lattice" and task_of(cfg.env).dim > 2:  # visited rows only
        q = None
    if q is not None:
        assert np.array_equal(q, ref["q"][:n]), "final Q rows"
        assert np.array_equal(got.snapshot.visits, ref["visits"][:n])


@pytest.mark.parametrize("store", list(STORE_SETTINGS))
def test_agent_equals_the_reference_on_mountaincar(store):
    assert_equal_to_reference(task_cfg("mountaincar", store))


@pytest.mark.parametrize("store", list(STORE_SETTINGS))
def test_agent_equals_the_reference_on_cartpole_4d(store):
    cfg = task_cfg("cartpole", store, max_steps=60)
    if store == "lattice":
        cfg.store.n = 4
    if store == "vqe":
        cfg.store.n = 3
    assert_equal_to_reference(cfg)


@pytest.mark.parametrize(("env", "store", "kw"), [
    ("acrobot", "qblock", {}), ("pendulum", "tiles", {"n_actions": 3}),
    ("pendulum", "radius", {}),
    ("gym", "vqe", {"id": "CartPole-v1", "obs_low": [-2.4, -2.0, -0.21, -2.0],
                    "obs_high": [2.4, 2.0, 0.21, 2.0]})])
def test_agent_equals_the_reference_on_the_other_tasks(env, store, kw):
    cfg = task_cfg(env, store, max_steps=50, **kw)
    if store == "vqe":
        cfg.store.n = 3
    assert_equal_to_reference(cfg)


def test_the_jittered_and_random_arrangements_equal_the_reference():
    cfg = task_cfg("mountaincar", "vqe")
    cfg.store.noise = 0.05
    assert_equal_to_reference(cfg)
    cfg.store.arrangement, cfg.store.noise = "random", 0.0
    assert_equal_to_reference(cfg)


def test_gymnasiums_own_env_gives_the_twins_records():
    """env=gym env.id=MountainCar-v0 (Gymnasium's Python env) and env=mountaincar (the
    compiled twin) give the same records: the twin is exact, the agent is the same."""
    twin = run_task_trial(task_cfg("mountaincar", "qblock", max_steps=0, episodes=2), 0)
    own = run_task_trial(task_cfg("gym", "qblock", max_steps=0, episodes=2,
                                  id="MountainCar-v0"), 0)
    assert np.array_equal(twin.extra["steps"], [200, 200])  # the time limit of MountainCar
    for k in EPISODE_EXTRAS:
        assert np.array_equal(twin.extra[k], own.extra[k]), k
    assert np.array_equal(twin.snapshot.q, own.snapshot.q)


class Corridor(gym.Env):
    """1-D: x starts at 0.5; action 1 adds 0.25, action 0 subtracts 0.25; terminated (reward
    10) beyond 1.0; reward -1 otherwise; observations are not clipped by the env."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = 0.5
        return np.array([self.x]), {}

    def step(self, action):
        self.x += 0.25 if action == 1 else -0.25
        done = self.x > 1.0
        return np.array([self.x]), 10.0 if done else -1.0, done, False, {}


def greedy_agent(store="lattice", **kw):
    env = Corridor()
    return env, Agent(env.observation_space, env.action_space, store=store, n=4,
                      learner={"epsilon": 0.0, "alpha": 0.5, "gamma": 0.9, "q_init": 0.0},
                      seed=5, **kw)


def test_no_bootstrap_from_a_terminal_state_and_bootstrap_on_truncation():
    env, agent = greedy_agent()
    # q_init = 0: ties go to action 0 until a value is learned; push right by hand instead
    q = agent.store_arrays().q
    assert not q.any()
    obs, _ = env.reset()
    agent.update(obs, 1, 3.0, np.array([0.75]), terminated=False, truncated=True)
    # truncated: y = r + gamma max Q(s') = 3 + 0.9 * 0; Q(cell of 0.5, 1) = 0.5 * 3
    q = agent.store_arrays().q
    assert q[2, 1] == 0.5 * 3.0
    agent.update(np.array([0.25]), 1, -1.0, np.array([0.5]), terminated=False)
    assert agent.store_arrays().q[1, 1] == 0.5 * (-1.0 + 0.9 * 1.5)  # bootstraps from 0.5's
    agent.update(np.array([0.5]), 1, 10.0, np.array([0.75]), terminated=True)
    # terminal: y = r, whatever Q(s') holds
    assert agent.store_arrays().q[2, 1] == 1.5 + 0.5 * (10.0 - 1.5)


class Blinker(gym.Env):
    """Never truncates by itself: step t observes 1.5 (outside the box [0, 1]) when t is
    odd, else 0.5; reward t; terminated at step ``end`` (0: never)."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
    action_space = spaces.Discrete(2)

    def __init__(self, end: int = 0):
        self.end = end

    def reset(self, *, seed=None, options=None):
        self.t = 0
        return np.array([0.5]), {}

    def step(self, action):
        self.t += 1
        return (np.array([1.5 if self.t % 2 else 0.5]), float(self.t), self.t == self.end,
                False, {})


def test_clipped_observations_are_counted_and_the_time_limit_truncates():
    env = Blinker()
    agent = Agent(env.observation_space, env.action_space, store="lattice", n=4)
    table = agent.learn(env, episodes=2, max_steps=7)
    assert table["steps"].tolist() == [7, 7]
    assert table["terminated"].tolist() == [0, 0]
    assert table["clipped"].tolist() == [4, 4]  # steps 1, 3, 5, 7
    assert table["episode_return"].tolist() == [28.0, 28.0]
    assert table["rewards"].tolist() == [7, 7]  # steps with a positive reward
    env = Blinker(end=3)
    table = Agent(env.observation_space, env.action_space, store="qblock",
                  n=4).learn(env, episodes=1, max_steps=7)
    assert (table["steps"][0], table["terminated"][0], table["clipped"][0]) == (3, 1, 2)
    # the terminal observation (1.5 at step 3) is counted, but no row is made for it
    assert table["n_states"][0] == 2


def test_act_and_update_equal_the_fast_path():
    cfg = task_cfg("mountaincar", "radius", max_steps=0)
    cfg.store.radius = 0.01
    task = task_of(cfg.env)
    fast = Agent.from_config(cfg, task, seed=11)
    slow = Agent.from_config(cfg, task, seed=11)
    env = gym.make("vqe/MountainCar-v0", max_episode_steps=60)
    records = fast.learn(env, episodes=2)
    for k in range(2):
        obs, _ = env.reset(seed=episode_seed(11, k))
        steps = 0
        while True:
            a = slow.act(obs)
            nxt, r, term, trunc, _ = env.step(a)
            steps += 1
            slow.update(obs, a, r, nxt, term, trunc)
            obs = nxt
            if term or trunc:
                break
        assert steps == records["steps"][k]
    a, b = fast.store_arrays(), slow.store_arrays()
    assert fast.n_states == slow.n_states > 1
    assert np.array_equal(a.q[: fast.n_states], b.q[: slow.n_states])
    assert np.array_equal(a.sites[: fast.n_states], b.sites[: slow.n_states])


def test_the_agent_refuses_what_it_cannot_run():
    box = spaces.Box(-np.inf, np.inf, shape=(2,))
    with pytest.raises(ValueError, match="obs_low"):
        Agent(box, spaces.Discrete(2))
    with pytest.raises(ValueError, match="action_space"):
        Agent(spaces.Box(0, 1, shape=(2,)), spaces.Box(0, 1, shape=(1,)))
    with pytest.raises(ConfigError, match="store.adapt.vote='best'"):
        Agent(spaces.Box(0, 1, shape=(2,)), spaces.Discrete(2), store="addition",
              adapt={"vote": "best"})
    with pytest.raises(ConfigError, match="learner.epsilon"):
        Agent(spaces.Box(0, 1, shape=(2,)), spaces.Discrete(2), learner={"epsilon": 2.0})
    agent = Agent(box, spaces.Discrete(2), obs_low=[-1, -1], obs_high=[1, 1], store="tiles")
    assert agent.act(np.array([5.0, 0.0])) in (0, 1)


@pytest.mark.parametrize(("over", "message"), [
    ({"name": "gym"}, "env.id: required"),
    ({"name": "gym", "id": "NoSuchEnv-v9"}, "env.id='NoSuchEnv-v9'"),
    ({"name": "gym", "id": "CartPole-v1"}, "env.obs_low: CartPole-v1's observation space is "
                                           "unbounded in dimension"),
    ({"name": "gym", "id": "FrozenLake-v1"}, "not a 1-D Box"),
    ({"name": "gym", "id": "Pendulum-v1"}, "not Discrete"),
    ({"name": "mountaincar", "obs_low": [0.0]}, "env.obs_high: required"),
    ({"name": "mountaincar", "obs_low": [0.0], "obs_high": [1.0]}, "env.obs_low=.*2 numbers"),
    ({"name": "mountaincar", "obs_low": [0.0, 1.0], "obs_high": [1.0, 0.5]}, "env.obs_high"),
    ({"name": "mountaincar", "max_steps": -1}, "env.max_steps"),
])
def test_composition_refuses_a_task_that_cannot_run(over, message):
    with pytest.raises(ConfigError, match=message):
        validate(RunConfig(env=EnvConfig(**over)))


def test_stores_and_policies_that_do_not_run_on_tasks_are_refused():
    # (the adaptive stores run on tasks: tests/test_adapt_tasks.py)
    with pytest.raises(ConfigError, match="learner.policy"):
        validate(RunConfig(env=EnvConfig(name="acrobot"),
                           learner=LearnerConfig(policy="softmax")))
    with pytest.raises(ConfigError, match="store.name='tiles'"):
        validate(RunConfig(store=StoreConfig(name="tiles")))
    with pytest.raises(ConfigError, match="store.angle"):
        validate(RunConfig(env=EnvConfig(name="cartpole"),
                           store=StoreConfig(name="vqe", angle=30.0)))
    with pytest.raises(ConfigError, match="store.memory_budget"):
        validate(RunConfig(env=EnvConfig(name="acrobot"),
                           store=StoreConfig(name="vqe", n=40, memory_budget=10**6)))


@pytest.mark.parametrize(("store", "kw"), [("radius", {"radius": 0.05}),
                                           ("qblock", {"n": 9}), ("tiles", {})])
def test_greedy_q_reads_the_store_without_changing_it(store, kw):
    env = gym.make("vqe/MountainCar-v0", max_episode_steps=100)
    agent = Agent(env.observation_space, env.action_space, store=store, seed=2, **kw)
    agent.learn(env, episodes=2)
    before = agent.store_arrays()
    # the observations of a fresh episode: each one's Q as the agent's own step reads it
    obs_seen, q_seen = [], []
    obs, _ = env.reset(seed=99)
    probe = Agent(env.observation_space, env.action_space, store=store, seed=2, **kw)
    probe.learn(env, episodes=2)
    count = probe.n_states
    for _ in range(30):
        a = probe.act(obs)
        if store == "radius" and probe.n_states > count:
            break  # a new site: later lookups of the probe may find it
        st = probe.store_arrays()
        rows = iview(probe._i, "rows")[: probe._tilings or 1]
        q_seen.append(sum(st.q[r] if r < count else np.zeros(3) for r in rows))
        obs_seen.append(obs.astype(np.float64))
        obs, *_ = env.step(a)
    got = agent.greedy_q(np.array(obs_seen))
    after = agent.store_arrays()
    assert agent.n_states == int(before.count[0]) and np.array_equal(before.q, after.q)
    known = np.array([g.any() for g in got])
    assert known.sum() >= 5
    assert np.allclose(got[known], np.array(q_seen)[known], rtol=0, atol=1e-12)


class Noise(gym.Env):
    """Uniform random observations in [0, 1]^2 (from the env's own seeded stream), never
    terminated: almost every step is a new cell or site, so growing stores grow."""

    observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float64)
    action_space = spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.np_random.random(2), {}

    def step(self, action):
        return self.np_random.random(2), float(action == 1), False, False, {}


if "vqe_test/Noise-v0" not in gym.registry:
    gym.register(id="vqe_test/Noise-v0", entry_point=Noise, max_episode_steps=700)


@pytest.mark.parametrize(("store", "kw"), [("qblock", {"n": 300}), ("radius", {"radius": 0.004})])
def test_growing_stores_grow_as_the_reference(store, kw):
    """Past the first 1024 rows Q-Block and radius stores grow (vqe.stores.grow on the
    unpacked agent, packed again) and go on as the reference does."""
    cfg = RunConfig(env=EnvConfig(name="gym", id="vqe_test/Noise-v0"),
                    store=StoreConfig(name=store, **kw), budget=BudgetConfig(episodes=2))
    got = run_task_trial(cfg, 0)
    ref = run_reference_trial(cfg, 0)
    n = int(got.episodes["n_states"][-1])
    assert n > 1100 and np.array_equal(got.episodes["n_states"], ref["episodes"]["n_states"])
    assert np.array_equal(got.snapshot.q, ref["q"][:n])
    assert np.array_equal(got.extra["episode_return"], ref["extra"]["episode_return"])
    if store == "radius":
        assert np.array_equal(got.snapshot.visits, ref["visits"][:n])
