"""The compiled lookups of the episodic agent (vqe.kernels.lookup) against brute force, the
plain twins (vqe.twin) and Sutton's tiles3 (tile coding, vqe.stores.tiles)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vqe.kernels.lookup import lattice_row, qblock_row, radius_row, sites_row, tiles_rows
from vqe.rng import Xoshiro256, splitmix64_state
from vqe.stores import qblock_store, radius_store, sites_store
from vqe.stores.arrangements import random_sites
from vqe.stores.tiles import TilesTwin, key_hash, tile_keys, tiles_store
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


def tiles3_coords(floats, numtilings):
    """Sutton's tiles3 ``tiles`` (http://incompleteideas.net/tiles/tiles3.py), the coordinates
    before its index hash table: one list [tiling, c_0, ...] per tiling."""
    qfloats = [math.floor(f * numtilings) for f in floats]
    out = []
    for tiling in range(numtilings):
        tiling_x2 = tiling * 2
        coords = [tiling]
        b = tiling
        for q in qfloats:
            coords.append((q + b) // numtilings)
            b += tiling_x2
        out.append(coords)
    return out


@pytest.mark.parametrize(("dim", "n", "tilings"), [(1, 4, 3), (2, 8, 8), (4, 3, 5)])
def test_tile_keys_are_tiles3s(dim, n, tilings):
    for u in points(300, dim):
        want = tiles3_coords([x * n for x in u], tilings)
        assert [list(k) for k in tile_keys(u, n, tilings)] == want


@pytest.mark.parametrize(("dim", "size"), [(2, 4096), (2, 40), (3, 25)])
def test_compiled_tiles_equal_the_twin_with_and_without_collisions(dim, size):
    n, tilings = 6, 4
    st = tiles_store(n, tilings, size, dim, 3, 0.2)
    keys = st.keys.astype(np.int64)
    twin = TilesTwin(n, tilings, size, 3, 0.2, Xoshiro256.from_seed(8))
    rng = splitmix64_state(8)
    rows = np.zeros(tilings, np.int64)
    full = 0
    for u in points(400, dim, seed=5):
        tiles_rows(u, n, tilings, keys, st.table, st.count, st.q, st.visits, 0.2, rng,
                   np.zeros(dim + 1, np.int64), rows)
        assert rows.tolist() == twin.rows(list(u))
        full += len(twin.w) == size
    count = int(st.count[0])
    assert count == len(twin.w) and np.array_equal(st.q[:count], np.array(twin.w))
    if size < 100:
        assert full > 100, "the table filled: collisions were tested"
        far = [50.0] * dim  # a tile never seen: it shares the row its hash names
        assert tile_keys(far, n, tilings)[0] == (0, *[300] * dim)
        assert twin.rows(far)[0] == key_hash((0, *[300] * dim)) % size
