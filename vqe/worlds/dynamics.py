"""The worlds' dynamics in plain Python: Model II (BugPos), Model I (BaitViewWorld), bait world.

These are the readable reference (docs/model.md §3, thesis 4.2), written apart from the
compiled world modules (``vqe.worlds.model2``, ``vqe.worlds.baitview``) so that they check
them: the same floating-point operations in the same order, from the same ``Params`` record
(``WorldSpec.params``, the one place a world's parameters are defined). The twin
(``vqe.twin``) and the Gymnasium environments (``vqe.worlds.gym_envs``) are built on them.

State: an ``Agent`` (x, y in arena units; heading in degrees, CCW from +x; turn counter t).
Randomness: a ``vqe.rng.Xoshiro256`` stream, drawn in the kernel's order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vqe.rng import Xoshiro256
from vqe.worlds.events import EVENT_NONE, EVENT_REWARD, EVENT_WALL
from vqe.worlds.spec import BUGPOS, WorldSpec

__all__ = ["EVENT_NONE", "EVENT_REWARD", "EVENT_WALL", "Agent", "World"]
_DEG = math.pi / 180.0


@dataclass
class Agent:
    x: float = 0.0
    y: float = 0.0
    heading: float = 0.0  # degrees in [0, 360); Model II ignores it
    t: int = 0  # turns taken (the moving reward area's clock)


class World:
    """Dynamics of one resolved world (``WorldSpec``) as plain functions of (agent, action, rng)."""

    def __init__(self, spec: WorldSpec):
        self.spec = spec
        p = spec.params  # vqe.worlds.model2.Params or vqe.worlds.baitview.Params
        self.is_bugpos = spec.kind == BUGPOS
        self.arena = p.arena
        self.step_length = p.step
        self.goal, self.wall = p.goal_reward, p.wall_reward
        self.terminal = bool(p.terminal)
        self.geo = [(float(a), float(b)) for a, b in spec.geo]
        if self.is_bugpos:
            self.disc_sq = p.reward_radius * p.reward_radius
            self.random_step = self.moving = False
        else:
            self.step_min, self.step_max = p.step_min, p.step_max
            self.random_step = bool(p.random_step)
            self.turn, self.half = p.turn_angle, p.bait_half
            self.moving = bool(p.moving)
            self.moving_radius, self.period = p.moving_radius, p.moving_period
            self.norm = p.norm

    # -- geometry
    def centres(self, t: int) -> list[tuple[float, float]]:
        """Reward-area centres at turn t (Model I's moving area: bait 0 on its circle)."""
        out = list(self.geo)
        if self.moving:
            angle = 2.0 * math.pi * (t % self.period) / self.period
            out[0] = (self.moving_radius * math.cos(angle), self.moving_radius * math.sin(angle))
        return out

    def inside(self, x: float, y: float, centres) -> bool:
        """Inside a reward area: Model II's disc, else any square bait (closed sets)."""
        if self.is_bugpos:
            return x * x + y * y <= self.disc_sq
        return any(abs(x - cx) <= self.half and abs(y - cy) <= self.half for cx, cy in centres)

    def observe(self, agent: Agent) -> list[float]:
        """Model II: (x, y). Otherwise, per bait, distance / (2 arena sqrt 2) and
        (angle to the bait - heading + 180) / 360 with the angle wrapped to [-180, 180)."""
        if self.is_bugpos:
            return [agent.x, agent.y]
        obs = []
        for cx, cy in self.centres(agent.t):
            dx, dy = cx - agent.x, cy - agent.y
            theta = math.atan2(dy, dx) / _DEG - agent.heading
            obs += [math.sqrt(dx * dx + dy * dy) / self.norm, ((theta + 180.0) % 360.0) / 360.0]
        return obs

    # -- dynamics
    def relocate(self, agent: Agent, rng: Xoshiro256) -> None:
        """Uniform in the arena, redrawn while inside a reward area; then (Model I) a heading."""
        centres = self.centres(agent.t)
        while True:
            x = -self.arena + 2.0 * self.arena * rng.uniform()
            y = -self.arena + 2.0 * self.arena * rng.uniform()
            if not self.inside(x, y, centres):
                break
        agent.x, agent.y = x, y
        if not self.is_bugpos:
            agent.heading = 360.0 * rng.uniform()

    def move(self, agent: Agent, action: int, rng: Xoshiro256) -> tuple[float, int]:
        """Take one action and advance the clock: returns (reward, event). A move that would
        leave the arena is cancelled (Model I keeps its turn) and earns the wall reward."""
        if self.is_bugpos:
            dx, dy = self.geo[action]
            nx = agent.x + self.step_length * dx
            ny = agent.y + self.step_length * dy
        else:
            if action == 1:
                agent.heading = (agent.heading - self.turn) % 360.0
            elif action == 2:
                agent.heading = (agent.heading + self.turn) % 360.0
            length = self.step_length
            if self.random_step:
                length = self.step_min + (self.step_max - self.step_min) * rng.uniform()
            heading = agent.heading * _DEG
            nx = agent.x + length * math.cos(heading)
            ny = agent.y + length * math.sin(heading)
        centres = self.centres(agent.t)
        agent.t += 1
        if nx < -self.arena or nx > self.arena or ny < -self.arena or ny > self.arena:
            return self.wall, EVENT_WALL
        agent.x, agent.y = nx, ny
        if self.inside(nx, ny, centres):
            return self.goal, EVENT_REWARD
        return 0.0, EVENT_NONE
