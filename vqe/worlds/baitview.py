"""Model I, "BaitViewWorld" (``env=model1``), and the bait world (``env=baitworld``):
docs/model.md §3.2-3.5, one world module for both (Model I is the bait-view world with one
bait).

The agent has a position (x, y) in the arena [-arena, arena]^2 and a heading (degrees, CCW
from +x); action 0 moves ``step`` units ahead, 1 turns right by ``turn_angle`` then moves, 2
turns left then moves (``random_step``: the length drawn from U[step_min, step_max)). The
reward areas are k closed squares of half-width ``bait_half`` centred on ``geo`` (Model I's
``moving`` bait: on a circle of ``moving_radius`` about the origin, one revolution per
``moving_period`` turns). The observation has two dimensions per bait: distance / (2 arena
sqrt 2) and (angle to the bait - heading + 180) / 360, the angle wrapped to [-180, 180).

World interface: as ``vqe.worlds.model2`` (docs/design.md, "Worlds"). ``FAST_CELLS``: the
observation is polar (distance and angle per bait, ``norm`` the distance scale, the heading's
cos and sin in row 16 of the ``move`` memo), so on a lattice store whose angle dimensions
share one geometry the loop finds the cells of an untraced observation without atan2
(vqe.kernels.polar).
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

NAME = "baitview"  # the loops' names (vqe.kernels.turns.loop_name)
WORLD = 1  # vqe.worlds.spec.BAITVIEW
OBS_DIM = 0  # 2 per bait: from the geometry
FAST_CELLS = True  # the loop's polar shortcut applies (vqe.kernels.polar)
N_ACTIONS = 3  # ahead, turn right, turn left
MEMO_ROWS = 17  # the heading memo: 16 sectors of 30 degrees, then the current heading
_DEG = math.pi / 180.0


class Params(NamedTuple):
    """The bait-view world's constants (docs/model.md §3.6); lengths in arena units, angles in
    degrees."""

    arena: float = 100.0  # half-width of the square arena
    step: float = 5.0  # move length per turn (without random steps)
    goal_reward: float = 1.0  # reward for entering a bait
    wall_reward: float = -1.0  # reward for a move cancelled at the wall
    terminal: bool = False  # entering a bait is terminal (no bootstrap)
    turn_angle: float = 30.0  # rotation of actions 1 (right) and 2 (left)
    bait_half: float = 5.0  # half-width of each square bait
    random_step: bool = False  # step length drawn from U[step_min, step_max) per move
    step_min: float = 2.0
    step_max: float = 5.0
    moving: bool = False  # bait 0 moves on a circle (Model I, docs/model.md §3.3)
    moving_radius: float = 50.0  # radius of that circle
    moving_period: int = 10000  # turns per revolution
    norm: float = 200.0 * math.sqrt(2.0)  # distance scale: 2 arena sqrt 2 (the diagonal)


def world_parameters(env: EnvConfig, moving: bool) -> Params:
    """The world's ``Params`` from its configuration (the env.* keys of docs/model.md §3.6);
    ``moving``: Model I's moving bait (the bait world's baits never move)."""
    return Params(arena=float(env.arena), step=float(env.step),
                  goal_reward=float(env.goal_reward), wall_reward=float(env.wall_reward),
                  terminal=bool(env.terminal), turn_angle=float(env.turn_angle),
                  bait_half=float(env.bait_half), random_step=bool(env.random_step),
                  step_min=float(env.step_min), step_max=float(env.step_max),
                  moving=bool(moving), moving_radius=float(env.moving_radius),
                  moving_period=int(env.moving_period),
                  norm=2.0 * env.arena * math.sqrt(2.0))


def place_baits(n_baits: int, arena: float, half: float, rng: np.random.Generator,
                max_tries: int = 100_000) -> np.ndarray:
    """k bait centres uniform in the arena (squares fully inside), pairwise not overlapping."""
    lim = arena - half
    baits: list[tuple[float, float]] = []
    for _ in range(max_tries):
        if len(baits) == n_baits:
            break
        x, y = rng.uniform(-lim, lim, size=2)
        if all(max(abs(x - bx), abs(y - by)) > 2.0 * half for bx, by in baits):
            baits.append((float(x), float(y)))
    if len(baits) < n_baits:
        raise ValueError(f"env.n_baits={n_baits} baits of half-width {half} do not fit the arena")
    return np.array(baits, dtype=np.float64)


def geometry(env: EnvConfig, rng: np.random.Generator) -> np.ndarray:
    """(k, 2) bait centres: Model I's one bait at the origin; the bait world's ``n_baits``
    drawn from rng (``place_baits``)."""
    if env.name == "model1":
        return np.zeros((1, 2))
    return place_baits(env.n_baits, env.arena, env.bait_half, rng)


def n_actions(env: EnvConfig) -> int:
    """3: ahead, turn right, turn left."""
    return N_ACTIONS


def obs_bounds(p: Params, geo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The observation box [0, 1]^(2k)."""
    dim = 2 * geo.shape[0]
    return np.zeros(dim), np.ones(dim)


def distance_bound(p: Params, geo: np.ndarray) -> float:
    """The largest distance coordinate x0 (|d| / norm) an observation can take: from a corner
    of the arena to the farthest bait centre (Model I's moving bait: anywhere on its circle)."""
    reach = float(np.max(np.hypot(geo[:, 0], geo[:, 1]))) if geo.shape[0] else 0.0
    if p.moving:
        reach = max(reach, p.moving_radius)
    return (reach + p.arena * math.sqrt(2.0)) / p.norm


# ---------------------------------------------------------------- compiled, inlined
@njit(cache=True, inline="always")
def mod360(v):
    """``v % 360.0`` with Python's float semantics, without the library fmod (~15 ns here)
    for the values the loop produces, |v| < 720: there fmod(v, 360) is v or v - 360, both
    exact (Sterbenz), and Python adds 360 to a negative remainder."""
    if 0.0 < v < 360.0:
        return v
    if -360.0 < v < 0.0:
        return v + 360.0
    if 360.0 < v < 720.0:
        return v - 360.0
    return v % 360.0


@njit(cache=True, inline="always")
def obs_dim(geo):
    """Observation dimensions: 2 per bait."""
    return 2 * geo.shape[0]


@njit(cache=True, inline="always")
def n_areas(geo, fixed_dim):
    """The baits: one per two observation dimensions (a constant in a loop compiled for
    ``fixed_dim`` dimensions, so the loops over baits unroll)."""
    return fixed_dim // 2 if fixed_dim > 0 else geo.shape[0]


@njit(cache=True, inline="always")
def advance(p, t, centres):
    """Bait 0 to where it is at turn t, if it moves."""
    if p.moving:
        angle = 2.0 * math.pi * (t % p.moving_period) / p.moving_period
        centres[0, 0] = p.moving_radius * math.cos(angle)
        centres[0, 1] = p.moving_radius * math.sin(angle)


@njit(cache=True, inline="always")
def areas(p, geo, t, centres):
    """Bait centres at turn t: ``geo``, bait 0 moved if it moves."""
    for k in range(geo.shape[0]):
        centres[k, 0] = geo[k, 0]
        centres[k, 1] = geo[k, 1]
    advance(p, t, centres)


@njit(cache=True, inline="always")
def inside(p, centres, n, x, y):
    """Inside any of the n closed square baits."""
    for k in range(n):
        if abs(x - centres[k, 0]) <= p.bait_half and abs(y - centres[k, 1]) <= p.bait_half:
            return True
    return False


@njit(cache=True, inline="always")
def reset(p, centres, n, h, s0, s1, s2, s3):
    """Relocation (docs/model.md §2.3): uniform in the arena (2 draws), redrawn while inside
    a bait, then a uniform heading (1 draw). Returns (x, y, heading, s0, s1, s2, s3)."""
    while True:
        u, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
        v, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
        x = -p.arena + 2.0 * p.arena * u
        y = -p.arena + 2.0 * p.arena * v
        if not inside(p, centres, n, x, y):
            break
    u, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
    return x, y, 360.0 * u, s0, s1, s2, s3


@njit(cache=True, inline="always")
def move(p, geo, memo, x, y, h, a, s0, s1, s2, s3):
    """Turn (actions 1 and 2), then where a step ahead would take the agent (random steps: 1
    draw). ``memo`` (MEMO_ROWS, 3), NaN at first: (heading, cos, sin) by 30-degree sector,
    then the current heading's (turns of +-turn_angle revisit the same headings; a hit needs
    the identical value, so the numbers are those of computing them every turn). Returns
    (x', y', heading, s0, s1, s2, s3)."""
    if a == 1:
        h = mod360(h - p.turn_angle)
    elif a == 2:
        h = mod360(h + p.turn_angle)
    length = p.step
    if p.random_step:
        u, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
        length = p.step_min + (p.step_max - p.step_min) * u
    if h != memo[16, 0]:
        slot = int(h * (1.0 / 30.0)) & 15
        if memo[slot, 0] == h:
            cos_h, sin_h = memo[slot, 1], memo[slot, 2]
        else:
            cos_h = math.cos(h * _DEG)
            sin_h = math.sin(h * _DEG)
            memo[slot, 0], memo[slot, 1], memo[slot, 2] = h, cos_h, sin_h
        memo[16, 0], memo[16, 1], memo[16, 2] = h, cos_h, sin_h
    return x + length * memo[16, 1], y + length * memo[16, 2], h, s0, s1, s2, s3


@njit(cache=True, inline="always")
def outcome(p, centres, n, x, y, nx, ny):
    """The move to (nx, ny): cancelled at the wall (EVENT_WALL, the agent stays; a turn is
    kept), else made, EVENT_REWARD inside a bait. Returns (x, y, event)."""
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
    """Per bait k: obs[2k] = distance / norm, obs[2k+1] = (angle to the bait - heading + 180)
    / 360 wrapped to [0, 1) (docs/model.md §3.2)."""
    for k in range(n):
        dx = centres[k, 0] - x
        dy = centres[k, 1] - y
        obs[2 * k] = math.sqrt(dx * dx + dy * dy) / p.norm
        theta = math.atan2(dy, dx) / _DEG - h
        obs[2 * k + 1] = mod360(theta + 180.0) / 360.0
