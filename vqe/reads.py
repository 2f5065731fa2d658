"""Which configuration keys a trial reads: the one declaration behind run keys and refusals.

``read_keys(cfg, trial_fn)`` is the set of dotted keys (``store.n``, ``env.n_actions``, ...)
whose values the trial ``trial_fn(cfg, k)`` can depend on. It must be a SUPERSET of what the
trial really reads: a key missing here would give two different computations one run key
(vqe.records.keys), the one error the records cannot recover from. A key listed that the trial
does not read only costs a rerun. tests/test_reads.py traces every field read by a tiny trial
of every (world, store, policy) and checks the traced keys are declared.

The default trial, ``vqe.trial:run_trial``, reads by world (``env.name``), store kind
(``store.name``), policy and two world switches (``env.random_step``, ``env.moving``): the
tables below. Another trial function declares its reads with the :func:`declares` decorator
(an attribute ``reads``: ``cfg -> iterable of dotted keys``), as ``vqe.nn.bench:run_trial``
does; a trial function without one is taken to read every key (:func:`every_key`), the safe
rule. Every trial reads :data:`RECORD_KEYS`: they say which record a result is (experiment,
seed, budget label and sizes), whatever the trial does with them.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from vqe.config import ADAPTIVE_STORES, EXECUTION_KEYS, TASKS, RunConfig

DEFAULT_TRIAL_FN = "vqe.trial:run_trial"
NOT_KEYS = frozenset(EXECUTION_KEYS) | {"trials"}  # where/how a run executes; rows of a point

# Keys of the record's identity, read for every trial function.
RECORD_KEYS = ("experiment", "seed", "budget.name", "budget.episodes", "budget.turns")

# ---- vqe.trial:run_trial ------------------------------------------------------------------
# The world: read by every world, then by each world (vqe/worlds/model2.py, vqe/worlds/baitview.py:
# Model II moves along N directions into a disc; Model I and the bait world turn, and find
# square baits; the bait world places n_baits of them and never moves them).
ENV_COMMON = ("env.name", "env.arena", "env.step", "env.goal_reward", "env.wall_reward",
              "env.terminal")
ENV_BY_WORLD = {
    "model2": ("env.n_actions", "env.action_angle", "env.reward_radius"),
    "model1": ("env.turn_angle", "env.bait_half", "env.random_step", "env.moving"),
    "baitworld": ("env.turn_angle", "env.bait_half", "env.random_step", "env.n_baits"),
}
# A switch read by the world, and the keys it brings in when it is on.
ENV_BY_SWITCH = {
    "env.random_step": ("env.step_min", "env.step_max"),
    "env.moving": ("env.moving_radius", "env.moving_period"),
}
LEARNER_COMMON = ("learner.alpha", "learner.gamma", "learner.policy", "learner.q_init")
LEARNER_BY_POLICY = {
    "egreedy": ("learner.epsilon",),
    "softmax": ("learner.temperature",),
    "roulette": (),
}
# store.memory_budget: every store kind checks its worst-case bytes against it.
STORE_COMMON = ("store.name", "store.memory_budget")
_ADAPT = tuple(f"store.adapt.{k}" for k in (
    "temp_n", "stv_batch", "ratio", "ratio_by_actions", "first_scope", "next_scope",
    "stv_point", "next_filter", "chunk"))
STORE_BY_KIND = {
    "lattice": ("store.n",),
    "qblock": ("store.n",),
    "vqe": ("store.n", "store.arrangement", "store.angle", "store.noise"),
    "radius": ("store.radius",),
    # addition stops at `target`; integration adds up to merge_min_added instead, then merges
    "addition": (*_ADAPT, "store.adapt.target"),
    "integration": (*_ADAPT, *(f"store.adapt.{k}" for k in (
        "merge_target", "merge_min_added", "merge_stable_turns", "merge_every", "probe"))),
    "tiles": ("store.n", "store.tilings", "store.table_size"),  # episodic tasks only
}
# The adaptive stores group STVs by block counting in Model II, by LBG in the other worlds
# (vqe/adapt/runner.py). store.adapt.magnification is read by nothing (docs/interpretations.md).
ADAPT_BY_WORLD = {
    "model2": ("store.adapt.blocks",),
    "model1": tuple(f"store.adapt.lbg_{k}" for k in ("threshold", "max_iter", "step", "spread")),
}
ADAPT_BY_WORLD["baitworld"] = ADAPT_BY_WORLD["model1"]


# ---- the episodic tasks (vqe.episodes: env=gym|mountaincar|cartpole|acrobot|pendulum) ---------
# The task: its box and time limit; env=gym makes env.id, Pendulum takes env.n_actions torques.
TASK_ENV_COMMON = ("env.name", "env.obs_low", "env.obs_high", "env.max_steps")
TASK_ENV_BY_NAME = {"gym": ("env.id",), "pendulum": ("env.n_actions",)}
TASK_LEARNER = ("learner.alpha", "learner.gamma", "learner.policy", "learner.q_init",
                "learner.epsilon")  # epsilon-greedy only


# The adaptive stores on a task (vqe.adapt.episodic): adaptation between episodes, so no
# store.adapt.chunk; the temporary lattice's cap, the grouping and the episodes' vote.
TASK_ADAPT = tuple(f"store.adapt.{k}" for k in (
    "temp_n", "temp_max", "stv_batch", "ratio", "ratio_by_actions", "first_scope",
    "next_scope", "stv_point", "next_filter", "grouping", "vote"))
TASK_STORE_BY_KIND = {
    "addition": (*TASK_ADAPT, "store.adapt.target"),
    "integration": (*TASK_ADAPT, *(f"store.adapt.{k}" for k in (
        "merge_target", "merge_min_added", "merge_stable_turns", "merge_every", "probe"))),
}
# by store.adapt.grouping on a task (auto is LBG: vqe.adapt.episodic.task_grouping)
TASK_ADAPT_BY_GROUPING = {"blocks": ADAPT_BY_WORLD["model2"],
                          "lbg": ADAPT_BY_WORLD["model1"], "auto": ADAPT_BY_WORLD["model1"]}


def task_reads(cfg: RunConfig) -> frozenset[str]:
    """The keys an episodic task's trial (``vqe.agent.run_task_trial``) reads."""
    kind = cfg.store.name
    keys = [*RECORD_KEYS, *TASK_ENV_COMMON, *TASK_ENV_BY_NAME.get(cfg.env.name, ()),
            *TASK_LEARNER, *STORE_COMMON,
            *TASK_STORE_BY_KIND.get(kind, STORE_BY_KIND.get(kind, ()))]
    if kind in ADAPTIVE_STORES:
        a = cfg.store.adapt
        keys += TASK_ADAPT_BY_GROUPING.get(a.grouping, ())
        if a.vote == "mean":
            keys.append("store.adapt.vote_window")
    return frozenset(keys)


def trial_reads(cfg: RunConfig) -> frozenset[str]:
    """The keys ``vqe.trial.run_trial(cfg, k)`` reads (the tables above; an episodic task:
    :func:`task_reads`)."""
    world, kind = cfg.env.name, cfg.store.name
    if world in TASKS:
        return task_reads(cfg)
    keys = [*RECORD_KEYS, *ENV_COMMON, *ENV_BY_WORLD.get(world, ()), *LEARNER_COMMON,
            *LEARNER_BY_POLICY.get(cfg.learner.policy, ()), *STORE_COMMON,
            *STORE_BY_KIND.get(kind, ())]
    for switch, brought in ENV_BY_SWITCH.items():
        if switch in keys and getattr(cfg.env, switch.split(".", 1)[1]):
            keys += brought
    if kind in ADAPTIVE_STORES:
        keys += ADAPT_BY_WORLD.get(world, ())
    return frozenset(keys)


def leaves(obj: Any, prefix: str = "") -> Iterator[tuple[str, dataclasses.Field, Any, Any]]:
    """(dotted key, field, value, the dataclass holding it) of every leaf of a config
    dataclass, but :data:`NOT_KEYS`."""
    for f in dataclasses.fields(obj):
        dotted = f"{prefix}{f.name}"
        if dotted in NOT_KEYS:
            continue
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from leaves(value, f"{dotted}.")
        else:
            yield dotted, f, value, obj


def every_key(cfg: RunConfig) -> frozenset[str]:
    """Every leaf of ``cfg`` except :data:`NOT_KEYS`: what an undeclared trial may read."""
    return frozenset(dotted for dotted, *_ in leaves(cfg))


ReadsFn = Callable[[RunConfig], Iterable[str]]


def declares(reads: ReadsFn) -> Callable:
    """Decorator of a trial function: ``reads(cfg)`` lists the keys it reads (RECORD_KEYS are
    added)."""

    def mark(fn: Callable) -> Callable:
        fn.reads = reads
        return fn

    return mark


def declared(trial_fn: str | Callable | None) -> ReadsFn | None:
    """The ``reads`` declaration of a trial function (``"module:function"`` or the callable;
    None: the default trial), or None when it declares nothing."""
    if trial_fn is None or trial_fn == DEFAULT_TRIAL_FN:
        return trial_reads  # without importing vqe.trial (compiled kernels) to learn it
    if not callable(trial_fn):
        module, _, name = str(trial_fn).partition(":")
        try:
            trial_fn = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError, ValueError):
            return None  # the driver reports an unimportable trial function by name
    return getattr(trial_fn, "reads", None)


def read_keys(cfg: RunConfig, trial_fn: str | Callable | None = None) -> frozenset[str]:
    """The dotted keys the trial ``trial_fn`` (default: run_trial) reads from ``cfg``."""
    reads = declared(trial_fn)
    if reads is None:
        return every_key(cfg)
    return frozenset(reads(cfg)) | frozenset(RECORD_KEYS)


def _choices(table: dict[str, tuple[str, ...]], key: str) -> list[str]:
    return [choice for choice, read in table.items() if key in read]


def readers(key: str) -> str:
    """Which configuration reads ``key`` (for a refusal message), e.g. ``store=vqe``."""
    stores = _choices(STORE_BY_KIND, key)
    worlds = _choices(ENV_BY_WORLD, key) + _choices(TASK_ENV_BY_NAME, key)
    on_tasks = _choices(TASK_STORE_BY_KIND, key)
    if (on_tasks and not stores) or key == "store.adapt.vote_window":
        return (f"store={'|'.join(ADAPTIVE_STORES)} on the episodic tasks (env="
                f"{'|'.join(TASKS)})")
    if stores:
        return "store=" + "|".join(stores)
    if worlds:
        return "env=" + "|".join(worlds)
    if key in TASK_ENV_COMMON:
        return "env=" + "|".join(TASKS)
    policies = _choices(LEARNER_BY_POLICY, key)
    if policies:
        return "learner.policy=" + "|".join(policies)
    for switch, brought in ENV_BY_SWITCH.items():
        if key in brought:
            return f"{switch}=true ({readers(switch)})"
    by_world = _choices(ADAPT_BY_WORLD, key)
    if by_world:
        return f"store={'|'.join(ADAPTIVE_STORES)} with env={'|'.join(by_world)}"
    if key.startswith("nn."):
        return "the chapter 3 benchmark (+experiment=ch3_nn: trial_fn vqe.nn.bench:run_trial)"
    return "no trial"
