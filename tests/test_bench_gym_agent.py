"""benchmarks/gym_agent.py measures every task store's agent on the no-op env, and the run's
summary keeps the headline (the figures themselves are make bench's)."""

from __future__ import annotations

import math

from benchmarks.gym_agent import STORES, NoOpEnv, measure
from benchmarks.run import summary
from vqe.config import TASK_STORES


def test_every_task_store_is_measured_and_the_headline_is_kept():
    out = measure(rounds=1, steps=300)
    assert set(out["per_store"]) == set(STORES) == set(TASK_STORES)
    assert out["gym_agent_overhead_us"] == out["per_store"]["vqe"]["overhead_us"]
    assert all(math.isfinite(v["overhead_us"]) for v in out["per_store"].values())
    env = NoOpEnv()
    obs, _ = env.reset()
    assert env.step(0)[0] is obs  # the env does nothing: the loop measures the agent
    run = {"cases": {}, "gym_agent_overhead_us": out["gym_agent_overhead_us"]}
    assert summary(run)["gym_agent_overhead_us"] == out["gym_agent_overhead_us"]
