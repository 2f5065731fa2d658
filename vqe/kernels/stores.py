"""The value stores' arrays as the compiled loop sees them (docs/model.md §5).

One ``StoreArrays`` record (a NamedTuple of arrays, so one compiled loop serves every store)
describes any store; ``kind`` picks the behaviour:

- KIND_LATTICE (Q-Table, thesis 2.6): row = lattice cell index, all rows allocated up front.
- KIND_QBLOCK (Q-Block, thesis 2.8.1): the cell's coordinates are hashed (open addressing,
  linear probing) to a row created on first visit.
- KIND_SITES (VQE set, thesis 3.2): row = nearest site (Euclidean; ties -> lowest index),
  found through a candidate grid (``vqe.kernels.index``).
- KIND_RADIUS (VQE with radius, thesis 4.3): nearest site through a grid whose buckets list the
  sites within the radius of them; when none is within ``radius`` a new site is created at the
  observation.

The store's scalar parameters are a named record per kind (``params``): :class:`RowParams`
for the stores whose rows are given (lattice, qblock, sites), :class:`RadiusParams` for VQE
with radius; numba compiles each loop for its kind's record.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

KIND_LATTICE = 0
KIND_QBLOCK = 1
KIND_SITES = 2
KIND_RADIUS = 3
GROWING_KINDS = (KIND_QBLOCK, KIND_RADIUS)

_HASH_MUL = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


class StoreArrays(NamedTuple):
    """Arrays of one value store; fields a kind does not use are empty.

    count: int64[1] rows in use. q: (cap, A) Q rows. visits: (cap,) turns spent per row.
    lo, inv_w: (D,) lattice origin and cells per observation unit; n: int64[1] divisions per dim
    (KIND_SITES: the lattice the sites are the cell centres of; n = -m for a 2-D m x m
    lattice turned by an angle, ``vqe.kernels.rotated``, lo and inv_w then unused; 0 if none).
    keys: (cap, D) int16 Q-Block cell coordinates; table: (2^k,) int64 slots holding row + 1.
    sites: (cap, D) site coordinates; origin (int8), stage (int16): per-site provenance.
    Grid (vqe.kernels.index): glo, gh, ginv (D,) float64; gdims, gstride (D,) int64;
    cstart (n_buckets + 1,), cand: each bucket's list of sites (KIND_SITES: candidates, CSR;
    KIND_RADIUS: sites within the radius, in segments); fill (n_buckets + 1,): KIND_RADIUS's
    list lengths, then the longest (``vqe.kernels.index``).
    ptab: (R, C) int16, a 2-D VQE set's site by (distance, pseudo-angle) for Model I's
    untraced turns (``vqe.kernels.polar_sites``), or (0, 0): an aid to the lookup, derived
    from the sites and their grid, so not counted in ``store_bytes``.
    params: the kind's parameter record, RowParams or (KIND_RADIUS) RadiusParams.
    """

    kind: int
    count: np.ndarray
    q: np.ndarray
    visits: np.ndarray
    lo: np.ndarray
    inv_w: np.ndarray
    n: np.ndarray
    keys: np.ndarray
    table: np.ndarray
    sites: np.ndarray
    origin: np.ndarray
    stage: np.ndarray
    glo: np.ndarray
    gh: np.ndarray
    ginv: np.ndarray
    gdims: np.ndarray
    gstride: np.ndarray
    cstart: np.ndarray
    cand: np.ndarray
    fill: np.ndarray
    ptab: np.ndarray
    params: RowParams | RadiusParams


# fields that are not the store's data but derived aids to its lookup: store_nbytes leaves
# them out, the packed agent does not carry them
DERIVED_FIELDS = ("ptab",)


class RowParams(NamedTuple):
    """Parameters of a lattice, Q-Block or VQE-set store (docs/model.md §4.3, §5)."""

    q_init: float  # a row's Q values start uniform in [0, q_init) (one draw per action)


class RadiusParams(NamedTuple):
    """Parameters of a VQE store with radius (docs/model.md §5.4)."""

    q_init: float  # a row's Q values start uniform in [0, q_init)
    radius_sq: float  # a new site when the nearest is farther than sqrt(radius_sq)
    touch: int  # the most bucket lists one new site joins (vqe.kernels.index.list_room)


# Bytes the parameters count for in ``vqe.stores.store_nbytes``: those of the float64 vector
# (radius^2, q_init[, touch]) the loop read before they were named, so that ``store_bytes`` in
# records stays what it was (docs/interpretations.md).
PARAMS_NBYTES = {RowParams: 16, RadiusParams: 24}


def param_vector(params) -> np.ndarray:
    """A store's parameters as the float64 vector the agent's packed buffer and the episodic
    loop read (vqe.kernels.packing, vqe.kernels.episodic): ``(radius_sq, q_init[, touch])``, 0
    for radius_sq where the kind has none; a vector (tile coding's ``(0, q_init, tilings,
    table_size)``, vqe.stores.tiles) as it is."""
    if isinstance(params, RadiusParams):
        return np.array([params.radius_sq, params.q_init, float(params.touch)])
    if isinstance(params, RowParams):
        return np.array([0.0, params.q_init])
    return np.asarray(params, dtype=np.float64)


def empty_fields(dim: int, n_actions: int) -> dict:
    """Every StoreArrays field but kind, empty, with the dtypes all kinds share."""
    i1 = np.zeros(0, dtype=np.int64)
    return dict(
        count=np.zeros(1, dtype=np.int64), q=np.zeros((0, n_actions)), visits=i1.copy(),
        lo=np.zeros(dim), inv_w=np.zeros(dim), n=np.zeros(1, dtype=np.int64),
        keys=np.zeros((0, dim), dtype=np.int16), table=np.zeros(1, dtype=np.int64),
        sites=np.zeros((0, dim)), origin=np.zeros(0, dtype=np.int8),
        stage=np.zeros(0, dtype=np.int16), glo=np.zeros(dim), gh=np.ones(dim),
        ginv=np.ones(dim), gdims=np.ones(dim, dtype=np.int64),
        gstride=np.ones(dim, dtype=np.int64), cstart=np.zeros(2, dtype=np.int64), cand=i1.copy(),
        fill=np.zeros(1, dtype=np.int64), ptab=np.zeros((0, 0), dtype=np.int16),
        params=RowParams(0.0),
    )


@njit(cache=True, inline="always")
def hash_step(h, c):
    """Fold one cell coordinate into a Q-Block hash (scalars only)."""
    h = (h ^ np.uint64(c + 1)) * _HASH_MUL
    return h ^ (h >> np.uint64(29))


@njit(cache=True, inline="always")
def hash_final(h):
    """splitmix64 finaliser of a Q-Block hash."""
    h = (h ^ (h >> np.uint64(30))) * _MIX1
    h = (h ^ (h >> np.uint64(27))) * _MIX2
    return h ^ (h >> np.uint64(31))


@njit(cache=True)
def rehash(table, keys, count):
    """Insert rows [0, count) (coordinates keys[row]) into an empty table."""
    mask = np.uint64(table.shape[0] - 1)
    for row in range(count):
        h = np.uint64(0)
        for d in range(keys.shape[1]):
            h = hash_step(h, keys[row, d])
        slot = hash_final(h) & mask
        while table[slot] != 0:
            slot = (slot + np.uint64(1)) & mask
        table[slot] = row + 1
