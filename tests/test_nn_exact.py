"""Every exact nearest-site method returns what brute force returns, ties -> lowest index."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vqe.nn import METHODS, make_method
from vqe.nn.brute import BruteForce, nearest_numpy, sqdist_numpy

DIMS = (2, 3, 4, 8, 16, 24, 40)


EXACT = tuple(name for name, cls in METHODS.items() if cls.exact)


def _methods():
    return [pytest.param(name, id=name) for name in EXACT]


def _assert_same(name, sites, points):
    expected = nearest_numpy(sites, points)
    got = make_method(name).build(sites).query(points)
    assert got.dtype == np.int64 and got.shape == (len(points),)
    bad = np.flatnonzero(got != expected)
    assert bad.size == 0, (
        f"{name}: {bad.size} of {len(points)} differ, first at {bad[0]}: "
        f"got {got[bad[0]]}, brute {expected[bad[0]]}")


def test_kernel_matches_numpy_twin_bit_for_bit():
    rng = np.random.default_rng(1)
    for d in DIMS:
        sites, points = rng.random((300, d)), rng.random((200, d))
        idx, dist = BruteForce().build(sites).query_with_distance(points)
        ref = sqdist_numpy(sites, points)
        assert np.array_equal(idx, nearest_numpy(sites, points))
        assert np.array_equal(dist, ref[np.arange(len(points)), idx])  # same bits, same order


@pytest.mark.parametrize("name", _methods())
@pytest.mark.parametrize("dims", DIMS)
def test_random_inputs(name, dims):
    rng = np.random.default_rng(100 + dims)
    sites = rng.random((500, dims))
    points = np.concatenate([rng.random((300, dims)), rng.uniform(-0.5, 1.5, (100, dims))])
    _assert_same(name, sites, points)


def _lattice(g, dims):
    """Cell centres (i + 0.5) / g of a g^dims lattice, dimension 0 fastest (exact dyadics for
    g a power of two)."""
    axes = [np.arange(g)] * dims
    idx = np.array(list(itertools.product(*axes)))[:, ::-1]
    return (idx + 0.5) / g


@pytest.mark.parametrize("name", _methods())
@pytest.mark.parametrize("dims", (2, 3, 4, 6))
def test_lattice_queries_on_cell_boundaries(name, dims):
    """Queries on cell faces, edges and corners: 2..2^D sites are exactly equidistant
    (coordinates are dyadic, so the distances are exact and the tie is real)."""
    g = 4 if dims <= 4 else 2
    sites = _lattice(g, dims)
    bounds = np.arange(g + 1) / g  # cell boundaries, including the cube's faces
    mids = (np.arange(g) + 0.5) / g
    vals = np.concatenate([bounds, mids])
    rng = np.random.default_rng(dims)
    points = vals[rng.integers(0, len(vals), size=(400, dims))]
    points[0] = 0.5  # the cube's centre: for g = 2 every site is equidistant
    _assert_same(name, sites, points)
    # the answer is the lowest index among the equidistant sites
    d2 = sqdist_numpy(sites, points)
    got = make_method(name).build(sites).query(points)
    first_min = np.array([np.flatnonzero(row == row.min())[0] for row in d2])
    assert np.array_equal(got, first_min)


@pytest.mark.parametrize("name", _methods())
@pytest.mark.parametrize("dims", (2, 8, 40))
def test_duplicate_sites_and_queries_at_sites(name, dims):
    rng = np.random.default_rng(7)
    base = rng.random((60, dims))
    sites = np.concatenate([base, base[::-1], base[:5]])  # every site at least twice
    points = np.concatenate([sites, rng.random((100, dims))])
    _assert_same(name, sites, points)
    got = make_method(name).build(sites).query(base)
    assert np.array_equal(got, np.arange(60))  # a query at a duplicated site -> first copy


@pytest.mark.parametrize("name", _methods())
def test_degenerate_sets(name):
    one = np.array([[0.3, 0.7]])
    assert np.array_equal(make_method(name).build(one).query(np.random.default_rng(0)
                                                             .random((5, 2))), np.zeros(5))
    same = np.full((9, 3), 0.25)
    pts = np.random.default_rng(1).random((20, 3))
    assert np.array_equal(make_method(name).build(same).query(pts), np.zeros(20))
    _assert_same(name, np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.5, 0.3], [0.5, -9.0]]))


@pytest.mark.parametrize("name", _methods())
def test_near_ties_from_rounding(name):
    """Sites a few ulps apart: the canonical sum order decides, as in brute force."""
    rng = np.random.default_rng(3)
    base = rng.random((50, 5))
    sites = np.concatenate([base, np.nextafter(base, 2.0), np.nextafter(base, -1.0)])
    points = base + rng.normal(0, 1e-3, base.shape)
    _assert_same(name, sites, points)


def test_input_checks():
    with pytest.raises(ValueError, match="sites must be"):
        BruteForce().build(np.zeros((0, 2)))
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="finite"):
            BruteForce().build(np.array([[0.0, 1.0], [bad, 0.0]]))
    with pytest.raises(ValueError, match="points must be"):
        BruteForce().build(np.zeros((3, 2))).query(np.zeros((4, 3)))
    with pytest.raises(RuntimeError, match="before build"):
        BruteForce().query(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="nn.method"):
        make_method("mdtree")


def test_build_copies_sites():
    sites = np.random.default_rng(0).random((10, 2))
    idx = BruteForce().build(sites)
    sites[:] = 99.0
    assert idx.query(np.array([[0.0, 0.0]]))[0] >= 0 and idx.sites.max() < 1.0
