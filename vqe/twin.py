"""The plain-Python twin of the compiled trial: the thesis's algorithm, written to be read.

Same setup (``vqe.trial.build_store``'s sites, the same seeds) and the same random stream,
draw for draw, as the loops of ``vqe.kernels.turns``, so the two produce identical numbers; the
tests hold them to that. It is about a hundred times slower: use it to check, not to run.

Per turn (thesis 2.4, docs/model.md §4): choose a in state s (epsilon-greedy / softmax /
roulette), move, observe s' where the move ended, Q(s,a) += alpha (r + gamma max_b Q(s',b) -
Q(s,a)) (no bootstrap on a terminal entry), and after entering a reward area relocate and
observe again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vqe.config import RunConfig
from vqe.result import ORIGIN_RADIUS
from vqe.rng import Xoshiro256
from vqe.seeding import STREAM_KERNEL, setup_rng, stream_seed, trial_seed
from vqe.trial import build_store
from vqe.validation import validate
from vqe.worlds.dynamics import EVENT_REWARD, Agent, World
from vqe.worlds.spec import make_world


class TwinStore:
    """Observation -> row, creating rows (Q uniform in [0, q_init)) where the store does."""

    def __init__(self, n_actions: int, q_init: float, rng: Xoshiro256):
        self.q: list[list[float]] = []
        self.visits: list[int] = []
        self.n_actions, self.q_init, self.rng = n_actions, q_init, rng

    def new_row(self) -> int:
        self.q.append([self.rng.uniform() * self.q_init for _ in range(self.n_actions)])
        self.visits.append(0)
        return len(self.q) - 1


class TwinLattice(TwinStore):
    """Q-Table (all n^D cells up front) or Q-Block (cells created on first visit, a dict)."""

    def __init__(self, n, lo, inv_w, lazy, *args):
        super().__init__(*args)
        self.n, self.lo, self.inv_w, self.lazy = n, list(lo), list(inv_w), lazy
        self.cells: dict[tuple[int, ...], int] = {}
        if not lazy:
            for _ in range(n ** len(self.lo)):
                self.new_row()

    def row(self, obs) -> int:
        coords = tuple(min(max(math.floor((x - lo) * w), 0), self.n - 1)
                       for x, lo, w in zip(obs, self.lo, self.inv_w, strict=True))
        if not self.lazy:
            return sum(c * self.n ** d for d, c in enumerate(coords))
        if coords not in self.cells:
            self.cells[coords] = self.new_row()
        return self.cells[coords]


class TwinSites(TwinStore):
    """VQE set: nearest site by a scan of every site (ties -> lowest index); with a radius,
    a new site at the observation when the nearest is farther than the radius."""

    def __init__(self, sites, radius_sq, *args):
        super().__init__(*args)
        self.sites = [list(map(float, s)) for s in sites]
        self.origin = []
        self.radius_sq = radius_sq
        for _ in self.sites:
            self.new_row()

    def row(self, obs) -> int:
        best, best_i = math.inf, -1
        for i, s in enumerate(self.sites):
            dist = 0.0
            for x, c in zip(obs, s, strict=True):
                dist += (x - c) * (x - c)
            if dist < best:
                best, best_i = dist, i
        if self.radius_sq is not None and (best_i < 0 or best > self.radius_sq):
            self.sites.append(list(obs))
            self.origin.append(ORIGIN_RADIUS)
            return self.new_row()
        return best_i


def select_action(q_row: list[float], policy: str, epsilon: float, temperature: float,
                  rng: Xoshiro256) -> int:
    """Thesis 2.5. One draw; epsilon-greedy's random branch draws the action with a second."""
    n = len(q_row)
    u = rng.uniform()
    if policy == "egreedy":
        if u < epsilon:
            return min(int(rng.uniform() * n), n - 1)
        return max(range(n), key=lambda b: (q_row[b], -b))  # argmax, ties -> lowest index
    if policy == "softmax":
        top = max(q_row)
        weights = [math.exp((v - top) / temperature) for v in q_row]
    else:  # roulette: proportional to Q shifted by the row minimum
        low = min(q_row)
        weights = [v - low for v in q_row]
    total = 0.0
    for w in weights:
        total += w
    if total <= 0.0:
        return min(int(u * n), n - 1)
    target, cum = u * total, 0.0
    for b, w in enumerate(weights):
        cum += w
        if target < cum:
            return b
    return n - 1


@dataclass
class TwinResult:
    rewards: np.ndarray  # per episode
    wall_hits: np.ndarray
    n_states: np.ndarray
    q: np.ndarray  # final Q rows
    visits: np.ndarray
    sites: np.ndarray | None  # final sites of a VQE store


def make_twin_store(cfg: RunConfig, world, setup, rng: Xoshiro256) -> TwinStore:
    st = build_store(cfg, world, setup)  # the same sites (and lattice geometry) as the kernel
    args = (world.n_actions, cfg.learner.q_init, rng)
    if cfg.store.name in ("lattice", "qblock"):
        return TwinLattice(int(st.n[0]), st.lo, st.inv_w, cfg.store.name == "qblock", *args)
    radius_sq = cfg.store.radius * cfg.store.radius if cfg.store.name == "radius" else None
    return TwinSites(st.sites[: int(st.count[0])], radius_sq, *args)


def run_trial_twin(cfg: RunConfig, trial: int) -> TwinResult:
    """One trial in plain Python (fixed stores only: lattice, qblock, vqe, radius)."""
    validate(cfg)
    seed = trial_seed(cfg.seed, trial)
    setup = setup_rng(seed)
    world_spec = make_world(cfg.env, setup)
    world = World(world_spec)
    rng = Xoshiro256.from_seed(stream_seed(seed, STREAM_KERNEL))
    store = make_twin_store(cfg, world_spec, setup, rng)
    lr = cfg.learner
    agent = Agent()
    world.relocate(agent, rng)
    row = store.row(world.observe(agent))
    episodes = cfg.budget.episodes
    rewards, walls, states = (np.zeros(episodes, dtype=np.int64) for _ in range(3))
    for e in range(episodes):
        for _ in range(cfg.budget.turns):
            a = select_action(store.q[row], lr.policy, lr.epsilon, lr.temperature, rng)
            reward, event = world.move(agent, a, rng)
            rewards[e] += event == EVENT_REWARD
            walls[e] += event == -1
            next_row = store.row(world.observe(agent))
            target = reward
            if not (world.terminal and event == EVENT_REWARD):
                target += lr.gamma * max(store.q[next_row])
            store.q[row][a] += lr.alpha * (target - store.q[row][a])
            store.visits[row] += 1
            if event == EVENT_REWARD:
                world.relocate(agent, rng)
                next_row = store.row(world.observe(agent))
            row = next_row
        states[e] = len(store.q)
    sites = np.array(store.sites) if isinstance(store, TwinSites) else None
    return TwinResult(rewards, walls, states, np.array(store.q), np.array(store.visits), sites)
