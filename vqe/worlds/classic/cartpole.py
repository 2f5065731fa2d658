"""CartPole-v1, compiled: Gymnasium's ``CartPoleEnv`` step for step, bit for bit.

Source: gymnasium 1.4.0, ``gymnasium/envs/classic_control/cartpole.py`` (after Sutton's
``pole.c``; the task is Barto, Sutton and Anderson 1983, "Neuronlike adaptive elements that
can solve difficult learning control problems"; the equations as corrected by Florian 2007).
docs/model.md §12.2 states them.

State (``N_STATE`` float64): cart position x, cart velocity, pole angle theta, pole angular
velocity, and a flag that is 1 once a step has returned ``terminated`` (Gymnasium's
``steps_beyond_terminated``, which sets the reward of steps taken after termination).
Observation: the first four as float32 (stored in float64). Actions: 0 push left, 1 push
right. Reward 1 every step, the terminating one included (``sutton_barto_reward=1``: 0, and -1
when terminating); terminated when |x| > x_threshold or |theta| > theta_threshold_radians.
The time limit (``MAX_STEPS``) is the caller's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

import vqe.worlds.classic.fields as fields
from vqe.worlds.classic.npmath import uniform

GYM_ID = "CartPole-v1"
MAX_STEPS = 500  # Gymnasium's TimeLimit for CartPole-v1
N_STATE = 5
N_OBS = 4
N_RESET_DRAWS = 4
# Gymnasium's observation space leaves both velocities unbounded; a partition of the
# observation box needs finite bounds: these leave out 1.3e-5 of the cart's and 9e-7 of the
# pole's velocities observed in 100,000 episodes of the uniformly random policy
# (docs/interpretations.md, "Classic control").
VELOCITY_BOUNDS = (3.0, 3.5)  # |cart velocity| (m/s), |pole angular velocity| (rad/s)


class Params(NamedTuple):
    """CartPole's constants (Gymnasium's attribute names and values; SI units)."""

    gravity: float = 9.8  # m/s^2
    masscart: float = 1.0  # kg
    masspole: float = 0.1  # kg
    length: float = 0.5  # m, half the pole's length
    force_mag: float = 10.0  # N, the push of either action
    tau: float = 0.02  # s between state updates
    theta_threshold_radians: float = 12 * 2 * math.pi / 360  # terminated beyond +-12 degrees
    x_threshold: float = 2.4  # m, terminated beyond
    semi_implicit: int = 0  # 1: Gymnasium's kinematics_integrator other than "euler"
    sutton_barto_reward: int = 0  # 1: reward 0 per step and -1 at termination
    init_low: float = -0.05  # reset: each state variable uniform in [init_low, init_high)
    init_high: float = 0.05


RULES = {"gravity": fields.NONNEGATIVE, "masscart": fields.POSITIVE,
         "masspole": fields.POSITIVE, "length": fields.POSITIVE,
         "force_mag": fields.NONNEGATIVE, "tau": fields.POSITIVE,
         "theta_threshold_radians": fields.POSITIVE, "x_threshold": fields.POSITIVE,
         "semi_implicit": fields.FLAG, "sutton_barto_reward": fields.FLAG}
RELATIONS = (fields.INIT_ORDER,)


def params(**overrides) -> Params:
    """CartPole's parameters, Gymnasium's defaults overridden by ``overrides``; a one-line
    ValueError naming the field when a value is out of range."""
    return fields.build("cartpole", Params, RULES, overrides, RELATIONS)


def n_actions(p: Params) -> int:
    """2: push left, push right."""
    return 2


def space_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Gymnasium's observation space bounds (float32): +-2 x_threshold, +-inf,
    +-2 theta_threshold_radians, +-inf."""
    high = np.array([p.x_threshold * 2, np.inf, p.theta_threshold_radians * 2, np.inf],
                    dtype=np.float32)
    return -high, high


def obs_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The observation box (float64): Gymnasium's observation space for position and angle,
    +-``VELOCITY_BOUNDS`` for the two velocities, which Gymnasium leaves unbounded."""
    low, high = space_bounds(p)
    high = high.astype(np.float64)
    high[1], high[3] = VELOCITY_BOUNDS
    return -high, high


@njit(cache=True)
def reset(p, state, u):
    """The initial state from four uniform doubles ``u`` in [0, 1)."""
    for i in range(4):
        state[i] = uniform(p.init_low, p.init_high, u[i])
    state[4] = 0.0


@njit(cache=True)
def step(p, state, action):
    """One step with action 0 or 1, in place; returns (reward, terminated)."""
    x = state[0]
    x_dot = state[1]
    theta = state[2]
    theta_dot = state[3]
    total_mass = p.masspole + p.masscart
    polemass_length = p.masspole * p.length
    force = p.force_mag if action == 1 else -p.force_mag
    costheta = np.cos(theta)
    sintheta = np.sin(theta)
    temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass
    thetaacc = (p.gravity * sintheta - costheta * temp) / (
        p.length * (4.0 / 3.0 - p.masspole * (costheta * costheta) / total_mass))
    xacc = temp - polemass_length * thetaacc * costheta / total_mass
    if p.semi_implicit == 0:
        x = x + p.tau * x_dot
        x_dot = x_dot + p.tau * xacc
        theta = theta + p.tau * theta_dot
        theta_dot = theta_dot + p.tau * thetaacc
    else:
        x_dot = x_dot + p.tau * xacc
        x = x + p.tau * x_dot
        theta_dot = theta_dot + p.tau * thetaacc
        theta = theta + p.tau * theta_dot
    state[0] = x
    state[1] = x_dot
    state[2] = theta
    state[3] = theta_dot
    terminated = (x < -p.x_threshold or x > p.x_threshold
                  or theta < -p.theta_threshold_radians or theta > p.theta_threshold_radians)
    if not terminated:
        reward = 0.0 if p.sutton_barto_reward else 1.0
    elif state[4] == 0.0:  # the pole just fell
        state[4] = 1.0
        reward = -1.0 if p.sutton_barto_reward else 1.0
    else:  # a step after termination (Gymnasium warns: undefined behaviour)
        reward = -1.0 if p.sutton_barto_reward else 0.0
    return reward, terminated


@njit(cache=True)
def observe(p, state, obs):
    """The observation (x, x_dot, theta, theta_dot) as float32 values."""
    for i in range(4):
        obs[i] = np.float32(state[i])
