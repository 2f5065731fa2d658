"""Building, growing and summarising value stores (SPEC section 4).

Each builder returns a ``vqe.kernels.stores.StoreArrays``. Stores that create rows while they run
(Q-Block, VQE with radius) start small and double (``grow``) when the kernel asks for room.
"""

from __future__ import annotations

import numpy as np

from vqe.config import ConfigError
from vqe.kernels.stores import (
    KIND_LATTICE,
    KIND_QBLOCK,
    KIND_RADIUS,
    KIND_SITES,
    StoreArrays,
    empty_fields,
    rehash,
)
from vqe.result import ORIGIN_ARRANGED, ORIGIN_CELL, Snapshot
from vqe.stores.index import (
    GRID_MAX_DIM,
    MAX_BUCKETS,
    bounding_box,
    candidate_lists,
    grid_spec,
    spacing_cell,
)

SNAPSHOT_MAX_ROWS = 50_000  # larger stores keep their most-visited rows in the snapshot


def qblock_store(n: int, lo, hi, n_actions: int, q_init: float,
                 capacity: int = 1024) -> StoreArrays:
    """Q-Block: lattice cells created on first visit, keyed by their coordinates."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    dim = lo.shape[0]
    if n > np.iinfo(np.int16).max:
        raise ConfigError(f"store.n={n} is out of range for store=qblock: allowed <= 32767")
    a = empty_fields(dim, n_actions)
    a.update(q=np.zeros((capacity, n_actions)), visits=np.zeros(capacity, dtype=np.int64),
             lo=lo.copy(), inv_w=n / (hi - lo), n=np.array([n], dtype=np.int64),
             keys=np.zeros((capacity, dim), dtype=np.int16),
             table=np.zeros(4 * capacity, dtype=np.int64), params=np.array([0.0, q_init]))
    return StoreArrays(kind=KIND_QBLOCK, **a)


def sites_store(sites: np.ndarray, n_actions: int, lo, hi, q_init: float = 0.0,
                cell: float | None = None, max_buckets: int = MAX_BUCKETS,
                with_q: bool = True, origin: int | np.ndarray = ORIGIN_ARRANGED,
                stage: np.ndarray | None = None) -> StoreArrays:
    """A fixed VQE set with its candidate grid over [lo, hi] and every site. Q rows are left
    at zero: the trial fills them (``fill_uniform``) so that the draw order is the trial's."""
    sites = np.ascontiguousarray(sites, dtype=np.float64)
    count, dim = sites.shape
    glo, ghi = bounding_box(sites, lo, hi)
    if cell is None:
        # about 4 buckets per site; a single bucket above GRID_MAX_DIM dimensions
        cell = spacing_cell(count, glo, ghi) / 4.0 ** (1.0 / dim)
        if dim > GRID_MAX_DIM:
            cell = np.inf
    g = grid_spec(glo, ghi, cell, max_buckets)
    cstart, cand = candidate_lists(sites, g)
    a = empty_fields(dim, n_actions)
    a.update(count=np.array([count], dtype=np.int64),
             q=np.zeros((count if with_q else 0, n_actions)),
             visits=np.zeros(count, dtype=np.int64), sites=sites.copy(),
             origin=np.broadcast_to(np.asarray(origin, dtype=np.int8), (count,)).copy(),
             stage=np.zeros(count, np.int16) if stage is None else np.asarray(stage, np.int16),
             glo=g.glo, gh=g.gh, ginv=g.ginv, gdims=g.gdims, gstride=g.gstride,
             cstart=cstart, cand=cand, params=np.array([0.0, q_init]))
    return StoreArrays(kind=KIND_SITES, **a)


def radius_store(radius: float, lo, hi, n_actions: int, q_init: float,
                 capacity: int = 1024, max_buckets: int = MAX_BUCKETS,
                 bucket_factor: float = 3.0) -> StoreArrays:
    """VQE with radius: starts empty. Buckets are bucket_factor x radius wide (>= radius, so one
    ring of buckets decides; 3 measured fastest in 4-D, against 1, 1.5, 2, 4, 6, 8)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    dim = lo.shape[0]
    g = grid_spec(lo, hi, bucket_factor * radius * (1.0 + 1e-6), max_buckets)
    a = empty_fields(dim, n_actions)
    a.update(q=np.zeros((capacity, n_actions)), visits=np.zeros(capacity, dtype=np.int64),
             sites=np.zeros((capacity, dim)), origin=np.zeros(capacity, dtype=np.int8),
             stage=np.zeros(capacity, dtype=np.int16), glo=g.glo, gh=g.gh, ginv=g.ginv,
             gdims=g.gdims, gstride=g.gstride, head=np.full(g.n_buckets, -1, dtype=np.int64),
             nxt=np.full(capacity, -1, dtype=np.int64),
             params=np.array([radius * radius, q_init]))
    return StoreArrays(kind=KIND_RADIUS, **a)


def _resized(arr: np.ndarray, rows: int, fill=0) -> np.ndarray:
    out = np.full((rows,) + arr.shape[1:], fill, dtype=arr.dtype)
    out[: arr.shape[0]] = arr
    return out


def grow(st: StoreArrays) -> StoreArrays:
    """Double the capacity of a growing store (Q-Block, radius), rebuilding its index."""
    cap = 2 * max(st.q.shape[0], 1)
    fields = st._asdict()
    fields.update(q=_resized(st.q, cap), visits=_resized(st.visits, cap))
    if st.kind == KIND_QBLOCK:
        fields.update(keys=_resized(st.keys, cap), table=np.zeros(4 * cap, dtype=np.int64))
        rehash(fields["table"], fields["keys"], int(st.count[0]))
    else:
        fields.update(sites=_resized(st.sites, cap), origin=_resized(st.origin, cap),
                      stage=_resized(st.stage, cap), nxt=_resized(st.nxt, cap, -1))
    return StoreArrays(**fields)


def n_states(st: StoreArrays) -> int:
    """Number of states (Q rows) the store holds."""
    return int(st.count[0])


def store_nbytes(st: StoreArrays) -> int:
    """Bytes held by the store's arrays (allocated, not just used)."""
    return int(sum(v.nbytes for v in st if isinstance(v, np.ndarray)))


def cell_centres(st: StoreArrays, rows: np.ndarray) -> np.ndarray:
    """Centres of lattice cells given by row (Q-Table) or by stored coordinates (Q-Block)."""
    n = int(st.n[0])
    dim = st.lo.shape[0]
    if st.kind == KIND_QBLOCK:
        coords = st.keys[rows].astype(np.float64)
    else:
        coords = np.stack([(rows // n**d) % n for d in range(dim)], axis=1).astype(np.float64)
    return st.lo + (coords + 0.5) / st.inv_w


def snapshot(st: StoreArrays, obs_low, obs_high) -> Snapshot:
    """The store's final state. Q-Tables keep visited rows only (all rows in 2-D); any store
    over SNAPSHOT_MAX_ROWS rows keeps its most-visited ones (ties: lower row first)."""
    count = n_states(st)
    rows = np.arange(count)
    if st.kind == KIND_LATTICE and st.lo.shape[0] > 2:
        rows = rows[st.visits[:count] > 0]
    if len(rows) > SNAPSHOT_MAX_ROWS:
        order = np.argsort(-st.visits[rows], kind="stable")[:SNAPSHOT_MAX_ROWS]
        rows = np.sort(rows[order])
    if st.kind in (KIND_LATTICE, KIND_QBLOCK):
        sites = cell_centres(st, rows)
        origin = np.full(len(rows), ORIGIN_CELL, dtype=np.int8)
        stage = np.zeros(len(rows), dtype=np.int16)
    else:
        sites, origin, stage = st.sites[rows].copy(), st.origin[rows].copy(), st.stage[rows].copy()
    return Snapshot(sites=sites, q=st.q[rows].copy(), visits=st.visits[rows].copy(),
                    origin=origin, stage=stage, obs_low=np.asarray(obs_low, np.float64),
                    obs_high=np.asarray(obs_high, np.float64))


__all__ = [
    "KIND_LATTICE", "KIND_QBLOCK", "KIND_RADIUS", "KIND_SITES", "grow", "n_states",
    "qblock_store", "radius_store", "sites_store", "snapshot", "store_nbytes",
]
