"""k-d tree: scipy's cKDTree, the modern counterpart of the thesis's MD-tree (thesis 3.3.1).

cKDTree is exact, but among equidistant sites it returns any one, and it sums squared
differences in its own order. To return exactly what brute force returns, a query asks the
tree for its two nearest sites; where the second is within a relative 1e-9 of the first (a tie
or a near-tie), it collects every site within that radius and re-ranks them with the canonical
distance (:func:`vqe.nn.brute.rerank_kernel`), ties -> lowest index. 1e-9 is far above the
rounding difference of two summation orders (about D * 2.2e-16 relative, D <= 40), so the
re-ranked set always contains the canonical nearest site. On inputs without near-ties the cost
over a plain ``query(k=1)`` is one extra neighbour per query.

Memory (``nbytes``): the sites, the permutation of site indices, and the tree's nodes, at
``NODE_BYTES`` each (the size of scipy's C++ ``ckdtreenode``: ten 8-byte fields). The node
array lives outside numpy, so this count is checked against resident memory in the benchmark
(:mod:`vqe.nn.memory`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from vqe.nn.base import NearestSite, as_points, as_sites
from vqe.nn.brute import rerank_kernel

NODE_BYTES = 80  # sizeof(ckdtreenode) in scipy/spatial/ckdtree/src/ckdtree_decl.h (64-bit)
TIE_RTOL = 1e-9  # relative distance within which two sites are re-ranked canonically


class KDTree(NearestSite):
    """Exact search with scipy's cKDTree (single worker), ties -> lowest index.

    leafsize: sites per leaf (scipy's default 16). Built balanced with compact nodes.
    """

    name = "kdtree"
    exact = True

    def __init__(self, leafsize: int = 16) -> None:
        if leafsize < 1:
            raise ValueError(f"leafsize={leafsize} must be >= 1")
        self.leafsize = int(leafsize)
        self._sites = None
        self._tree = None

    def build(self, sites: np.ndarray) -> KDTree:
        self._sites = as_sites(sites)
        # copy_data=False: the tree keeps a reference to our copy rather than a second one.
        self._tree = cKDTree(self._sites, leafsize=self.leafsize, balanced_tree=True,
                             compact_nodes=True, copy_data=False)
        return self

    def query(self, points: np.ndarray) -> np.ndarray:
        self._require_built()
        points = as_points(points, self.dims)
        m = points.shape[0]
        if self.n_sites == 1:
            return np.zeros(m, dtype=np.int64)
        dist, idx = self._tree.query(points, k=2, workers=1)
        out = idx[:, 0].astype(np.int64)
        radius = dist[:, 0] * (1.0 + TIE_RTOL)
        rows = np.flatnonzero(dist[:, 1] <= radius)
        if rows.size:
            balls = self._tree.query_ball_point(points[rows], r=radius[rows], workers=1,
                                                return_sorted=False)
            lengths = np.fromiter((len(b) for b in balls), dtype=np.int64, count=rows.size)
            offsets = np.zeros(rows.size + 1, dtype=np.int64)
            np.cumsum(lengths, out=offsets[1:])
            cand = np.fromiter((i for b in balls for i in b), dtype=np.int64,
                               count=int(offsets[-1]))
            rerank_kernel(self._sites, points, rows.astype(np.int64), cand, offsets, out)
        return out

    @property
    def nbytes(self) -> int:
        if self._tree is None:
            return 0
        t = self._tree
        own = self._sites.nbytes + t.indices.nbytes + t.maxes.nbytes + t.mins.nbytes
        if not np.shares_memory(t.data, self._sites):
            own += t.data.nbytes
        return int(own + t.size * NODE_BYTES)


class ApproxKDTree(KDTree):
    """(1 + eps)-approximate k-d tree search, the idea of Arya and Mount's ANN (thesis 3.3.3):
    the returned site is at most (1 + eps) times farther than the nearest. Ties are whatever
    cKDTree returns (not re-ranked): this is an approximate method."""

    name = "ann"
    exact = False

    def __init__(self, leafsize: int = 16, eps: float = 1.0) -> None:
        super().__init__(leafsize)
        if not eps >= 0.0:
            raise ValueError(f"ann eps={eps} must be >= 0")
        self.eps = float(eps)

    def query(self, points: np.ndarray) -> np.ndarray:
        self._require_built()
        points = as_points(points, self.dims)
        _, idx = self._tree.query(points, k=1, eps=self.eps, workers=1)
        return np.asarray(idx, dtype=np.int64)
