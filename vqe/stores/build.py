"""Building, growing and summarising value stores (docs/model.md §5).

Each builder returns a ``vqe.kernels.stores.StoreArrays``. Stores that create rows while they run
(Q-Block, VQE with radius) start small and double (``grow``) when the kernel asks for room.
"""

from __future__ import annotations

import numpy as np

from vqe.kernels.index import LIST_SLACK, MIN_SEGMENT, compact_lists, list_room
from vqe.kernels.rotated import lattice_size
from vqe.kernels.stores import (
    DERIVED_FIELDS,
    KIND_LATTICE,
    KIND_QBLOCK,
    KIND_RADIUS,
    KIND_SITES,
    PARAMS_NBYTES,
    RadiusParams,
    RowParams,
    StoreArrays,
    empty_fields,
    rehash,
)
from vqe.result import ORIGIN_ARRANGED, ORIGIN_CELL, Snapshot
from vqe.stores.arrangements import lattice_of
from vqe.stores.index import (
    GRID_MAX_DIM,
    MAX_BUCKETS,
    bounding_box,
    candidate_lists,
    grid_spec,
    spaced_grid,
    spacing_cell,
)
from vqe.stores.memory import MemoryBudgetError, gib

SNAPSHOT_MAX_ROWS = 50_000  # larger stores keep their most-visited rows in the snapshot
QBLOCK_MAX_N = int(np.iinfo(np.int16).max)  # Q-Block keys cells by int16 coordinates


def qblock_store(n: int, lo, hi, n_actions: int, q_init: float,
                 capacity: int = 1024) -> StoreArrays:
    """Q-Block: lattice cells created on first visit, keyed by their int16 coordinates (so
    n <= QBLOCK_MAX_N, which vqe.validation checks)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    dim = lo.shape[0]
    a = empty_fields(dim, n_actions)
    a.update(q=np.zeros((capacity, n_actions)), visits=np.zeros(capacity, dtype=np.int64),
             lo=lo.copy(), inv_w=n / (hi - lo), n=np.array([n], dtype=np.int64),
             keys=np.zeros((capacity, dim), dtype=np.int16),
             table=np.zeros(4 * capacity, dtype=np.int64), params=RowParams(float(q_init)))
    return StoreArrays(kind=KIND_QBLOCK, **a)


def sites_store(sites: np.ndarray, n_actions: int, lo, hi, q_init: float = 0.0,
                cell: float | None = None, max_buckets: int = MAX_BUCKETS,
                with_q: bool = True, origin: int | np.ndarray = ORIGIN_ARRANGED,
                stage: np.ndarray | None = None, lists=None) -> StoreArrays:
    """A fixed VQE set with its candidate grid over [lo, hi] and every site. Q rows are left
    at zero: the trial fills them (``fill_uniform``) so that the draw order is the trial's.
    lists: the grid and its lists, (GridSpec, cstart, cand), when the caller has them
    (``vqe.stores.edited_grid.EditedGrid``); cell and max_buckets are then unused."""
    sites = np.ascontiguousarray(sites, dtype=np.float64)
    count, dim = sites.shape
    # the default grid of a small set in two compiled calls (vqe.stores.index.spaced_grid:
    # the adaptive stores rebuild theirs at every stage), else step by step
    built = lists
    if built is None and cell is None and 0 < count and dim <= GRID_MAX_DIM:
        built = spaced_grid(sites, lo, hi, max_buckets)
    if built is None:
        glo, ghi = bounding_box(sites, lo, hi)
        if cell is None:
            # about 4 buckets per site; a single bucket above GRID_MAX_DIM dimensions
            cell = spacing_cell(count, glo, ghi) / 4.0 ** (1.0 / dim)
            if dim > GRID_MAX_DIM:
                cell = np.inf
        g = grid_spec(glo, ghi, cell, max_buckets)
        cstart, cand = candidate_lists(sites, g)
    else:
        g, cstart, cand = built
    a = empty_fields(dim, n_actions)
    a.update(count=np.array([count], dtype=np.int64),
             q=np.zeros((count if with_q else 0, n_actions)),
             visits=np.zeros(count, dtype=np.int64), sites=sites.copy(),
             origin=np.broadcast_to(np.asarray(origin, dtype=np.int8), (count,)).copy(),
             stage=np.zeros(count, np.int16) if stage is None else np.asarray(stage, np.int16),
             glo=g.glo, gh=g.gh, ginv=g.ginv, gdims=g.gdims, gstride=g.gstride,
             cstart=cstart, cand=cand, params=RowParams(float(q_init)))
    lattice = lattice_of(sites)
    if lattice is not None:  # the lattice the sites form: lo, inv_w, n as a Q-Table's (else n = 0)
        a.update(lo=lattice[0], inv_w=lattice[1], n=np.array([lattice[2]], dtype=np.int64))
    elif m := lattice_size(sites):  # a turned m x m lattice: n = -m (vqe.kernels.rotated)
        a.update(n=np.array([-m], dtype=np.int64))
    return StoreArrays(kind=KIND_SITES, **a)


def radius_store(radius: float, lo, hi, n_actions: int, q_init: float,
                 capacity: int = 1024, max_buckets: int = MAX_BUCKETS,
                 bucket_factor: float = 1.0) -> StoreArrays:
    """VQE with radius: starts empty. Buckets are about bucket_factor x radius wide; each lists
    the sites within the radius of it (``vqe.kernels.index``). In the 4-D bait world at r =
    0.045 (7,000 sites), 1.0 measured fastest: 2.15-2.26 M turns/s, against 2.13-2.31 for 0.8
    (with 1.7 x the list slots), 1.88-2.0 for 1.5 and 1.8 for 2.0. Above GRID_MAX_DIM
    dimensions, one bucket."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    dim = lo.shape[0]
    # above GRID_MAX_DIM dimensions one bucket (a scan), like a fixed set: a grid's buckets,
    # and the lists each site joins, explode with the dimension
    cell = bucket_factor * radius if dim <= GRID_MAX_DIM else np.inf
    g = grid_spec(lo, hi, cell, max_buckets)
    # most lists one site joins: the buckets an interval of 2 r_list overlaps, per dimension
    # (floor(2 r_list / width) + 2, and 1 more in case rounding puts an end across a boundary)
    r_list = radius * LIST_SLACK
    touch = int(np.prod(np.minimum(g.gdims, np.floor(2 * r_list * g.ginv) + 3)))
    fill = np.zeros(g.n_buckets + 1, dtype=np.int64)
    a = empty_fields(dim, n_actions)
    a.update(q=np.zeros((capacity, n_actions)), visits=np.zeros(capacity, dtype=np.int64),
             sites=np.zeros((capacity, dim)), origin=np.zeros(capacity, dtype=np.int8),
             stage=np.zeros(capacity, dtype=np.int16), glo=g.glo, gh=g.gh, ginv=g.ginv,
             gdims=g.gdims, gstride=g.gstride, cstart=np.zeros(g.n_buckets + 1, dtype=np.int64),
             cand=np.zeros(max(16 * capacity, 2 * list_room(0, touch)), dtype=np.int64),
             fill=fill, params=RadiusParams(float(q_init), float(radius * radius), touch))
    return StoreArrays(kind=KIND_RADIUS, **a)


def _resized(arr: np.ndarray, rows: int, fill=0) -> np.ndarray:
    out = np.full((rows,) + arr.shape[1:], fill, dtype=arr.dtype)
    out[: arr.shape[0]] = arr
    return out


def _compacted_slots(fill: np.ndarray) -> int:
    """Slots the radius lists take once compacted (``compact_lists``'s ``cstart[-1]``): per
    list of f > 0 rows the smallest power of two >= f, at least MIN_SEGMENT."""
    f = fill[:-1][fill[:-1] > 0]
    _, bits = np.frexp((f - 1).astype(np.float64))  # (f - 1).bit_length(), exact below 2^53
    return int(np.maximum(MIN_SEGMENT, np.left_shift(1, bits.astype(np.int64))).sum())


def _compacted_lists(st: StoreArrays, length: int) -> dict:
    """A radius store's lists without unused slots, in a ``cand`` of ``length`` slots
    (:func:`_grown_lengths`)."""
    cstart = np.empty_like(st.cstart)
    cand = np.zeros(length, dtype=np.int64)
    compact_lists(st.fill, st.cstart, st.cand, cstart, cand)
    return dict(cstart=cstart, cand=cand, fill=st.fill.copy())


# the growing stores: their name (store.name) and the arrays with one entry per row
GROWN_ROWS = {KIND_QBLOCK: ("qblock", ("q", "visits", "keys")),
              KIND_RADIUS: ("radius", ("q", "visits", "sites", "origin", "stage"))}


def _grown_lengths(st: StoreArrays) -> dict[str, int]:
    """The first-dimension length of every array :func:`grow` replaces: its rows double when
    fewer than two are free (a turn creates at most two); Q-Block's table is 4 x the rows; the
    radius lists' ``cand`` keeps its length, or takes twice what the compacted lists use with
    the room of one more turn (so it doubles geometrically)."""
    cap = st.q.shape[0]
    if int(st.count[0]) + 2 > cap:
        cap = 2 * max(cap, 1)
    out = dict.fromkeys(GROWN_ROWS[st.kind][1], cap)
    if st.kind == KIND_QBLOCK:
        out["table"] = 4 * cap
    else:
        need = _compacted_slots(st.fill) + int(list_room(st.fill[-1], st.params.touch))
        out["cand"] = max(st.cand.shape[0], 2 * need)
    return out


def grown_nbytes(st: StoreArrays) -> int:
    """Bytes :func:`store_nbytes` will give for ``grow(st)``, computed before allocating."""
    return _nbytes_with(st, _grown_lengths(st))


def _nbytes_with(st: StoreArrays, lengths: dict[str, int]) -> int:
    """Bytes of the store's arrays once those named in ``lengths`` have that many rows."""
    total = PARAMS_NBYTES.get(type(st.params), 0)
    for name, arr in st._asdict().items():
        if isinstance(arr, np.ndarray) and name not in DERIVED_FIELDS:
            rows = lengths.get(name)
            total += arr.nbytes if rows is None else rows * arr.itemsize * int(
                np.prod(arr.shape[1:]))
    return total


def grow(st: StoreArrays, memory_budget: int | None = None) -> StoreArrays:
    """Give a growing store (Q-Block, radius) room for the next turn (:func:`_grown_lengths`):
    its index is rebuilt (Q-Block's table) or compacted (the radius lists). Raises
    MemoryBudgetError, before allocating, when the grown store would hold more than
    ``memory_budget`` bytes (the trial is then recorded as refused)."""
    lengths = _grown_lengths(st)
    if memory_budget is not None:
        need = _nbytes_with(st, lengths)
        if need > memory_budget:
            name = GROWN_ROWS[st.kind][0]
            raise MemoryBudgetError(
                need, memory_budget, f"store={name} needs {gib(need)} ({need} bytes) to grow "
                f"to {lengths['q']} rows of {st.lo.shape[0]} dimensions", "raise "
                "store.memory_budget or shorten the trial (budget.turns, budget.episodes)"
                + (", or a larger store.radius" if st.kind == KIND_RADIUS else ""))
    cap = lengths["q"]
    fields = st._asdict()
    fields.update(q=_resized(st.q, cap), visits=_resized(st.visits, cap))
    if st.kind == KIND_QBLOCK:
        fields.update(keys=_resized(st.keys, cap), table=np.zeros(lengths["table"],
                                                                  dtype=np.int64))
        rehash(fields["table"], fields["keys"], int(st.count[0]))
    else:
        fields.update(sites=_resized(st.sites, cap), origin=_resized(st.origin, cap),
                      stage=_resized(st.stage, cap), **_compacted_lists(st, lengths["cand"]))
    return StoreArrays(**fields)


def n_states(st: StoreArrays) -> int:
    """Number of states (Q rows) the store holds."""
    return int(st.count[0])


def store_nbytes(st: StoreArrays) -> int:
    """Bytes held by the store's arrays (allocated, not just used), and its parameters as the
    float64 vector they were (``vqe.kernels.stores.PARAMS_NBYTES``); the lookup's derived aids
    (``vqe.kernels.stores.DERIVED_FIELDS``: Model I's polar table) are not counted."""
    return _nbytes_with(st, {})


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
