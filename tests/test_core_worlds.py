"""World transitions against hand-worked cases (docs/model.md §3)."""

import math

import numpy as np
import pytest

from vqe.config import EnvConfig
from vqe.rng import Xoshiro256
from vqe.worlds.dynamics import EVENT_NONE, EVENT_REWARD, EVENT_WALL, Agent, World
from vqe.worlds.spec import make_world, place_baits


def world(**kw) -> World:
    return World(make_world(EnvConfig(**kw), np.random.default_rng(0)))


def test_model2_wall_cancels_the_move_and_costs_one():
    w = world(name="model2", n_actions=4)
    agent = Agent(x=98.0, y=0.0)
    reward, event = w.move(agent, 0, Xoshiro256.from_seed(1))  # action 0: +x by 5
    assert (reward, event) == (-1.0, EVENT_WALL)
    assert (agent.x, agent.y) == (98.0, 0.0)


def test_model2_actions_point_at_action_angle_plus_360k_over_n():
    w = world(name="model2", n_actions=3, action_angle=30.0)
    for k, (dx, dy) in enumerate(w.geo):
        angle = math.radians(30.0 + 120.0 * k)
        assert (dx, dy) == pytest.approx((math.cos(angle), math.sin(angle)), abs=1e-15)


def test_model2_entry_into_the_reward_disc_and_relocation_outside_it():
    w = world(name="model2", n_actions=4)
    agent = Agent(x=7.0, y=0.0)
    reward, event = w.move(agent, 2, Xoshiro256.from_seed(1))  # action 2: -x by 5 -> (2, 0)
    assert (reward, event) == (1.0, EVENT_REWARD)
    assert (agent.x, agent.y) == pytest.approx((2.0, 0.0))
    rng = Xoshiro256.from_seed(3)
    for _ in range(2000):
        w.relocate(agent, rng)
        assert agent.x**2 + agent.y**2 > 25.0
        assert -100.0 <= agent.x <= 100.0 and -100.0 <= agent.y <= 100.0


def test_model1_turns_wrap_the_heading_and_the_wall_keeps_the_turn():
    w = world(name="model1", n_actions=3)
    agent = Agent(x=0.0, y=99.0, heading=10.0)
    reward, event = w.move(agent, 1, Xoshiro256.from_seed(1))  # right: 10 - 30 -> 340
    assert agent.heading == pytest.approx(340.0)
    assert event == EVENT_NONE and reward == 0.0
    agent = Agent(x=0.0, y=99.0, heading=60.0)
    reward, event = w.move(agent, 2, Xoshiro256.from_seed(1))  # left to 90: wall straight up
    assert (reward, event) == (-1.0, EVENT_WALL)
    assert agent.heading == pytest.approx(90.0) and (agent.x, agent.y) == (0.0, 99.0)


def test_model1_observation_is_normalised_distance_and_relative_angle():
    w = world(name="model1", n_actions=3)
    # at (100, 100) facing the centre (heading 225): distance 100 sqrt 2, angle difference 0
    d, u = w.observe(Agent(x=100.0, y=100.0, heading=225.0))
    assert d == pytest.approx(0.5) and u == pytest.approx(0.5)
    # reward area straight to the left of the heading: +90 degrees -> u = 270 / 360
    d, u = w.observe(Agent(x=0.0, y=-50.0, heading=0.0))
    assert d == pytest.approx(50.0 / (200.0 * math.sqrt(2.0)))
    assert u == pytest.approx(0.75)
    # just behind: theta = -180 (wrapped into [-180, 180)) -> u = 0
    _, u = w.observe(Agent(x=50.0, y=0.0, heading=0.0))
    assert u == pytest.approx(0.0)


def test_model1_square_reward_area_and_moving_centre():
    w = world(name="model1", n_actions=3)
    agent = Agent(x=-9.0, y=4.9, heading=0.0)
    assert w.move(agent, 0, Xoshiro256.from_seed(1)) == (1.0, EVENT_REWARD)  # (-4, 4.9)
    m = world(name="model1", n_actions=3, moving=True)
    assert m.centres(0)[0] == pytest.approx((50.0, 0.0))
    assert m.centres(2500)[0] == pytest.approx((0.0, 50.0), abs=1e-12)
    assert m.centres(10000)[0] == pytest.approx((50.0, 0.0))


def test_random_step_length_stays_in_its_range():
    w = world(name="model1", n_actions=3, random_step=True)
    rng = Xoshiro256.from_seed(5)
    for _ in range(500):
        agent = Agent(x=0.0, y=-60.0, heading=0.0)
        w.move(agent, 0, rng)
        assert 2.0 <= agent.x < 5.0


@pytest.mark.parametrize("k", [1, 2, 5, 20])
def test_bait_world_observations_lie_in_the_unit_box(k):
    w = world(name="baitworld", n_actions=3, n_baits=k)
    assert len(w.geo) == k
    rng = Xoshiro256.from_seed(k)
    agent = Agent()
    for _ in range(300):
        w.relocate(agent, rng)
        obs = np.array(w.observe(agent))
        assert obs.shape == (2 * k,) and np.all(obs >= 0.0) and np.all(obs <= 1.0)


def test_baits_are_inside_the_arena_and_do_not_overlap():
    baits = place_baits(20, 100.0, 5.0, np.random.default_rng(7))
    assert np.all(np.abs(baits) <= 95.0)
    for i in range(20):
        for j in range(i):
            assert np.max(np.abs(baits[i] - baits[j])) > 10.0


def test_the_kernels_heading_wrap_equals_pythons_float_modulo():
    from numba import njit

    from vqe.worlds.baitview import mod360

    wrap = njit(lambda v: mod360(v))
    edges = [0.0, -0.0, 360.0, -360.0, 720.0, -720.0, 359.99999999999994, -1e-300, 1e-300,
             -5e-324, 719.9999999999999, 30.0, -30.0, 390.0, 1e9, -1e9, math.inf, -math.inf]
    rng = np.random.default_rng(7)
    values = edges + list(rng.uniform(-800.0, 800.0, 2000))
    for v in values:
        got, want = wrap(v), v % 360.0
        assert (math.isnan(got) and math.isnan(want)) or (
            got == want and math.copysign(1.0, got) == math.copysign(1.0, want)), v
    assert math.isnan(wrap(math.nan))
