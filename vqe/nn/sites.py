"""Site sets and query points for the chapter 3 benchmark, like those the learning runs produce.

Every set has exactly ``n_sites`` sites in ``dims`` dimensions, in observation units (the unit
cube [0, 1]^D of the bait world, docs/model.md §3.5), and is a pure function of its arguments
and the Generator passed in. Arrangements (``ARRANGEMENTS``):

- ``lattice``: cell centres of a g^D grid, g = the smallest integer >= 2 with g^D >= n_sites.
  When g^D == n_sites it is the whole lattice (the VQE lattice / Q-Table of chapters 4-5);
  otherwise n_sites distinct cells drawn uniformly (like the cells a Q-Block creates in high
  dimensions, thesis 2.8.1), kept in cell-index order, dimension 0 fastest.
- ``rotated``: that lattice turned by ``angle`` degrees about the cube's centre in each
  coordinate plane (0, 1), (2, 3), ... (docs/model.md §5 rotates the 2-D lattice; bait-world
  coordinates come in (d_k, u_k) pairs). Sites may leave the cube, as rotated VQE lattices do.
- ``jittered``: the lattice plus U(-jitter / g, jitter / g) per coordinate (a fraction of the
  cell width, so the same value means the same thing at every g).
- ``radius``: grown by the radius rule (thesis 4.3): a reflecting random walk in the cube, with
  steps of length ``step_ratio * r`` in uniformly random directions, becomes a site wherever its
  nearest site is farther than r, until there are n_sites. r = ``radius_scale * n_sites^(-1/D)``.
  step_ratio 0.5 is about the thesis's own ratio (step 5 of 200 = 0.025 against r = 0.045).
- ``uniform``: independent U[0, 1)^D sites (thesis Fig. 3.2).

Query kinds (``QUERY_KINDS``): ``uniform`` in the cube (the states a lattice store is asked
about), or ``near``: a uniformly chosen site plus N(0, s^2 I) with s = 0.5 r_nn / sqrt(D),
r_nn the median nearest-other-site distance, so a query lies about half a spacing from its site
(the observations a radius store is asked about).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from vqe.nn.brute import median_spacing

ARRANGEMENTS = ("lattice", "rotated", "jittered", "radius", "uniform")
QUERY_KINDS = ("uniform", "near")


def lattice_divisions(n_sites: int, dims: int) -> int:
    """The smallest integer g >= 2 with g^dims >= n_sites (exact integer arithmetic)."""
    g = max(2, int(round(n_sites ** (1.0 / dims))))
    while g > 2 and (g - 1) ** dims >= n_sites:
        g -= 1
    while g**dims < n_sites:
        g += 1
    return g


def _distinct_cells(total: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """count distinct integers in [0, total), sorted; uniform over such subsets."""
    if count == total:
        return np.arange(total, dtype=np.int64)
    if total <= 4 * count or total < 2**20:
        return np.sort(rng.choice(total, size=count, replace=False)).astype(np.int64)
    picked = np.empty(0, dtype=np.int64)
    while picked.size < count:  # rejection of repeats; total >> count so this is quick
        draw = rng.integers(0, total, size=2 * (count - picked.size), dtype=np.int64)
        picked = np.unique(np.concatenate([picked, draw]))
    return np.sort(rng.permutation(picked)[:count])


def lattice(n_sites: int, dims: int, rng: np.random.Generator) -> np.ndarray:
    """n_sites cell centres of the g^D lattice over the unit cube (see module docstring)."""
    g = lattice_divisions(n_sites, dims)
    cells = _distinct_cells(g**dims, n_sites, rng)
    coords = np.empty((n_sites, dims), dtype=np.int64)
    rest = cells.copy()
    for d in range(dims):  # dimension 0 fastest, as in vqe.stores.arrangements
        coords[:, d] = rest % g
        rest //= g
    return (coords + 0.5) / g


def rotate_pairs(sites: np.ndarray, angle_deg: float) -> np.ndarray:
    """Rotate coordinate planes (0, 1), (2, 3), ... by angle_deg about 0.5 (an odd last
    coordinate is left alone)."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    out = sites.copy()
    for d in range(0, sites.shape[1] - 1, 2):
        x, y = sites[:, d] - 0.5, sites[:, d + 1] - 0.5
        out[:, d] = 0.5 + c * x - s * y
        out[:, d + 1] = 0.5 + s * x + c * y
    return out


def _triangle(u: np.ndarray) -> np.ndarray:
    """Fold the real line onto [0, 1] by reflection at 0 and 1 (a reflecting walk)."""
    v = np.mod(u, 2.0)
    return np.where(v > 1.0, 2.0 - v, v)


@njit(cache=True)
def _accept_chunk(walk, near_old, sites, head, start, count, n_target, r2):
    """Append walk points whose nearest site is farther than r (sqrt(r2)); sites[:start] were
    already checked through near_old, sites[start:count] are scanned here, newest first, with
    early exit. head[i] holds the first HEAD coordinates of site i contiguously (less memory
    traffic for the many sites rejected on those alone). Returns (new count, points consumed)."""
    dims = walk.shape[1]
    nh = head.shape[1]
    for t in range(walk.shape[0]):
        if count == n_target:
            return count, t
        if near_old[t]:
            continue
        ok = True
        for i in range(count - 1, start - 1, -1):  # newest first: the walk is usually near them
            acc = 0.0
            for d in range(nh):
                diff = walk[t, d] - head[i, d]
                acc += diff * diff
            if acc > r2:
                continue
            for d in range(nh, dims):
                diff = walk[t, d] - sites[i, d]
                acc += diff * diff
                if acc > r2:
                    break
            if acc <= r2:
                ok = False
                break
        if ok:
            for d in range(dims):
                sites[count, d] = walk[t, d]
            for d in range(nh):
                head[count, d] = walk[t, d]
            count += 1
    return count, walk.shape[0]


def grown_by_radius(n_sites: int, dims: int, rng: np.random.Generator,
                    radius_scale: float = 0.5, step_ratio: float = 0.5,
                    max_steps_per_site: int = 2000) -> np.ndarray:
    """n_sites sites grown by the radius rule along a reflecting random walk (module docstring).

    Raises RuntimeError when the walk needs more than max_steps_per_site * n_sites steps (r too
    large for the cube to hold n_sites sites)."""
    r = radius_scale * n_sites ** (-1.0 / dims)
    step = step_ratio * r
    sites = np.empty((n_sites, dims))
    head = np.empty((n_sites, min(dims, 4)))
    u = rng.random(dims)
    count, tree_n, tree = 0, 0, None
    # A k-d tree over older sites (rebuilt every `rebuild` new ones) plus a scan of the newer.
    chunk, rebuild = 1024, 4096
    steps_taken = 0
    while count < n_sites:
        if steps_taken > max_steps_per_site * n_sites:
            raise RuntimeError(f"radius arrangement: {count} of {n_sites} sites after "
                               f"{steps_taken} walk steps in {dims} dimensions (r = {r:.4g})")
        dirs = rng.standard_normal((chunk, dims))
        dirs *= step / np.linalg.norm(dirs, axis=1, keepdims=True)
        path = u + np.cumsum(dirs, axis=0)
        walk = _triangle(path)
        if tree is None:
            near_old = np.zeros(chunk, dtype=np.bool_)
        else:
            dist, _ = tree.query(walk, k=1, distance_upper_bound=r * (1 + 1e-12), workers=1)
            near_old = dist <= r
        count, used = _accept_chunk(walk, near_old, sites, head, tree_n, count, n_sites, r * r)
        steps_taken += used
        u = path[used - 1] if used else u
        if count - tree_n >= rebuild and count < n_sites:
            tree_n = count
            tree = cKDTree(sites[:tree_n].copy())
    return sites


def make_sites(arrangement: str, n_sites: int, dims: int, rng: np.random.Generator,
               angle: float = 30.0, jitter: float = 0.25, radius_scale: float = 0.5,
               step_ratio: float = 0.5) -> np.ndarray:
    """(n_sites, dims) float64 sites of one arrangement (module docstring); units: the cube."""
    if arrangement not in ARRANGEMENTS:
        raise ValueError(f"nn.arrangement={arrangement!r}: allowed {' | '.join(ARRANGEMENTS)}")
    if n_sites < 1 or dims < 1:
        raise ValueError(f"n_sites={n_sites} and dims={dims} must be >= 1")
    if arrangement == "uniform":
        return rng.random((n_sites, dims))
    if arrangement == "radius":
        return grown_by_radius(n_sites, dims, rng, radius_scale, step_ratio)
    sites = lattice(n_sites, dims, rng)
    if arrangement == "rotated":
        return rotate_pairs(sites, angle)
    if arrangement == "jittered":
        half = jitter / lattice_divisions(n_sites, dims)
        return sites + rng.uniform(-half, half, size=sites.shape)
    return sites


def make_queries(kind: str, n_queries: int, sites: np.ndarray,
                 rng: np.random.Generator) -> np.ndarray:
    """(n_queries, D) float64 query points of one kind (module docstring)."""
    if kind not in QUERY_KINDS:
        raise ValueError(f"nn.query_kind={kind!r}: allowed {' | '.join(QUERY_KINDS)}")
    n, dims = sites.shape
    if kind == "uniform":
        return rng.random((n_queries, dims))
    scale = 0.5 * median_spacing(sites, rng) / math.sqrt(dims)
    pick = rng.integers(0, n, size=n_queries)
    return sites[pick] + rng.normal(0.0, scale, size=(n_queries, dims))
