"""Every check a configuration passes, in one place, before anything runs.

:func:`validate` is what composition runs on every point (``vqe.sweep.compose``: Hydra's
callback for a single run, the launcher for every job of a sweep) and what the Python API's
doors run on a hand-built RunConfig (``vqe.trial.TrialRunner``, ``vqe.twin``,
``vqe.sweep.Point``, the Gymnasium wrappers); trial code does not check keys again. A failure
is a :class:`vqe.config.ConfigError` of one line naming the key, its value and what is allowed
(``python -m vqe`` prints it and exits with status 2, nothing written). In order:

1. types and numbers: every field holds its type, every float (and every number inside a
   mapping: ``store.adapt.ratio_by_actions``, ``budgets``) is finite, no nan, no inf;
2. names: ``experiment`` is a safe file-name part (it names folders under results_dir); every
   value with a list of allowed values is one of them (lists in ``vqe.config``);
3. ranges group by group, with the bounds of what the code holds: ``seed`` (the records'
   int64 ``sweep_seed`` column), ``trials`` and ``budget.episodes`` (int32 columns),
   episodes x turns (the turn loop's int64 turn counter), every other int within int64;
4. keys that depend on each other: ``store.angle`` rotates 2-D spaces only, a reward area must
   leave room for the agent's start (else relocation never ends), Q-Block's int16 keys;
5. memory: a store whose bytes follow from the configuration alone (VQE sets, the adaptive
   stores, tile coding) within ``store.memory_budget`` (``vqe.stores.memory``; the Q-Table
   and the growing stores refuse at run time instead, as a recorded result);
6. an episodic task (``env=gym|mountaincar|...``): its env can be made from its id, has a
   1-D Box observation space with a finite box and Discrete actions (``vqe.tasks.task_of``),
   a time limit, a store and a policy that run on tasks (``store=tiles`` on tasks only).
   :func:`validate_task_settings` checks an agent built by hand (``vqe.agent.Agent``).

:func:`validate_sweep` checks what all points of one sweep must share (results_dir, ...).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import operator
import os
import re
import typing
from collections.abc import Sequence
from typing import Any
from urllib.parse import urlsplit

from vqe.config import (
    ADAPT_GROUPINGS,
    ADAPT_VOTES,
    ADAPTIVE_STORES,
    ALL_STORES,
    ARRANGEMENTS,
    BACKENDS,
    NEXT_FILTERS,
    NN_ARRANGEMENTS,
    NN_FALLBACKS,
    NN_METHODS,
    NN_PROTOCOLS,
    NN_QUERY_KINDS,
    POLICIES,
    STORES,
    STV_POINTS,
    STV_SCOPES,
    TASK_STORES,
    TASKS,
    WORLDS,
    ConfigError,
    LauncherConfig,
    NNConfig,
    RunConfig,
    field_types,
)
from vqe.stores.build import QBLOCK_MAX_N
from vqe.stores.memory import gib, over_budget, sites_bytes, trace_bytes, votes_bytes
from vqe.worlds.spec import obs_dim

INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
INT32_MAX = 2**31 - 1
# experiment names a folder (runs/<id>/): one safe path part, at most 200 characters, never
# hidden and without "=" (a hive-style name: every Parquet reader would add a column for it)
EXPERIMENT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,199}")
# what one sweep has one value of: it writes to one place and runs on one pool
SWEEP_CONSTANTS = ("results_dir", "mlflow_uri",
                   *(f"launcher.{f.name}" for f in dataclasses.fields(LauncherConfig)))


def _check(ok: bool, key: str, allowed: str, value: Any) -> None:
    if not ok:
        raise ConfigError(f"{key}={value!r} is out of range: allowed {allowed}")


def _one_of(value: str, key: str, allowed: Sequence[str]) -> None:
    _check(value in allowed, key, " | ".join(allowed), value)


def validate(cfg: RunConfig) -> RunConfig:
    """Check every key of every group; raise ConfigError on the first failure, else return
    ``cfg`` (unchanged)."""
    for key, get, expected, item in _FIELDS:
        _check_value(key, expected, item, get(cfg))
    _check_names(cfg)
    _check_env(cfg)
    _check_store(cfg)
    _check_adapt(cfg)
    _check_learner(cfg)
    _check_run(cfg)
    validate_launcher(cfg.launcher)
    validate_nn(cfg.nn)
    _check_memory(cfg)
    return cfg


# the type a field holds: (test, what the error says); a mapping's entries are checked too
_TYPES: dict[Any, tuple[Any, str]] = {
    float: (lambda v: isinstance(v, numbers.Real) and not isinstance(v, bool), "a number"),
    int: (lambda v: isinstance(v, numbers.Integral) and not isinstance(v, bool), "an integer"),
    str: (lambda v: isinstance(v, str), "a string"),
    bool: (lambda v: isinstance(v, bool), "true or false"),
    dict: (lambda v: isinstance(v, dict), "a mapping"),
    list: (lambda v: isinstance(v, list), "a list"),
    Any: (lambda v: True, ""),
}
# integers with stricter bounds of their own (_check_run), so not the generic int64 message
_BOUNDED_INTS = frozenset({"seed", "trials", "budget.episodes", "budget.turns"})


def _field(key: str, hint: Any) -> tuple[str, Any, Any, Any]:
    """(key, getter, type, type of a mapping's entries) of one schema field."""
    if typing.get_origin(hint) is dict:
        args = typing.get_args(hint)
        return key, operator.attrgetter(key), dict, args[1] if len(args) == 2 else Any
    if typing.get_origin(hint) is list:
        args = typing.get_args(hint)
        return key, operator.attrgetter(key), list, args[0] if args else Any
    return key, operator.attrgetter(key), hint, None


_FIELDS = [_field(key, hint) for key, hint in field_types().items()]
_GETTERS = {key: get for key, get, _, _ in _FIELDS}


def _check_value(key: str, expected: Any, item: Any, value: Any) -> None:
    """``value`` has the type ``expected`` (a mapping: its entries have ``item``), a float is
    finite (no nan, no inf), an int fits the records' int64 columns."""
    kind = type(value)
    if kind is not expected and not (kind is int and expected is float):  # else the slow path
        test, what = _TYPES[expected]
        if not test(value):
            raise ConfigError(f"{key}={value!r} has the wrong type: expected {what}")
    if kind in (str, bool):
        return
    if kind is dict:
        for k, v in value.items():
            _check_value(f"{key}.{k}", Any if item is None else item, None, v)
    elif kind is list:
        for k, v in enumerate(value):
            _check_value(f"{key}[{k}]", Any if item is None else item, None, v)
    elif kind is int or isinstance(value, numbers.Integral):  # numpy integers too
        if key not in _BOUNDED_INTS:
            _check(INT64_MIN <= value <= INT64_MAX, key,
                   "a 64-bit integer (the records' integer columns are int64)", value)
    elif kind is float or isinstance(value, numbers.Real):
        _check(math.isfinite(value), key, "a finite number (no nan, no inf)", value)


def _check_names(cfg: RunConfig) -> None:
    name = cfg.experiment
    _check(EXPERIMENT_NAME.fullmatch(name) is not None and ".." not in name, "experiment",
           "a name of letters, digits, '_', '.' and '-' that starts with a letter or digit, "
           "without '..', at most 200 characters (it names folders under results_dir)", name)
    _check(bool(cfg.results_dir), "results_dir", "a path (not empty)", cfg.results_dir)
    _one_of(cfg.env.name, "env.name", (*WORLDS, *TASKS))
    _one_of(cfg.store.name, "store.name", ALL_STORES)
    _one_of(cfg.store.arrangement, "store.arrangement", ARRANGEMENTS)
    _one_of(cfg.learner.policy, "learner.policy", POLICIES)
    a = cfg.store.adapt
    _one_of(a.first_scope, "store.adapt.first_scope", STV_SCOPES)
    _one_of(a.next_scope, "store.adapt.next_scope", STV_SCOPES)
    _one_of(a.stv_point, "store.adapt.stv_point", STV_POINTS)
    _one_of(a.next_filter, "store.adapt.next_filter", NEXT_FILTERS)
    _one_of(a.grouping, "store.adapt.grouping", ADAPT_GROUPINGS)
    _one_of(a.vote, "store.adapt.vote", ADAPT_VOTES)


def _check_task_store(cfg: RunConfig) -> None:
    """The store and the policy of an episodic task (vqe.episodes)."""
    s = cfg.store
    if s.name not in (*TASK_STORES, *ADAPTIVE_STORES):
        raise ConfigError(f"store={s.name}: not available on the episodic tasks (env="
                          f"{cfg.env.name}): allowed "
                          f"{' | '.join((*TASK_STORES, *ADAPTIVE_STORES))} "
                          "(docs/interpretations.md, \"Episodic tasks\")")
    _check(cfg.learner.policy == "egreedy", "learner.policy",
           f"egreedy on the episodic tasks (env={cfg.env.name})", cfg.learner.policy)


def _check_task(cfg: RunConfig) -> None:
    """An episodic task (env=gym|mountaincar|...): the env can be made and has a box, the
    store and the policy run on tasks (vqe.tasks, vqe.episodes)."""
    from vqe.tasks import task_of

    e = cfg.env
    _check(e.n_actions >= 2, "env.n_actions", ">= 2", e.n_actions)
    _check(e.max_steps >= 0, "env.max_steps", ">= 0 (0: the task's time limit)", e.max_steps)
    _check_task_store(cfg)
    task_of(e)  # ConfigError naming env.id, env.obs_low, env.obs_high or env.max_steps


def validate_task_settings(cfg: RunConfig, dim: int, n_actions: int) -> RunConfig:
    """The store and learner groups of an agent built by hand (vqe.agent.Agent) on a space
    of ``dim`` dimensions and ``n_actions`` actions: the checks of :func:`validate` that
    concern them (ConfigError naming the key)."""
    for key, get, expected, item in _FIELDS:
        if key.startswith(("store.", "learner.")):
            _check_value(key, expected, item, get(cfg))
    _one_of(cfg.store.name, "store.name", ALL_STORES)
    _one_of(cfg.store.arrangement, "store.arrangement", ARRANGEMENTS)
    a = cfg.store.adapt
    for value, key, allowed in ((a.first_scope, "first_scope", STV_SCOPES),
                                (a.next_scope, "next_scope", STV_SCOPES),
                                (a.stv_point, "stv_point", STV_POINTS),
                                (a.next_filter, "next_filter", NEXT_FILTERS),
                                (a.grouping, "grouping", ADAPT_GROUPINGS),
                                (a.vote, "vote", ADAPT_VOTES)):
        _one_of(value, f"store.adapt.{key}", allowed)
    _check_task_store(cfg)
    _check_store(cfg, dim)
    _check_adapt(cfg, dim, n_actions, task=True)
    _check_learner(cfg)
    _check_memory(cfg, dim, n_actions, task=True)
    return cfg


def _check_env(cfg: RunConfig) -> None:
    e = cfg.env
    if e.name in TASKS:
        _check_task(cfg)
        return
    _check(cfg.store.name in STORES, "store.name", f"{' | '.join(STORES)} in env={e.name} "
           "(store=tiles runs on the episodic tasks: env=gym|mountaincar|cartpole|acrobot|"
           "pendulum)", cfg.store.name)
    _check(e.n_actions >= 2, "env.n_actions", ">= 2", e.n_actions)
    if e.name != "model2":
        _check(e.n_actions == 3, "env.n_actions", "3 for model1 and baitworld", e.n_actions)
    _check(1 <= e.n_baits <= 20, "env.n_baits", "1..20", e.n_baits)
    _check(e.arena > 0.0, "env.arena", "> 0", e.arena)
    _check(e.step > 0.0, "env.step", "> 0", e.step)
    _check(0.0 < e.step_min <= e.step_max, "env.step_min", "0 < step_min <= step_max", e.step_min)
    _check(e.reward_radius > 0.0, "env.reward_radius", "> 0", e.reward_radius)
    _check(e.bait_half > 0.0, "env.bait_half", "> 0", e.bait_half)
    _check(e.moving_radius >= 0.0, "env.moving_radius", ">= 0", e.moving_radius)
    _check(e.moving_period >= 1, "env.moving_period", ">= 1", e.moving_period)
    # the agent starts (and restarts) uniformly in the arena outside every reward area: an
    # area that covers the arena would make that draw loop for ever
    if e.name == "model2":
        corner = e.arena * math.sqrt(2.0)
        _check(e.reward_radius < corner, "env.reward_radius",
               f"< env.arena x sqrt(2) = {corner:.6g} (the reward disc must leave room for "
               "the agent)", e.reward_radius)
    else:
        _check(e.bait_half < e.arena, "env.bait_half", f"< env.arena = {e.arena!r} (a reward "
               "area must leave room for the agent)", e.bait_half)


def _check_store(cfg: RunConfig, dim: int | None = None) -> None:
    s = cfg.store
    _check(s.n >= 1, "store.n", ">= 1", s.n)
    _check(s.tilings >= 1, "store.tilings", ">= 1", s.tilings)
    _check(s.table_size >= 1, "store.table_size", ">= 1", s.table_size)
    if s.name == "tiles":
        from vqe.stores.tiles import TILES_MAX_N

        _check(s.n <= TILES_MAX_N, "store.n", f"<= {TILES_MAX_N} for store=tiles (tiles are "
               "keyed by int16 coordinates)", s.n)
    if s.name == "qblock":
        _check(s.n <= QBLOCK_MAX_N, "store.n", f"<= {QBLOCK_MAX_N} for store=qblock (cells are "
               "keyed by int16 coordinates)", s.n)
    _check(s.radius > 0.0, "store.radius", "> 0", s.radius)
    _check(s.noise >= 0.0, "store.noise", ">= 0", s.noise)
    _check(s.memory_budget >= 1, "store.memory_budget", ">= 1 byte", s.memory_budget)
    dim = env_dim(cfg.env) if dim is None else dim
    rotated = s.name == "vqe" and s.arrangement == "lattice" and s.angle % 360.0 != 0.0
    _check(not rotated or dim == 2, "store.angle", f"a multiple of 360 in env={cfg.env.name}'s "
           f"{dim} dimensions (a lattice is rotated in 2-D spaces only)", s.angle)


def _check_adapt(cfg: RunConfig, dim: int | None = None, n_actions: int | None = None,
                 task: bool | None = None) -> None:
    a = cfg.store.adapt
    task = cfg.env.name in TASKS if task is None else task

    def at_least(key: str, low: int) -> None:
        value = getattr(a, key)
        _check(value >= low, f"store.adapt.{key}", f">= {low}", value)

    for key in ("temp_n", "stv_batch", "blocks", "target", "lbg_max_iter", "merge_target",
                "merge_every", "chunk", "probe"):
        at_least(key, 1)
    at_least("merge_stable_turns", 0)
    at_least("vote_window", 1)
    at_least("temp_max", 1)
    if cfg.store.name in ADAPTIVE_STORES and not task:
        _check(a.grouping == "auto", "store.adapt.grouping", f"auto in env={cfg.env.name} (the "
               "thesis's grouping: block counting in Model II, LBG in Model I and the bait "
               "world; blocks | lbg on the episodic tasks)", a.grouping)
    if cfg.store.name in ADAPTIVE_STORES and task and a.grouping == "blocks":
        dim = env_dim(cfg.env) if dim is None else dim
        n_actions = env_actions(cfg.env) if n_actions is None else n_actions
        groups = a.blocks**dim * n_actions
        _check(groups <= INT64_MAX, "store.adapt.blocks", f"at most "
               f"{int((INT64_MAX // n_actions) ** (1.0 / dim))} in {dim} dimensions (the block "
               "votes' group ids, blocks^D x actions, are int64)", a.blocks)
    _check(a.merge_min_added >= a.merge_target, "store.adapt.merge_min_added",
           f">= store.adapt.merge_target ({a.merge_target})", a.merge_min_added)
    _check(0.0 < a.lbg_step <= 1.0, "store.adapt.lbg_step", "(0, 1]", a.lbg_step)
    _check(a.lbg_threshold > 0.0, "store.adapt.lbg_threshold", "> 0", a.lbg_threshold)
    _check(a.lbg_spread >= 0.0, "store.adapt.lbg_spread", ">= 0", a.lbg_spread)
    _check(a.magnification > 0.0, "store.adapt.magnification", "> 0", a.magnification)
    _check(a.ratio >= 0.0, "store.adapt.ratio", ">= 0", a.ratio)
    for actions, ratio in a.ratio_by_actions.items():
        key = f"store.adapt.ratio_by_actions.{actions}"
        _check(str(actions).isdigit(), "store.adapt.ratio_by_actions",
               '{"N": ratio} with N a number of actions', a.ratio_by_actions)
        _check(ratio >= 0.0, key, ">= 0", ratio)


def _check_learner(cfg: RunConfig) -> None:
    lr = cfg.learner
    _check(0.0 <= lr.epsilon <= 1.0, "learner.epsilon", "[0, 1]", lr.epsilon)
    _check(0.0 < lr.alpha <= 1.0, "learner.alpha", "(0, 1]", lr.alpha)
    _check(0.0 <= lr.gamma < 1.0, "learner.gamma", "[0, 1)", lr.gamma)
    _check(lr.temperature > 0.0, "learner.temperature", "> 0", lr.temperature)
    _check(lr.q_init >= 0.0, "learner.q_init", ">= 0", lr.q_init)


def _check_run(cfg: RunConfig) -> None:
    """budget, trials and seed, with the bounds of the records' columns and the turn loop; a
    budget the experiment refuses (its ``budgets.<name>.refused``: the beyond_* experiments
    have no thesis budget) is refused with the experiment's line."""
    b = cfg.budget
    row = cfg.budgets.get(b.name) if isinstance(cfg.budgets, dict) else None
    if isinstance(row, dict) and row.get("refused"):
        raise ConfigError(f"budget={b.name}: {row['refused']}")
    _check(b.episodes >= 1, "budget.episodes", ">= 1", b.episodes)
    _check(b.episodes <= INT32_MAX, "budget.episodes",
           f"<= {INT32_MAX} (the records' episode column is int32)", b.episodes)
    _check(b.turns >= 1, "budget.turns", ">= 1", b.turns)
    most = INT64_MAX // b.episodes
    _check(b.turns <= most, "budget.turns", f"<= {most} at budget.episodes={b.episodes} "
           "(the turn loop counts a trial's episodes x turns in int64)", b.turns)
    _check(cfg.trials >= 1, "trials", ">= 1", cfg.trials)
    _check(cfg.trials <= INT32_MAX, "trials",
           f"<= {INT32_MAX} (the records' trial column is int32)", cfg.trials)
    _check(0 <= cfg.seed <= INT64_MAX, "seed",
           f"0..{INT64_MAX} (2^63 - 1: the records' sweep_seed column is int64)", cfg.seed)


DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")  # distributed's network protocols


def check_address(address: str) -> None:
    """Raise ConfigError unless ``address`` is a scheduler URL, ``SCHEME://HOST[:PORT]``
    (an empty address is left to the caller)."""
    if not address:
        return
    try:
        parts = urlsplit(address)
        ok = (parts.scheme in DASK_SCHEMES and bool(parts.hostname) and parts.path in ("", "/")
              and not parts.query and (parts.port is None or parts.port > 0))
    except ValueError:  # a port that is not a number, or out of range
        ok = False
    if not ok:
        raise ConfigError(f"launcher.address={address!r} is out of range: allowed "
                          f"SCHEME://HOST:PORT with SCHEME {' | '.join(DASK_SCHEMES)} "
                          "(e.g. tcp://127.0.0.1:8786)")


def validate_launcher(launcher: LauncherConfig) -> LauncherConfig:
    """Range checks of the launcher group (one-line ConfigError naming the key)."""
    _one_of(launcher.backend, "launcher.backend", BACKENDS)
    if launcher.backend == "dask":
        check_address(launcher.address)
    if launcher.backend == "dask" and not launcher.address:
        raise ConfigError("launcher.address: required for launcher.backend=dask "
                          "(tcp://HOST:PORT of the scheduler)")
    _check(launcher.n_jobs != 0, "launcher.n_jobs", ">= 1, or -1 (all cores), or -k (all but "
           "k - 1)", launcher.n_jobs)
    return launcher


def validate_nn(nn: NNConfig) -> NNConfig:
    """Range checks of the nn group (one-line ConfigError naming the key)."""
    _one_of(nn.method, "nn.method", NN_METHODS)
    _one_of(nn.arrangement, "nn.arrangement", NN_ARRANGEMENTS)
    _one_of(nn.query_kind, "nn.query_kind", NN_QUERY_KINDS)
    _one_of(nn.lsh_fallback, "nn.lsh_fallback", NN_FALLBACKS)
    _one_of(nn.protocol, "nn.protocol", NN_PROTOCOLS)
    for key in ("n_sites", "dims", "queries", "repeats", "leafsize", "lsh_tables", "lsh_hashes"):
        _check(getattr(nn, key) >= 1, f"nn.{key}", ">= 1", getattr(nn, key))
    for key in ("time_budget", "jitter", "ann_eps", "rss_trials"):
        _check(getattr(nn, key) >= 0, f"nn.{key}", ">= 0", getattr(nn, key))
    _check(nn.grid_cell >= 0.0, "nn.grid_cell", ">= 0 (0 = default)", nn.grid_cell)
    _check(0.0 <= nn.precision < 1.0, "nn.precision", "in [0, 1) (0 = off)", nn.precision)
    for key in ("radius_scale", "step_ratio", "lsh_width"):
        _check(getattr(nn, key) > 0.0, f"nn.{key}", "> 0", getattr(nn, key))
    return nn


def store_parts(cfg: RunConfig, dim: int | None = None, n_actions: int | None = None,
                task: bool | None = None) -> list[tuple[int, str]]:
    """(bytes, what they are, naming the key) of a store whose size follows from the
    configuration alone; [] for the Q-Table and the growing stores (they refuse at run time).
    ``dim`` / ``n_actions``: the space's, by default the configured env's; ``task``: whether
    the store runs on an episodic task (by default: whether the configured env is one)."""
    s = cfg.store
    dim = env_dim(cfg.env) if dim is None else dim
    n_actions = env_actions(cfg.env) if n_actions is None else n_actions
    if s.name == "tiles":
        from vqe.stores.tiles import tiles_bytes

        return [(tiles_bytes(s.table_size, dim, n_actions),
                 f"a table of store.table_size={s.table_size} rows")]
    if s.name == "vqe":
        count = s.n**dim
        return [(sites_bytes(count, dim, n_actions),
                 f"{count} sites (store.n={s.n} per dimension, {dim} dimensions)")]
    if s.name not in ADAPTIVE_STORES:
        return []
    a = s.adapt
    limit_key = "merge_min_added" if s.name == "integration" else "target"
    task = cfg.env.name in TASKS if task is None else task
    if task:  # the temporary lattice, sparse votes, a trace of one episode (vqe.adapt.episodic)
        from vqe.adapt.episodic import task_temp_n

        n = task_temp_n(a.temp_n, a.temp_max, dim)
        count = max(n**dim, getattr(a, limit_key))
        parts = [(sites_bytes(count, dim, n_actions),
                  f"up to {count} sites ({n} per dimension from store.adapt.temp_n={a.temp_n} "
                  f"and store.adapt.temp_max={a.temp_max} in {dim} dimensions, "
                  f"store.adapt.{limit_key}={getattr(a, limit_key)})")]
        if s.name == "integration":
            parts.append((8 * dim * a.probe, f"store.adapt.probe={a.probe} probe points"))
        if cfg.env.name in TASKS:  # an episode's trace (an Agent's env has no known limit)
            from vqe.tasks import task_of

            steps = task_of(cfg.env).max_steps
            parts.append((trace_bytes(steps, dim), f"the trace of an episode of {steps} steps "
                          "(env.max_steps)"))
        return parts
    count = max(a.temp_n**dim, getattr(a, limit_key))
    parts = [(sites_bytes(count, dim, n_actions),
              f"up to {count} sites (store.adapt.temp_n={a.temp_n} per dimension in {dim} "
              f"dimensions, store.adapt.{limit_key}={getattr(a, limit_key)})"),
             (trace_bytes(a.chunk, dim), f"a trace of store.adapt.chunk={a.chunk} turns")]
    if cfg.env.name == "model2":  # block counting (vqe.adapt.runner: Model II's grouping)
        parts.append((votes_bytes(a.blocks, dim, n_actions),
                      f"block votes of {a.blocks}^{dim} x {n_actions} groups "
                      f"(store.adapt.blocks={a.blocks})"))
    if s.name == "integration":
        parts.append((8 * dim * a.probe, f"store.adapt.probe={a.probe} probe points"))
    return parts


def env_dim(env) -> int:
    """Observation dimensions of a thesis world or an episodic task."""
    if env.name in TASKS:
        from vqe.tasks import task_of

        return task_of(env).dim
    return obs_dim(env)


def env_actions(env) -> int:
    """Actions of a thesis world (env.n_actions) or an episodic task (its Discrete space)."""
    if env.name in TASKS:
        from vqe.tasks import task_of

        return task_of(env).n_actions
    return env.n_actions


def _check_memory(cfg: RunConfig, dim: int | None = None, n_actions: int | None = None,
                  task: bool | None = None) -> None:
    parts = store_parts(cfg, dim, n_actions, task)
    need = sum(b for b, _ in parts)
    if need > cfg.store.memory_budget:
        most, what = max(parts)
        share = "" if most == need else f", {gib(most)} of it"
        raise ConfigError(over_budget(
            f"store={cfg.store.name} needs {gib(need)} ({need} bytes){share} for {what}",
            cfg.store.memory_budget, "use a smaller size or raise store.memory_budget"))


def validate_sweep(cfgs: Sequence[RunConfig]) -> None:
    """The points of one sweep share SWEEP_CONSTANTS (results_dir compared as an absolute
    path): the driver writes its records to one place and runs on one pool."""
    for key in SWEEP_CONSTANTS:
        get = _GETTERS[key]
        values = list(dict.fromkeys(
            os.path.abspath(get(c)) if key == "results_dir" else get(c) for c in cfgs))
        if len(values) > 1:
            shown = ", ".join(repr(v) for v in values[:3]) + (", ..." if len(values) > 3 else "")
            raise ConfigError(f"{key}: one value per sweep, got {len(values)} ({shown}): "
                              "run one sweep per value")
