"""``run_classic_trial``: a trial on a compiled classic-control task, whole in compiled code.

``env=mountaincar|cartpole|acrobot|pendulum`` run here (``vqe.trial.run_trial`` sends them),
through the compiled episodic loop ``vqe.kernels.episodic``: the world (``vqe.worlds.classic``)
and the agent in one compiled call for all of a trial's episodes. The result is the one
``vqe.agent.run_task_trial`` gives on the same task (the generic path: a Python loop around
Gymnasium's ``env.step``, which stays for ``env=gym``), bit for bit: the same episode
records and extras, the same final store (tests/test_classic_trial.py, for every world and
store kind, on Gymnasium's own envs). The semantics are ``vqe.episodes``' (docs/model.md
§13).

Set-up as vqe.agent's: the task (``vqe.tasks.task_of``), the store over the unit box
(``vqe.agent.build_task_store``, the arrangement's draws from ``setup_rng``), the kernel
stream's Q values of the rows that exist from the start. The loop stops only when a growing
store needs room; the store grows (``vqe.stores.grow``) and the loop resumes where it stopped.
The adaptive stores (``store=addition|integration``, vqe.adapt.episodic) run one loop call
per episode, recording the episode's trace, and the controller between calls.
``store_bytes`` is the packed agent's size (``vqe.agent.Agent.nbytes``, as the generic path
records it), constant between growths; ``seconds`` is a call's wall-clock time shared evenly
by the episodes it ended (the loop never leaves compiled code between episodes).
"""

from __future__ import annotations

import time

import numpy as np

from vqe.config import ADAPTIVE_STORES, RunConfig
from vqe.episodes import EPISODE_EXTRAS
from vqe.kernels import episodic as loop
from vqe.kernels.rng import fill_uniform
from vqe.kernels.stores import DERIVED_FIELDS, param_vector
from vqe.result import TrialResult
from vqe.rng import splitmix64_state
from vqe.seeding import STREAM_ENV, STREAM_KERNEL, setup_rng, stream_seed, trial_seed


class ClassicRunner:
    """The state of one trial on a classic task between loop calls: world parameters, store,
    random stream, the loop's control arrays and the per-episode outputs."""

    def __init__(self, cfg: RunConfig, trial: int):
        from vqe.agent import build_task_store
        from vqe.stores.tiles import KIND_TILES
        from vqe.tasks import task_of
        from vqe.validation import validate
        from vqe.worlds.classic import WORLDS

        self.cfg = validate(cfg)
        self.task = task = task_of(cfg.env)
        self.world = WORLDS[cfg.env.name]
        self.params = self.world.params(**dict(task.kwargs))
        self.seed = trial_seed(cfg.seed, trial)
        self.trial = trial
        st = build_task_store(cfg, task.dim, task.n_actions, setup_rng(self.seed))
        self.rng = splitmix64_state(stream_seed(self.seed, STREAM_KERNEL))
        fill_uniform(self.rng, st.q[: int(st.count[0])], cfg.learner.q_init)
        self.store = st
        self.tilings = cfg.store.tilings if st.kind == KIND_TILES else 0
        lr = cfg.learner
        self.lp = np.array([lr.alpha, lr.gamma, lr.epsilon])
        self.seeds = np.array([self.seed, STREAM_ENV], dtype=np.uint64)
        self.wstate = np.zeros(self.world.N_STATE)
        self.obs = np.zeros(self.world.N_OBS)
        self.u = np.zeros(task.dim)
        self.ctl = np.zeros(loop.N_CTL, dtype=np.int64)
        self.acc = np.zeros(loop.N_ACC)
        self.key = np.zeros(task.dim + 1, dtype=np.int64)  # tiles: a tile's key
        self.rows = np.zeros(max(1, self.tilings), dtype=np.int64)  # tiles: current rows
        self.nxt = np.zeros(max(1, self.tilings), dtype=np.int64)  # tiles: the next ones
        # the adaptive stores (vqe.adapt.episodic): the controller and the episode's trace
        self.adaptation = None
        z = np.zeros(0, np.int64)
        self.trace = (np.zeros((0, task.dim)), z, z.copy())
        if cfg.store.name in ADAPTIVE_STORES:
            from vqe.adapt.episodic import TaskAdaptation

            q_init, n_actions = lr.q_init, task.n_actions

            def fresh_q(k: int) -> np.ndarray:
                q = np.zeros((k, n_actions))
                fill_uniform(self.rng, q, q_init)
                return q

            count = int(st.count[0])
            self.adaptation = TaskAdaptation(cfg, task.dim, n_actions, st.q[:count].copy(),
                                             self.seed, fresh_q)
            m = task.max_steps
            self.trace = (np.zeros((m + 1, task.dim)), np.zeros(m, np.int64),
                          np.zeros(m, np.int64))
        n = cfg.budget.episodes
        self.out = {"episode_return": np.zeros(n), "steps": np.zeros(n, np.int64),
                    "terminated": np.zeros(n, np.int8), "clipped": np.zeros(n, np.int64),
                    "rewards": np.zeros(n, np.int64), "n_states": np.zeros(n, np.int64)}

    @property
    def episodes_done(self) -> int:
        return int(self.ctl[loop.C_EPISODE])

    @property
    def steps_done(self) -> int:
        """Steps taken since the trial began."""
        return int(self.ctl[loop.C_TOTAL])

    def nbytes(self) -> int:
        """Bytes of the generic path's packed agent on this store (vqe.agent.Agent.nbytes)."""
        from vqe.kernels.packing import pack

        f, i = pack(self.store, self.lp, self.task.obs_low, self.task.obs_high, self.rng,
                    self.tilings)
        return int(f.nbytes + i.nbytes)

    def _store_args(self) -> tuple:
        """The store's arrays as the loop takes them (its parameters as a float vector; not
        the lookup aids of vqe.kernels.stores.DERIVED_FIELDS)."""
        st = self.store._replace(params=param_vector(self.store.params))
        return tuple(v for k, v in st._asdict().items() if k not in DERIVED_FIELDS)

    def call(self, end: int) -> int:
        """One loop call towards episode ``end``; returns the steps it ran (it stops early
        when a growing store needs room)."""
        o = self.out
        fn = loop.kernel(self.store.kind)
        return fn(end, self.params, self.task.max_steps, self.seeds, self.lp,
                  self.task.obs_low, self.task.obs_high, *self._store_args(), self.rng, self.wstate,
                  self.obs, self.u, self.ctl, self.acc, self.key, self.rows, self.nxt,
                  o["episode_return"], o["steps"], o["terminated"], o["clipped"],
                  o["rewards"], o["n_states"], *self.trace)

    def run(self, end: int, cols: dict[str, np.ndarray] | None = None) -> None:
        """Run until ``end`` episodes are done, growing the store when the loop asks; fills
        ``cols`` (EPISODE_COLUMNS) for the episodes ended."""
        from vqe.stores.build import grow

        if self.adaptation is not None:
            return self._run_adaptive(end, cols)
        while self.episodes_done < end:
            first = self.episodes_done
            start = time.perf_counter()
            self.call(end)
            seconds = time.perf_counter() - start
            last = self.episodes_done
            if cols is not None and last > first:
                cols["seconds"][first:last] = seconds / (last - first)
                cols["store_bytes"][first:last] = self.nbytes()
            if last < end:
                self.store = grow(self.store, self.cfg.store.memory_budget)

    def _run_adaptive(self, end: int, cols: dict[str, np.ndarray] | None) -> None:
        """:meth:`run` for the adaptive stores: one loop call per episode (a VQE set never
        grows), its trace to the controller at the episode's end, the new site set (if any)
        swapped in before the next (``vqe.agent.AdaptiveAgent``'s steps, in the same order)."""
        from vqe.adapt.episodic import swapped_store

        o, dim, (tr_u, tr_a, tr_row) = self.out, self.task.dim, self.trace
        while self.episodes_done < end:
            e = self.episodes_done
            start = time.perf_counter()
            self.call(e + 1)
            if self.episodes_done != e + 1:  # only a growing store stops early
                raise RuntimeError("the episodic loop stopped early on a VQE set")
            t = int(o["steps"][e])
            st, c = self.store, int(self.store.count[0])
            new = self.adaptation.end_episode(
                tr_u[:t], tr_u[1:t + 1], tr_a[:t], tr_row[:t], float(o["episode_return"][e]),
                bool(o["terminated"][e]), st.sites[:c], st.q[:c], st.origin[:c],
                st.stage[:c])
            if new is not None:
                self.store = swapped_store(new, st.visits[:c], self.task.n_actions, dim,
                                           self.cfg.learner.q_init)
            o["n_states"][e] = int(self.store.count[0])
            if cols is not None:
                cols["seconds"][e] = time.perf_counter() - start
                cols["store_bytes"][e] = self.nbytes()

    def snapshot(self):
        """The store's final state in observation units (vqe.agent.Agent.snapshot's)."""
        from vqe.stores.build import snapshot
        from vqe.stores.tiles import KIND_TILES, tiles_snapshot

        st, dim = self.store, self.task.dim
        unit = np.zeros(dim), np.ones(dim)
        snap = tiles_snapshot(st, *unit) if st.kind == KIND_TILES else snapshot(st, *unit)
        low, high = self.task.obs_low, self.task.obs_high
        snap.sites = low + snap.sites * (high - low)
        snap.obs_low, snap.obs_high = low.copy(), high.copy()
        return snap


def run_classic_trial(cfg: RunConfig, trial: int) -> TrialResult:
    """Every episode of one trial on a compiled classic task (module docstring)."""
    from vqe.result import EPISODE_COLUMNS

    runner = ClassicRunner(cfg, trial)
    n = cfg.budget.episodes
    cols = {k: np.zeros(n, dtype=t) for k, t in EPISODE_COLUMNS.items()}
    runner.run(n, cols)
    cols["episode"][:] = np.arange(n)
    cols["rewards"][:] = runner.out["rewards"]
    cols["n_states"][:] = runner.out["n_states"]
    extra = {k: runner.out[k].copy() for k in EPISODE_EXTRAS}
    if runner.adaptation is not None:
        extra.update(runner.adaptation.extra())
    return TrialResult(trial=trial, seed=runner.seed, episodes=cols,
                       snapshot=runner.snapshot(), extra=extra)
