"""Q updates on tiny hand-made problems, and the action-selection distributions (thesis 2.4-2.5)."""

import math

import numpy as np
import pytest

from vqe.config import BudgetConfig, EnvConfig, LearnerConfig, RunConfig, StoreConfig
from vqe.rng import Xoshiro256
from vqe.trial import TrialRunner
from vqe.twin import select_action


def runner(terminal=False) -> TrialRunner:
    """Model II on a 2 x 2 Q-Table (quadrants; row = cx + 2 cy), greedy."""
    cfg = RunConfig(env=EnvConfig(name="model2", n_actions=4, terminal=terminal),
                    store=StoreConfig(name="lattice", n=2), learner=LearnerConfig(epsilon=0.0),
                    budget=BudgetConfig(episodes=1, turns=1))
    r = TrialRunner(cfg, 0)
    r.store.q[:] = 0.0
    return r


def place(r: TrialRunner, x: float, y: float, row: int) -> None:
    r.pos[:] = (x, y, 0.0)
    r.clock[1] = row


def test_update_without_reward():
    r = runner()
    r.store.q[3] = [0.1, 0.5, 0.2, 0.3]  # greedy: action 1, +y
    place(r, 50.0, 50.0, 3)
    assert r.run(1) == (0, 0)
    # 0.5 + 0.1 * (0 + 0.9 * max(0.1, 0.5, 0.2, 0.3) - 0.5)
    assert r.store.q[3, 1] == pytest.approx(0.495, abs=1e-15)
    assert tuple(r.pos[:2]) == pytest.approx((50.0, 55.0))


def test_update_on_the_wall():
    r = runner()
    r.store.q[3] = [0.1, 0.5, 0.2, 0.3]
    place(r, 50.0, 98.0, 3)
    assert r.run(1) == (0, 1)
    assert r.store.q[3, 1] == pytest.approx(0.5 + 0.1 * (-1.0 + 0.45 - 0.5), abs=1e-15)


@pytest.mark.parametrize("terminal, expected", [(False, 1.0 + 0.1 * (1.0 + 0.9 - 1.0)),
                                                (True, 1.0)])
def test_update_on_entering_the_reward_area(terminal, expected):
    r = runner(terminal)
    r.store.q[1] = [0.0, 1.0, 0.0, 0.0]  # at (0, -7): cell (1, 0), greedy +y -> (0, -2)
    place(r, 0.0, -7.0, 1)
    assert r.run(1) == (1, 0)
    assert r.store.q[1, 1] == pytest.approx(expected, abs=1e-15)
    assert r.pos[0] ** 2 + r.pos[1] ** 2 > 25.0  # relocated outside the disc


def frequencies(q_row, policy, n=40_000, **kw):
    rng = Xoshiro256.from_seed(11)
    counts = np.zeros(len(q_row))
    for _ in range(n):
        counts[select_action(list(q_row), policy, kw.get("epsilon", 0.3),
                             kw.get("temperature", 0.1), rng)] += 1
    return counts / n


def assert_close(freq, p, n=40_000):
    # 5 standard errors of a binomial proportion: a false alarm about once in 3 million
    tol = 5 * np.sqrt(np.asarray(p) * (1 - np.asarray(p)) / n) + 1e-12
    assert np.all(np.abs(freq - p) <= tol), (freq, p)


def test_epsilon_greedy_distribution_and_tie_break():
    assert_close(frequencies([0.0, 0.2, 0.2, 0.1], "egreedy"), [0.075, 0.775, 0.075, 0.075])


def test_softmax_distribution():
    q = [0.0, 0.1, 0.3]
    w = np.exp(np.array(q) / 0.1)
    assert_close(frequencies(q, "softmax"), w / w.sum())


def test_roulette_distribution_shifts_by_the_row_minimum():
    q = [-0.2, 0.0, 0.2]  # weights 0, 0.2, 0.4
    assert_close(frequencies(q, "roulette"), [0.0, 1 / 3, 2 / 3])
    assert_close(frequencies([0.5, 0.5], "roulette"), [0.5, 0.5])  # all equal: uniform


def test_q_values_start_uniform_in_the_configured_range():
    cfg = RunConfig(env=EnvConfig(name="model2"), store=StoreConfig(name="lattice", n=100))
    q = TrialRunner(cfg, 0).store.q
    assert q.min() >= 0.0 and q.max() < 0.01 and math.isclose(q.mean(), 0.005, rel_tol=0.02)
