"""Compiled lookups: a point of the unit box -> its Q row(s), for the episodic agent.

One function per store kind (docs/model.md §5; the episodic semantics: vqe.episodes), each
the turn loop's lookup (vqe.kernels.turns) on arrays, so the agent (vqe.kernels.agent_step)
calls them once per step. Rows a lookup creates draw their Q values from the xoshiro256** state
``rng`` (uint64[4], updated): one draw per action, ``scale * U``. Q-Block's and tiles' keys are
int64 here (the packed agent keeps every integer array in one int64 buffer,
vqe.kernels.packing). Tested against brute force and the plain twins (tests/test_lookup.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vqe.kernels.index import LIST_SLACK, bucket_coord, radius_insert
from vqe.kernels.rng import step
from vqe.kernels.stores import hash_final, hash_step

ORIGIN_RADIUS = 2  # vqe.result.ORIGIN_RADIUS


@njit(cache=True)
def new_row(row, q, visits, count, scale, rng):
    """Row ``row`` created: Q values ``scale * U[0, 1)`` (one draw per action), no visits,
    ``count[0] = row + 1``."""
    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
    for b in range(q.shape[1]):
        u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        q[row, b] = u * scale
    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
    visits[row] = 0
    count[0] = row + 1


@njit(cache=True)
def lattice_row(u, lo, inv_w, n):
    """Q-Table cell of u: per dimension ``min(max(int((u_d - lo_d) * inv_w_d), 0), n - 1)``,
    dimension 0 fastest."""
    row = 0
    mult = 1
    for d in range(u.shape[0]):
        c = min(max(int((u[d] - lo[d]) * inv_w[d]), 0), n - 1)
        row += c * mult
        mult *= n
    return row


@njit(cache=True)
def _find_or_add(key, keys, table, count, q, visits, scale, rng, size):
    """The row of ``key`` in an open-addressing table (linear probing) over ``keys``; a new
    key takes row count[0] while fewer than ``size`` rows exist, else (tiles, table full) the
    row ``hash % size`` with no new row."""
    width = key.shape[0]
    h = np.uint64(0)
    for d in range(width):
        h = hash_step(h, key[d])
    h = hash_final(h)
    mask = np.uint64(table.shape[0] - 1)
    slot = h & mask
    while True:
        entry = table[slot]
        if entry == 0:
            break
        same = True
        for d in range(width):
            if keys[entry - 1, d] != key[d]:
                same = False
                break
        if same:
            return entry - 1
        slot = (slot + np.uint64(1)) & mask
    row = count[0]
    if row >= size:
        return np.int64(h % np.uint64(size))
    for d in range(width):
        keys[row, d] = key[d]
    table[slot] = row + 1
    new_row(row, q, visits, count, scale, rng)
    return row


@njit(cache=True)
def qblock_row(u, lo, inv_w, n, keys, table, count, q, visits, q_init, rng, coord):
    """Q-Block: u's cell coordinates (as the Q-Table's) hashed to a row, created on first
    visit (the caller leaves room: one more row, table at most half full)."""
    for d in range(u.shape[0]):
        coord[d] = min(max(int((u[d] - lo[d]) * inv_w[d]), 0), n - 1)
    return _find_or_add(coord, keys, table, count, q, visits, q_init, rng, q.shape[0])


@njit(cache=True)
def sites_row(u, sites, glo, ginv, gdims, gstride, cstart, cand):
    """VQE set: the nearest site among the candidates of u's bucket (squared distances summed
    in dimension order; ties to the lowest index)."""
    cell = 0
    for d in range(u.shape[0]):
        cell += bucket_coord(u[d], glo[d], ginv[d], gdims[d]) * gstride[d]
    best = np.inf
    row = -1
    for m in range(cstart[cell], cstart[cell + 1]):
        j = cand[m]
        dist = 0.0
        for d in range(u.shape[0]):
            diff = u[d] - sites[j, d]
            dist += diff * diff
        if dist < best:
            best = dist
            row = j
    return row


@njit(cache=True)
def radius_row(u, sites, origin, stage, glo, gh, ginv, gdims, gstride, cstart, cand, fill,
               count, q, visits, r_sq, q_init, rng):
    """VQE with radius: the nearest site within the radius (distance <= r, ties to the lowest
    index), else a new site at u (the caller leaves room: a row and the lists' slots)."""
    cell = 0
    for d in range(u.shape[0]):
        cell += bucket_coord(u[d], glo[d], ginv[d], gdims[d]) * gstride[d]
    best = r_sq
    row = -1
    start = cstart[cell]
    for m in range(start, start + fill[cell]):
        j = cand[m]
        dist = 0.0
        for d in range(u.shape[0]):
            diff = u[d] - sites[j, d]
            dist += diff * diff
        if dist < best or (dist == best and row < 0):
            best = dist
            row = j
    if row < 0:
        row = count[0]
        for d in range(u.shape[0]):
            sites[row, d] = u[d]
        origin[row] = ORIGIN_RADIUS
        stage[row] = 0
        radius_insert(u, row, math.sqrt(r_sq) * LIST_SLACK, glo, gh, ginv, gdims, gstride,
                      fill, cstart, cand)
        new_row(row, q, visits, count, q_init, rng)
    return row


@njit(cache=True)
def tiles_rows(u, n, tilings, keys, table, count, q, visits, q_init, rng, key, rows):
    """Tile coding (vqe.stores.tiles): rows[t] = the row of tiling t's tile holding u, rows
    created in tiling order while the table has room (weights ``(q_init / T) * U``)."""
    dim = u.shape[0]
    scale = q_init / tilings
    for t in range(tilings):
        key[0] = t
        for d in range(dim):
            qd = math.floor(u[d] * n * tilings)
            key[d + 1] = (np.int64(qd) + t * (2 * d + 1)) // tilings
        rows[t] = _find_or_add(key, keys, table, count, q, visits, scale, rng, q.shape[0])
