"""A world's resolved parameters, shared by the compiled loops, the twin and Gymnasium.

``make_world(env_cfg, rng)`` turns an EnvConfig (and, for the bait world, the trial's setup
generator, which places the baits) into the arrays the loops read: see the parameter layouts in
``vqe.kernels.turns`` (``wp``). Observation boxes: Model II [-arena, arena]^2 (arena units);
Model I and the bait world [0, 1]^(2k) (normalised distance and angle per bait, docs/model.md
§3.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vqe.config import EnvConfig

BUGPOS = 0  # vqe.kernels.turns.WORLD_BUGPOS
BAITVIEW = 1  # vqe.kernels.turns.WORLD_BAITVIEW


@dataclass(frozen=True)
class WorldSpec:
    """kind: BUGPOS | BAITVIEW; wp: float64 parameters; geo: (k, 2) directions or bait centres."""

    kind: int
    wp: np.ndarray
    geo: np.ndarray
    n_actions: int
    obs_low: np.ndarray
    obs_high: np.ndarray

    @property
    def dim(self) -> int:
        return int(self.obs_low.shape[0])


def obs_dim(env: EnvConfig) -> int:
    """Dimensions of the world's observation space, from its configuration alone: 2 for
    Model I and Model II, 2 k for the bait world with k = ``n_baits`` baits (= make_world's)."""
    return 2 * env.n_baits if env.name == "baitworld" else 2


def action_directions(n_actions: int, action_angle: float) -> np.ndarray:
    """Model II: unit vectors at action_angle + 360 k / N degrees, k = 0..N-1 (docs/model.md
    §3.1)."""
    out = np.empty((n_actions, 2))
    for k in range(n_actions):
        a = math.radians(action_angle + 360.0 * k / n_actions)
        out[k] = (math.cos(a), math.sin(a))
    return out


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


def world_parameters(env: EnvConfig, moving: bool) -> np.ndarray:
    """The loop's parameter vector (layout: the W_* indices of vqe.kernels.turns)."""
    from vqe.kernels import turns as k

    wp = np.zeros(k.N_WORLD_PARAMS)
    wp[k.W_ARENA], wp[k.W_STEP] = env.arena, env.step
    wp[k.W_GOAL], wp[k.W_WALL], wp[k.W_TERMINAL] = env.goal_reward, env.wall_reward, env.terminal
    wp[k.W_RADIUS] = env.reward_radius
    wp[k.W_STEP_MIN], wp[k.W_STEP_MAX] = env.step_min, env.step_max
    wp[k.W_RANDOM_STEP], wp[k.W_TURN], wp[k.W_HALF] = env.random_step, env.turn_angle, env.bait_half
    wp[k.W_MOVING], wp[k.W_MOVING_RADIUS] = moving, env.moving_radius
    wp[k.W_MOVING_PERIOD] = env.moving_period
    wp[k.W_NORM] = 2.0 * env.arena * math.sqrt(2.0)
    return wp


def make_world(env: EnvConfig, rng: np.random.Generator) -> WorldSpec:
    """Resolve an EnvConfig; the bait world draws its bait positions from rng."""
    if env.name == "model2":
        lo = np.full(2, -env.arena)
        return WorldSpec(BUGPOS, world_parameters(env, False),
                         action_directions(env.n_actions, env.action_angle), env.n_actions,
                         lo, -lo)
    if env.name == "model1":
        geo = np.zeros((1, 2))
        moving = env.moving
    else:
        geo = place_baits(env.n_baits, env.arena, env.bait_half, rng)
        moving = False
    dim = 2 * geo.shape[0]
    return WorldSpec(BAITVIEW, world_parameters(env, moving), geo, 3, np.zeros(dim),
                     np.ones(dim))
