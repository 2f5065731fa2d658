"""The Gymnasium environments: registered ids, env_checker, seeded determinism, spaces."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vqe  # noqa: F401  (registers the environments)

IDS = ("vqe/BugPos-v0", "vqe/BaitView-v0", "vqe/BaitWorld-v0")


@pytest.mark.parametrize("env_id", IDS)
def test_env_checker_passes(env_id):
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)


def rollout(env_id, seed, steps=400, **kw):
    env = gym.make(env_id, **kw)
    obs, _ = env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, steps)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, terminated, truncated, info = env.step(int(a))
        assert env.observation_space.contains(obs)
        out.append(obs)
        rewards.append(r)
        if terminated or truncated:
            obs, _ = env.reset()
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout(env_id):
    a, ra = rollout(env_id, 3)
    b, rb = rollout(env_id, 3)
    c, _ = rollout(env_id, 4)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(a, c)
    assert set(np.unique(ra)) <= {-1.0, 0.0, 1.0}


def test_options_reach_the_world():
    env = gym.make("vqe/BugPos-v0", n_actions=6)
    assert env.action_space.n == 6
    env = gym.make("vqe/BaitWorld-v0", n_baits=5)
    assert env.observation_space.shape == (10,)


def test_terminal_entry_ends_the_episode():
    env = gym.make("vqe/BugPos-v0", terminal=True, max_episode_steps=100_000)
    env.reset(seed=0)
    for _ in range(100_000):
        _, r, terminated, _, info = env.step(int(env.action_space.sample()))
        if r == 1.0:
            assert terminated and "goal_observation" in info
            break
    else:
        pytest.fail("no reward entered in 1e5 random steps")
