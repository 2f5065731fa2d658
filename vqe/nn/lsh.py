"""Locality-sensitive hashing, E2LSH style (Datar et al. 2004; thesis 3.3.2): approximate search.

L tables; table l hashes a point x by K p-stable (Gaussian) projections
``h_lk(x) = floor((a_lk . x + b_lk) / w)``, a_lk ~ N(0, I_D), b_lk ~ U[0, w), and folds the K
integers into one 64-bit bucket key ``sum_k h_lk * m_lk`` (mod 2^64, m_lk random odd). Two
points at distance c share one projection's bucket with probability p(c) that falls with c/w,
so a site shares a whole table bucket with probability p(c)^K and some bucket with probability
1 - (1 - p(c)^K)^L. A folded-key collision of different K-tuples only adds candidates.

A query collects the sites of its L buckets and returns the nearest of them by exact
(canonical) distance, ties -> lowest index: always a true site index, never an invented point.
When no site shares any bucket (an empty candidate set) it does what ``fallback`` says:
``"brute"`` (default) scans every site, so the answer is the exact nearest; ``"none"`` returns -1.
``last_stats`` counts those fallbacks and the candidates examined, so the benchmark can report
the recall of hashing alone.

Bucket width: ``w = width * r_nn`` where r_nn is the median distance from up to 256 sampled
sites to their nearest other site, so the same ``width`` means the same thing at every density
and dimension. Everything random comes from the explicit ``seed``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.nn.base import NearestSite, as_points, as_sites
from vqe.nn.brute import median_spacing, sqdist

FALLBACKS = ("brute", "none")
_SAMPLE = 256  # sites sampled to estimate the nearest-neighbour spacing r_nn


@njit(cache=True)
def _keys_kernel(points, proj, offs, inv_w, mult, out):
    """out[l, q] = folded bucket key of points[q] in table l (uint64, wrapping arithmetic)."""
    n_tables, n_hash, dims = proj.shape
    for q in range(points.shape[0]):
        for l in range(n_tables):
            key = np.uint64(0)
            for k in range(n_hash):
                acc = offs[l, k]
                for d in range(dims):
                    acc += proj[l, k, d] * points[q, d]
                h = np.int64(np.floor(acc * inv_w))
                key += np.uint64(h) * mult[l, k]
            out[l, q] = key


@njit(cache=True)
def _query_kernel(sites, points, qkeys, sorted_keys, order, brute_fallback, out, n_cand):
    """Nearest candidate of each point (ties -> lowest index); see the module docstring."""
    n_tables = sorted_keys.shape[0]
    n = sites.shape[0]
    stamp = np.full(n, -1, dtype=np.int64)
    for q in range(points.shape[0]):
        best = np.inf
        best_i = -1
        seen = 0
        for l in range(n_tables):
            row = sorted_keys[l]
            key = qkeys[l, q]
            lo = np.searchsorted(row, key, side="left")
            hi = np.searchsorted(row, key, side="right")
            for j in range(lo, hi):
                i = order[l, j]
                if stamp[i] == q:
                    continue
                stamp[i] = q
                seen += 1
                dist = sqdist(sites, i, points, q)
                if dist < best or (dist == best and i < best_i):
                    best = dist
                    best_i = i
        n_cand[q] = seen
        if best_i < 0 and brute_fallback:
            for i in range(n):
                dist = sqdist(sites, i, points, q)
                if dist < best:
                    best = dist
                    best_i = i
        out[q] = best_i


class LSH(NearestSite):
    """E2LSH with ``tables`` (L) tables of ``hashes`` (K) projections, bucket width
    ``width`` x r_nn, random state from ``seed``. ``fallback``: "brute" | "none" (see module)."""

    name = "lsh"
    exact = False

    def __init__(self, tables: int = 16, hashes: int = 8, width: float = 4.0, seed: int = 0,
                 fallback: str = "brute") -> None:
        if tables < 1 or hashes < 1:
            raise ValueError(f"lsh tables={tables} and hashes={hashes} must be >= 1")
        if not width > 0.0:
            raise ValueError(f"lsh width={width} must be > 0")
        if fallback not in FALLBACKS:
            raise ValueError(f"lsh fallback={fallback!r}: allowed {' | '.join(FALLBACKS)}")
        self.tables, self.hashes, self.width = int(tables), int(hashes), float(width)
        self.seed, self.fallback = int(seed), fallback
        self._sites = None
        self.last_stats: dict[str, float] = {}

    def build(self, sites: np.ndarray) -> LSH:
        self._sites = sites = as_sites(sites)
        n, dims = sites.shape
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, n, dims]))
        self.r_nn = median_spacing(sites, rng, _SAMPLE)
        self.w = self.width * self.r_nn
        L, K = self.tables, self.hashes
        self._proj = rng.standard_normal((L, K, dims))
        self._offs = rng.uniform(0.0, self.w, size=(L, K))
        self._mult = rng.integers(0, 2**63, size=(L, K), dtype=np.uint64) * np.uint64(2) + \
            np.uint64(1)
        keys = np.empty((L, n), dtype=np.uint64)
        _keys_kernel(sites, self._proj, self._offs, 1.0 / self.w, self._mult, keys)
        itype = np.int32 if n < 2**31 else np.int64
        self._order = np.empty((L, n), dtype=itype)
        for l in range(L):  # one table at a time, sorting keys in place: small build peak
            perm = np.argsort(keys[l], kind="stable")
            self._order[l] = perm
            keys[l] = keys[l][perm]
        self._sorted = keys
        return self

    def query(self, points: np.ndarray) -> np.ndarray:
        self._require_built()
        points = as_points(points, self.dims)
        m = points.shape[0]
        qkeys = np.empty((self.tables, m), dtype=np.uint64)
        _keys_kernel(points, self._proj, self._offs, 1.0 / self.w, self._mult, qkeys)
        out = np.empty(m, dtype=np.int64)
        n_cand = np.empty(m, dtype=np.int64)
        _query_kernel(self._sites, points, qkeys, self._sorted, self._order,
                      self.fallback == "brute", out, n_cand)
        self.last_stats = {
            "fallback_frac": float(np.mean(n_cand == 0)) if m else 0.0,
            "candidates": float(np.mean(n_cand)) if m else 0.0,
        }
        return out

    @property
    def nbytes(self) -> int:
        if self._sites is None:
            return 0
        arrays = (self._sites, self._proj, self._offs, self._mult, self._order, self._sorted)
        return int(sum(a.nbytes for a in arrays))
