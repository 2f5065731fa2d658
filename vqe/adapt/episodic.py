"""``store=addition | integration`` on an episodic task (docs/model.md §6.11): the thesis's
controllers between episodes, in the unit box [0, 1]^D.

``vqe.agent.AdaptiveAgent`` (the generic path, ``vqe.agent.run_task_trial``) and the compiled
episodic loop of the classic tasks (``vqe.classic_trial``, one loop call per episode, the same
records bit for bit: tests/test_classic_trial.py) record each step's unit-box observation, the
observation after the step, the action and the row, and at the episode's end call
:meth:`TaskAdaptation.end_episode`, which

1. decides whether the episode votes (``store.adapt.vote``): ``mean`` (default) when its return
   is at least the mean return of the last ``vote_window`` episodes, itself included;
   ``terminated`` when it ended in a terminal state; ``all`` always;
2. cuts a voting episode into its STVs (``vqe.adapt.stv.episode_stvs``: maximal runs of one
   action, the episode's end closing the last run, the "final" one) and hands them to the
   addition controller (``AdditionController.observe_episode``), which keeps those of its scope
   (``first_scope`` / ``next_scope``: the last run, or every run) and its reference filter,
   queues their representative points and groups each complete batch of ``stv_batch`` --
   block counting (sparse votes over ``blocks`` divisions per dimension) or LBG
   (``store.adapt.grouping``; ``auto`` is LBG on a task) -- with the minimum-distance rule in
   the unit box, up to ``target`` VQEs;
3. for integration, reads the greedy actions (dated to the episode's end, in steps) and runs a
   merge round at the first episode end at or after each multiple of ``merge_every`` steps
   (Delaunay neighbours in D dimensions, scipy.spatial.Delaunay).

The site set in force changes only between episodes; the caller swaps the new one in before the
next reset. The temporary lattice is ``task_temp_n(temp_n, temp_max, D)`` per dimension.
Random streams as the thesis's (docs/model.md §7.5): new VQEs' Q rows from the kernel stream at
the episode's end, LBG's draws from the adapt stream (``STREAM_ADAPT`` of the trial seed). The
trial is a pure function of (config, trial).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable

import numpy as np

from vqe.config import AdaptConfig, RunConfig
from vqe.seeding import stream_seed

from .controller import AdditionController, IntegrationController
from .siteset import SiteSet
from .stv import Stvs, episode_stvs

STREAM_ADAPT = 2  # as vqe.adapt.runner's: LBG's placements and splits

# per-episode extras of an adaptive task trial, besides vqe.episodes.EPISODE_EXTRAS
ADAPT_EXTRAS = ("added", "merged", "over_integration", "stage", "voted")


def task_temp_n(temp_n: int, temp_max: int, dim: int) -> int:
    """Divisions per dimension of a task's temporary lattice: ``temp_n``, lowered to the
    largest n >= 1 with n^dim <= ``temp_max`` (10 per dimension is 100 points on MountainCar,
    1000 on Pendulum, 5^4 = 625 on CartPole, 3^6 = 729 on Acrobot at temp_max = 1000)."""
    n = max(1, int(temp_n))
    while n > 1 and n ** int(dim) > int(temp_max):
        n -= 1
    return n


def task_grouping(adapt: AdaptConfig) -> str:
    """The addition method's grouping on a task: ``store.adapt.grouping``, ``auto`` being LBG
    (Model I's, the thesis's world of normalised observations, like the unit box)."""
    return "lbg" if adapt.grouping == "auto" else adapt.grouping


def task_adapt(cfg: RunConfig, dim: int, n_actions: int) -> AdaptConfig:
    """The adaptive parameters as a task's trial uses them: the temporary lattice's divisions
    (:func:`task_temp_n`), the ratio of ``n_actions`` (``ratio_by_actions``), the target
    (integration adds up to ``merge_min_added``)."""
    a = cfg.store.adapt
    ratio = float(a.ratio_by_actions.get(str(n_actions), a.ratio))
    target = a.merge_min_added if cfg.store.name == "integration" else a.target
    return dataclasses.replace(a, ratio=ratio, target=target,
                               temp_n=task_temp_n(a.temp_n, a.temp_max, dim))


def swapped_store(new: SiteSet, visits: np.ndarray, n_actions: int, dim: int, q_init: float):
    """The fixed VQE store (vqe.stores.sites_store, over the unit box) of a new site set: its
    Q rows, origins and stages, the visits of the rows it keeps (``visits``: the old rows')."""
    from vqe.stores import sites_store

    st = sites_store(new.sites, n_actions, np.zeros(dim), np.ones(dim), q_init,
                     origin=new.origin, stage=new.stage)
    st.q[:] = new.q
    st.visits[:] = new.carry(np.asarray(visits))
    return st


class TaskAdaptation:
    """The adaptive controller of one task trial, fed one episode at a time (module
    docstring). ``q0``: the temporary lattice's Q rows; ``seed``: the trial's derived seed;
    ``fresh_q(k) -> (k, A)``: new rows' Q values (drawn from the kernel stream)."""

    def __init__(self, cfg: RunConfig, dim: int, n_actions: int, q0: np.ndarray, seed: int,
                 fresh_q: Callable[[int], np.ndarray]):
        a = task_adapt(cfg, dim, n_actions)
        self.cfg, self.dim = a, int(dim)
        rng = np.random.default_rng(stream_seed(seed, STREAM_ADAPT))
        unit = np.zeros(self.dim), np.ones(self.dim)
        self.addition = AdditionController(a, n_actions, *unit, task_grouping(a), fresh_q, rng,
                                           episodic=True)
        self.ctrl = self.addition
        if cfg.store.name == "integration":
            self.ctrl = IntegrationController(self.addition, np.asarray(q0), 0, a.probe)
        # the vote's window (read under vote=mean only: vqe.reads declares it so)
        self.returns: deque[float] = deque(maxlen=a.vote_window if a.vote == "mean" else 1)
        self.steps = 0  # steps of the trial so far (the integration's clock)
        self.per_episode: list[tuple[int, int, float, int, int]] = []

    def votes(self, episode_return: float, terminated: bool) -> bool:
        """Whether the episode just ended votes (``store.adapt.vote``); its return joins the
        window of the last ``vote_window`` returns first."""
        self.returns.append(float(episode_return))
        if self.cfg.vote == "all":
            return True
        if self.cfg.vote == "terminated":
            return bool(terminated)
        return float(episode_return) >= math.fsum(self.returns) / len(self.returns)

    def end_episode(self, obs, next_obs, action, row, episode_return: float,
                    terminated: bool, sites, q, origin, stage) -> SiteSet | None:
        """One episode's trace (unit-box obs (T, D), next_obs (T, D), action (T,), row (T,)),
        its return and termination, and the site set in force (views are fine); returns the
        site set for the next episode, or None to keep it."""
        t0 = self.steps
        self.steps += len(action)
        voted = self.votes(episode_return, terminated)
        log0, r0 = len(self.addition.log), len(getattr(self.ctrl, "rounds", []))
        new = None
        if not self.ctrl.finished(len(sites)):
            stvs = episode_stvs(obs, next_obs, action, row, t0) if voted and len(action) \
                else Stvs.empty(self.dim)
            new = self.ctrl.observe_episode(stvs, sites, q, origin, stage, self.steps)
        added = sum(x[2] for x in self.addition.log[log0:])
        rounds = getattr(self.ctrl, "rounds", [])[r0:]
        merged = sum(x[1] for x in rounds)
        over = float(np.mean([x[2] for x in rounds])) if rounds else float("nan")
        self.per_episode.append((added, merged, over, self.addition.stage, int(voted)))
        return new

    def extra(self) -> dict[str, np.ndarray]:
        """Per-episode extras: VQEs added, VQEs merged away, mean over-integration share of the
        episode's merge rounds (NaN without one), the stage at the episode's end, whether the
        episode voted (1 / 0)."""
        cols = list(zip(*self.per_episode, strict=True)) if self.per_episode else [[]] * 5
        return {"added": np.asarray(cols[0], np.int64), "merged": np.asarray(cols[1], np.int64),
                "over_integration": np.asarray(cols[2], np.float64),
                "stage": np.asarray(cols[3], np.int16), "voted": np.asarray(cols[4], np.int8)}
