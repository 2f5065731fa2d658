"""Model II, "BugPos" (``env=model2``; docs/model.md §3.1): a thesis world as a plug-in of the
turn loop.

The agent is a point (x, y) in the arena [-arena, arena]^2 (arena units); action k moves it
``step`` units along the direction at action_angle + 360 k / N degrees (``geo[k]``: cos, sin);
the reward area is the closed disc of radius ``reward_radius`` at the origin; the observation
is (x, y).

World interface (every thesis world module has it; docs/design.md, "Worlds"): ``NAME``,
``WORLD``, ``OBS_DIM`` (0: from the geometry), ``Params`` (the world's constants, a NamedTuple
numba takes by value), ``world_parameters(env)``, ``geometry(env, rng)``, ``n_actions(env)``,
``obs_bounds(p, geo)``; compiled and inlined into the loop, on scalars (x, y, heading) and the
world's small arrays: ``obs_dim``, ``n_areas``, ``areas``, ``advance``, ``inside``,
``reset``, ``move``, ``outcome``, ``reward``, ``terminated``, ``observe``; ``FAST_CELLS``,
whether the loop's polar shortcut to lattice cells applies (not here). The twin
(``vqe.worlds.dynamics``) reads the same ``Params``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vqe.config import EnvConfig
from vqe.kernels.rng import step as draw
from vqe.worlds import events
from vqe.worlds.events import EVENT_NONE, EVENT_REWARD, EVENT_WALL

NAME = "bugpos"  # the loops' names (vqe.kernels.turns.loop_name)
WORLD = 0  # vqe.worlds.spec.BUGPOS
OBS_DIM = 2  # (x, y)
FAST_CELLS = False  # the observation is not polar: no shortcut to lattice cells


class Params(NamedTuple):
    """Model II's constants (docs/model.md §3.1, §3.6); lengths in arena units."""

    arena: float = 100.0  # half-width of the square arena
    step: float = 5.0  # move length per turn
    goal_reward: float = 1.0  # reward for entering the disc
    wall_reward: float = -1.0  # reward for a move cancelled at the wall
    terminal: bool = False  # entering the disc is terminal (no bootstrap)
    reward_radius: float = 5.0  # radius of the reward disc at the origin


def world_parameters(env: EnvConfig) -> Params:
    """Model II's ``Params`` from its configuration (the env.* keys of docs/model.md §3.6)."""
    return Params(arena=float(env.arena), step=float(env.step),
                  goal_reward=float(env.goal_reward), wall_reward=float(env.wall_reward),
                  terminal=bool(env.terminal), reward_radius=float(env.reward_radius))


def action_directions(n_actions: int, action_angle: float) -> np.ndarray:
    """Unit vectors at action_angle + 360 k / N degrees, k = 0..N-1 (docs/model.md §3.1)."""
    out = np.empty((n_actions, 2))
    for k in range(n_actions):
        a = math.radians(action_angle + 360.0 * k / n_actions)
        out[k] = (math.cos(a), math.sin(a))
    return out


def geometry(env: EnvConfig, rng: np.random.Generator) -> np.ndarray:
    """(N, 2): the action directions (no draw from rng)."""
    return action_directions(env.n_actions, env.action_angle)


def n_actions(env: EnvConfig) -> int:
    """N = env.n_actions directions."""
    return int(env.n_actions)


def obs_bounds(p: Params, geo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The observation box [-arena, arena]^2."""
    lo = np.full(2, -p.arena)
    return lo, -lo


# ---------------------------------------------------------------- compiled, inlined
@njit(cache=True, inline="always")
def obs_dim(geo):
    """Observation dimensions: 2."""
    return 2


@njit(cache=True, inline="always")
def n_areas(geo, fixed_dim):
    """Reward areas the loop keeps centres of: none (the disc is fixed at the origin)."""
    return 0


@njit(cache=True, inline="always")
def areas(p, geo, t, centres):
    """Reward-area centres at turn t: nothing to place."""


@njit(cache=True, inline="always")
def advance(p, t, centres):
    """Move the moving reward areas to turn t: none move."""


@njit(cache=True, inline="always")
def inside(p, centres, n, x, y):
    """Inside the closed reward disc."""
    return x * x + y * y <= p.reward_radius * p.reward_radius


@njit(cache=True, inline="always")
def reset(p, centres, n, h, s0, s1, s2, s3):
    """Relocation (docs/model.md §2.3): uniform in the arena (2 draws), redrawn while inside
    the disc. Returns (x, y, heading unchanged, s0, s1, s2, s3)."""
    while True:
        u, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
        v, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
        x = -p.arena + 2.0 * p.arena * u
        y = -p.arena + 2.0 * p.arena * v
        if not inside(p, centres, n, x, y):
            break
    return x, y, h, s0, s1, s2, s3


@njit(cache=True, inline="always")
def move(p, geo, memo, x, y, h, a, s0, s1, s2, s3):
    """Where action a would take the agent: ``step`` along direction a (no draw). Returns
    (x', y', heading, s0, s1, s2, s3)."""
    return x + p.step * geo[a, 0], y + p.step * geo[a, 1], h, s0, s1, s2, s3


@njit(cache=True, inline="always")
def outcome(p, centres, n, x, y, nx, ny):
    """The move to (nx, ny): cancelled at the wall (EVENT_WALL, the agent stays), else made,
    EVENT_REWARD inside the disc. Returns (x, y, event)."""
    if nx < -p.arena or nx > p.arena or ny < -p.arena or ny > p.arena:
        return x, y, EVENT_WALL
    if inside(p, centres, n, nx, ny):
        return nx, ny, EVENT_REWARD
    return nx, ny, EVENT_NONE


# the reward of a move's event, and whether it ends the task: the thesis worlds' rules
reward = events.reward
terminated = events.terminated


@njit(cache=True, inline="always")
def observe(p, centres, n, x, y, h, obs):
    """obs = (x, y)."""
    obs[0] = x
    obs[1] = y
