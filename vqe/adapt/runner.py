"""``store=addition | integration`` in a trial: the kernel run in chunks, a controller between.

``vqe.trial.run_trial`` calls :func:`make_controller` once per trial and then, per episode,
``run_episode(runner, turns) -> (rewards, wall_hits)``; at the end ``extra()`` gives the
per-episode extras. Each chunk of ``store.adapt.chunk`` turns is run with a trace; the
controller reads it and may return a new site set, which is built into a fixed VQE store and
swapped in (``TrialRunner.replace_store``) before the next chunk. Visit counts follow their rows.

Two implementations give the same bytes: the compiled chunk loop
(``vqe.adapt.compiled.chunk_loop.drive``, the default: the kernel, the STV pipe and the
integration tracker back to back, Python entered only when a grouping or a merge round is due,
via the controllers' ``resume``) and
:meth:`AdaptiveRun.run_episode_reference` (a Python loop calling ``observe`` after each chunk;
``make_controller(runner, fast=False)``). Once no chunk can change the site set any more
(``finished``), the rest of an episode is one untraced kernel call.

Random streams: fresh Q rows of new VQEs come from the kernel stream (like every row the
stores create, docs/model.md §4); LBG's placements and splits from a numpy Generator on stream
``STREAM_ADAPT`` of the trial seed. The run is therefore a pure function of (config, trial).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vqe.kernels.rng import fill_uniform
from vqe.kernels.turns import Trace
from vqe.seeding import stream_seed
from vqe.stores import n_states, sites_store
from vqe.stores.edited_grid import EditedGrid
from vqe.worlds.spec import BUGPOS

from .compiled.chunk_loop import R_ROOM, R_TURNS, drive, empty_tracker
from .controller import AdditionController, IntegrationController
from .siteset import SiteSet

STREAM_ADAPT = 2  # spawn key of the adaptation stream (vqe.seeding uses 0 and 1)


class AdaptiveRun:
    """Chunked running of one trial with an addition or integration controller."""

    def __init__(self, runner, fast: bool | None = None):
        cfg = runner.cfg  # validated (vqe.validation) by the runner
        a, w = cfg.store.adapt, runner.world
        self.chunk = int(a.chunk)
        q_init, n_actions = cfg.learner.q_init, w.n_actions

        def fresh_q(k: int) -> np.ndarray:
            q = np.zeros((k, n_actions))
            fill_uniform(runner.rng, q, q_init)
            return q

        st = runner.store
        count = n_states(st)
        # the addition method's parameters as this trial uses them (docs/model.md §6)
        ratio = float(a.ratio_by_actions.get(str(n_actions), a.ratio))
        target = a.merge_min_added if cfg.store.name == "integration" else a.target
        a = dataclasses.replace(a, ratio=ratio, target=target)
        grouping = "blocks" if w.kind == BUGPOS else "lbg"
        rng = np.random.default_rng(stream_seed(runner.seed, STREAM_ADAPT))
        self.ctrl = AdditionController(a, n_actions, w.obs_low, w.obs_high, grouping, fresh_q,
                                       rng, fast)
        self.addition = self.ctrl
        # fast: the compiled chunk loop (vqe.adapt.compiled.chunk_loop.drive), else
        # run_episode_reference
        self.fast = self.addition.fast
        self.integration = cfg.store.name == "integration"
        if self.integration:
            self.ctrl = IntegrationController(self.addition, st.q[:count], 0, a.probe)
        self.ctl = np.zeros(8, np.int64)
        self.ctl[0], self.ctl[4] = self.chunk, int(self.integration)
        if self.integration:  # the merge rounds' period (drive reads it for integration only)
            self.ctl[3] = a.merge_every
        self._no_tracker = empty_tracker()
        d = w.dim
        self.trace = Trace(np.zeros((self.chunk, d)), np.zeros((self.chunk, d)),
                           np.zeros(self.chunk, np.int64), np.zeros(self.chunk, np.int8),
                           np.zeros(self.chunk, np.int64))
        self._q_init, self._lo, self._hi, self._n_actions = q_init, w.obs_low, w.obs_high, \
            n_actions
        # its stores' grid: one for every site set, each listed from the last
        self._grid = EditedGrid(w.obs_low, w.obs_high, a.target)
        self.per_episode: list[tuple[int, int, float, int]] = []

    def _store(self, new: SiteSet, old):
        st = sites_store(new.sites, self._n_actions, self._lo, self._hi, self._q_init,
                         origin=new.origin, stage=new.stage,
                         lists=self._grid.lists(new.sites, new.keep))
        st.q[:] = new.q
        st.visits[:] = new.carry(old.visits[: n_states(old)])
        return st

    def run_episode(self, runner, turns: int) -> tuple[int, int]:
        """Run one episode of ``turns`` turns in chunks; returns (rewards, wall hits)."""
        if not self.fast:
            return self.run_episode_reference(runner, turns)
        log0, r0 = self._marks()
        counts = np.zeros(2, np.int64)
        ctl, add, w = self.ctl, self.addition, runner.world
        ctl[1] = turns
        while ctl[1] > 0:
            st = runner.store
            if self.ctrl.finished(n_states(st)):
                # no later chunk can change the site set: the rest of the episode needs no
                # trace and no controller, and runs in one kernel call (the same turns)
                r, h = runner.run(int(ctl[1]))
                counts += (r, h)
                break
            add.pipe.set_mode(*add.pipe_mode())
            add.pipe.sync_in()
            ctl[5] = int(add.done)
            greedy, since = self._no_tracker
            if self.integration:
                ctl[2] = self.ctrl.next_round
                greedy, since = self.ctrl.tracker.greedy, self.ctrl.tracker.since
                if greedy.shape != (n_states(st),) or since.shape != greedy.shape:
                    raise RuntimeError("greedy tracker out of step with the site set")
            drive(ctl, w, runner.learner, st, runner.state(counts), self.trace,
                  add.pipe.arrays(), greedy, since)
            add.pipe.sync_out()
            if self.integration:
                self.ctrl.next_round = int(ctl[2])
            reason = int(ctl[6])
            if reason == R_ROOM:
                add.pipe.make_room(min(self.chunk, int(ctl[1])))
            elif reason != R_TURNS:
                c = n_states(st)
                new = self.ctrl.resume(reason, st.sites[:c], st.q[:c], st.origin[:c],
                                       st.stage[:c], int(runner.clock[0]))
                if new is not None:
                    # the next kernel call (drive's, or runner.run's) looks the row up
                    runner.replace_store(self._store(new, st), look_up=False)
        self._episode_extra(log0, r0)
        return int(counts[0]), int(counts[1])

    def _marks(self) -> tuple[int, int]:
        return len(self.addition.log), len(getattr(self.ctrl, "rounds", []))

    def _episode_extra(self, log0: int, r0: int) -> None:
        added = sum(x[2] for x in self.addition.log[log0:])
        ep_rounds = getattr(self.ctrl, "rounds", [])[r0:]
        merged = sum(x[1] for x in ep_rounds)
        over = float(np.mean([x[2] for x in ep_rounds])) if ep_rounds else float("nan")
        self.per_episode.append((added, merged, over, self.addition.stage))

    def run_episode_reference(self, runner, turns: int) -> tuple[int, int]:
        """:meth:`run_episode` as a Python loop over chunks calling the controller's
        ``observe`` (the reference of the compiled loop)."""
        rewards = walls = 0
        log0, r0 = self._marks()
        done = 0
        while done < turns:
            k = min(self.chunk, turns - done)
            tr = tuple(x[:k] for x in self.trace)
            r, w = runner.run(k, tr)
            rewards, walls, done = rewards + r, walls + w, done + k
            st = runner.store
            c = n_states(st)
            new = self.ctrl.observe(tr, st.sites[:c], st.q[:c], st.origin[:c], st.stage[:c],
                                    int(runner.clock[0]))
            if new is not None:
                runner.replace_store(self._store(new, st))
        self._episode_extra(log0, r0)
        return rewards, walls

    def extra(self) -> dict[str, np.ndarray]:
        """Per-episode extras: VQEs added, VQEs merged away, mean over-integration share of the
        episode's merge rounds (NaN without a round), adaptation stage at the episode's end."""
        cols = list(zip(*self.per_episode, strict=True)) if self.per_episode else [[]] * 4
        return {"added": np.asarray(cols[0], np.int64), "merged": np.asarray(cols[1], np.int64),
                "over_integration": np.asarray(cols[2], np.float64),
                "stage": np.asarray(cols[3], np.int16)}


def make_controller(runner, fast: bool | None = None) -> AdaptiveRun:
    """The adaptive run of a ``vqe.trial.TrialRunner`` whose store is addition | integration.
    fast: compiled passes and chunk loop (default where D <= 7), else the Python twins."""
    return AdaptiveRun(runner, fast)
