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


def frames_until_the_agent_moves(env_id, seed=0):
    """(frame before, frame after) of the first step whose observation changed without a
    relocation (a wall bump cancels a move; entering the reward area relocates)."""
    env = gym.make(env_id, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    before = env.render()
    for _ in range(1000):
        new, _, terminated, truncated, info = env.step(int(env.action_space.sample()))
        after = env.render()
        if not np.array_equal(new, obs) and "goal_observation" not in info:
            return before, after
        obs, before = new, after
    pytest.fail("the agent never moved")


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_is_a_picture_that_changes_when_the_agent_moves(env_id):
    before, after = frames_until_the_agent_moves(env_id)
    for frame in (before, after):
        assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
        colours = {tuple(c) for c in frame.reshape(-1, 3)[::7]}
        assert {(255, 255, 255), (0, 0, 0), (60, 170, 60), (30, 90, 200)} <= colours
    assert not np.array_equal(before, after)


def test_human_mode_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(RuntimeError, match=r"^render_mode='human' needs a display"):
        gym.make("vqe/BaitView-v0", render_mode="human")
    with pytest.raises(ValueError, match="render_mode='ascii'"):
        gym.make("vqe/BaitView-v0", render_mode="ascii")


def test_record_video_gets_every_frame_of_an_episode(tmp_path, monkeypatch):
    """gymnasium.wrappers.RecordVideo over an rgb_array env. Its encoder is moviepy, which is
    not installed: every moviepy 2.x release requires pillow < 12 and this project pins pillow
    13, and moviepy 1.0.3 is source-only. So moviepy's ImageSequenceClip is stood in for by a
    writer of the frames it is given (an .npz): what is tested is RecordVideo driving the env,
    the frames it takes and the file it writes per episode."""
    import sys
    import types

    written = {}

    class ImageSequenceClip:
        def __init__(self, frames, fps):
            self.frames, self.fps = [np.asarray(f) for f in frames], fps

        def write_videofile(self, path, logger=None):
            with open(path, "wb") as f:
                np.savez(f, frames=np.stack(self.frames))
            written[path] = len(self.frames)

    fake = types.ModuleType("moviepy")
    sub = types.ModuleType("moviepy.video.io.ImageSequenceClip")
    sub.ImageSequenceClip = ImageSequenceClip
    for name, mod in (("moviepy", fake), ("moviepy.video", types.ModuleType("moviepy.video")),
                      ("moviepy.video.io", types.ModuleType("moviepy.video.io")),
                      ("moviepy.video.io.ImageSequenceClip", sub)):
        monkeypatch.setitem(sys.modules, name, mod)
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("vqe/BugPos-v0", render_mode="rgb_array", max_episode_steps=25),
                      str(tmp_path / "videos"), episode_trigger=lambda episode: True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(int(env.action_space.sample()))
        done = terminated or truncated
    env.close()
    (path, count), = written.items()
    assert path.startswith(str(tmp_path / "videos")) and path.endswith(".mp4")
    frames = np.load(path)["frames"]
    assert count == 26 and frames.shape == (26, 400, 400, 3)  # reset + 25 steps
    assert frames.dtype == np.uint8 and len({f.tobytes() for f in frames}) > 1
