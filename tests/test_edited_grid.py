"""vqe.stores.edited_grid: one candidate grid for an adaptive trial's site sets, each set's
lists made from the last one's, equal to candidate_lists on that grid; and the trials it
serves learn exactly what they learnt on each set's own grid."""

from __future__ import annotations

import numpy as np
import pytest

from vqe.stores.edited_grid import EditedGrid
from vqe.stores.index import candidate_lists


def _merged(sites, rng, k):
    """A merge round's set: k disjoint random pairs gone, their midpoints appended, the rest
    in order (as vqe.adapt.integrate.apply_merges); returns (sites, keep)."""
    pairs = rng.permutation(len(sites))[: 2 * k].reshape(k, 2)
    gone = np.zeros(len(sites), bool)
    gone[pairs.ravel()] = True
    rest = np.flatnonzero(~gone)
    mid = 0.5 * (sites[pairs[:, 0]] + sites[pairs[:, 1]])
    return np.vstack([sites[rest], mid]), np.r_[rest, np.full(k, -1)]


def _appended(sites, new):
    return np.vstack([sites, new]), np.r_[np.arange(len(sites)), np.full(len(new), -1)]


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("rounded", [False, True])
def test_edited_lists_equal_candidate_lists_on_the_grid(dim, rounded):
    """Stages that append (the addition), rounds that merge (the integration), a reordered
    set and a first set: each set's arrays are candidate_lists' on the grid; rounded
    coordinates make tied bucket centres (the k-d tree's answers) and duplicate sites."""
    rng = np.random.default_rng(dim + 10 * rounded)
    lo, hi = np.zeros(dim), np.ones(dim)

    def draw(k):
        x = rng.random((k, dim))
        return np.round(x * 8) / 8 if rounded else x

    eg = EditedGrid(lo, hi, 120)
    sites, keep = draw(3), np.full(3, -1)
    steps = []
    for k in (1, 9, 20, 2, 40, 30):  # addition stages
        steps.append((sites, keep))
        sites, keep = _appended(sites, draw(k))
    steps.append((sites, keep))
    for k in (30, 1, 4, 0, 2):  # merge rounds
        sites, keep = _merged(sites, rng, k)
        steps.append((sites, keep))
    perm = rng.permutation(len(sites))  # kept rows out of order: listed afresh
    steps.append((sites[perm], perm))
    steps.append(_appended(sites[perm], draw(5)))
    tied = 0
    for sites, keep in steps:
        g, cstart, cand = eg.lists(sites, keep)
        want = candidate_lists(sites, g)
        assert np.array_equal(cstart, want[0]) and np.array_equal(cand, want[1])
        assert g.n_buckets == eg.grid.n_buckets
        from vqe.stores.index import _TIE, _scan_nearest

        tied += int(np.sum(_scan_nearest(sites, g.glo, g.gh, g.gdims, g.gstride, _TIE) < 0))
    assert (tied > 0) == rounded


def test_sets_the_grid_cannot_serve():
    """A site outside the box, or NaN, is not served (the store builds its own grid); the next
    set is then listed afresh, and right."""
    rng = np.random.default_rng(3)
    eg = EditedGrid(np.zeros(2), np.ones(2), 50)
    sites = rng.random((20, 2))
    assert eg.lists(sites, np.full(20, -1)) is not None
    out = np.vstack([sites, [[1.5, 0.5]]])
    assert eg.lists(out, np.r_[np.arange(20), -1]) is None
    nan = np.vstack([sites, [[np.nan, 0.5]]])
    assert eg.lists(nan, np.r_[np.arange(20), -1]) is None
    more, keep = _appended(sites, rng.random((4, 2)))
    g, cstart, cand = eg.lists(more, keep)
    want = candidate_lists(more, g)
    assert np.array_equal(cstart, want[0]) and np.array_equal(cand, want[1])
    assert EditedGrid(np.zeros(5), np.ones(5), 50).lists(rng.random((4, 5)), np.full(4, -1)) \
        is None  # above GRID_MAX_DIM: the store's own single bucket


@pytest.mark.parametrize("world,store", [("model1", "integration"), ("model2", "addition")])
def test_trials_learn_the_same_on_the_edited_grid(monkeypatch, world, store):
    """The grid changes where the nearest site is looked up, not which it is: a trial's
    rewards, states, extras and snapshot are those of the same trial on each set's own grid
    (its store_bytes count the other grid)."""
    from trial_hashes import tiny

    import vqe.stores.edited_grid as edited
    from vqe.trial import run_trial

    cfg = tiny(world, store, "egreedy")
    a = run_trial(cfg, 0)
    monkeypatch.setattr(edited.EditedGrid, "lists", lambda self, sites, keep: None)
    b = run_trial(cfg, 0)
    for col in ("rewards", "wall_hits", "n_states"):
        assert np.array_equal(a.episodes[col], b.episodes[col])
    for key in a.extra:
        assert np.array_equal(a.extra[key], b.extra[key], equal_nan=True)
    for f in ("sites", "q", "visits", "origin", "stage"):
        assert np.array_equal(getattr(a.snapshot, f), getattr(b.snapshot, f))
