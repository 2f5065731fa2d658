"""Rotated lattices: the nearest site of a turned square lattice by arithmetic, certified.

A VQE lattice rotated by ``store.angle`` (docs/model.md §5.3; thesis 5.2.2, 5.3.2) is a lattice
in rotated coordinates: its sites, numbered k = i + m j (i, j in [0, m)), sit at the points
where the similarity map

    u = a x0 + b x1 + t0,    v = a x1 - b x0 + t1        (cell widths)

takes the values (i + 1/2, j + 1/2). The map's rows (a, b) and (-b, a) are orthogonal and of
equal length for any floats a, b, so in exact arithmetic it is a rotation and a scaling:
squared distances are w^2 (du^2 + dv^2) with w = 1 / sqrt(a^2 + b^2). They separate, so the
lattice site nearest a point is (clamp(floor u), clamp(floor v)) -- the clamp covers the
points beyond the lattice's square, whose corners a rotation carries out of the box and whose
points it brings into it. The store's own rule (docs/model.md §5.3: Euclidean, ties to the
lowest index) is evaluated in floating point, so the cell answers only where both agree
(:func:`lattice_cell`): where the computed (u, v) lies farther than ``margin`` from every
interior cell boundary (the integers 1 .. m - 1) and within [-m, 2m] (a region holding the
box). Elsewhere (a point that close to an edge, or on it, where sites tie) the candidate grid
answers, as it does for every other set. Both give the same row on every query.

The margin (:func:`lattice_frame`, in cell widths) is 4 times the sum of

- the rounding of the computed (u, v) against the exact map of the float query:
  ``eq = 3.03 u_r (|a| X + |b| X + |t|)``, X the largest coordinate of the region, u_r = 2^-53;
- ``2 delta R + 2 delta^2 + gamma R^2``: the exact squared distances of the nearest lattice
  point and any other differ by at least 2 T (cell widths^2) for a point T from the nearest
  interior boundary; the sites are off their lattice points by at most delta = FRAME_TOL + eq
  (checked when the store is built, :func:`lattice_size`), which moves a squared distance by
  at most 2 delta R + delta^2 (R = 4 m + 2 bounds |du| + |dv| between the region and any
  site), and the loop's computed squared distances carry a relative error of at most
  gamma = 4.04 u_r (two differences, two squares, one sum), so the float comparison picks the
  nearest lattice point whenever T exceeds that sum; T >= (the computed distance) - eq.

For a 20 x 20 lattice it is 7e-10 cell widths (FRAME_TOL's term; the rounding terms are
~1e-12), so the candidate grid answers about 3 queries in 10^9. The rows need no map: the sets
this detects are whole lattices in row order (every site exists, inside the box or not), so
the cell's row is i + m j. A subset of a lattice (say, only the sites inside the box) would
need a dense map from (i, j) to the row, -1 where the site is absent and the grid answers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

FRAME_TOL = 1e-12  # cell widths: a site's largest computed offset from its lattice point
MAX_MARGIN = 1e-6  # cell widths: a larger bound refuses the set (never met: ~1e-9)
_U = 2.0**-53  # unit roundoff of float64


@njit(cache=True, inline="always")
def lattice_coords(x0, x1, a, b, t0, t1):
    """(u, v): the point (x0, x1) in the lattice's cell coordinates (its sites at half
    integers), computed in this order everywhere."""
    return a * x0 + b * x1 + t0, a * x1 - b * x0 + t1


@njit(cache=True)
def lattice_frame(sites, m):
    """(a, b, t0, t1, margin) of the m x m lattice (m >= 2) the sites are, in row order
    k = i + m j: the map of the module docstring from sites 0 and m - 1 (the i axis), with v
    the i axis turned +90 degrees, and the margin of its certificate (cell widths)."""
    p0x, p0y = sites[0, 0], sites[0, 1]
    ex = (sites[m - 1, 0] - p0x) / (m - 1)
    ey = (sites[m - 1, 1] - p0y) / (m - 1)
    w2 = ex * ex + ey * ey
    if not 0.0 < w2 < np.inf:  # coincident sites (or NaN, inf): no frame
        return np.nan, np.nan, np.nan, np.nan, np.inf
    a = ex / w2
    b = ey / w2
    t0 = 0.5 - (a * p0x + b * p0y)
    t1 = 0.5 - (a * p0y - b * p0x)
    # the region u, v in [-m, 2m] lies within 4 m + 1 cell widths of site 0
    big_x = max(abs(p0x), abs(p0y)) + (4.0 * m + 1.0) * math.sqrt(w2) * 1.01
    eq = 3.03 * _U * ((abs(a) + abs(b)) * big_x + max(abs(t0), abs(t1)))
    delta = FRAME_TOL + eq
    reach = 4.0 * m + 2.0 + 2.0 * delta
    gamma = 4.04 * _U
    margin = 4.0 * (eq + 2.0 * delta * reach + 2.0 * delta * delta + gamma * reach * reach)
    return a, b, t0, t1, margin


@njit(cache=True, inline="always")
def lattice_cell(x0, x1, a, b, t0, t1, m, margin):
    """Row i + m j of the site of an m x m rotated lattice nearest (x0, x1) when the
    certificate holds (module docstring), else -1 (NaN too). Scalars only: the turn loop
    inlines it without reference counting."""
    u, v = lattice_coords(x0, x1, a, b, t0, t1)
    if not (-m <= u <= 2 * m and -m <= v <= 2 * m):
        return -1
    edge = math.floor(u + 0.5)  # the nearest cell boundary; only 1 .. m - 1 separate sites
    if edge >= 1.0 and edge <= m - 1 and abs(u - edge) <= margin:
        return -1
    edge = math.floor(v + 0.5)
    if edge >= 1.0 and edge <= m - 1 and abs(v - edge) <= margin:
        return -1
    i = min(max(int(math.floor(u)), 0), m - 1)
    j = min(max(int(math.floor(v)), 0), m - 1)
    return i + m * j


@njit(cache=True)
def _on_frame(sites, m):
    """Whether every site k = i + m j lies within FRAME_TOL (computed) of its lattice point,
    with a finite margin below MAX_MARGIN."""
    a, b, t0, t1, margin = lattice_frame(sites, m)
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(t0) and math.isfinite(t1)
            and margin < MAX_MARGIN and (a != 0.0 or b != 0.0)):
        return False
    for k in range(m * m):
        u, v = lattice_coords(sites[k, 0], sites[k, 1], a, b, t0, t1)
        if not (abs(u - (k % m + 0.5)) <= FRAME_TOL and abs(v - (k // m + 0.5)) <= FRAME_TOL):
            return False
    return True


def lattice_size(sites: np.ndarray) -> int:
    """m when the sites are an m x m square lattice turned by any angle (2-D, m >= 2, row
    order k = i + m j, each site within FRAME_TOL cell widths of its lattice point), else 0."""
    sites = np.ascontiguousarray(sites, dtype=np.float64)
    count, dim = sites.shape
    m = math.isqrt(count)
    if dim != 2 or m < 2 or m * m != count:  # (NaN or inf sites fail _on_frame)
        return 0
    return m if _on_frame(sites, m) else 0


@njit(cache=True)
def lattice_nearest_batch(sites, m, points, out):
    """:func:`lattice_cell` for each point (the turn loop's arithmetic, for tests and
    benchmarks): out[k] = the certified row, or -1."""
    a, b, t0, t1, margin = lattice_frame(sites, m)
    for k in range(points.shape[0]):
        out[k] = lattice_cell(points[k, 0], points[k, 1], a, b, t0, t1, m, margin)
