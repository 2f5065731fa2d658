"""Nearest-site search methods compared in chapter 3 (thesis 3.3) behind one interface.

``make_method(name, **params).build(sites).query(points) -> (M,) int64``; see
:class:`vqe.nn.base.NearestSite`. Methods: ``brute`` (exact reference), ``kdtree`` (scipy's
cKDTree, exact), ``grid`` (the project's own bucket grid, ``vqe.nn.grid.GridIndex``, exact) and
``lsh`` (E2LSH, approximate), ``ann`` ((1 + eps)-approximate k-d tree search).
:mod:`vqe.nn.bench` measures them on :mod:`vqe.nn.sites`.
"""

from __future__ import annotations

from vqe.nn.base import NearestSite
from vqe.nn.brute import BruteForce
from vqe.nn.grid import Grid
from vqe.nn.kdtree import ApproxKDTree, KDTree
from vqe.nn.lsh import LSH

METHODS: dict[str, type[NearestSite]] = {
    cls.name: cls for cls in (BruteForce, KDTree, Grid, LSH, ApproxKDTree)
}


def make_method(name: str, **params) -> NearestSite:
    """An unbuilt method by its ``nn.method`` name; ``params`` go to its constructor."""
    if name not in METHODS:
        raise ValueError(f"nn.method={name!r}: allowed {' | '.join(METHODS)}")
    return METHODS[name](**params)


__all__ = ["METHODS", "NearestSite", "make_method", "ApproxKDTree", "BruteForce", "KDTree",
           "Grid", "LSH"]
