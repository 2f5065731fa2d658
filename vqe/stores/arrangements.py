"""Site arrangements of the VQE store (thesis chapter 5, docs/model.md §5).

All functions return (S, D) float64 arrays in observation units; site k of an n^D lattice has
coordinates (i_0, i_1, ...) with k = sum_d i_d * n^d (dimension 0 fastest), matching the
Q-Table's cell order.
"""

from __future__ import annotations

import math

import numpy as np


def lattice_sites(n: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Centres of the n^D cells of an n-per-dimension grid over the box [lo, hi]."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    dim = lo.shape[0]
    width = (hi - lo) / n
    idx = np.indices((n,) * dim).reshape(dim, -1)[::-1].T  # dimension 0 fastest
    return lo + (idx + 0.5) * width


LATTICE_TOLERANCE = 1e-12  # cell widths: lattice_of's bound on a site's offset from its centre


def lattice_of(sites: np.ndarray) -> tuple[np.ndarray, np.ndarray, int] | None:
    """The lattice the sites are the cell centres of, the inverse of :func:`lattice_sites`:
    (lo, cells per unit 1 / width, n) when the S sites are, in order, the centres of an n^D
    grid (n >= 2, S = n^D, dimension 0 fastest) to within LATTICE_TOLERANCE of a cell width;
    None for any other set. The turn loop then finds a cell arithmetically (the polar
    shortcut, ``vqe.kernels.polar``): a site's nearest points are its cell."""
    sites = np.asarray(sites, dtype=np.float64)
    count, dim = sites.shape
    n = int(round(count ** (1.0 / dim))) if count > 0 and dim > 0 else 0
    if n < 2 or n**dim != count:
        return None
    width = (sites[-1] - sites[0]) / (n - 1)
    if not np.all(width > 0.0):
        return None
    lo = sites[0] - 0.5 * width
    idx = np.indices((n,) * dim).reshape(dim, -1)[::-1].T  # dimension 0 fastest
    if np.max(np.abs(sites - (lo + (idx + 0.5) * width)) / width) > LATTICE_TOLERANCE:
        return None
    return lo, 1.0 / width, n


def rotate_sites(sites: np.ndarray, angle_deg: float, centre: np.ndarray) -> np.ndarray:
    """Rotate 2-D sites counter-clockwise by angle_deg about centre (thesis 5.2.2, 5.3.2)."""
    if sites.shape[1] != 2:
        raise ValueError(f"store.angle rotates 2-D lattices only; this space has {sites.shape[1]}")
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    rel = sites - centre
    out = np.empty_like(sites)
    out[:, 0] = centre[0] + c * rel[:, 0] - s * rel[:, 1]
    out[:, 1] = centre[1] + s * rel[:, 0] + c * rel[:, 1]
    return out


def jitter_sites(sites: np.ndarray, noise: float, rng: np.random.Generator) -> np.ndarray:
    """Add U(-noise, noise) to every coordinate ("random noise of flat distribution", 5.2.1)."""
    return sites + rng.uniform(-noise, noise, size=sites.shape)


def random_sites(count: int, lo: np.ndarray, hi: np.ndarray,
                 rng: np.random.Generator) -> np.ndarray:
    """count sites uniform in the box [lo, hi] (thesis Fig. 3.2)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    return lo + rng.random((count, lo.shape[0])) * (hi - lo)


def arranged_sites(n: int, lo, hi, arrangement: str, angle: float, noise: float,
                   rng: np.random.Generator) -> np.ndarray:
    """The VQE store's initial sites: lattice, then rotation, then jitter (docs/model.md §5)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if arrangement == "random":
        return random_sites(n ** lo.shape[0], lo, hi, rng)
    sites = lattice_sites(n, lo, hi)
    if angle % 360.0 != 0.0:
        sites = rotate_sites(sites, angle, (lo + hi) / 2.0)
    if noise > 0.0:
        sites = jitter_sites(sites, noise, rng)
    return sites
