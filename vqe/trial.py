"""``run_trial(cfg, trial) -> TrialResult``: the one door into the compiled kernels.

A trial is a pure function of its resolved configuration and its index: the seed of every
random stream derives from ``(cfg.seed, trial)`` (``vqe.seeding``), so the same inputs give the
same bytes in any process. Setup order (the twin, ``vqe.twin``, follows it exactly):

1. setup generator (numpy): bait positions (bait world), then site jitter / random sites;
2. kernel stream (xoshiro256**): Q values of the rows that exist from the start, row by row;
3. the agent's start (position, and heading in Model I), drawn like a relocation;
4. the start state's row (created if the store creates rows).
"""

from __future__ import annotations

import time

import numpy as np

from vqe.config import ADAPTIVE_STORES, CLASSIC_TASKS, TASKS, LearnerConfig, RunConfig
from vqe.kernels import polar_sites
from vqe.kernels.rng import fill_uniform
from vqe.kernels.stores import GROWING_KINDS, KIND_SITES, StoreArrays
from vqe.kernels.turns import (
    POLICY_CODES,
    LearnerParams,
    Trace,
    TurnState,
    kernel,
    no_trace,
    start,
)
from vqe.reads import declares, trial_reads
from vqe.result import EPISODE_COLUMNS, ORIGIN_TEMPORARY, TrialResult
from vqe.rng import splitmix64_state
from vqe.seeding import STREAM_KERNEL, setup_rng, stream_seed, trial_seed
from vqe.stores import (
    grow,
    lattice_store,
    n_states,
    qblock_store,
    radius_store,
    sites_store,
    snapshot,
    store_nbytes,
)
from vqe.stores.arrangements import arranged_sites, lattice_sites
from vqe.validation import validate
from vqe.worlds import baitview
from vqe.worlds.spec import BAITVIEW, WorldSpec, make_world


def initial_sites(cfg: RunConfig, world: WorldSpec, setup: np.random.Generator):
    """The sites a VQE store starts with: the arrangement, or the addition method's
    temporary lattice (thesis 6.3.1). Returns (sites, origin code) or None for cell stores."""
    s = cfg.store
    if s.name == "vqe":
        return arranged_sites(s.n, world.obs_low, world.obs_high, s.arrangement, s.angle,
                              s.noise, setup), None
    if s.name in ADAPTIVE_STORES:
        return lattice_sites(s.adapt.temp_n, world.obs_low, world.obs_high), ORIGIN_TEMPORARY
    return None


def build_store(cfg: RunConfig, world: WorldSpec, setup: np.random.Generator) -> StoreArrays:
    """The configured value store, before any Q value is drawn."""
    s = cfg.store
    lo, hi, n_actions, q_init = world.obs_low, world.obs_high, world.n_actions, cfg.learner.q_init
    if s.name == "lattice":
        return lattice_store(s.n, lo, hi, n_actions, q_init, s.memory_budget)
    if s.name == "qblock":
        return qblock_store(s.n, lo, hi, n_actions, q_init)
    if s.name == "radius":
        return radius_store(s.radius, lo, hi, n_actions, q_init)
    sites, origin = initial_sites(cfg, world, setup)
    kwargs = {} if origin is None else {"origin": origin}
    return sites_store(sites, n_actions, lo, hi, q_init, **kwargs)


def learner_parameters(lr: LearnerConfig) -> LearnerParams:
    """The loop's learner record (vqe.kernels.turns.LearnerParams). The loop reads epsilon
    under epsilon-greedy only and the temperature under softmax only (vqe.reads declares them
    so)."""
    return LearnerParams(alpha=float(lr.alpha), gamma=float(lr.gamma),
                         epsilon=float(lr.epsilon), temperature=float(lr.temperature),
                         policy=POLICY_CODES[lr.policy])


class TrialRunner:
    """The mutable state of one trial between kernel calls: store, agent, random stream.

    An untraced call of at least ``table_min_turns`` turns on Model I's irregular VQE set
    first gives the store its polar sites table (``vqe.kernels.polar_sites``: the same rows,
    fewer atan2 calls; built once per site set, not counted in ``store_bytes``)."""

    table_min_turns = 10_000  # shorter calls do not repay the table's build (~1 ms)

    def __init__(self, cfg: RunConfig, trial: int):
        self.cfg = validate(cfg)
        self.trial = trial
        self.seed = trial_seed(cfg.seed, trial)
        setup = setup_rng(self.seed)
        self.world = make_world(cfg.env, setup)
        self.store = build_store(cfg, self.world, setup)
        self._table_tried = None  # the site set a polar table was last tried for
        self.rng = splitmix64_state(stream_seed(self.seed, STREAM_KERNEL))
        lr = cfg.learner
        self.learner = learner_parameters(lr)
        fill_uniform(self.rng, self.store.q[: n_states(self.store)], lr.q_init)
        self.pos = np.zeros(3)
        self.clock = np.array([0, -1], dtype=np.int64)  # turn counter, current row (unknown)
        start(self.world.params, self.world.geo, self.rng, self.pos)
        self._no_trace = no_trace(self.world.dim)
        self.run(0)  # looks up (and creates) the start state's row

    def state(self, counts: np.ndarray) -> TurnState:
        """The loop's TurnState: this trial's stream, position and clock, ``counts``."""
        return TurnState(self.rng, self.pos, self.clock, counts)

    @property
    def row(self) -> int:
        """The current state's row."""
        return int(self.clock[1])

    def run(self, n: int, trace=None) -> tuple[int, int]:
        """Run n turns; returns (rewards, wall hits). trace: optional tuple of arrays
        (obs (n, D), next_obs (n, D), action (n,) int64, event (n,) int8, row (n,) int64)."""
        counts = np.zeros(2, dtype=np.int64)
        state = self.state(counts)
        w = self.world
        if trace is None and n >= self.table_min_turns:
            self.add_polar_table()
        done = 0
        while done < n or self.clock[1] < 0:
            tr = self._no_trace if trace is None else Trace(*(a[done:] for a in trace))
            turns = kernel(w.kind, self.store.kind, w.dim, w.n_actions)
            done += turns(n - done, w.params, w.geo, self.learner, self.store, state, tr)
            if done < n or self.clock[1] < 0:
                if self.store.kind not in GROWING_KINDS:  # only growing stores stop early
                    raise RuntimeError("the turn loop stopped early on a fixed store")
                self.store = grow(self.store, self.cfg.store.memory_budget)
        return int(counts[0]), int(counts[1])

    def add_polar_table(self) -> None:
        """Give the store its polar sites table if it is Model I's irregular 2-D VQE set
        (not a lattice, nor a turned one: those have their own arithmetic) without one."""
        st, w = self.store, self.world
        if (w.kind != BAITVIEW or w.dim != 2 or st.kind != KIND_SITES or int(st.n[0]) != 0
                or st.ptab.shape[0] > 0 or self._table_tried is st.sites):
            return
        self._table_tried = st.sites  # a set too large for the table is not tried again
        self.store = st._replace(ptab=polar_sites.build(
            st, baitview.distance_bound(w.params, w.geo)))

    def replace_store(self, store: StoreArrays, look_up: bool = True) -> None:
        """Swap in a new site set (adaptive methods); the current state is looked up again,
        now or (``look_up=False``) by the next kernel call, which looks up an unknown row
        before its first turn (``clock[1] = -1``: the same lookup, no random draw for a fixed
        set)."""
        self.store = store
        self.clock[1] = -1
        if look_up:
            self.run(0)


def empty_episodes(n: int) -> dict[str, np.ndarray]:
    return {k: np.zeros(n, dtype=t) for k, t in EPISODE_COLUMNS.items()}


@declares(trial_reads)
def run_trial(cfg: RunConfig, trial: int) -> TrialResult:
    """Run every episode of one trial; raises MemoryBudgetError for a Q-Table, or a growing
    store's next doubling, over ``store.memory_budget``. An episodic task runs
    ``vqe.classic_trial.run_classic_trial`` (``env=mountaincar|cartpole|acrobot|pendulum``,
    compiled whole) or ``vqe.agent.run_task_trial`` (``env=gym``); vqe.episodes."""
    if cfg.env.name in CLASSIC_TASKS:
        from vqe.classic_trial import run_classic_trial

        return run_classic_trial(cfg, trial)
    if cfg.env.name in TASKS:
        from vqe.agent import run_task_trial

        return run_task_trial(cfg, trial)
    runner = TrialRunner(cfg, trial)
    episodes = empty_episodes(cfg.budget.episodes)
    extra: dict[str, np.ndarray] = {}
    controller = None
    if cfg.store.name in ADAPTIVE_STORES:
        from vqe.adapt.runner import make_controller

        controller = make_controller(runner)
    for e in range(cfg.budget.episodes):
        start = time.perf_counter()
        if controller is None:
            rewards, walls = runner.run(cfg.budget.turns)
        else:
            rewards, walls = controller.run_episode(runner, cfg.budget.turns)
        episodes["seconds"][e] = time.perf_counter() - start
        episodes["episode"][e] = e
        episodes["rewards"][e] = rewards
        episodes["wall_hits"][e] = walls
        episodes["n_states"][e] = n_states(runner.store)
        episodes["store_bytes"][e] = store_nbytes(runner.store)
    if controller is not None:
        extra = controller.extra()
    snap = snapshot(runner.store, runner.world.obs_low, runner.world.obs_high)
    return TrialResult(trial=trial, seed=runner.seed, episodes=episodes, snapshot=snap,
                       extra=extra)
