"""Tile coding (``store=tiles``): the baseline of the field on the episodic tasks.

Several offset tilings of the unit box, each tile a row of weights, hashed into a table of
``store.table_size`` rows, after Sutton's tiles3 (``tiles3.py``, as in Sutton & Barto 2018,
10.1, on MountainCar: 8 tilings of 8 x 8 tiles, a table of 4096). For a point u of [0, 1]^D,
``n`` tiles per dimension and ``T`` tilings (docs/gym.md, "Tile coding"):

- q_d = floor(u_d * n * T) (the product ``(u_d * n) * T`` in float64, then floor);
- tiling t (t = 0..T-1) holds the tile with the key (t, c_0, ..., c_{D-1}),
  c_d = (q_d + t (2 d + 1)) // T: the tiles3 asymmetric offsets (1, 3, 5, ... times t / T
  of a tile);
- a key seen for the first time gets the next row while rows remain (tiles3's index hash
  table, IHT); once every row is taken, an unseen key shares row ``hash(key) % table_size``
  (a collision, no new row), with the Q-Block hash of the key's fields in order
  (``vqe.kernels.stores.hash_step`` / ``hash_final``, on ``c + 1`` for each field c).

Q(u, a) = sum over tilings, t = 0..T-1 in order, of w[row_t, a] (from 0.0); the update of a
step with target y adds (alpha / T) (y - Q(u, a)) to each w[row_t, a], in tiling order (a row
two tilings share gets both). A new row's weights are U[0, 1) x (q_init / T), one draw per
action, so Q starts in [0, q_init) as in the tabular stores. One tiling (T = 1) is a lattice of
n^D cells with one more cell per dimension at u_d = 1.

:class:`TilesTwin` is this in plain Python (a dict for the IHT); ``vqe.kernels.lookup``'s
``tiles_rows`` is the compiled version, tested equal (tests/test_tiles.py).
"""

from __future__ import annotations

import math

import numpy as np

from vqe.kernels.stores import StoreArrays, empty_fields
from vqe.result import ORIGIN_CELL, Snapshot

KIND_TILES = 4  # after vqe.kernels.stores' KIND_LATTICE .. KIND_RADIUS (0..3)
MASK = 0xFFFFFFFFFFFFFFFF
_HASH_MUL = 0x9E3779B97F4A7C15
_MIX1 = 0xBF58476D1CE4E5B9
_MIX2 = 0x94D049BB133111EB
TILES_MAX_N = 30_000  # keys hold int16 tile coordinates (n + 2 D at most)


def key_hash(key) -> int:
    """The 64-bit hash of a tile key (``vqe.kernels.stores.hash_step`` per field, then
    ``hash_final``), in plain Python."""
    h = 0
    for c in key:
        h = ((h ^ ((c + 1) & MASK)) * _HASH_MUL) & MASK
        h ^= h >> 29
    h = ((h ^ (h >> 30)) * _MIX1) & MASK
    h = ((h ^ (h >> 27)) * _MIX2) & MASK
    return h ^ (h >> 31)


def tile_keys(u, n: int, tilings: int) -> list[tuple[int, ...]]:
    """The key of the tile of each tiling holding the unit-box point u (module docstring)."""
    qs = [math.floor(x * n * tilings) for x in u]
    keys = []
    for t in range(tilings):
        keys.append((t, *((q + t * (2 * d + 1)) // tilings for d, q in enumerate(qs))))
    return keys


class TilesTwin:
    """Tile coding in plain Python: rows created in order of first visit, Q as sums."""

    def __init__(self, n: int, tilings: int, table_size: int, n_actions: int, q_init: float,
                 rng):
        self.n, self.tilings, self.size = n, tilings, table_size
        self.n_actions, self.rng = n_actions, rng
        self.w0 = q_init / tilings
        self.iht: dict[tuple[int, ...], int] = {}
        self.w: list[list[float]] = []
        self.visits: list[int] = []

    def rows(self, u) -> list[int]:
        """The row of each tiling's tile (creating rows, each drawing its weights)."""
        out = []
        for key in tile_keys(u, self.n, self.tilings):
            row = self.iht.get(key)
            if row is None:
                if len(self.w) < self.size:
                    row = len(self.w)
                    self.iht[key] = row
                    self.w.append([self.rng.uniform() * self.w0
                                   for _ in range(self.n_actions)])
                    self.visits.append(0)
                else:
                    row = key_hash(key) % self.size
            out.append(row)
        return out

    def values(self, rows) -> list[float]:
        """Q(u, a) for every action: the sum of the tilings' weights, in tiling order."""
        out = []
        for a in range(self.n_actions):
            total = 0.0
            for r in rows:
                total += self.w[r][a]
            out.append(total)
        return out

    def update(self, rows, a: int, target: float, alpha: float) -> None:
        step = alpha / self.tilings
        delta = target - self.values(rows)[a]
        for r in rows:
            self.w[r][a] += step * delta
            self.visits[r] += 1


def table_slots(table_size: int) -> int:
    """Slots of the open-addressing table: the smallest power of two >= 2 x table_size."""
    slots = 1
    while slots < 2 * table_size:
        slots *= 2
    return slots


def tiles_store(n: int, tilings: int, table_size: int, dim: int, n_actions: int,
                q_init: float) -> StoreArrays:
    """An empty tile-coding store (``kind`` KIND_TILES) over the unit box: ``keys`` (rows,
    1 + D) int16 hold (tiling, c_0, ...), ``table`` the open-addressing slots (row + 1),
    ``params`` (0, q_init, tilings, table_size)."""
    a = empty_fields(dim, n_actions)
    a.update(q=np.zeros((table_size, n_actions)), visits=np.zeros(table_size, dtype=np.int64),
             lo=np.zeros(dim), inv_w=np.full(dim, float(n)), n=np.array([n], dtype=np.int64),
             keys=np.zeros((table_size, dim + 1), dtype=np.int16),
             table=np.zeros(table_slots(table_size), dtype=np.int64),
             params=np.array([0.0, q_init, float(tilings), float(table_size)]))
    return StoreArrays(kind=KIND_TILES, **a)


def tiles_bytes(table_size: int, dim: int, n_actions: int) -> int:
    """Bytes of a tile-coding store's main arrays (weights, visits, keys, table)."""
    return table_size * (8 * n_actions + 8 + 2 * (dim + 1)) + 8 * table_slots(table_size)


def tile_centres(keys: np.ndarray, n: int, tilings: int) -> np.ndarray:
    """Centres (unit box) of the tiles with these keys: tile c of tiling t in dimension d
    covers u_d in [(c - t (2 d + 1) / T) / n, (c + 1 - t (2 d + 1) / T) / n)."""
    t = keys[:, :1].astype(np.float64)
    c = keys[:, 1:].astype(np.float64)
    offset = t * (2.0 * np.arange(c.shape[1]) + 1.0) / tilings
    return (c + 0.5 - offset) / n


def tiles_snapshot(st: StoreArrays, obs_low, obs_high) -> Snapshot:
    """The store's rows as a snapshot: sites are the tile centres in the unit box, q the
    rows' weights times T (a tile's share of Q on the scale of Q)."""
    count = int(st.count[0])
    tilings = int(st.params[2])
    sites = tile_centres(st.keys[:count], int(st.n[0]), tilings)
    return Snapshot(sites=sites, q=st.q[:count] * tilings, visits=st.visits[:count].copy(),
                    origin=np.full(count, ORIGIN_CELL, dtype=np.int8),
                    stage=np.zeros(count, dtype=np.int16),
                    obs_low=np.asarray(obs_low, np.float64),
                    obs_high=np.asarray(obs_high, np.float64))
