"""The compiled classic-control worlds against Gymnasium's own environments, bit for bit.

Every comparison is exact: float32 observations by their bytes, float64 states by their bytes,
rewards and flags by ==. Gymnasium's environment is the reference; ours is compared through
its registered ``vqe/`` id (the compiled functions) and through the plain-Python twin
(``reset.py_func``, ``step.py_func``, ``observe.py_func``) on draws from its own generator.
"""

from __future__ import annotations

import math
from fractions import Fraction

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numba import njit

import vqe  # noqa: F401  (registers the environments)
from vqe.worlds.classic import WORLDS, npmath
from vqe.worlds.classic.envs import ENV_IDS

NAMES = tuple(WORLDS)
SEEDS = 50  # an episode after reset(seed=s) for each
FULL_SEEDS = 10  # of which a second episode after reset() (the stream goes on) and the twin


def _their_state(env) -> np.ndarray:
    """Gymnasium's state (a tuple or an array, float32 or float64) as float64."""
    return np.asarray(env.unwrapped.state, dtype=np.float64)


def _action(name: str, obs: np.ndarray, rng: np.random.Generator, n: int) -> int:
    """A seeded random action, 30 % of the time; otherwise, for MountainCar and Acrobot, the
    energy-pumping push (so that episodes also end by termination), else random."""
    if name in ("mountaincar", "acrobot") and rng.random() >= 0.3:
        velocity = obs[1] if name == "mountaincar" else obs[5]
        return 2 if velocity >= 0 else 0
    return int(rng.integers(n))


def _their_action(name: str, p, action: int):
    """Gymnasium's action for ours: Pendulum's float32 torque, else the same index."""
    if name == "pendulum":
        return np.array([WORLDS["pendulum"].torque(p, action)], dtype=np.float32)
    return action


def _twin_observation(world, p, state) -> np.ndarray:
    obs = np.zeros(world.N_OBS)
    world.observe.py_func(p, state, obs)
    return obs.astype(np.float32)


def _compare_episodes(name, ours, theirs, seed, episodes, options=None, twin=True):
    """Run ``episodes`` episodes of ours, Gymnasium's and (``twin``) the plain-Python twin
    from ``seed`` with the same actions, asserting equality at every reset and step; returns
    the number of episodes that ended by termination and by truncation."""
    world = WORLDS[name]
    p = ours.unwrapped.params
    twin_rng = np.random.default_rng(seed)  # = Gymnasium's np_random for reset(seed=seed)
    twin_state = np.zeros(world.N_STATE)
    rng = np.random.default_rng(10_000 + seed)
    ended = {"terminated": 0, "truncated": 0}
    for episode in range(episodes):
        first = seed if episode == 0 else None
        obs, _ = ours.reset(seed=first, options=options)
        their_obs, _ = theirs.reset(seed=first, options=options)
        twin_p = ours.unwrapped.reset_params(options)
        world.reset.py_func(twin_p, twin_state, twin_rng.random(world.N_RESET_DRAWS))
        where = f"{name} seed {seed} episode {episode}"
        assert obs.dtype == their_obs.dtype == np.float32
        assert obs.tobytes() == their_obs.tobytes(), f"{where}: reset {obs} != {their_obs}"
        if twin:
            assert _twin_observation(world, p, twin_state).tobytes() == obs.tobytes(), where
            assert twin_state.tobytes() == ours.unwrapped._state.tobytes(), where
        n = _their_state(theirs).shape[0]
        assert ours.unwrapped._state[:n].tobytes() == _their_state(theirs).tobytes(), where
        for t in range(1, world.MAX_STEPS + 1):
            a = _action(name, obs, rng, ours.action_space.n)
            obs, reward, terminated, truncated, _ = ours.step(a)
            their = theirs.step(_their_action(name, p, a))
            at = f"{where} step {t} action {a}"
            assert obs.tobytes() == their[0].tobytes(), f"{at}: {obs} != {their[0]}"
            assert (reward, terminated, truncated) == tuple(their[1:4]), at
            assert ours.unwrapped._state[:n].tobytes() == _their_state(theirs).tobytes(), at
            if twin:
                twin_reward, twin_terminated = world.step.py_func(p, twin_state, a)
                assert type(twin_reward) in (float, np.float64), at  # numpy's typing too
                assert (twin_reward, twin_terminated) == (reward, terminated), at
                assert twin_state.tobytes() == ours.unwrapped._state.tobytes(), at
                assert _twin_observation(world, p, twin_state).tobytes() == obs.tobytes(), at
            if terminated or truncated:
                assert truncated == (t == world.MAX_STEPS), at
                ended["terminated" if terminated else "truncated"] += 1
                break
    return ended


# how the test policy's episodes end (the seeds are fixed): CartPole's by termination,
# Pendulum's (never terminated) at the time limit, MountainCar's and Acrobot's both ways
ENDINGS = {"mountaincar": ("terminated", "truncated"), "cartpole": ("terminated",),
           "acrobot": ("terminated", "truncated"), "pendulum": ("truncated",)}


@pytest.mark.parametrize("name", NAMES)
def test_every_step_matches_gymnasium(name):
    world = WORLDS[name]
    ours, theirs = gym.make(f"vqe/{world.GYM_ID}"), gym.make(world.GYM_ID)
    ended = {"terminated": 0, "truncated": 0}
    for seed in range(SEEDS):
        full = seed < FULL_SEEDS
        episodes = 2 if full else 1
        for how, count in _compare_episodes(name, ours, theirs, seed, episodes, twin=full).items():
            ended[how] += count
    assert sum(ended.values()) == SEEDS + FULL_SEEDS
    assert {how for how, count in ended.items() if count} == set(ENDINGS[name]), ended


@pytest.mark.parametrize("name", NAMES)
def test_reset_matches_gymnasium_for_many_seeds(name):
    """numpy's Generator.uniform (low + (high - low) u) and, for Acrobot's float32 reset
    state, numpy's float32 cos and sin: 2,000 seeds, state and observation."""
    world = WORLDS[name]
    ours, theirs = gym.make(f"vqe/{world.GYM_ID}"), gym.make(world.GYM_ID)
    for seed in range(2000):
        obs, _ = ours.reset(seed=seed)
        their_obs, _ = theirs.reset(seed=seed)
        assert obs.tobytes() == their_obs.tobytes(), f"seed {seed}: {obs} != {their_obs}"
        n = _their_state(theirs).shape[0]
        assert ours.unwrapped._state[:n].tobytes() == _their_state(theirs).tobytes(), seed
        # the reset consumed exactly N_RESET_DRAWS doubles, as Gymnasium's did
        assert (ours.unwrapped.np_random.bit_generator.state
                == theirs.unwrapped.np_random.bit_generator.state), seed


@njit(cache=True)
def _compiled_trig32(x):
    cos, sin = np.empty_like(x), np.empty_like(x)
    for i in range(x.shape[0]):
        cos[i] = npmath.cos32(x[i])
        sin[i] = npmath.sin32(x[i])
    return cos, sin


@njit(cache=True)
def _compiled_squares(x64, x32):
    out64, out32 = np.empty_like(x64), np.empty_like(x32)
    for i in range(x64.shape[0]):
        out64[i] = npmath.pow64(x64[i], 2.0)
        out32[i] = npmath.powf(x32[i], 2.0)
    return out64, out32


def test_float32_sin_cos_are_numpys():
    """Across Acrobot's reset range, the reduction's whole range and beyond it (the C
    library's cosf / sinf there), 0 and the non-finite values."""
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-0.1, 0.1, 50_000), rng.uniform(-4.0, 4.0, 50_000),
                        rng.uniform(-2e5, 2e5, 50_000),
                        [0.0, -0.0, np.inf, -np.inf, np.nan, 71476.0625, 117435.992]]
                       ).astype(np.float32)
    cos, sin = _compiled_trig32(x)
    with np.errstate(invalid="ignore"):
        their_cos, their_sin = np.cos(x), np.sin(x)
        rounded = np.cos(x.astype(np.float64)).astype(np.float32)
    assert cos.tobytes() == their_cos.tobytes()
    assert sin.tobytes() == their_sin.tobytes()
    # the test can fail: numpy's float32 algorithm is not the rounded float64 value
    assert (their_cos != rounded).sum() > 10


def test_squares_are_the_c_librarys_pow():
    """numpy's ``x ** 2`` of a float64 / float32 scalar is pow / powf, not x * x."""
    rng = np.random.default_rng(8)
    x64 = rng.uniform(-10.0, 10.0, 40_000)
    x32 = x64.astype(np.float32)
    out64, out32 = _compiled_squares(x64, x32)
    numpy64 = np.array([np.float64(v) ** 2 for v in x64])
    numpy32 = np.array([np.float32(v) ** 2 for v in x32], dtype=np.float32)
    assert out64.tobytes() == numpy64.tobytes()
    assert out32.tobytes() == numpy32.tobytes()
    assert (numpy64 != x64 * x64).sum() > 10 and (numpy32 != x32 * x32).sum() > 10


def test_fma32_rounds_once():
    rng = np.random.default_rng(9)
    a, b, c = (rng.uniform(-1e3, 1e3, 3000).astype(np.float32) for _ in range(3))
    for x, y, z in zip(a, b, c, strict=True):
        exact = Fraction(float(x)) * Fraction(float(y)) + Fraction(float(z))
        got = npmath.fma32(x, y, z)
        below, above = np.nextafter(got, np.float32(-np.inf)), np.nextafter(got, np.float32(np.inf))
        error = abs(Fraction(float(got)) - exact)
        assert error <= abs(Fraction(float(below)) - exact)
        assert error <= abs(Fraction(float(above)) - exact)


@pytest.mark.filterwarnings("ignore:.*A Box observation space m:UserWarning")  # CartPole's
@pytest.mark.parametrize("env_id", tuple(ENV_IDS))
def test_env_checker_passes(env_id):
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("name", NAMES)
def test_spaces_limits_and_constants_are_gymnasiums(name):
    world = WORLDS[name]
    ours, theirs = gym.make(f"vqe/{world.GYM_ID}"), gym.make(world.GYM_ID)
    p = world.params()
    assert ours.observation_space == theirs.observation_space
    if name == "pendulum":
        assert ours.action_space == gym.spaces.Discrete(5)
    else:
        assert ours.action_space == theirs.action_space
    assert world.MAX_STEPS == theirs.spec.max_episode_steps == ours.spec.max_episode_steps
    assert ours.spec.reward_threshold == theirs.spec.reward_threshold
    assert world.N_OBS == ours.observation_space.shape[0]
    low, high = world.obs_bounds(p)
    assert low.dtype == high.dtype == np.float64
    assert np.isfinite(low).all() and np.isfinite(high).all() and (low < high).all()
    finite = np.isfinite(theirs.observation_space.high)
    np.testing.assert_array_equal(low[finite], theirs.observation_space.low[finite])
    np.testing.assert_array_equal(high[finite], theirs.observation_space.high[finite])
    if name == "cartpole":
        assert (high[~finite] == np.array(WORLDS["cartpole"].VELOCITY_BOUNDS)).all()
        assert (low[~finite] == -high[~finite]).all()


def test_pendulum_torques():
    pendulum = WORLDS["pendulum"]
    np.testing.assert_array_equal(pendulum.torques(pendulum.params()), [-2, -1, 0, 1, 2])
    t4 = pendulum.torques(pendulum.params(n_actions=4, max_torque=1.5))
    np.testing.assert_array_equal(t4, [-1.5, -0.5, 0.5, 1.5])
    t7 = pendulum.torques(pendulum.params(n_actions=7, max_torque=0.3))
    assert t7[0] == -0.3 and t7[-1] == 0.3 and t7[3] == 0.0
    np.testing.assert_array_equal(t7, -t7[::-1])
    assert (np.diff(t7) > 0).all()
    assert gym.make("vqe/Pendulum-v1", n_actions=7).action_space == gym.spaces.Discrete(7)
    with pytest.raises(ValueError, match=r"^pendulum\.n_actions: must be >= 2, got 1$"):
        pendulum.params(n_actions=1)


# overrides of ours -> Gymnasium's attributes that give the same dynamics (CartPole's derived
# total_mass and polemass_length are computed once in Gymnasium's __init__)
OVERRIDES = {
    "mountaincar": ({"force": 0.0012, "gravity": 0.0022, "max_speed": 0.06,
                     "goal_velocity": 0.001},
                    {"force": 0.0012, "gravity": 0.0022, "max_speed": 0.06,
                     "goal_velocity": 0.001}),
    "cartpole": ({"force_mag": 6.0, "masspole": 0.3, "length": 0.6, "tau": 0.01,
                  "semi_implicit": 1, "sutton_barto_reward": True},
                 {"force_mag": 6.0, "masspole": 0.3, "length": 0.6, "tau": 0.01,
                  "total_mass": 0.3 + 1.0, "polemass_length": 0.3 * 0.6,
                  "kinematics_integrator": "semi-implicit euler", "_sutton_barto_reward": True}),
    "acrobot": ({"link_mass_2": 1.5, "link_com_pos_2": 0.4, "link_moi": 0.8,
                 "max_torque": 2.0, "nips_dynamics": 1, "dt": 0.1},
                {"LINK_MASS_2": 1.5, "LINK_COM_POS_2": 0.4, "LINK_MOI": 0.8,
                 "AVAIL_TORQUE": [-2.0, 0.0, 2.0], "book_or_nips": "nips", "dt": 0.1}),
    "pendulum": ({"g": 9.81, "m": 1.3, "l": 0.8, "dt": 0.04, "max_speed": 7.0,
                  "max_torque": 1.5, "n_actions": 4},
                 {"g": 9.81, "m": 1.3, "l": 0.8, "dt": 0.04, "max_speed": 7.0,
                  "max_torque": 1.5}),
}
OPTIONS = {"mountaincar": {"low": -0.9, "high": -0.2}, "cartpole": {"low": -0.1, "high": 0.12},
           "acrobot": {"low": -0.5, "high": 0.3}, "pendulum": {"x_init": 1.0, "y_init": 0.25}}


@pytest.mark.parametrize("name", NAMES)
def test_overrides_act_as_gymnasiums_attributes(name):
    world = WORLDS[name]
    ours_fields, their_attributes = OVERRIDES[name]
    ours = gym.make(f"vqe/{world.GYM_ID}", **ours_fields)
    theirs = gym.make(world.GYM_ID)
    for attribute, value in their_attributes.items():
        assert hasattr(theirs.unwrapped, attribute), attribute
        setattr(theirs.unwrapped, attribute, value)
    for seed in range(3):
        _compare_episodes(name, ours, theirs, seed, episodes=2)
        _compare_episodes(name, ours, theirs, seed, episodes=1, options=OPTIONS[name])
    # and the overrides changed the dynamics: the default world differs on the same actions
    default = gym.make(f"vqe/{world.GYM_ID}")
    ours.reset(seed=1)
    default.reset(seed=1)
    moved = [ours.step(1)[0].tobytes() != default.step(1)[0].tobytes() for _ in range(5)]
    assert any(moved)


@pytest.mark.parametrize(("name", "fields", "message"), [
    ("cartpole", {"masspole": -1.0}, r"^cartpole\.masspole: must be > 0, got -1\.0$"),
    ("cartpole", {"mass_pole": 1.0}, r"^cartpole\.mass_pole: unknown parameter \(known: "),
    ("cartpole", {"semi_implicit": 2}, r"^cartpole\.semi_implicit: must be 0 or 1, got 2$"),
    ("cartpole", {"tau": math.nan}, r"^cartpole\.tau: must be finite, got nan$"),
    ("cartpole", {"init_low": 0.2}, r"^cartpole\.init_low: must be <= init_high$"),
    ("mountaincar", {"force": "0.1"}, r"^mountaincar\.force: must be a number, got '0\.1'$"),
    ("mountaincar", {"min_position": 1.0}, r"^mountaincar\.min_position: must be < max_"),
    ("acrobot", {"nips_dynamics": 0.5}, r"^acrobot\.nips_dynamics: must be an integer, got"),
    ("acrobot", {"dt": 0}, r"^acrobot\.dt: must be > 0, got 0\.0$"),
    ("pendulum", {"g": True}, r"^pendulum\.g: must be a number, got True$"),
])
def test_bad_parameters_are_one_line_errors_naming_the_field(name, fields, message):
    with pytest.raises(ValueError, match=message):
        WORLDS[name].params(**fields)
    with pytest.raises(ValueError, match=message):
        gym.make(f"vqe/{WORLDS[name].GYM_ID}", **fields)


def test_params_take_gymnasium_kinds_and_keep_field_kinds():
    cartpole = WORLDS["cartpole"]
    p = cartpole.params(sutton_barto_reward=True, force_mag=np.float32(5.0), masscart=2)
    assert p.sutton_barto_reward == 1 and type(p.sutton_barto_reward) is int
    assert type(p.force_mag) is float and type(p.masscart) is float and p.masscart == 2.0
    assert cartpole.params() == cartpole.Params()
