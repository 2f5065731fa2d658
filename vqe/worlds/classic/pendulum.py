"""Pendulum-v1 with ``n_actions`` torques, compiled: Gymnasium's ``PendulumEnv`` step for step,
bit for bit, given the same torque.

Source: gymnasium 1.4.0, ``gymnasium/envs/classic_control/pendulum.py`` (the inverted
pendulum swing-up of classic control; Gymnasium cites no paper). docs/model.md §12.4 states
the equations.

Gymnasium's action is a continuous torque in [-max_torque, max_torque] (a float32 Box); here
action k of ``n_actions`` (default 5) is the torque :func:`torque` (p, k) = max_torque (2 k -
(n - 1)) / (n - 1): evenly spaced from -max_torque to +max_torque, both ends included, 0 among
them when n is odd. A step with action k is Gymnasium's step with the float32 torque
``np.array([torque(p, k)], dtype=np.float32)``; its float32 arithmetic (numpy's rule for a
float32 action with Python constants) is reproduced here.

State (``N_STATE`` float64): angle theta (rad, 0 upright, not wrapped) and angular velocity
(rad/s). Observation: cos theta, sin theta, angular velocity, as float32 (stored in float64).
Reward -(angle_normalize(theta)^2 + 0.1 thdot^2 + 0.001 torque^2) of the state before the step;
never terminated. The time limit (``MAX_STEPS``) is the caller's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

import vqe.worlds.classic.fields as fields
from vqe.worlds.classic.npmath import pow64, powf, uniform

GYM_ID = "Pendulum-v1"
MAX_STEPS = 200  # Gymnasium's TimeLimit for Pendulum-v1
N_STATE = 2
N_OBS = 3
N_RESET_DRAWS = 2


class Params(NamedTuple):
    """Pendulum's constants (Gymnasium's attribute names and values; SI units) and the number
    of torques."""

    max_speed: float = 8.0  # rad/s, |angular velocity| is clipped to this
    max_torque: float = 2.0  # N m
    dt: float = 0.05  # s, one step
    g: float = 10.0  # m/s^2 (Gymnasium's keyword argument g)
    m: float = 1.0  # kg
    l: float = 1.0  # noqa: E741 - Gymnasium's name; m, the pendulum's length
    n_actions: int = 5  # evenly spaced torques from -max_torque to +max_torque
    init_angle: float = math.pi  # reset: theta uniform in [-init_angle, init_angle) (x_init)
    init_speed: float = 1.0  # reset: angular velocity in [-init_speed, init_speed) (y_init)


RULES = {"max_speed": fields.POSITIVE, "max_torque": fields.NONNEGATIVE,
         "dt": fields.POSITIVE, "g": fields.NONNEGATIVE, "m": fields.POSITIVE,
         "l": fields.POSITIVE, "n_actions": fields.at_least(2),
         "init_angle": fields.NONNEGATIVE, "init_speed": fields.NONNEGATIVE}


def params(**overrides) -> Params:
    """Pendulum's parameters, Gymnasium's defaults overridden by ``overrides``; a one-line
    ValueError naming the field when a value is out of range."""
    return fields.build("pendulum", Params, RULES, overrides)


def n_actions(p: Params) -> int:
    """``p.n_actions`` torques."""
    return p.n_actions


def torques(p: Params) -> np.ndarray:
    """The torque of each action (float64, N m): :func:`torque` (p, k) for k = 0..n-1."""
    return np.array([torque(p, k) for k in range(p.n_actions)])


def space_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Gymnasium's observation space bounds (float32): +-1, +-1, +-max_speed."""
    high = np.array([1.0, 1.0, p.max_speed], dtype=np.float32)
    return -high, high


def obs_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The observation box (float64): Gymnasium's observation space, which is finite."""
    low, high = space_bounds(p)
    return low.astype(np.float64), high.astype(np.float64)


@njit(cache=True)
def torque(p, action):
    """Action k's torque, N m: max_torque (2 k - (n - 1)) / (n - 1), so -max_torque at k = 0,
    +max_torque at k = n - 1, and torque(n - 1 - k) = -torque(k) exactly."""
    return p.max_torque * ((2 * action - (p.n_actions - 1)) / (p.n_actions - 1))


@njit(cache=True)
def reset(p, state, u):
    """The initial state from two uniform doubles ``u`` in [0, 1)."""
    state[0] = uniform(-p.init_angle, p.init_angle, u[0])
    state[1] = uniform(-p.init_speed, p.init_speed, u[1])


@njit(cache=True)
def step(p, state, action):
    """One step with torque :func:`torque` (p, action), in place; returns (reward, False)."""
    th = state[0]
    thdot = state[1]
    bound = np.float32(p.max_torque)
    u = min(max(np.float32(torque(p, action)), -bound), bound)  # float32, as Gymnasium's
    angle = ((th + np.pi) % (2 * np.pi)) - np.pi  # Gymnasium's angle_normalize
    costs = (pow64(angle, 2.0) + 0.1 * pow64(thdot, 2.0)
             + np.float32(0.001) * powf(u, 2.0))  # the last term in float32
    push = np.float32(3.0 / (p.m * pow64(p.l, 2.0))) * u  # float32
    newthdot = thdot + (3 * p.g / (2 * p.l) * np.sin(th) + push) * p.dt
    newthdot = min(max(newthdot, -p.max_speed), p.max_speed)
    state[0] = th + newthdot * p.dt
    state[1] = newthdot
    return -costs, False


@njit(cache=True)
def observe(p, state, obs):
    """The observation (cos theta, sin theta, angular velocity) as float32 values."""
    obs[0] = np.float32(np.cos(state[0]))
    obs[1] = np.float32(np.sin(state[0]))
    obs[2] = np.float32(state[1])
