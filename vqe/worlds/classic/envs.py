"""The compiled classic-control worlds as Gymnasium environments, drop-in replacements for
Gymnasium's own: ``vqe/MountainCar-v0``, ``vqe/CartPole-v1``, ``vqe/Acrobot-v1``,
``vqe/Pendulum-v1``, registered on ``import vqe``.

``gymnasium.make("vqe/CartPole-v1")`` has Gymnasium's observation space, action space, time
limit and reward threshold, and for the same seed and actions returns the same observations
(float32, bit for bit), rewards, ``terminated`` and ``truncated`` as
``gymnasium.make("CartPole-v1")``: ``reset`` draws its uniform doubles from ``self.np_random``
as Gymnasium's reset does, and ``options`` (``low`` / ``high``; Pendulum's ``x_init`` /
``y_init``) set the reset bounds of that reset, as in Gymnasium. Keyword arguments are the
world's ``Params`` fields: ``gymnasium.make("vqe/CartPole-v1", force_mag=5.0)``. The one
difference: Pendulum's action space is ``Discrete(n_actions)`` (torques evenly spaced from
-max_torque to +max_torque, ``vqe.worlds.classic.pendulum.torque``), not a Box. No render
modes yet.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vqe.worlds.classic import WORLDS

ENV_IDS = {f"vqe/{module.GYM_ID}": name for name, module in WORLDS.items()}
# Gymnasium's reset options -> the Params fields they set for one reset
RESET_OPTIONS = {"mountaincar": {"low": "init_low", "high": "init_high"},
                 "cartpole": {"low": "init_low", "high": "init_high"},
                 "acrobot": {"low": "init_low", "high": "init_high"},
                 "pendulum": {"x_init": "init_angle", "y_init": "init_speed"}}


class ClassicControlEnv(gym.Env):
    """One compiled classic-control world (``world``: a key of ``WORLDS``) as a Gymnasium
    environment; ``fields``: overrides of the world's ``Params``."""

    metadata = {"render_modes": []}  # none yet

    def __init__(self, world: str = "mountaincar", render_mode: str | None = None, **fields):
        if world not in WORLDS:
            raise ValueError(f"world: unknown classic-control world {world!r} (known: "
                             f"{', '.join(WORLDS)})")
        if render_mode is not None:
            raise ValueError(f"render_mode: {render_mode!r} is not available (no render modes)")
        self.world_name = world
        self.world = WORLDS[world]
        self.params = self.world.params(**fields)
        low, high = self.world.space_bounds(self.params)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(self.world.n_actions(self.params))
        self._state = np.zeros(self.world.N_STATE)
        self._obs = np.zeros(self.world.N_OBS)
        self._started = False

    def reset_params(self, options: dict | None):
        """The parameters of one reset: ``self.params`` with ``options``' reset bounds."""
        names = RESET_OPTIONS[self.world_name]
        overrides = {field: options[key] for key, field in names.items()
                     if options and key in options}
        if not overrides:
            return self.params
        return self.world.params(**{**self.params._asdict(), **overrides})

    def _observation(self) -> np.ndarray:
        """The current observation, a new float32 array (as Gymnasium returns)."""
        self.world.observe(self.params, self._state, self._obs)
        return self._obs.astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        p = self.reset_params(options)  # a bad option fails before anything is drawn
        self.world.reset(p, self._state, self.np_random.random(self.world.N_RESET_DRAWS))
        self._started = True
        return self._observation(), {}

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        fast = isinstance(action, (int, np.integer)) and 0 <= action < self.action_space.n
        if not (fast or self.action_space.contains(action)):
            raise ValueError(f"action: {action!r} is not in {self.action_space}")
        reward, terminated = self.world.step(self.params, self._state, int(action))
        return self._observation(), float(reward), bool(terminated), False, {}


def register_envs() -> None:
    """Register the four environments with Gymnasium (idempotent), with Gymnasium's time
    limits (each world's ``MAX_STEPS``) and reward thresholds."""
    for env_id, name in ENV_IDS.items():
        if env_id not in gym.registry:
            module = WORLDS[name]
            gym.register(id=env_id, entry_point="vqe.worlds.classic.envs:ClassicControlEnv",
                         kwargs={"world": name}, max_episode_steps=module.MAX_STEPS,
                         reward_threshold=gym.spec(module.GYM_ID).reward_threshold)


register_envs()
