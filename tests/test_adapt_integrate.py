"""Integration: Delaunay adjacency against scipy and brute force; each condition blocks alone."""

import itertools

import numpy as np
import pytest
from scipy.spatial import Delaunay

from vqe.adapt.integrate import (
    GreedyTracker,
    apply_merges,
    delaunay_edges,
    greedy_at,
    merge_pairs,
    over_integration,
    probe_points,
)
from vqe.adapt.siteset import SiteSet
from vqe.result import ORIGIN_ADDED, ORIGIN_ARRANGED, ORIGIN_MERGED, ORIGIN_TEMPORARY


def _brute_delaunay_edges(p):
    """Edges of triangles whose circumcircle holds no other point (general position)."""
    edges = set()
    for i, j, k in itertools.combinations(range(len(p)), 3):
        a, b, c = p[i], p[j], p[k]
        d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        if abs(d) < 1e-12:
            continue
        ux = ((a @ a) * (b[1] - c[1]) + (b @ b) * (c[1] - a[1]) + (c @ c) * (a[1] - b[1])) / d
        uy = ((a @ a) * (c[0] - b[0]) + (b @ b) * (a[0] - c[0]) + (c @ c) * (b[0] - a[0])) / d
        centre = np.array([ux, uy])
        r2 = ((a - centre) ** 2).sum()
        others = np.delete(p, [i, j, k], axis=0)
        if np.all(((others - centre) ** 2).sum(1) > r2 * (1 + 1e-9)):
            edges |= {(i, j), (i, k), (j, k)}
    return np.array(sorted(edges))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_delaunay_edges_equal_scipy_and_brute_force(seed):
    p = np.random.default_rng(seed).random((14, 2))
    e = delaunay_edges(p)
    tri = Delaunay(p)
    scipy_edges = set()
    for simplex in tri.simplices:
        for a, b in itertools.combinations(sorted(simplex.tolist()), 2):
            scipy_edges.add((a, b))
    assert [tuple(x) for x in e.tolist()] == sorted(scipy_edges)
    np.testing.assert_array_equal(e, _brute_delaunay_edges(p))


def test_delaunay_degenerate_sets():
    assert delaunay_edges(np.zeros((1, 2))).shape == (0, 2)
    assert delaunay_edges(np.array([[0.0, 0.0], [1.0, 1.0]])).tolist() == [[0, 1]]
    line = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [3.0, 0.0]])
    assert delaunay_edges(line).tolist() == [[0, 2], [1, 2], [1, 3]]


# A, B share greedy action 0 and are Delaunay neighbours; C (1) and D (2) far above/below.
SITES = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 3.0], [1.0, -3.0]])
Q = np.eye(4)[[0, 0, 1, 2]] + 0.01


def _pairs(sites=SITES, q=Q, origin=None, stable=None, n_added=300, target=3, used=None):
    origin = np.full(4, ORIGIN_ADDED, np.int8) if origin is None else origin
    stable = np.ones(4, bool) if stable is None else stable
    return merge_pairs(sites, q, origin, stable, n_added, 300, target, used).tolist()


def test_all_conditions_hold_merges_a_and_b():
    assert _pairs() == [[0, 1]]


@pytest.mark.parametrize("other", [ORIGIN_TEMPORARY, ORIGIN_ARRANGED, ORIGIN_MERGED])
def test_condition_1_both_added(other):
    origin = np.full(4, ORIGIN_ADDED, np.int8)
    origin[1] = other
    assert _pairs(origin=origin) == []


def test_condition_2_delaunay_neighbours():
    close = SITES.copy()
    close[2:, 1] = [0.5, -0.5]  # C, D between A and B: the Delaunay edge is now C-D
    assert [0, 1] not in delaunay_edges(close).tolist()
    assert _pairs(sites=close) == []


def test_condition_3_same_greedy_action():
    q = Q.copy()
    q[1] = np.eye(4)[3] + 0.01
    assert _pairs(q=q) == []


def test_condition_4_greedy_stable():
    stable = np.ones(4, bool)
    stable[0] = False
    assert _pairs(stable=stable) == []


def test_condition_5_not_merged_this_round():
    used = np.zeros(4, bool)
    used[1] = True
    assert _pairs(used=used) == []


def test_condition_6_enough_added():
    assert _pairs(n_added=299) == []


def test_target_is_a_floor():
    assert _pairs(target=4) == []
    rng = np.random.default_rng(5)
    sites = rng.random((60, 2))
    q = np.zeros((60, 3))
    q[:, 1] = 1.0  # everyone agrees: only the target and the matching limit merges
    cur = SiteSet(sites, q, np.full(60, ORIGIN_ADDED), np.ones(60), np.arange(60))
    for target in (1, 30, 45, 59, 60, 80):
        pairs = merge_pairs(sites, q, cur.origin, np.ones(60, bool), 300, 300, target)
        assert len(np.unique(pairs)) == pairs.size  # one merge per VQE per round
        assert len(apply_merges(cur, pairs, 2)) >= min(target, 60)
    # repeated rounds reach the target exactly and stop there
    n_added = 300
    while True:
        pairs = merge_pairs(cur.sites, cur.q, np.full(len(cur), ORIGIN_ADDED),
                            np.ones(len(cur), bool), n_added, 300, 25)
        if not len(pairs):
            break
        cur = apply_merges(cur, pairs, 3)
    assert len(cur) == 25


def test_apply_merges_midpoint_and_mean_row():
    cur = SiteSet(SITES, Q, np.full(4, ORIGIN_ADDED), np.array([1, 1, 2, 2]), np.arange(4))
    new = apply_merges(cur, np.array([[0, 1]]), 5)
    np.testing.assert_array_equal(new.sites, [[1, 3], [1, -3], [1, 0]])
    np.testing.assert_array_equal(new.q[2], (Q[0] + Q[1]) / 2)
    assert new.origin.tolist() == [ORIGIN_ADDED, ORIGIN_ADDED, ORIGIN_MERGED]
    assert new.stage.tolist() == [2, 2, 5]
    assert new.keep.tolist() == [2, 3, -1]
    assert new.old_to_new(4).tolist() == [-1, -1, 0, 1]


def test_greedy_tracker():
    q = np.array([[1.0, 0.0], [0.0, 1.0]])
    t = GreedyTracker(q, turn=0)
    assert t.stable(9999, 10000).tolist() == [False, False]
    assert t.stable(10000, 10000).tolist() == [True, True]
    q2 = q.copy()
    q2[0] = [0.0, 2.0]
    t.update(q2, turn=5000)
    assert t.stable(14999, 10000).tolist() == [False, True]
    assert t.stable(15000, 10000).tolist() == [True, True]
    new = SiteSet(np.zeros((3, 2)), np.array([[0, 1], [1, 0], [1, 0]], float),
                  np.zeros(3), np.zeros(3), np.array([1, 0, -1]))
    t.rebuild(new, turn=20000)  # row 0 <- old 1 (same greedy), row 1 <- old 0 (changed)
    assert t.since.tolist() == [0, 20000, 20000]


def test_over_integration_by_hand():
    probe = probe_points([0, 0], [1, 1], 2000, seed=3)
    before = SiteSet([[0.25, 0.5], [0.75, 0.5]], [[1, 0], [0, 1]], [4, 4], [1, 1], [0, 1])
    after = SiteSet([[0.5, 0.5]], [[0.5, 0.5]], [5], [2], [-1])  # tie -> action 0 everywhere
    assert over_integration(before, after, probe) == np.mean(probe[:, 0] > 0.5)
    assert over_integration(before, before, probe) == 0.0
    assert greedy_at(np.array([[0.5, 0.1]]), before.sites, before.q).tolist() == [0]  # tie
