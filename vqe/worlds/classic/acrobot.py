"""Acrobot-v1, compiled: Gymnasium's ``AcrobotEnv`` step for step, bit for bit.

Source: gymnasium 1.4.0, ``gymnasium/envs/classic_control/acrobot.py`` (from RLPy; the task is
Sutton 1996, "Generalization in Reinforcement Learning: Successful Examples Using Sparse
Coarse Coding", and Sutton and Barto, "Reinforcement Learning: An Introduction"). docs/model.md
§12.3 states the equations.

State (``N_STATE`` float64): theta1, theta2 (rad), dtheta1, dtheta2 (rad/s), and a flag that
is 1 while the state is the one reset drew: Gymnasium keeps that state in float32 (and
computes its observation with numpy's float32 cos and sin) until the first step makes it
float64. Observation: cos theta1, sin theta1, cos theta2, sin theta2, dtheta1, dtheta2, as
float32 (stored in float64). Actions: torque -max_torque, 0, +max_torque on the joint between
the links. Reward -1 per step, 0 on the terminating step; terminated when the tip is more
than one link length above the pivot: -cos theta1 - cos(theta2 + theta1) > 1. One step
integrates the dynamics over ``dt`` with one classic Runge-Kutta step (Gymnasium's ``rk4``
with t = [0, dt]), then wraps the angles to [-pi, pi] and clips the velocities. The time limit
(``MAX_STEPS``) is the caller's.

Gymnasium's ``torque_noise_max`` (default 0) is not a parameter: noise would draw from the
environment's stream at every step, and a world's step here is deterministic.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

import vqe.worlds.classic.fields as fields
from vqe.worlds.classic.npmath import cos32, pow64, sin32, uniform

GYM_ID = "Acrobot-v1"
MAX_STEPS = 500  # Gymnasium's TimeLimit for Acrobot-v1
N_STATE = 5
N_OBS = 6
N_RESET_DRAWS = 4
_PI = math.pi


class Params(NamedTuple):
    """Acrobot's constants (Gymnasium's class attributes, lower-cased; SI units)."""

    dt: float = 0.2  # s, one step
    link_length_1: float = 1.0  # m (link 2's length only draws the picture in Gymnasium)
    link_mass_1: float = 1.0  # kg
    link_mass_2: float = 1.0  # kg
    link_com_pos_1: float = 0.5  # m, centre of mass of link 1 from the pivot
    link_com_pos_2: float = 0.5  # m, centre of mass of link 2 from the joint
    link_moi: float = 1.0  # kg m^2, moment of inertia of either link
    max_vel_1: float = 4 * _PI  # rad/s, |dtheta1| is clipped to this
    max_vel_2: float = 9 * _PI  # rad/s, |dtheta2| is clipped to this
    max_torque: float = 1.0  # N m: AVAIL_TORQUE = [-max_torque, 0, +max_torque]
    gravity: float = 9.8  # m/s^2 (a constant inside Gymnasium's _dsdt)
    nips_dynamics: int = 0  # 1: Gymnasium's book_or_nips = "nips" (the paper's ddtheta2)
    init_low: float = -0.1  # reset: each state variable uniform in [init_low, init_high)
    init_high: float = 0.1


RULES = {"dt": fields.POSITIVE, "link_length_1": fields.POSITIVE,
         "link_mass_1": fields.POSITIVE, "link_mass_2": fields.POSITIVE,
         "link_com_pos_1": fields.NONNEGATIVE, "link_com_pos_2": fields.NONNEGATIVE,
         "link_moi": fields.POSITIVE, "max_vel_1": fields.POSITIVE, "max_vel_2": fields.POSITIVE,
         "max_torque": fields.NONNEGATIVE, "gravity": fields.NONNEGATIVE,
         "nips_dynamics": fields.FLAG}
RELATIONS = (fields.INIT_ORDER,)


def params(**overrides) -> Params:
    """Acrobot's parameters, Gymnasium's defaults overridden by ``overrides``; a one-line
    ValueError naming the field when a value is out of range."""
    return fields.build("acrobot", Params, RULES, overrides, RELATIONS)


def n_actions(p: Params) -> int:
    """3: torque -max_torque, 0, +max_torque."""
    return 3


def space_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Gymnasium's observation space bounds (float32): +-1 for the four cosines and sines,
    +-max_vel_1, +-max_vel_2."""
    high = np.array([1.0, 1.0, 1.0, 1.0, p.max_vel_1, p.max_vel_2], dtype=np.float32)
    return -high, high


def obs_bounds(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The observation box (float64): Gymnasium's observation space, which is finite."""
    low, high = space_bounds(p)
    return low.astype(np.float64), high.astype(np.float64)


@njit(cache=True)
def reset(p, state, u):
    """The initial state from four uniform doubles ``u`` in [0, 1), rounded to float32 as
    Gymnasium's reset does."""
    for i in range(4):
        state[i] = np.float32(uniform(p.init_low, p.init_high, u[i]))
    state[4] = 1.0


@register_jitable
def _derivatives(p, squares, theta1, theta2, dtheta1, dtheta2, a):
    """Gymnasium's ``_dsdt``: (dtheta1, dtheta2, ddtheta1, ddtheta2) under torque ``a``, with
    its operations in its order. ``x ** 2`` is the C library's pow, as numpy computes it;
    ``squares`` = (lc1 ** 2, l1 ** 2, lc2 ** 2), computed once a step, and cos theta2 and sin
    theta2 are computed once: the same values as Gymnasium's repeated calls."""
    m1 = p.link_mass_1
    m2 = p.link_mass_2
    l1 = p.link_length_1
    lc1 = p.link_com_pos_1
    lc2 = p.link_com_pos_2
    moi = p.link_moi
    g = p.gravity
    lc1_sq, l1_sq, lc2_sq = squares
    cos2 = np.cos(theta2)
    sin2 = np.sin(theta2)
    d1 = m1 * lc1_sq + m2 * (l1_sq + lc2_sq + 2 * l1 * lc2 * cos2) + moi + moi
    d2 = m2 * (lc2_sq + l1 * lc2 * cos2) + moi
    phi2 = m2 * lc2 * g * np.cos(theta1 + theta2 - _PI / 2.0)
    phi1 = (-m2 * l1 * lc2 * pow64(dtheta2, 2.0) * sin2
            - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin2
            + (m1 * lc1 + m2 * l1) * g * np.cos(theta1 - _PI / 2) + phi2)
    denominator = m2 * lc2_sq + moi - pow64(d2, 2.0) / d1
    if p.nips_dynamics:
        ddtheta2 = (a + d2 / d1 * phi1 - phi2) / denominator
    else:
        ddtheta2 = (a + d2 / d1 * phi1
                    - m2 * l1 * lc2 * pow64(dtheta1, 2.0) * sin2 - phi2) / denominator
    ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
    return dtheta1, dtheta2, ddtheta1, ddtheta2


@register_jitable
def _wrap(x, m, big_m):
    """Gymnasium's ``wrap``: x shifted by whole turns (big_m - m) into [m, big_m]."""
    diff = big_m - m
    while x > big_m:
        x = x - diff
    while x < m:
        x = x + diff
    return x


@njit(cache=True)
def step(p, state, action):
    """One step with action 0, 1 or 2, in place; returns (reward, terminated)."""
    if action == 0:
        a = -p.max_torque
    elif action == 1:
        a = 0.0
    else:
        a = p.max_torque
    sq = (pow64(p.link_com_pos_1, 2.0), pow64(p.link_length_1, 2.0),
          pow64(p.link_com_pos_2, 2.0))
    dt = p.dt  # Gymnasium's rk4 with t = [0, dt]: one step of t[1] - t[0] = dt
    dt2 = dt / 2.0
    y0, y1, y2, y3 = state[0], state[1], state[2], state[3]
    # the torque is Gymnasium's fifth state variable, of derivative 0.0
    k1 = _derivatives(p, sq, y0, y1, y2, y3, a)
    k2 = _derivatives(p, sq, y0 + dt2 * k1[0], y1 + dt2 * k1[1], y2 + dt2 * k1[2],
                      y3 + dt2 * k1[3], a + dt2 * 0.0)
    k3 = _derivatives(p, sq, y0 + dt2 * k2[0], y1 + dt2 * k2[1], y2 + dt2 * k2[2],
                      y3 + dt2 * k2[3], a + dt2 * 0.0)
    k4 = _derivatives(p, sq, y0 + dt * k3[0], y1 + dt * k3[1], y2 + dt * k3[2],
                      y3 + dt * k3[3], a + dt * 0.0)
    sixth = dt / 6.0
    for i in range(4):
        state[i] = state[i] + sixth * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
    state[0] = _wrap(state[0], -_PI, _PI)
    state[1] = _wrap(state[1], -_PI, _PI)
    state[2] = min(max(state[2], -p.max_vel_1), p.max_vel_1)
    state[3] = min(max(state[3], -p.max_vel_2), p.max_vel_2)
    state[4] = 0.0
    terminated = -np.cos(state[0]) - np.cos(state[1] + state[0]) > 1.0
    return (0.0 if terminated else -1.0), terminated


@njit(cache=True)
def observe(p, state, obs):
    """The observation (cos theta1, sin theta1, cos theta2, sin theta2, dtheta1, dtheta2) as
    float32 values; of the reset state, with numpy's float32 cos and sin (Gymnasium's)."""
    if state[4] != 0.0:
        obs[0] = cos32(state[0])
        obs[1] = sin32(state[0])
        obs[2] = cos32(state[1])
        obs[3] = sin32(state[1])
    else:
        obs[0] = np.float32(np.cos(state[0]))
        obs[1] = np.float32(np.sin(state[0]))
        obs[2] = np.float32(np.cos(state[1]))
        obs[3] = np.float32(np.sin(state[1]))
    obs[4] = np.float32(state[2])
    obs[5] = np.float32(state[3])
