"""The generic path's own cost (issue 15, item 6): ``vqe.agent.Agent`` per step, on a no-op env.

:func:`measure` runs ``vqe.episodes.run_episode`` on :class:`NoOpEnv` (a 2-D Box observation,
3 actions; ``step`` returns one preallocated observation, reward 0, never terminates; episodes
are truncated at ``STEPS``) with the agent, and with :class:`NullAgent` (``begin`` / ``step``
return action 0, nothing else), interleaved, ``rounds`` times. The agent's overhead per step is
``(agent loop - null loop) / steps``: the compiled step (observe, look up, update, select) and
its call from Python, without the env's cost or the loop's, in CPU time of the process (on a
shared machine wall time counts the other processes' turns too). Median of the rounds, in µs; the
target is <= 2 µs (bench.json ``gym_agent_overhead_us``, VQE 20 x 20; ``per_store`` gives
every store). ``python -m benchmarks.gym_agent`` prints them as JSON.
"""

from __future__ import annotations

import json
import statistics
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vqe.agent import Agent
from vqe.episodes import run_episode

STEPS = 20_000  # steps per episode (one episode per measurement)
STORES = {"vqe": {"n": 20}, "lattice": {"n": 20}, "qblock": {"n": 20},
          "radius": {"radius": 0.05}, "tiles": {"n": 8, "tilings": 8}}
HEADLINE = "vqe"


class NoOpEnv(gym.Env):
    """An env that costs nothing: one observation, reward 0, never terminated."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    action_space = spaces.Discrete(3)

    def __init__(self):
        self._obs = np.array([0.25, -0.5], dtype=np.float32)
        self._out = (self._obs, 0.0, False, False, {})

    def reset(self, *, seed=None, options=None):
        return self._obs, {}

    def step(self, action):
        return self._out


class NullAgent:
    """Does nothing: the loop's own cost."""

    clipped = 0

    def begin(self, obs) -> int:
        return 0

    def step(self, obs, reward, terminated, truncated) -> int:
        return 0


def _per_step(agent, env, steps: int) -> float:
    """CPU seconds of this process per step (time.process_time: the time the machine's other
    work takes from it is not counted)."""
    start = time.process_time()
    run_episode(agent, env, None, steps)
    return (time.process_time() - start) / steps


def measure(rounds: int = 7, steps: int = STEPS) -> dict:
    """Per store: the agent's median overhead per step (µs) and each round's."""
    env = NoOpEnv()
    null = NullAgent()
    out: dict = {"per_store": {}, "steps": steps, "rounds": rounds}
    agents = {name: Agent(env.observation_space, env.action_space, store=name, seed=1,
                          learner={"epsilon": 0.1}, **kw) for name, kw in STORES.items()}
    for agent in agents.values():
        _per_step(agent, env, 1000)  # compiled and warm
    _per_step(null, env, 1000)
    runs: dict[str, list[float]] = {name: [] for name in agents}
    loop = []
    for _ in range(rounds):
        for name, agent in agents.items():
            base = _per_step(null, env, steps)
            runs[name].append((_per_step(agent, env, steps) - base) * 1e6)
            loop.append(base * 1e6)
    for name, values in runs.items():
        out["per_store"][name] = {"overhead_us": round(statistics.median(values), 3),
                                  "runs": [round(v, 3) for v in values]}
    out["loop_us"] = round(statistics.median(loop), 3)
    out["gym_agent_overhead_us"] = out["per_store"][HEADLINE]["overhead_us"]
    out["target_us"] = 2.0
    return out


if __name__ == "__main__":
    print(json.dumps(measure(), indent=2))
