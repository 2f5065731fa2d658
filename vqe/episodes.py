"""Episodic Q-learning on a task: the semantics, in one place, with a plain reference
(docs/model.md §13).

Every path that learns on an episodic task (``env=gym|mountaincar|cartpole|acrobot|pendulum``)
computes exactly what this module's plain-Python reference computes, bit for bit:
``vqe.agent.Agent`` (compiled store operations around Gymnasium's ``env.step``) and any compiled
episodic loop (a compiled world and agent in one call) must give the same episode records and
the same final Q rows for the same configuration, seed and trial. :func:`run_reference_trial`
is the reference; tests/test_episodes.py holds the agent to it.

Trial set-up (seeds: ``vqe.seeding``). ``s = trial_seed(cfg.seed, trial)``.

1. Task: ``vqe.tasks.task_of(cfg.env)``: the env's id, the observation box [low, high] (D,
   float64), A actions, ``max_steps`` (``env.max_steps``, or the task's time limit: 200
   MountainCar and Pendulum, 500 CartPole and Acrobot).
2. Store, over the unit box [0, 1]^D (``vqe.agent.build_task_store``): the numpy generator
   ``setup_rng(s)`` draws the VQE arrangement's random sites or jitter (as a thesis trial's).
3. The kernel stream, xoshiro256** seeded ``stream_seed(s, STREAM_KERNEL)`` (``vqe.rng``):
   first the Q values of the rows that exist from the start (Q-Table cells, VQE sites), row by
   row, action by action, ``q_init * U``; then, in the order they happen, every draw below.
   It is never reseeded within the trial.

Episode e (e = 0 .. budget.episodes - 1):

1. ``obs = env.reset(seed=episode_seed(s, e))`` (Gymnasium seeds the env's own
   ``np_random`` from it: ``np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))``;
   the compiled twins draw their ``N_RESET_DRAWS`` doubles from it, ``np_random.random(k)``).
2. Observe ``obs`` (the rule below), look up its rows (creating rows, each drawing its Q values:
   one draw per action, ``q_init * U`` for the tabular stores, ``(q_init / T) * U`` for tiles),
   and select the action a.
3. Step: ``obs, r, terminated, truncated = env.step(a + action_start)``; ``steps += 1``;
   ``episode_return += float(r)`` (float64, step order); ``truncated = truncated or steps >=
   max_steps``; observe ``obs``. Then, if not terminated, look up the rows of ``obs``
   (creating as above) and ``y = r + gamma * max_b Q(obs, b)``; if terminated, ``y = r`` (no
   bootstrap from a terminal state; no lookup, no row created, no draw). Truncation bootstraps.
   Update ``Q(s, a) += alpha * (y - Q(s, a))`` (tiles: module vqe.stores.tiles), ``visits[row]
   += 1``, with Q(obs, .) read before the update. If terminated or truncated the episode ends;
   else select a for obs and step again.

Observing (``vqe.tasks.unit_observation``): each coordinate as float64, clipped to [low, high]
(``clipped`` counts, per episode, the observations, reset and step, terminal ones too, with at
least one coordinate outside), then ``u = (x - low) / (high - low)`` (a division in float64).
A NaN observation raises.

Selecting (epsilon-greedy, thesis 2.5, the only policy on tasks): one draw v; if v < epsilon, a
second draw w and ``a = min(int(w * A), A - 1)``; else the argmax of Q(s, .), ties to the
lowest action.

Rows (docs/model.md §5, in the unit box): Q-Table and Q-Block: the cell ``min(max(int(u_d *
n), 0), n - 1)`` per dimension (dimension 0 fastest; Q-Block creates a cell's row on first
visit); VQE: the nearest site (squared Euclidean distance summed over dimensions in order; ties
to the lowest index); radius: the nearest site within the radius (distance <= radius, ties to
the lowest index), else a new site at u; tiles: one row per tiling (vqe.stores.tiles).

Records per episode (vqe.records.schema): ``rewards`` = steps with r > 0, ``wall_hits`` = 0,
``n_states`` = rows held at the episode's end, ``store_bytes``, ``seconds``; extras
``episode_return``, ``steps``, ``terminated`` (0 / 1), ``clipped``. ``budget.turns`` is not
read (an episode lasts until it terminates or is truncated).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from vqe.config import RunConfig
from vqe.rng import Xoshiro256
from vqe.seeding import STREAM_KERNEL, episode_seed, setup_rng, stream_seed, trial_seed
from vqe.tasks import Task, make_env, task_of, unit_observation

# Per-episode extras of a task trial (vqe.records.schema.EXTRA_TYPES declares them).
EPISODE_EXTRAS = ("episode_return", "steps", "terminated", "clipped")


class EpisodicAgent(Protocol):
    """What :func:`run_episode` drives: ``begin(obs)`` observes the reset observation and
    returns the first action; ``step(obs, reward, terminated, truncated)`` observes the step's
    observation, updates, and returns the next action (ignored when the episode is over);
    ``clipped`` counts clipped observations since the last ``begin``."""

    clipped: int

    def begin(self, obs) -> int: ...

    def step(self, obs, reward: float, terminated: bool, truncated: bool) -> int: ...


def run_episode(agent: EpisodicAgent, env, seed: int | None, max_steps: int,
                action_start: int = 0) -> dict:
    """One episode (module docstring, steps 1-3); returns its record: episode_return, steps,
    terminated, clipped, rewards (steps with r > 0)."""
    obs, _ = env.reset(seed=seed)
    a = agent.begin(obs)
    steps, total, positive = 0, 0.0, 0
    while True:
        obs, reward, terminated, truncated, _ = env.step(a + action_start)
        steps += 1
        reward = float(reward)
        total += reward
        positive += reward > 0.0
        truncated = bool(truncated) or steps >= max_steps
        a = agent.step(obs, reward, bool(terminated), truncated)
        if terminated or truncated:
            break
    return {"episode_return": total, "steps": steps, "terminated": int(bool(terminated)),
            "clipped": agent.clipped, "rewards": positive}


def run_episodes(agent: EpisodicAgent, env, task: Task, seed: int, episodes: int,
                 n_states: Callable[[], int], store_bytes: Callable[[], int] = lambda: 0,
                 ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``episodes`` episodes of a trial whose derived seed is ``seed`` (episode e resets with
    ``episode_seed(seed, e)``); returns (EPISODE_COLUMNS table, extras)."""
    from vqe.result import EPISODE_COLUMNS

    cols = {k: np.zeros(episodes, dtype=t) for k, t in EPISODE_COLUMNS.items()}
    extra = {"episode_return": np.zeros(episodes), "steps": np.zeros(episodes, np.int64),
             "terminated": np.zeros(episodes, np.int8), "clipped": np.zeros(episodes, np.int64)}
    for e in range(episodes):
        start = time.perf_counter()
        rec = run_episode(agent, env, episode_seed(seed, e), task.max_steps, task.action_start)
        cols["seconds"][e] = time.perf_counter() - start
        cols["episode"][e] = e
        cols["rewards"][e] = rec["rewards"]
        cols["n_states"][e] = n_states()
        cols["store_bytes"][e] = store_bytes()
        for k in EPISODE_EXTRAS:
            extra[k][e] = rec[k]
    return cols, extra


# ---------------------------------------------------------------- the plain reference
class _TabularRows:
    """A thesis store's plain twin (vqe.twin) seen as rows / values / update."""

    def __init__(self, twin):
        self.twin = twin

    def rows(self, u) -> list[int]:
        return [self.twin.row(u)]

    def values(self, rows) -> list[float]:
        return list(self.twin.q[rows[0]])

    def update(self, rows, a: int, target: float, alpha: float) -> None:
        q = self.twin.q[rows[0]]
        q[a] += alpha * (target - q[a])
        self.twin.visits[rows[0]] += 1

    @property
    def q(self):
        return self.twin.q

    @property
    def visits(self):
        return self.twin.visits


def reference_store(cfg: RunConfig, task: Task, setup: np.random.Generator, rng: Xoshiro256):
    """The plain store of the reference: same sites and geometry as the compiled store
    (``vqe.agent.build_task_store``), Q rows drawn from ``rng`` in row order."""
    from vqe.agent import build_task_store
    from vqe.stores.tiles import TilesTwin
    from vqe.twin import TwinLattice, TwinSites

    s, lr = cfg.store, cfg.learner
    if s.name == "tiles":
        return TilesTwin(s.n, s.tilings, s.table_size, task.n_actions, lr.q_init, rng)
    st = build_task_store(cfg, task.dim, task.n_actions, setup)
    args = (task.n_actions, lr.q_init, rng)
    if s.name in ("lattice", "qblock"):
        return _TabularRows(TwinLattice(int(st.n[0]), st.lo, st.inv_w, s.name == "qblock",
                                        *args))
    radius_sq = s.radius * s.radius if s.name == "radius" else None
    return _TabularRows(TwinSites(st.sites[: int(st.count[0])], radius_sq, *args))


class ReferenceAgent:
    """The episodic agent of the module docstring in plain Python (slow: to read and test)."""

    def __init__(self, store, task: Task, alpha: float, gamma: float, epsilon: float,
                 rng: Xoshiro256):
        self.store, self.task, self.rng = store, task, rng
        self.alpha, self.gamma, self.epsilon = alpha, gamma, epsilon
        self.rows: list[int] = []
        self.a = 0
        self.clipped = 0

    def _observe(self, obs) -> list[float]:
        u, clipped = unit_observation(obs, self.task.obs_low, self.task.obs_high)
        self.clipped += clipped
        return u

    def _select(self, rows) -> int:
        q = self.store.values(rows)
        n = len(q)
        if self.rng.uniform() < self.epsilon:
            return min(int(self.rng.uniform() * n), n - 1)
        best = 0
        for b in range(1, n):
            if q[b] > q[best]:
                best = b
        return best

    def begin(self, obs) -> int:
        self.clipped = 0
        self.rows = self.store.rows(self._observe(obs))
        self.a = self._select(self.rows)
        return self.a

    def step(self, obs, reward: float, terminated: bool, truncated: bool) -> int:
        u = self._observe(obs)
        target = reward
        if not terminated:
            nxt = self.store.rows(u)
            q_next = self.store.values(nxt)
            top = q_next[0]
            for v in q_next[1:]:
                top = max(top, v)
            target = reward + self.gamma * top
        self.store.update(self.rows, self.a, target, self.alpha)
        if terminated or truncated:
            return -1
        self.rows = nxt
        self.a = self._select(nxt)
        return self.a


def run_reference_trial(cfg: RunConfig, trial: int, env=None) -> dict:
    """One trial of an episodic task in plain Python (module docstring). Returns the
    episode table, the extras, and the final Q rows and visits (lists of rows)."""
    from vqe.validation import validate

    validate(cfg)
    task = task_of(cfg.env)
    seed = trial_seed(cfg.seed, trial)
    setup = setup_rng(seed)
    rng = Xoshiro256.from_seed(stream_seed(seed, STREAM_KERNEL))
    store = reference_store(cfg, task, setup, rng)
    lr = cfg.learner
    agent = ReferenceAgent(store, task, lr.alpha, lr.gamma, lr.epsilon, rng)
    env = make_env(task) if env is None else env
    q = store.w if hasattr(store, "w") else store.q
    cols, extra = run_episodes(agent, env, task, seed, cfg.budget.episodes,
                               n_states=lambda: len(q))
    return {"episodes": cols, "extra": extra, "q": np.array(q), "visits":
            np.array(store.visits), "seed": seed}
