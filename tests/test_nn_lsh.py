"""LSH returns true site indices only, is a pure function of its seed, and keeps its recall."""

from __future__ import annotations

import numpy as np
import pytest

from vqe.nn import LSH, BruteForce
from vqe.nn.brute import sqdist_numpy
from vqe.nn.sites import make_queries, make_sites


def _keys_numpy(index: LSH, points: np.ndarray) -> np.ndarray:
    """(L, M) folded bucket keys, computed in numpy with the kernel's summation order."""
    L, K, D = index._proj.shape
    keys = np.zeros((L, len(points)), dtype=np.uint64)
    for l in range(L):
        for k in range(K):
            acc = np.full(len(points), index._offs[l, k])
            for d in range(D):
                acc += index._proj[l, k, d] * points[:, d]
            h = np.floor(acc * (1.0 / index.w)).astype(np.int64).astype(np.uint64)
            keys[l] += h * index._mult[l, k]
    return keys


def _twin(index: LSH, points: np.ndarray) -> np.ndarray:
    """Plain-numpy twin of LSH.query (fallback "none"): hash sites and points into every table,
    pool the sites sharing any of the point's buckets, take the nearest (first on ties)."""
    site_keys = _keys_numpy(index, index.sites)
    stored = index._sorted[np.arange(site_keys.shape[0])[:, None], np.argsort(index._order, 1)]
    assert np.array_equal(site_keys, stored)
    keys = _keys_numpy(index, points)
    out = np.full(len(points), -1, dtype=np.int64)
    d2 = sqdist_numpy(index.sites, points)
    for q in range(len(points)):
        cand = np.flatnonzero((site_keys == keys[:, q:q + 1]).any(axis=0))
        if cand.size:
            out[q] = cand[np.argmin(d2[q, cand])]
    return out


def _case(dims=8, n=2000, m=500, seed=0, kind="uniform"):
    rng = np.random.default_rng(seed)
    sites = make_sites("uniform", n, dims, rng)
    return sites, make_queries(kind, m, sites, rng)


@pytest.mark.parametrize("dims", (2, 8, 40))
def test_returns_true_sites_and_matches_twin(dims):
    sites, points = _case(dims=dims, n=400, m=150, seed=dims)
    index = LSH(tables=6, hashes=4, seed=11, fallback="none").build(sites)
    got = index.query(points)
    assert got.dtype == np.int64 and np.all((got >= -1) & (got < len(sites)))
    assert np.array_equal(got, _twin(index, points))


def test_fallback_brute_is_exact_where_nothing_collides():
    sites, points = _case(dims=4, n=300, m=50)
    far = points + 1e6  # no query shares a bucket with any site
    none = LSH(seed=1, fallback="none").build(sites)
    assert np.all(none.query(far) == -1) and none.last_stats["fallback_frac"] == 1.0
    brute = LSH(seed=1, fallback="brute").build(sites)
    assert np.array_equal(brute.query(far), BruteForce().build(sites).query(far))
    assert np.all(brute.query(points) >= 0)


def test_ties_and_duplicates_go_to_lowest_index():
    base = np.random.default_rng(2).random((40, 3))
    sites = np.concatenate([base, base])
    got = LSH(seed=3).build(sites).query(base)
    assert np.array_equal(got, np.arange(40))  # a query at a site finds itself, first copy


def test_deterministic_from_seed():
    sites, points = _case(n=500, m=200)
    a = LSH(seed=5).build(sites).query(points)
    b = LSH(seed=5).build(sites.copy()).query(points.copy())
    assert np.array_equal(a, b)
    c, d = LSH(seed=5).build(sites), LSH(seed=6).build(sites)
    assert not np.array_equal(c._proj, d._proj)


def test_recall_floor_on_fixed_case():
    """Hashing alone (no fallback), 2000 uniform sites in 8-D, 500 uniform queries, default
    L = 16, K = 8, w = 4 r_nn. The case is seeded, so the number is fixed (0.936 when written);
    the floor 0.85 is also safe if a seed changes: over 30 LSH seeds and 30 site seeds the
    recall had mean 0.93, sd 0.017, minimum 0.894, so 0.85 is ~4.7 sd below the mean."""
    sites, points = _case()
    index = LSH(seed=0, fallback="none").build(sites)
    got = index.query(points)
    exact = sqdist_numpy(sites, points).min(axis=1)
    hit = np.zeros(len(points), dtype=bool)
    ok = got >= 0
    hit[ok] = sqdist_numpy(sites, points)[np.flatnonzero(ok), got[ok]] == exact[ok]
    recall = hit.mean()
    assert recall >= 0.85, f"LSH recall {recall:.3f} fell below the floor 0.85"
    assert index.last_stats["candidates"] < 0.25 * len(sites)  # and it is not a disguised scan


def test_parameter_checks():
    with pytest.raises(ValueError, match="fallback"):
        LSH(fallback="nearest")
    with pytest.raises(ValueError, match="width"):
        LSH(width=0.0)
    with pytest.raises(ValueError, match="tables"):
        LSH(tables=0)
