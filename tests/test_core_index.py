"""The spatial indices equal brute force: random and adversarial inputs, 2 to 40 dimensions."""

import numpy as np
import pytest

from vqe.nn.grid import GridIndex
from vqe.stores.arrangements import jitter_sites, lattice_sites, rotate_sites
from vqe.stores.index import brute_nearest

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



def test_large_sets_bucket_build_equals_the_k_d_tree_build(monkeypatch):
    """Sets above SCAN_MAX_PAIRS (a 10^5-site set in 4-D) are built by binning the sites into
    the grid's buckets (vqe.stores.index._lists_by_buckets); the arrays are the k-d tree
    build's exactly: uniform, rounded (ties), duplicated, lattice and turned sets in 1-4 D, at
    three bucket widths, and through candidate_lists once the scan's limit is lowered."""
    from vqe.nn.sites import make_sites
    from vqe.stores import index
    from vqe.stores.index import (
        _lists_by_buckets,
        bounding_box,
        candidate_lists,
        candidate_lists_reference,
        grid_spec,
        spacing_cell,
    )

    rng = np.random.default_rng(5)
    cases = [lattice_sites(13, LO, HI), rotate_sites(lattice_sites(12, LO, HI), 30.0,
                                                     np.zeros(2))]
    for dim in (1, 2, 3, 4):
        for n in (1, 2, 9, 200):
            cases.append(rng.random((n, dim)))
            cases.append(np.round(rng.random((n, dim)) * 4) / 4)  # ties
            cases.append(np.vstack([rng.random((n // 2 + 1, dim))] * 2))  # duplicates
        for arr in ("lattice", "rotated", "jittered"):
            cases.append(make_sites(arr, 300, dim, rng))
    for sites in cases:
        dim = sites.shape[1]
        glo, ghi = bounding_box(sites, -np.ones(dim) if sites.min() < 0 else np.zeros(dim),
                                np.ones(dim))
        for scale in (0.5, 1.0, 3.0):
            g = grid_spec(glo, ghi, scale * spacing_cell(len(sites), glo, ghi) / 4.0 ** (1 / dim))
            want = candidate_lists_reference(sites, g)
            for a, b in zip(_lists_by_buckets(sites, g), want, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a, b)
    monkeypatch.setattr(index, "SCAN_MAX_PAIRS", 0)
    sites = rng.random((300, 3))
    g = grid_spec(np.zeros(3), np.ones(3), 0.1)
    for a, b in zip(candidate_lists(sites, g), candidate_lists_reference(sites, g), strict=True):
        assert np.array_equal(a, b)
    # and the grid built this way answers as brute force does, ties on a lattice included
    from vqe.nn.grid import GridIndex
    from vqe.stores.index import brute_nearest

    for sites in (rng.random((400, 4)), np.round(rng.random((300, 3)) * 4) / 4):
        dim = sites.shape[1]
        points = np.vstack([rng.random((500, dim)), np.round(rng.random((200, dim)) * 8) / 8])
        got = GridIndex(sites, np.zeros(dim), np.ones(dim)).query(points)
        assert np.array_equal(got, brute_nearest(sites, points))


def test_candidate_lists_drop_sites_the_centre_site_dominates():
    """A hand-worked 1-D grid of four buckets on [0, 1]: a site within the distance bound is
    dropped when the site nearest the bucket's centre is nearer on the whole bucket, kept when
    the two tie anywhere in it (a lattice's buckets end on its cells' edges)."""
    from vqe.stores.index import candidate_lists, candidate_lists_reference, grid_spec

    g = grid_spec(np.zeros(1), np.ones(1), 0.25)
    assert list(g.gdims) == [4]
    # bucket 1, [0.25, 0.5]: site 0 (0.05) is within the bound (mindist 0.2 = maxdist of site
    # 1 at 0.3) but site 1 is nearer on all of it (their midpoint is 0.175): only [1] is kept
    sites = np.array([[0.05], [0.3], [0.9]])
    for build in (candidate_lists, candidate_lists_reference):
        cstart, cand = build(sites, g)
        assert cstart.tolist() == [0, 2, 3, 5, 6]
        assert cand.tolist() == [0, 1, 1, 1, 2, 2]
    # midpoint 0.25 on the edge of buckets 0 and 1: the sites tie there, both stay in both
    tie = np.array([[0.125], [0.375]])
    for build in (candidate_lists, candidate_lists_reference):
        cstart, cand = build(tie, g)
        assert cstart.tolist() == [0, 2, 4, 5, 6]
        assert cand.tolist() == [0, 1, 0, 1, 1, 1]


def radius_lists_reference(sites, st, r_list):
    """Each bucket's list by definition: the sites whose distance to the bucket's box (edge
    buckets open outward) is at most r_list, in increasing index order."""
    lists = {}
    for cell_coord in np.ndindex(*st.gdims):
        c = np.array(cell_coord)
        low = np.where(c > 0, st.glo + c * st.gh, -np.inf)
        high = np.where(c < st.gdims - 1, st.glo + (c + 1) * st.gh, np.inf)
        gap = np.maximum(0.0, np.maximum(low - sites, sites - high))
        lists[int(c @ st.gstride)] = np.flatnonzero((gap**2).sum(axis=1) <= r_list**2)
    return lists


@pytest.mark.parametrize("dim, radius", [(2, 0.02), (4, 0.12)])
def test_radius_lists_hold_the_sites_within_the_radius_of_each_bucket(dim, radius):
    """The radius store's lists, grown from a store of capacity 4 (so they move, and the
    store grows and compacts them, many times), equal their definition; a query of the
    compiled loop equals brute force over the sites (tested in test_core_trial)."""
    from vqe.kernels.index import LIST_SLACK, radius_insert, segment_slots
    from vqe.stores import grow, radius_store

    st = radius_store(radius, np.zeros(dim), np.ones(dim), 3, 1.0, capacity=4)
    rng = np.random.default_rng(dim)
    r_list = radius * LIST_SLACK
    points = rng.random((600, dim)) * 1.2 - 0.1  # some beyond the grid's box
    for row, x in enumerate(points):
        if row + 2 > st.q.shape[0]:
            st = grow(st)
        radius_insert(x, row, r_list, st.glo, st.gh, st.ginv, st.gdims, st.gstride, st.fill,
                      st.cstart, st.cand)
        st.count[0] = row + 1
    n_buckets = st.fill.shape[0] - 1
    assert st.fill[n_buckets] == st.fill[:n_buckets].max()
    for cell, expected in radius_lists_reference(points, st, r_list).items():
        got = st.cand[st.cstart[cell]: st.cstart[cell] + st.fill[cell]]
        np.testing.assert_array_equal(got, expected)
        assert st.cstart[cell] + segment_slots(st.fill[cell]) <= st.cstart[n_buckets]
    # segments do not overlap
    used = [(st.cstart[b], st.cstart[b] + segment_slots(st.fill[b]))
            for b in range(n_buckets) if st.fill[b]]
    used.sort()
    assert all(a[1] <= b[0] for a, b in zip(used, used[1:], strict=False))


def test_default_grid_of_a_fixed_set_equals_the_step_by_step_build():
    """sites_store's default grid (vqe.stores.index.spaced_grid: two compiled calls, ties asked
    of the k-d tree) is the step-by-step build's (bounding_box, spacing_cell, grid_spec,
    candidate_lists), array for array; a grid that must be widened takes the general path."""
    from vqe.stores.build import sites_store
    from vqe.stores.index import (
        MAX_BUCKETS,
        bounding_box,
        candidate_lists,
        grid_spec,
        spaced_grid,
        spacing_cell,
    )

    rng = np.random.default_rng(21)
    cases = [(lattice_sites(n, LO, HI), LO, HI, MAX_BUCKETS) for n in (1, 3, 10, 14)]
    cases.append((rotate_sites(lattice_sites(12, LO, HI), 30.0, np.zeros(2)), LO, HI,
                  MAX_BUCKETS))
    for dim in (1, 2, 3, 4):
        lo, hi = -np.ones(dim), np.ones(dim)
        for n in (1, 7, 46, 200):
            cases.append((rng.uniform(-1.2, 1.1, (n, dim)), lo, hi, MAX_BUCKETS))
            cases.append((np.round(rng.uniform(-1, 1, (n, dim)) * 4) / 4, lo, hi, MAX_BUCKETS))
    cases.append((rng.uniform(-1, 1, (50, 2)), -np.ones(2), np.ones(2), 16))  # widened
    fast_built = 0
    for sites, lo, hi, cap in cases:
        dim = sites.shape[1]
        glo, ghi = bounding_box(sites, lo, hi)
        cell = spacing_cell(len(sites), glo, ghi) / 4.0 ** (1.0 / dim)
        g = grid_spec(glo, ghi, cell, cap)
        want_lists = candidate_lists(sites, g)
        got = spaced_grid(sites, lo, hi, cap)
        if got is not None:
            fast_built += 1
            for f in ("glo", "gh", "ginv", "gdims", "gstride"):
                a, b = getattr(got[0], f), getattr(g, f)
                assert a.dtype == b.dtype and np.array_equal(a, b), f
            for a, b in zip(got[1:], want_lists, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a, b)
        origin = rng.integers(0, 3, len(sites)).astype(np.int8)
        fast = sites_store(sites, 4, lo, hi, 0.5, max_buckets=cap, origin=origin)
        slow = sites_store(sites, 4, lo, hi, 0.5, cell=cell, max_buckets=cap, origin=origin)
        assert fast.params == slow.params
        for f in fast._fields[1:-1]:  # the arrays (then params, a record)
            a, b = getattr(fast, f), getattr(slow, f)
            assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), f
    assert spaced_grid(cases[-1][0], -np.ones(2), np.ones(2), 16) is None
    assert fast_built >= len(cases) - 1
