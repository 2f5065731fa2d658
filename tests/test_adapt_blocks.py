"""Block counting: hand-computed groups, threshold crossing order, distance rule, N wedges."""

import numpy as np
import pytest

from vqe.adapt.blocks import (
    BlockVotes,
    block_index,
    first_stage,
    min_distance_select,
    min_pairwise_distance,
    stv_points,
)
from vqe.adapt.stv import Stvs

LOW, HIGH = np.array([-100.0, -100.0]), np.array([100.0, 100.0])


def test_block_index_hand_values():
    pts = np.array([[-100, -100], [-93.34, -100], [-93.33, -100], [0, 0], [100, 100],
                    [-100, 99.99], [150, -150]], float)
    # 30 blocks of 200/30 = 6.667 units; flat = bx * 30 + by
    assert block_index(pts, LOW, HIGH, 30).tolist() == [0, 0, 30, 15 * 30 + 15, 899, 29, 870]


def test_stv_points():
    s = Stvs(np.array([[0.0, 0.0]]), np.array([[4.0, 2.0]]), np.array([1]), np.array([0]),
             np.array([-1]), np.array([1]), np.array([0]), np.array([True]))
    assert stv_points(s, "mid").tolist() == [[2.0, 1.0]]
    assert stv_points(s, "start").tolist() == [[0.0, 0.0]]
    assert stv_points(s, "end").tolist() == [[4.0, 2.0]]
    with pytest.raises(ValueError):
        stv_points(s, "middle")


def test_first_stage_centroids_by_hand():
    pts = np.array([[0, 0], [2, 0], [10, 10], [-4, 4], [-6, 6]], float)
    act = np.array([0, 0, 2, 3, 3])
    sites, acts = first_stage(pts, act, 4)
    assert acts.tolist() == [0, 2, 3]  # action 1 had no STV: no VQE
    assert sites.tolist() == [[1, 0], [10, 10], [-5, 5]]


def test_votes_groups_and_crossing_order():
    # stv_batch 10, N = 4 -> threshold 2.5: a group needs 3 votes
    v = BlockVotes(LOW, HIGH, 30, 4, 10 / 4)
    a = [1.0, 1.0]  # block 465
    b = [50.0, 50.0]  # block 22*30+22
    v.add(np.array([b, a, b, a, a]), np.array([1, 0, 1, 0, 2]))  # (a,0):2 (b,1):2 (a,2):1
    assert v.candidates()[1].size == 0
    v.add(np.array([[2.0, 3.0], b, [3.0, 2.0]]), np.array([0, 1, 2]))  # a,0 crosses first
    cent, groups, acts = v.candidates()
    assert acts.tolist() == [0, 1]
    assert groups.tolist() == [465 * 4 + 0, (22 * 30 + 22) * 4 + 1]
    np.testing.assert_allclose(cent, [[4 / 3, 5 / 3], [50, 50]])
    v.clear(groups[:1])
    assert v.candidates()[2].tolist() == [1]
    v.clear()
    assert v.count.sum() == 0 and v.candidates()[1].size == 0


def test_crossing_inside_one_batch_uses_vote_order():
    v = BlockVotes(LOW, HIGH, 30, 2, 2.0)  # needs 3 votes
    p, q = [0.5, 0.5], [-50.0, 20.0]
    v.add(np.array([q, p, q, p, p, q]), np.array([0, 0, 0, 0, 0, 0]))  # p crosses at vote 4
    assert v.candidates()[1].tolist() == [v.group_of(np.array([p, q]), np.array([0, 0]))[0],
                                          v.group_of(np.array([q]), np.array([0]))[0]]


def test_min_distance_rule_by_hand():
    existing = np.array([[0.0, 0.0], [10.0, 0.0]])  # min distance 10; ratio 0.5 -> radius 5
    cands = np.array([[2.0, 0.0], [20.0, 0.0], [22.0, 0.0], [0.0, 8.0], [40.0, 0.0]])
    assert min_pairwise_distance(existing) == 10.0
    assert min_distance_select(cands, existing, 0.5, 10).tolist() == [1, 3, 4]
    assert min_distance_select(cands, existing, 0.5, 2).tolist() == [1, 3]  # limit (target)
    assert min_distance_select(cands, existing, 1.2, 10).tolist() == [2, 4]  # radius 12
    assert min_distance_select(cands, existing[:1], 0.5, 10).tolist() == [0, 1, 2, 3, 4]


def _approach_runs(rng, n_actions, per_action, action_angle=0.0):
    """Final runs of Model II: straight moves of 5 units per turn ending in the disc r=5."""
    start, end, act = [], [], []
    for k in range(n_actions):
        th = np.deg2rad(action_angle + 360.0 * k / n_actions)
        u = np.array([np.cos(th), np.sin(th)])
        r, phi = 5 * np.sqrt(rng.random(per_action)), 2 * np.pi * rng.random(per_action)
        e = np.c_[r * np.cos(phi), r * np.sin(phi)]
        turns = rng.integers(1, 20, per_action)
        s = e - (5.0 * turns)[:, None] * u
        keep = np.all(np.abs(s) <= 100, axis=1)
        start.append(s[keep])
        end.append(e[keep])
        act.append(np.full(keep.sum(), k))
    n = sum(len(a) for a in act)
    z = np.zeros(n, np.int64)
    return Stvs(np.concatenate(start), np.concatenate(end), np.concatenate(act), z, z - 1, z,
                z, np.ones(n, bool))


@pytest.mark.parametrize("n_actions", [3, 4, 6, 7])
def test_first_stage_makes_n_wedges(n_actions):
    rng = np.random.default_rng(n_actions)
    stvs = _approach_runs(rng, n_actions, 1000 // n_actions)
    sites, acts = first_stage(stv_points(stvs, "mid"), stvs.action, n_actions)
    assert acts.tolist() == list(range(n_actions))
    # each VQE lies on the side from which its action leads into the reward area
    ang = np.rad2deg(np.arctan2(sites[:, 1], sites[:, 0]))
    want = 360.0 * np.arange(n_actions) / n_actions + 180.0
    err = (ang - want + 180.0) % 360.0 - 180.0
    assert np.abs(err).max() < 5.0
    # greedy-free geometry: on circles about the reward area each Voronoi cell is one
    # contiguous angular sector of about 360/N degrees
    theta = np.deg2rad(np.arange(0.0, 360.0, 0.25))
    for radius in (20.0, 60.0, 95.0):
        ring = radius * np.c_[np.cos(theta), np.sin(theta)]
        owner = np.argmin(((ring[:, None] - sites[None]) ** 2).sum(-1), axis=1)
        changes = np.count_nonzero(owner != np.roll(owner, 1))
        assert changes == n_actions  # N arcs, one per VQE
        width = np.bincount(owner, minlength=n_actions) * 0.25
        np.testing.assert_allclose(width, 360.0 / n_actions, atol=0.15 * 360.0 / n_actions)
