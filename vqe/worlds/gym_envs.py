"""Gymnasium environments for the thesis's worlds, so that agents from other libraries can use
them: ``vqe/BugPos-v0`` (Model II), ``vqe/BaitView-v0`` (Model I), ``vqe/BaitWorld-v0`` (k baits).

Thin shells around ``vqe.worlds.dynamics.World``. The task is continuing (never terminated, a
``TimeLimit`` of 1000 steps truncates episodes by default): entering a reward area pays the goal
reward and relocates the agent, and the observation returned is the one after relocation; the
observation inside the area (what the thesis's learner bootstraps from) is in
``info["goal_observation"]``. With ``terminal=True`` the entry terminates the episode instead.
Keyword arguments are ``vqe.config.EnvConfig`` fields: ``gymnasium.make("vqe/BugPos-v0",
n_actions=6, action_angle=45.0)``.

``render_mode="rgb_array"``: ``render()`` returns a picture of the world, an (H, W, 3) uint8
array (:data:`FRAME_PIXELS` square): the arena (black frame), the reward area(s) (green: Model
II's disc, the baits' squares, where they are at this turn), the agent (blue disc) and its
heading (Model I and the bait world) or its last move (Model II) as a line; so
``gymnasium.wrappers.RecordVideo`` records episodes. ``render_mode="human"`` shows the same
picture in a matplotlib window at each reset and step; without a display it fails at once with
a one-line RuntimeError.
"""

from __future__ import annotations

import math
import os
import sys

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vqe.config import EnvConfig, RunConfig
from vqe.rng import Xoshiro256
from vqe.validation import validate
from vqe.worlds.dynamics import EVENT_REWARD, Agent, World
from vqe.worlds.spec import make_world

ENV_IDS = {"vqe/BugPos-v0": "model2", "vqe/BaitView-v0": "model1", "vqe/BaitWorld-v0": "baitworld"}


FRAME_PIXELS = 400  # side of a rendered frame
_MARGIN = 10  # pixels around the arena
_ARENA, _REWARD, _AGENT = (0, 0, 0), (60, 170, 60), (30, 90, 200)


class VQEWorldEnv(gym.Env):
    """One of the thesis's worlds as a Gymnasium environment (Box observation, Discrete action)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(self, world: str = "model2", render_mode: str | None = None, **env_fields):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r}: allowed None, "
                             + ", ".join(map(repr, self.metadata["render_modes"])))
        self.render_mode = render_mode
        self._window = _Window(world) if render_mode == "human" else None
        self._last_action: int | None = None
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
        self._last_action = None
        if self._window is not None:
            self._window.show(self._frame())
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        return np.array(self._world.observe(self._agent), dtype=np.float64)

    def step(self, action):
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        reward, event = self._world.move(self._agent, int(action), self._rng)
        self._last_action = int(action)
        info = {"event": int(event)}
        terminated = False
        if event == EVENT_REWARD:
            info["goal_observation"] = self._obs()
            if self._world.terminal:
                terminated = True
            else:
                self._world.relocate(self._agent, self._rng)
        if self._window is not None:
            self._window.show(self._frame())
        return self._obs(), float(reward), terminated, False, info

    def render(self):
        """The frame (``rgb_array``), or None (``human``: shown at each step; no mode: None)."""
        if self.render_mode == "rgb_array":
            return self._frame()
        return None

    def _frame(self) -> np.ndarray:
        """The world now, as an (FRAME_PIXELS, FRAME_PIXELS, 3) uint8 picture (y up)."""
        from PIL import Image, ImageDraw

        if self._world is None:
            raise RuntimeError("call reset() before render()")
        w, a = self._world, self._agent
        scale = (FRAME_PIXELS - 2 * _MARGIN) / (2.0 * w.arena)

        def px(x: float, y: float) -> tuple[float, float]:
            return _MARGIN + (x + w.arena) * scale, FRAME_PIXELS - _MARGIN - (y + w.arena) * scale

        img = Image.new("RGB", (FRAME_PIXELS, FRAME_PIXELS), (255, 255, 255))
        draw = ImageDraw.Draw(img)
        if w.is_bugpos:
            r = math.sqrt(w.disc_sq) * scale
            cx, cy = px(0.0, 0.0)
            draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=_REWARD)
        else:
            for bx, by in w.centres(a.t):
                x0, y0 = px(bx - w.half, by + w.half)
                x1, y1 = px(bx + w.half, by - w.half)
                draw.rectangle([x0, y0, x1, y1], fill=_REWARD)
        draw.rectangle([*px(-w.arena, w.arena), *px(w.arena, -w.arena)], outline=_ARENA, width=2)
        x, y = px(a.x, a.y)
        r = FRAME_PIXELS / 60
        draw.ellipse([x - r, y - r, x + r, y + r], fill=_AGENT)
        if w.is_bugpos:
            direction = None if self._last_action is None else w.geo[self._last_action]
        else:
            direction = (math.cos(math.radians(a.heading)), math.sin(math.radians(a.heading)))
        if direction is not None:
            draw.line([x, y, x + 3 * r * direction[0], y - 3 * r * direction[1]], fill=_AGENT,
                      width=3)
        return np.asarray(img, dtype=np.uint8)

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None


class _Window:
    """``render_mode="human"``: the frames in a matplotlib window (an interactive backend and a
    display are needed: without them, a one-line RuntimeError when the environment is made)."""

    def __init__(self, world: str) -> None:
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                     or os.environ.get("WAYLAND_DISPLAY")):
            raise RuntimeError("render_mode='human' needs a display and there is none (DISPLAY "
                               "is not set): use render_mode='rgb_array' (frames as arrays, "
                               "e.g. for gymnasium.wrappers.RecordVideo)")
        import matplotlib.pyplot as plt

        if not plt.get_backend().lower().endswith(("tkagg", "qtagg", "gtk3agg", "gtk4agg",
                                                   "wxagg", "macosx")):
            raise RuntimeError(f"render_mode='human' needs an interactive matplotlib backend "
                               f"(tkinter or Qt), not {plt.get_backend()!r}: use "
                               "render_mode='rgb_array'")
        self.plt = plt
        self.fig, self.ax = plt.subplots(num=f"vqe {world}")
        self.ax.set_axis_off()
        self.image = None

    def show(self, frame: np.ndarray) -> None:
        if self.image is None:
            self.image = self.ax.imshow(frame)
        else:
            self.image.set_data(frame)
        self.plt.pause(1.0 / VQEWorldEnv.metadata["render_fps"])

    def close(self) -> None:
        self.plt.close(self.fig)


def register_envs() -> None:
    """Register the three environments with Gymnasium (idempotent)."""
    for env_id, world in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=VQEWorldEnv, kwargs={"world": world},
                         max_episode_steps=1000)


register_envs()
