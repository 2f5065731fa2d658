"""Episodic tasks: a Gymnasium env made from its id, its observation box and its time limit.

``env=mountaincar|cartpole|acrobot|pendulum`` name the compiled twins of Gymnasium's classic
control (``vqe/MountainCar-v0``, ...: docs/model.md §12); ``env=gym env.id=<id>`` names any
registered Gymnasium env whose observation space is a 1-D ``Box`` and whose action space is
``Discrete``. :func:`task_of` resolves an EnvConfig into a :class:`Task` (raising a one-line
ConfigError naming the key: vqe.validation calls it at composition), :func:`make_env` makes the
env from the Task alone, so any worker (loky, Dask) makes its own from the configuration.

The observation box (float64, observation units) is ``env.obs_low`` / ``env.obs_high`` when
given (both, one number per dimension), else the task's: a named task's ``obs_bounds`` (its
Gymnasium space, and for CartPole's unbounded velocities ±3.0 m/s and ±3.5 rad/s,
``vqe.worlds.classic.cartpole.VELOCITY_BOUNDS``), or the space's bounds of a Gymnasium id (an
unbounded dimension needs ``env.obs_low`` / ``env.obs_high``). Every store partitions the unit
box [0, 1]^D: an observation is clipped to the box (and counted) and scaled,
:func:`unit_observation`, the reference of vqe.episodes. docs/model.md §13, docs/gym.md.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vqe.config import CLASSIC_TASKS, ConfigError, EnvConfig

# env=<name> -> the Gymnasium id of its compiled twin (vqe.worlds.classic.envs)
TASK_IDS = {"mountaincar": "vqe/MountainCar-v0", "cartpole": "vqe/CartPole-v1",
            "acrobot": "vqe/Acrobot-v1", "pendulum": "vqe/Pendulum-v1"}


@dataclass(frozen=True)
class Task:
    """One resolved task. ``id`` and ``kwargs``: what ``gymnasium.make`` takes; ``obs_low`` /
    ``obs_high`` (D,) float64: the observation box; ``n_actions``: the Discrete space's n (an
    agent's action k is the env's action ``action_start + k``); ``max_steps``: steps before an
    episode is truncated (>= 1)."""

    id: str
    kwargs: tuple[tuple[str, object], ...]
    obs_low: np.ndarray
    obs_high: np.ndarray
    n_actions: int
    max_steps: int
    action_start: int = 0

    @property
    def dim(self) -> int:
        return int(self.obs_low.shape[0])


def task_id(env: EnvConfig) -> str:
    """The Gymnasium id an EnvConfig of an episodic task makes."""
    return env.id if env.name == "gym" else TASK_IDS[env.name]


def task_kwargs(env: EnvConfig) -> tuple[tuple[str, object], ...]:
    """Keyword arguments of ``gymnasium.make`` (Pendulum's number of torques)."""
    return (("n_actions", int(env.n_actions)),) if env.name == "pendulum" else ()


@functools.lru_cache(maxsize=64)
def _spaces(env_id: str, kwargs: tuple) -> tuple:
    """(observation space, action space, the spec's time limit) of an id, made once per
    process (a throwaway env)."""
    import gymnasium as gym

    import vqe.worlds.classic.envs  # noqa: F401 - registers vqe/MountainCar-v0, ...

    try:
        env = gym.make(env_id, disable_env_checker=True, **dict(kwargs))
    except Exception as err:  # noqa: BLE001 - any failure to make it is the id's
        text = str(err).strip().splitlines()
        raise ConfigError(f"env.id={env_id!r}: cannot make this Gymnasium env "
                          f"({type(err).__name__}: {text[0] if text else ''})") from err
    try:
        limit = env.spec.max_episode_steps if env.spec is not None else None
        return env.observation_space, env.action_space, limit
    finally:
        env.close()


def _vector(values, key: str, dim: int) -> np.ndarray:
    arr = np.asarray(list(values), dtype=np.float64)
    if arr.shape != (dim,):
        raise ConfigError(f"{key}={list(values)!r} is out of range: allowed {dim} numbers (the "
                          f"observation has {dim} dimensions)")
    if not np.isfinite(arr).all():
        raise ConfigError(f"{key}={list(values)!r} is out of range: allowed finite numbers")
    return arr


def task_of(env: EnvConfig) -> Task:
    """Resolve an episodic task (ConfigError, one line naming the key, when it cannot run)."""
    from gymnasium import spaces

    if env.name == "gym" and not env.id:
        raise ConfigError("env.id: required with env=gym (a registered Gymnasium id, e.g. "
                          "env.id=MountainCar-v0)")
    env_id, kwargs = task_id(env), task_kwargs(env)
    obs_space, act_space, limit = _spaces(env_id, kwargs)
    if not (isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1):
        raise ConfigError(f"env.id={env_id!r}: its observation space {obs_space} is not a "
                          "1-D Box (vqe runs Box observations and Discrete actions)")
    if not isinstance(act_space, spaces.Discrete):
        raise ConfigError(f"env.id={env_id!r}: its action space {act_space} is not Discrete "
                          "(vqe runs Box observations and Discrete actions)")
    dim = int(obs_space.shape[0])
    if env.name in CLASSIC_TASKS:
        from vqe.worlds.classic import WORLDS

        world = WORLDS[env.name]
        low, high = world.obs_bounds(world.params(**dict(kwargs)))
    else:
        low = obs_space.low.astype(np.float64)
        high = obs_space.high.astype(np.float64)
    if env.obs_low or env.obs_high:
        if not (env.obs_low and env.obs_high):
            given, other = ("env.obs_low", "env.obs_high") if env.obs_low else (
                "env.obs_high", "env.obs_low")
            raise ConfigError(f"{other}: required with {given} ({dim} numbers each)")
        low = _vector(env.obs_low, "env.obs_low", dim)
        high = _vector(env.obs_high, "env.obs_high", dim)
    unbounded = [d for d in range(dim) if not (math.isfinite(low[d]) and math.isfinite(high[d]))]
    if unbounded:
        raise ConfigError(
            f"env.obs_low: {env_id}'s observation space is unbounded in dimension(s) "
            f"{', '.join(map(str, unbounded))}: give env.obs_low and env.obs_high ({dim} numbers "
            "each, the box a store partitions)")
    bad = [d for d in range(dim) if not low[d] < high[d]]
    if bad:
        raise ConfigError(f"env.obs_high={high.tolist()!r} is out of range: allowed above "
                          f"env.obs_low={low.tolist()!r} in every dimension")
    max_steps = env.max_steps if env.max_steps > 0 else limit
    if not max_steps:
        raise ConfigError(f"env.max_steps: required for {env_id}, which has no time limit "
                          "(steps per episode, >= 1)")
    return Task(id=env_id, kwargs=kwargs, obs_low=low, obs_high=high,
                n_actions=int(act_space.n), max_steps=int(max_steps),
                action_start=int(act_space.start))


def make_env(task: Task):
    """A new env of the task, truncated by Gymnasium's TimeLimit at ``task.max_steps`` (the
    env checker off: it would check every step)."""
    import gymnasium as gym

    import vqe.worlds.classic.envs  # noqa: F401 - registers vqe/MountainCar-v0, ...

    return gym.make(task.id, max_episode_steps=task.max_steps, disable_env_checker=True,
                    **dict(task.kwargs))


def unit_observation(obs, low: np.ndarray, high: np.ndarray) -> tuple[list[float], bool]:
    """The reference of the observation step (vqe.episodes): each coordinate as a float64,
    clipped to [low, high], then ``(x - low) / (high - low)`` (a division, computed in
    float64), so in [0, 1]. Returns (the unit-box point, whether any coordinate was clipped).
    A NaN coordinate raises ValueError."""
    out, clipped = [], False
    for d in range(low.shape[0]):
        x = float(obs[d])
        if x != x:
            raise ValueError(f"observation coordinate {d} is NaN")
        if x < low[d]:
            x, clipped = float(low[d]), True
        elif x > high[d]:
            x, clipped = float(high[d]), True
        out.append((x - float(low[d])) / (float(high[d]) - float(low[d])))
    return out, clipped
