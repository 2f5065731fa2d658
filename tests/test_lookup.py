"""The compiled lookups of the episodic agent (vqe.kernels.lookup) against brute force and the
plain twins (vqe.twin); tile coding's: tests/test_tiles.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vqe.kernels.lookup import lattice_row, qblock_row, radius_row, sites_row
from vqe.rng import Xoshiro256, splitmix64_state
from vqe.stores import qblock_store, radius_store, sites_store
from vqe.stores.arrangements import random_sites
from vqe.twin import TwinSites


def points(k: int, dim: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = rng.random((k, dim))
    pts[:8] = np.round(pts[:8] * 4) / 4  # on cell boundaries and the box's faces
    return pts


@pytest.mark.parametrize("dim", [1, 2, 4])
def test_lattice_and_qblock_rows_are_the_cells(dim):
    n = 5
    lo, inv_w = np.zeros(dim), np.full(dim, float(n))
    st = qblock_store(n, lo, np.ones(dim), 2, 0.01, capacity=1024)
    keys = st.keys.astype(np.int64)
    rng = splitmix64_state(9)
    seen: dict = {}
    for u in points(300, dim):
        cell = [min(max(math.floor(x * n), 0), n - 1) for x in u]
        assert lattice_row(u, lo, inv_w, n) == sum(c * n**d for d, c in enumerate(cell))
        row = qblock_row(u, lo, inv_w, n, keys, st.table, st.count, st.q, st.visits, 0.01,
                         rng, np.zeros(dim, np.int64))
        assert row == seen.setdefault(tuple(cell), len(seen))
    assert int(st.count[0]) == len(seen)


@pytest.mark.parametrize("dim", [2, 3, 6])
def test_sites_row_is_the_nearest_site(dim):
    sites = random_sites(7**2 if dim == 2 else 60, np.zeros(dim), np.ones(dim),
                         np.random.default_rng(dim))
    st = sites_store(sites, 3, np.zeros(dim), np.ones(dim))
    for u in points(400, dim, seed=dim):
        d2 = ((sites - u) ** 2).sum(axis=1)
        row = sites_row(u, st.sites, st.glo, st.ginv, st.gdims, st.gstride, st.cstart, st.cand)
        assert d2[row] == d2.min() and row == int(np.flatnonzero(d2 == d2.min())[0])


@pytest.mark.parametrize("dim", [2, 4])
def test_radius_rows_equal_the_twin(dim):
    r = 0.2
    st = radius_store(r, np.zeros(dim), np.ones(dim), 2, 0.5, capacity=4096)
    twin = TwinSites([], r * r, 2, 0.5, Xoshiro256.from_seed(4))
    rng = splitmix64_state(4)
    for u in points(500, dim, seed=3):
        row = radius_row(u, st.sites, st.origin, st.stage, st.glo, st.gh, st.ginv, st.gdims,
                         st.gstride, st.cstart, st.cand, st.fill, st.count, st.q, st.visits,
                         r * r, 0.5, rng)
        assert row == twin.row(list(u))
    count = int(st.count[0])
    assert 10 < count == len(twin.sites)
    assert np.array_equal(st.sites[:count], np.array(twin.sites))
    assert np.array_equal(st.q[:count], np.array(twin.q))
