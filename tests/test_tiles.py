"""Tile coding (vqe.stores.tiles): its tiles are Sutton's tiles3's, and the compiled lookup
(vqe.kernels.lookup.tiles_rows) equals the plain twin, before and after the table fills."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_lookup import points

from vqe.kernels.lookup import tiles_rows
from vqe.rng import Xoshiro256, splitmix64_state
from vqe.stores.tiles import TilesTwin, key_hash, tile_keys, tiles_store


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
