"""MountainCar-v0, compiled: Gymnasium's ``MountainCarEnv`` step for step, bit for bit.

Source: gymnasium 1.4.0, ``gymnasium/envs/classic_control/mountain_car.py`` (after Sutton's
``MountainCar1.cp``; the task is Moore 1990, "Efficient Memory-based Learning for Robot
Control"). docs/model.md §12.1 states the equations.

State (``N_STATE`` float64): position, velocity. Observation: the same two values as float32
(stored in float64). Actions: 0 push left, 1 no push, 2 push right. Reward -1 every step;
terminated when position >= goal_position and velocity >= goal_velocity. The time limit
(``MAX_STEPS``) is the caller's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

import vqe.worlds.classic.fields as fields
from vqe.worlds.classic.npmath import uniform

GYM_ID = "MountainCar-v0"
MAX_STEPS = 200  # Gymnasium's TimeLimit for MountainCar-v0
N_STATE = 2
N_OBS = 2
N_RESET_DRAWS = 1


class Params(NamedTuple):
    """MountainCar's constants (Gymnasium's attribute names and values). Positions in
    Gymnasium's position units (the track's x coordinate), velocities in position units per
    step, force and gravity in position units per step squared."""

    min_position: float = -1.2  # left wall; the car stops there (velocity set to 0)
    max_position: float = 0.6  # right end of the track
    max_speed: float = 0.07  # |velocity| is clipped to this
    goal_position: float = 0.5  # terminated at position >= goal_position ...
    goal_velocity: float = 0.0  # ... and velocity >= goal_velocity
    force: float = 0.001  # the push of actions 0 and 2
    gravity: float = 0.0025  # the slope's pull: -gravity cos(3 position)
    init_low: float = -0.6  # reset: position uniform in [init_low, init_high), velocity 0
    init_high: float = -0.4


RULES = {"max_speed": fields.POSITIVE, "force": fields.NONNEGATIVE,
         "gravity": fields.NONNEGATIVE}
RELATIONS = ((lambda p: p.min_position < p.max_position, "min_position: must be < max_position"),
             fields.INIT_ORDER)


def params(**overrides) -> Params:
    """MountainCar's parameters, Gymnasium's defaults overridden by ``overrides``; a
    one-line ValueError naming the field when a value is out of range."""
    return fields.build("mountaincar", Params, RULES, overrides, RELATIONS)


def n_actions(p: Params) -> int:
    """3: push left, no push, push right."""
    return 3


def space_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Gymnasium's observation space bounds (float32): [min_position, -max_speed] to
    [max_position, max_speed]."""
    return (np.array([p.min_position, -p.max_speed], dtype=np.float32),
            np.array([p.max_position, p.max_speed], dtype=np.float32))


def obs_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The observation box (float64): Gymnasium's observation space, which is finite."""
    low, high = space_bounds(p)
    return low.astype(np.float64), high.astype(np.float64)


@njit(cache=True)
def reset(p, state, u):
    """The initial state from one uniform double ``u[0]`` in [0, 1)."""
    state[0] = uniform(p.init_low, p.init_high, u[0])
    state[1] = 0.0


@njit(cache=True)
def step(p, state, action):
    """One step with action 0, 1 or 2, in place; returns (reward, terminated)."""
    position = state[0]
    velocity = state[1]
    velocity += (action - 1) * p.force + math.cos(3 * position) * (-p.gravity)
    velocity = min(max(velocity, -p.max_speed), p.max_speed)
    position += velocity
    position = min(max(position, p.min_position), p.max_position)
    if position == p.min_position and velocity < 0:
        velocity = 0.0
    state[0] = position
    state[1] = velocity
    return -1.0, position >= p.goal_position and velocity >= p.goal_velocity


@njit(cache=True)
def observe(p, state, obs):
    """The observation (position, velocity) as float32 values."""
    obs[0] = np.float32(state[0])
    obs[1] = np.float32(state[1])
