"""Gymnasium environments for the thesis's worlds, so that agents from other libraries can use
them: ``vqe/BugPos-v0`` (Model II), ``vqe/BaitView-v0`` (Model I), ``vqe/BaitWorld-v0`` (k baits).

Thin shells around ``vqe.worlds.dynamics.World``. The task is continuing (never terminated, a
``TimeLimit`` of 1000 steps truncates episodes by default): entering a reward area pays the goal
reward and relocates the agent, and the observation returned is the one after relocation; the
observation inside the area (what the thesis's learner bootstraps from) is in
``info["goal_observation"]``. With ``terminal=True`` the entry terminates the episode instead.
Keyword arguments are ``vqe.config.EnvConfig`` fields: ``gymnasium.make("vqe/BugPos-v0",
n_actions=6, action_angle=45.0)``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vqe.config import EnvConfig, RunConfig
from vqe.rng import Xoshiro256
from vqe.validation import validate
from vqe.worlds.dynamics import EVENT_REWARD, Agent, World
from vqe.worlds.spec import make_world

ENV_IDS = {"vqe/BugPos-v0": "model2", "vqe/BaitView-v0": "model1", "vqe/BaitWorld-v0": "baitworld"}


class VQEWorldEnv(gym.Env):
    """One of the thesis's worlds as a Gymnasium environment (Box observation, Discrete action)."""

    metadata = {"render_modes": []}

    def __init__(self, world: str = "model2", **env_fields):
        defaults = {"model1": {"n_actions": 3}, "baitworld": {"n_actions": 3, "n_baits": 2}}
        fields = {**defaults.get(world, {}), **env_fields}
        self.env_cfg = EnvConfig(name=world, **fields)
        validate(RunConfig(env=self.env_cfg))
        spec = make_world(self.env_cfg, np.random.default_rng(0))
        self.action_space = spaces.Discrete(spec.n_actions)
        self.observation_space = spaces.Box(spec.obs_low, spec.obs_high, dtype=np.float64)
        self._world: World | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # bait positions and the xoshiro256** stream both come from the seeded np_random
        self._world = World(make_world(self.env_cfg, self.np_random))
        self._rng = Xoshiro256.from_seed(int(self.np_random.integers(0, 2**63)))
        self._agent = Agent()
        self._world.relocate(self._agent, self._rng)
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        return np.array(self._world.observe(self._agent), dtype=np.float64)

    def step(self, action):
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        reward, event = self._world.move(self._agent, int(action), self._rng)
        info = {"event": int(event)}
        terminated = False
        if event == EVENT_REWARD:
            info["goal_observation"] = self._obs()
            if self._world.terminal:
                terminated = True
            else:
                self._world.relocate(self._agent, self._rng)
        return self._obs(), float(reward), terminated, False, info


def register_envs() -> None:
    """Register the three environments with Gymnasium (idempotent)."""
    for env_id, world in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=VQEWorldEnv, kwargs={"world": world},
                         max_episode_steps=1000)


register_envs()
