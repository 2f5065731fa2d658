"""``Agent``: tabular Q-learning over any of vqe's state-space partitions, on any Box-observation,
Discrete-action environment, in the style of the field (``act``, ``update``, ``learn``).

>>> import gymnasium as gym
>>> from vqe.agent import Agent
>>> env = gym.make("MountainCar-v0")
>>> agent = Agent(env.observation_space, env.action_space, store="vqe", n=20,
...               learner={"alpha": 0.1, "gamma": 0.99, "epsilon": 0.1}, seed=0)
>>> table = agent.learn(env, episodes=2)          # one row per episode (pandas)
>>> a = agent.act(obs); agent.update(obs, a, r, next_obs, terminated, truncated)

Every store works in the unit box [0, 1]^D: an observation is clipped to the observation box
(the space's bounds, or ``obs_low`` / ``obs_high`` where the space is unbounded) and scaled
(vqe.tasks). The semantics of a step are vqe.episodes' (no bootstrap from a terminal state,
bootstrap on truncation, epsilon-greedy with ties to the lowest action, the xoshiro256** stream
of vqe.rng); each step is one compiled call (vqe.kernels.agent_step) on the packed agent
(vqe.kernels.packing), so the agent's own cost per step is 1-2 µs (bench case
``gym_agent_overhead_us``). :func:`run_task_trial` is the sweep's trial on an episodic task
(``env=gym|mountaincar|cartpole|acrobot|pendulum``): the env is made on the worker from its id.
docs/model.md §13, docs/gym.md.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np

from vqe.config import ADAPTIVE_STORES, AdaptConfig, LearnerConfig, RunConfig, StoreConfig
from vqe.kernels.agent_step import (
    DONE,
    MODE_BEGIN,
    MODE_SET,
    MODE_STEP,
    MODE_UPDATE,
    NEED_ROOM,
    agent_step,
)
from vqe.kernels.packing import (
    AGENT_ACTION,
    AGENT_CLIPPED,
    fview,
    iview,
    pack,
    rng_state,
    unpack,
)
from vqe.kernels.rng import fill_uniform
from vqe.kernels.stores import KIND_RADIUS
from vqe.result import Snapshot, TrialResult
from vqe.rng import splitmix64_state
from vqe.seeding import STREAM_KERNEL, episode_seed, setup_rng, stream_seed, trial_seed
from vqe.stores.build import grow, snapshot
from vqe.stores.tiles import KIND_TILES, tiles_snapshot, tiles_store


def build_task_store(cfg: RunConfig, dim: int, n_actions: int, setup: np.random.Generator):
    """The configured store over the unit box [0, 1]^dim, before any Q value is drawn (the
    VQE arrangement's random draws from ``setup``): ``vqe.trial.build_store``'s, or tiles."""
    from vqe.trial import build_store

    s = cfg.store
    if s.name == "tiles":
        return tiles_store(s.n, s.tilings, s.table_size, dim, n_actions, cfg.learner.q_init)
    unit = SimpleNamespace(obs_low=np.zeros(dim), obs_high=np.ones(dim), n_actions=n_actions)
    if s.name in ADAPTIVE_STORES:  # the temporary lattice (vqe.adapt.episodic.task_temp_n)
        from vqe.adapt.episodic import task_temp_n
        from vqe.result import ORIGIN_TEMPORARY
        from vqe.stores import sites_store
        from vqe.stores.arrangements import lattice_sites

        n = task_temp_n(s.adapt.temp_n, s.adapt.temp_max, dim)
        return sites_store(lattice_sites(n, unit.obs_low, unit.obs_high), n_actions,
                           unit.obs_low, unit.obs_high, cfg.learner.q_init,
                           origin=ORIGIN_TEMPORARY)
    return build_store(cfg, unit, setup)


def _config(value, cls, **extra):
    """A StoreConfig / LearnerConfig from an instance, a mapping, or (store) a name."""
    if isinstance(value, cls):
        return dataclasses.replace(value, **extra)
    if isinstance(value, str):
        return cls(name=value, **extra)
    return cls(**{**(value or {}), **extra})


def space_box(observation_space, obs_low=None, obs_high=None) -> tuple[np.ndarray, np.ndarray]:
    """The observation box (float64) of a 1-D Box space, ``obs_low`` / ``obs_high`` where
    given (ValueError naming them where the space is unbounded and they are not)."""
    from gymnasium import spaces

    if not (isinstance(observation_space, spaces.Box) and len(observation_space.shape) == 1):
        raise ValueError(f"observation_space: {observation_space} is not a 1-D Box")
    low = observation_space.low.astype(np.float64)
    high = observation_space.high.astype(np.float64)
    if obs_low is not None:
        low = np.asarray(obs_low, np.float64).reshape(low.shape)
    if obs_high is not None:
        high = np.asarray(obs_high, np.float64).reshape(high.shape)
    if not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ValueError("obs_low / obs_high: the observation space is unbounded in dimension(s) "
                         f"{np.flatnonzero(~(np.isfinite(low) & np.isfinite(high))).tolist()}: "
                         "give finite obs_low and obs_high")
    if not (low < high).all():
        raise ValueError("obs_high: must be above obs_low in every dimension")
    return low, high


class Agent:
    """Q-learning over a partition of the observation box (``store``: lattice | qblock | vqe |
    radius | tiles | addition | integration, with its settings as keywords: ``n``,
    ``arrangement``, ``radius``, ``tilings``, ``adapt={...}`` (vqe.config.AdaptConfig's
    fields), ...: vqe.config.StoreConfig, ``store="tiles"`` with n = 8 unless given, as
    ``store=tiles`` on the command line; the adaptive stores make an :class:`AdaptiveAgent`)
    for Discrete actions. ``learner``: alpha, gamma,
    epsilon, q_init (vqe.config.LearnerConfig; epsilon-greedy). ``seed``: the 64-bit seed of
    the agent's streams (a trial's derived seed, vqe.seeding): the store's set-up and the
    xoshiro256** stream of Q values and actions; ``learn`` resets episode k of the agent's
    life with ``episode_seed(seed, k)``."""

    def __init__(self, observation_space, action_space, store: str | StoreConfig | dict = "vqe",
                 learner: LearnerConfig | dict | None = None, seed: int = 0, obs_low=None,
                 obs_high=None, **store_settings):
        from gymnasium import spaces

        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"action_space: {action_space} is not Discrete")
        low, high = space_box(observation_space, obs_low, obs_high)
        if store == "tiles" and "n" not in store_settings:
            store_settings["n"] = 8  # conf/store/tiles.yaml's: 8 tiles a dimension
        if isinstance(store_settings.get("adapt"), dict):  # store="addition", adapt={...}
            store_settings["adapt"] = AdaptConfig(**store_settings["adapt"])
        cfg = RunConfig(store=_config(store, StoreConfig, **store_settings),
                        learner=_config(learner, LearnerConfig))
        from vqe.validation import validate_task_settings

        validate_task_settings(cfg, low.shape[0], int(action_space.n))
        self._setup(cfg, low, high, int(action_space.n), int(action_space.start), seed)

    @classmethod
    def from_config(cls, cfg: RunConfig, task, seed: int) -> Agent:
        """The agent of a trial on a task (vqe.tasks.Task) with the trial's derived seed."""
        agent = cls.__new__(cls)
        agent._setup(cfg, task.obs_low, task.obs_high, task.n_actions, task.action_start, seed)
        return agent

    def _setup(self, cfg: RunConfig, low, high, n_actions: int, action_start: int,
               seed: int) -> None:
        self.cfg, self.seed = cfg, int(seed)
        self.obs_low, self.obs_high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        self.n_actions, self.action_start = n_actions, action_start
        self.episodes_done = 0
        setup = setup_rng(self.seed)
        st = build_task_store(cfg, self.obs_low.shape[0], n_actions, setup)
        rng = splitmix64_state(stream_seed(self.seed, STREAM_KERNEL))
        fill_uniform(rng, st.q[: int(st.count[0])], cfg.learner.q_init)
        self._template = st
        lr = cfg.learner
        self._learner = (lr.alpha, lr.gamma, lr.epsilon)
        self._tilings = cfg.store.tilings if st.kind == KIND_TILES else 0
        self._f, self._i = pack(st, self._learner, self.obs_low, self.obs_high, rng,
                                self._tilings)
        self._agent = iview(self._i, "agent")
        self._last_obs = None
        if cfg.store.name in ADAPTIVE_STORES:  # addition | integration: vqe.adapt.episodic
            self.__class__ = AdaptiveAgent
            self._start_adaptation(st)

    # ---- the fast path (vqe.episodes.run_episode drives it)
    @property
    def clipped(self) -> int:
        """Observations clipped to the box since the last ``begin``."""
        return int(self._agent[AGENT_CLIPPED])

    def _call(self, obs, reward, terminated, truncated, mode, action=0) -> int:
        if type(obs) is not np.ndarray:
            obs = np.asarray(obs, np.float64)
        a = agent_step(self._f, self._i, obs, reward, terminated, truncated, mode, action)
        if a == NEED_ROOM:
            self._grow()
            a = agent_step(self._f, self._i, obs, reward, terminated, truncated, mode, action)
            if a == NEED_ROOM:
                raise RuntimeError("the store did not grow")
        return a

    def begin(self, obs) -> int:
        """The first observation of an episode: its rows, the first action."""
        self._agent[AGENT_CLIPPED] = 0
        return self._call(obs, 0.0, False, False, MODE_BEGIN)

    def step(self, obs, reward: float, terminated: bool, truncated: bool) -> int:
        """The step's observation: update, then the next action (DONE, -1, when the episode
        ended)."""
        return self._call(obs, reward, terminated, truncated, MODE_STEP)

    def _grow(self) -> None:
        st = grow(unpack(self._f, self._i, self._template), self.cfg.store.memory_budget)
        rows = iview(self._i, "rows").copy()
        f, i = pack(st, self._learner, self.obs_low, self.obs_high, rng_state(self._i),
                    self._tilings, agent=self._agent.copy())
        iview(i, "rows")[:] = rows
        self._template, self._f, self._i = st, f, i
        self._agent = iview(i, "agent")

    # ---- the field's API
    def act(self, obs) -> int:
        """Observe ``obs`` (creating its rows where the store does) and choose an action
        (epsilon-greedy)."""
        a = self._call(obs, 0.0, False, False, MODE_BEGIN)
        self._last_obs = obs
        return a + self.action_start

    def update(self, obs, action: int, reward: float, next_obs, terminated: bool,
               truncated: bool = False) -> None:
        """Q-learning update of (obs, action) towards ``reward + gamma max_b Q(next_obs, b)``
        (``reward`` alone when terminated). After ``a = act(obs)`` this is the fast path's
        step, draw for draw; for another (obs, action) the rows of obs are looked up first."""
        action = int(action) - self.action_start
        if obs is not self._last_obs or action != int(self._agent[AGENT_ACTION]):
            self._call(obs, 0.0, False, False, MODE_SET, action)
        self._call(next_obs, float(reward), bool(terminated), bool(truncated), MODE_UPDATE)
        self._last_obs = None

    def learn(self, env, episodes: int, max_steps: int | None = None):
        """Run ``episodes`` episodes on ``env`` (vqe.episodes.run_episode): episode k of the
        agent's life resets with ``episode_seed(seed, k)``; an episode ends when it terminates,
        is truncated, or after ``max_steps`` steps (default: the env's time limit, else
        unlimited). Returns a pandas DataFrame, one row per episode: episode,
        episode_return, steps, terminated, clipped, rewards, n_states."""
        import pandas as pd

        from vqe.episodes import run_episode

        if max_steps is None:
            spec = getattr(env, "spec", None)
            max_steps = getattr(spec, "max_episode_steps", None) or np.iinfo(np.int64).max
        rows = []
        for _ in range(episodes):
            k = self.episodes_done
            rec = run_episode(self, env, episode_seed(self.seed, k), max_steps,
                              self.action_start)
            self.episodes_done += 1
            rows.append({"episode": k, **rec, "n_states": self.n_states})
        return pd.DataFrame(rows)

    # ---- what it holds
    def store_arrays(self):
        """The store as a vqe.kernels.stores.StoreArrays (copies; unit-box coordinates)."""
        return unpack(self._f, self._i, self._template)

    @property
    def n_states(self) -> int:
        """Rows the store holds."""
        return int(iview(self._i, "count")[0])

    @property
    def nbytes(self) -> int:
        """Bytes of the packed agent."""
        return int(self._f.nbytes + self._i.nbytes)

    def snapshot(self) -> Snapshot:
        """The store's final state (docs/model.md §10) in observation units: sites (cell or
        tile centres for the lattice stores and tiles), Q rows, visits."""
        st = self.store_arrays()
        unit = np.zeros(st.lo.shape[0]), np.ones(st.lo.shape[0])
        snap = tiles_snapshot(st, *unit) if st.kind == KIND_TILES else snapshot(st, *unit)
        snap.sites = self.obs_low + snap.sites * (self.obs_high - self.obs_low)
        snap.obs_low, snap.obs_high = self.obs_low.copy(), self.obs_high.copy()
        return snap

    def greedy_q(self, points) -> np.ndarray:
        """Q values (k, A) at observation points (k, D), without changing the agent: a point
        the store holds no row for (a Q-Block cell never visited, no radius site within the
        radius, a tile never seen while the table had room) reads as zeros."""
        st = self.store_arrays()
        points = np.asarray(points, np.float64)
        u = (np.clip(points, self.obs_low, self.obs_high) - self.obs_low) / (
            self.obs_high - self.obs_low)
        count = self.n_states
        out = np.zeros((len(u), self.n_actions))
        if st.kind == KIND_TILES:
            from vqe.stores.tiles import key_hash, tile_keys

            size = int(st.params[3])
            iht = {tuple(int(c) for c in key): row for row, key in enumerate(st.keys[:count])}
            for k, x in enumerate(u):
                for key in tile_keys(x, int(st.n[0]), self._tilings):
                    row = iht.get(key)
                    if row is None and count == size:
                        row = key_hash(key) % size
                    if row is not None:
                        out[k] += st.q[row]
            return out
        if st.kind == KIND_RADIUS:  # the nearest site within the radius (ties: lowest index)
            sites = st.sites[:count]
            for at in range(0, len(u), 1024):
                d2 = ((u[at: at + 1024, None, :] - sites[None]) ** 2).sum(axis=2)
                near = d2.argmin(axis=1)
                hit = d2[np.arange(len(near)), near] <= st.params.radius_sq
                out[at: at + 1024][hit] = st.q[near[hit]]
            return out
        probe = Agent.__new__(Agent)  # a copy: a Q-Block lookup would create a row
        probe.__dict__.update(self.__dict__)
        probe._f, probe._i = self._f.copy(), self._i.copy()
        probe._agent = iview(probe._i, "agent")
        for k, x in enumerate(points):
            probe._call(x, 0.0, False, False, MODE_SET, 0)
            row = int(iview(probe._i, "rows")[0])
            if row < count:
                out[k] = st.q[row]
        return out

    def partition_figure(self, ax=None, resolution: int = 300, labels=("observation 0",
                                                                        "observation 1"),
                         legend: bool = True):
        """The partition of a 2-D observation box coloured by greedy action (the thesis's
        partition pictures, vqe.pipelines.partition: cells and sites); tile coding has no
        cells, so its picture is the greedy action of Q on a grid of ``resolution`` / 2 per
        side. Returns the matplotlib Figure."""
        import matplotlib.pyplot as plt

        from vqe.pipelines import figures
        from vqe.pipelines.partition import draw

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 5))
        if self._tilings:
            side = max(2, resolution // 2)
            lo, hi = self.obs_low, self.obs_high
            g = [lo[d] + (np.arange(side) + 0.5) * (hi[d] - lo[d]) / side for d in (0, 1)]
            xx, yy = np.meshgrid(*g)
            act = self.greedy_q(np.column_stack([xx.ravel(), yy.ravel()])).argmax(axis=1)
            colours = np.array([plt.matplotlib.colors.to_rgb(
                figures.ACTION_COLOURS[a % len(figures.ACTION_COLOURS)])
                for a in range(self.n_actions)])
            ax.imshow(colours[act.reshape(side, side)], origin="lower", aspect="auto",
                      extent=(lo[0], hi[0], lo[1], hi[1]), interpolation="nearest")
            if legend:
                from matplotlib.patches import Patch

                ax.legend(handles=[Patch(facecolor=colours[a], label=f"action {a}")
                                   for a in sorted(set(act.tolist()))], loc="upper left",
                          bbox_to_anchor=(1.02, 1.0), frameon=False, title="greedy action",
                          title_fontsize=8)
        else:
            draw(ax, self.snapshot().arrays(), env_name="task", resolution=resolution,
                 legend=legend)
            ax.set_aspect("auto")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        return ax.figure


class AdaptiveAgent(Agent):
    """The agent of ``store=addition | integration`` (an :class:`Agent` whose store is a VQE
    set that the addition and integration methods change between episodes; docs/model.md
    §6.11, vqe.adapt.episodic). ``begin`` and ``step`` record each step's unit-box
    observation, the observation after it, the action and the row; at an episode's end the
    controller reads them and a new site set, if any, is swapped in before the next episode
    (kept rows keep their Q values and visits, new rows get Q values from the agent's kernel
    stream). Learn with ``learn`` (or ``begin`` / ``step``): ``act`` / ``update`` drive no
    episodes and are refused."""

    def _start_adaptation(self, st) -> None:
        from vqe.adapt.episodic import TaskAdaptation

        q_init, n_actions = self.cfg.learner.q_init, self.n_actions

        def fresh_q(k: int) -> np.ndarray:
            q = np.zeros((k, n_actions))
            fill_uniform(iview(self._i, "rng").view(np.uint64), q, q_init)
            return q

        count = int(st.count[0])
        self.adaptation = TaskAdaptation(self.cfg, self.obs_low.shape[0], n_actions,
                                         st.q[:count].copy(), self.seed, fresh_q)
        self._views()
        self._trace: list[tuple] = []

    def _views(self) -> None:
        self._u = fview(self._f, self._i, "u")
        self._rows = iview(self._i, "rows")

    def begin(self, obs) -> int:
        a = Agent.begin(self, obs)
        self._trace = []
        self._at = (self._u.copy(), a, int(self._rows[0]))
        self._return = 0.0
        return a

    def step(self, obs, reward: float, terminated: bool, truncated: bool) -> int:
        a = Agent.step(self, obs, reward, terminated, truncated)
        u = self._u.copy()
        self._trace.append((*self._at, u))
        self._return += float(reward)
        if terminated or truncated:
            self._end_episode(bool(terminated))
        else:
            self._at = (u, a, int(self._rows[0]))
        return a

    def act(self, obs) -> int:
        raise NotImplementedError("store=addition | integration adapt between episodes: use "
                                  "learn(env, episodes) (or begin / step)")

    def update(self, *args, **kwargs) -> None:
        self.act(None)

    def _end_episode(self, terminated: bool) -> None:
        from vqe.adapt.episodic import swapped_store

        tr = self._trace
        dim, n_actions = self.obs_low.shape[0], self.n_actions
        obs = np.array([x[0] for x in tr]).reshape(-1, dim)
        nobs = np.array([x[3] for x in tr]).reshape(-1, dim)
        act = np.array([x[1] for x in tr], np.int64)
        row = np.array([x[2] for x in tr], np.int64)
        c = self.n_states
        cap = int(self._template.q.shape[0])
        q = fview(self._f, self._i, "q").reshape(cap, n_actions)[:c]
        sites = fview(self._f, self._i, "sites").reshape(cap, dim)[:c]
        origin = iview(self._i, "origin")[:c].astype(np.int8)
        stage = iview(self._i, "stage")[:c].astype(np.int16)
        new = self.adaptation.end_episode(obs, nobs, act, row, self._return, terminated,
                                          sites, q, origin, stage)
        self._trace = []
        if new is None:
            return
        st = swapped_store(new, iview(self._i, "visits")[:c].copy(), n_actions, dim,
                           self.cfg.learner.q_init)
        self._template = st
        self._f, self._i = pack(st, self._learner, self.obs_low, self.obs_high,
                                rng_state(self._i), 0, agent=self._agent.copy())
        self._agent = iview(self._i, "agent")
        self._views()


def run_task_trial(cfg: RunConfig, trial: int, env=None) -> TrialResult:
    """One trial of an episodic task (vqe.episodes): the env made from the task's id (or the
    given one), ``budget.episodes`` episodes, per-episode records with the extras
    episode_return, steps, terminated, clipped."""
    from vqe.episodes import run_episodes
    from vqe.tasks import make_env, task_of
    from vqe.validation import validate

    validate(cfg)
    task = task_of(cfg.env)
    seed = trial_seed(cfg.seed, trial)
    agent = Agent.from_config(cfg, task, seed)
    made = env is None
    env = make_env(task) if made else env
    try:
        cols, extra = run_episodes(agent, env, task, seed, cfg.budget.episodes,
                                   n_states=lambda: agent.n_states,
                                   store_bytes=lambda: agent.nbytes)
    finally:
        if made:
            env.close()
    if isinstance(agent, AdaptiveAgent):
        extra.update(agent.adaptation.extra())
    return TrialResult(trial=trial, seed=seed, episodes=cols, snapshot=agent.snapshot(),
                       extra=extra)


__all__ = ["DONE", "AdaptiveAgent", "Agent", "build_task_store", "run_task_trial", "space_box"]
