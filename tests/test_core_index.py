"""The spatial indices equal brute force: random and adversarial inputs, 2 to 40 dimensions."""

import numpy as np
import pytest

from vqe.stores.arrangements import jitter_sites, lattice_sites, rotate_sites
from vqe.stores.index import GridIndex, brute_nearest

LO, HI = np.full(2, -100.0), np.full(2, 100.0)


def check(sites, points, **kw):
    idx = GridIndex(sites, **kw)
    np.testing.assert_array_equal(idx.query(points), brute_nearest(sites, points))


@pytest.mark.parametrize("dim", [2, 3, 4, 8, 16, 40])
def test_random_sites_any_dimension(dim):
    rng = np.random.default_rng(dim)
    sites = rng.random((300, dim))
    points = rng.random((500, dim)) * 1.4 - 0.2  # includes points outside the sites' box
    check(sites, points, lo=np.zeros(dim), hi=np.ones(dim))


def test_ties_go_to_the_lowest_index():
    sites = lattice_sites(10, LO, HI)  # spacing 20; midpoints are equidistant to 2 or 4 sites
    g = np.arange(-100.0, 100.1, 10.0)
    points = np.array([(x, y) for x in g for y in g])
    check(sites, points, lo=LO, hi=HI)
    dup = np.vstack([sites, sites[:5]])  # duplicated sites: the first copy wins
    check(dup, points, lo=LO, hi=HI)


@pytest.mark.parametrize("angle", [0.0, 5.0, 30.0, 45.0, 90.0])
def test_rotated_and_jittered_lattices_with_sites_outside_the_arena(angle):
    rng = np.random.default_rng(int(angle))
    sites = jitter_sites(rotate_sites(lattice_sites(20, LO, HI), angle, np.zeros(2)), 4.0, rng)
    assert np.abs(sites).max() > 100.0 or angle in (0.0, 90.0)  # corners stick out
    points = rng.uniform(-100, 100, (3000, 2))
    check(sites, points, lo=LO, hi=HI)


def test_site_coordinates_follow_the_lattice_cell_order():
    sites = lattice_sites(3, LO, HI)
    assert sites[0] == pytest.approx((-200 / 3, -200 / 3))
    assert sites[1] == pytest.approx((0.0, -200 / 3))  # dimension 0 fastest
    assert sites[3] == pytest.approx((-200 / 3, 0.0))


def test_compiled_candidate_lists_equal_the_k_d_tree_build():
    """Small sets are built by a compiled scan; the arrays are the k-d tree build's exactly,
    ties at bucket centres (asked of the tree) included."""
    from vqe.stores.index import (
        bounding_box,
        candidate_lists,
        candidate_lists_reference,
        grid_spec,
        spacing_cell,
    )

    rng = np.random.default_rng(11)
    cases = [(lattice_sites(n, LO, HI), LO, HI) for n in (1, 2, 3, 10, 13, 14)]
    cases += [(rotate_sites(lattice_sites(12, LO, HI), a, np.zeros(2)), LO, HI)
              for a in (5.0, 30.0, 45.0)]
    cases.append((np.vstack([lattice_sites(10, LO, HI)] * 2), LO, HI))  # duplicates
    for dim in (1, 2, 3, 4):
        lo, hi = np.zeros(dim), np.ones(dim)
        for n in (1, 5, 60, 300):
            cases.append((rng.random((n, dim)), lo, hi))
            cases.append((np.round(rng.random((n, dim)) * 4) / 4, lo, hi))  # ties
    tied = 0
    for sites, lo, hi in cases:
        glo, ghi = bounding_box(sites, lo, hi)
        dim = sites.shape[1]
        g = grid_spec(glo, ghi, spacing_cell(len(sites), glo, ghi) / 4.0 ** (1.0 / dim))
        got, want = candidate_lists(sites, g), candidate_lists_reference(sites, g)
        for a, b in zip(got, want, strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        from vqe.stores.index import _TIE, _scan_nearest

        tied += int(np.sum(_scan_nearest(sites, g.glo, g.gh, g.gdims, g.gstride, _TIE) < 0))
    assert tied > 0  # the tree's tie-breaking was exercised
