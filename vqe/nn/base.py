"""The interface every nearest-site method implements (thesis 3.3, docs/model.md §5).

A method is built once on a fixed site set and then answers batches of queries::

    index = BruteForce().build(sites)   # sites: (N, D) float64, observation units
    rows = index.query(points)          # points: (M, D) -> (M,) int64 site indices
    index.nbytes                        # bytes held by the structure's own arrays

"Nearest" is Euclidean with ties going to the lowest site index, the rule the VQE store uses.
Distances are compared as squared distances summed over dimensions in index order
(:func:`vqe.nn.brute.sqdist`), so every exact method returns bit-for-bit the same index as brute
force, even on exact ties. An approximate method (``exact = False``) returns true site indices
only, but not necessarily the nearest one.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np


def as_sites(sites: np.ndarray) -> np.ndarray:
    """An owned, C-contiguous float64 copy of an (N, D) site array with N >= 1, D >= 1."""
    arr = np.array(sites, dtype=np.float64, order="C", copy=True)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"sites must be an (N, D) array with N, D >= 1; got shape {arr.shape}")
    if not (np.isfinite(arr.min()) and np.isfinite(arr.max())):  # no (N, D) temporary
        raise ValueError("sites must be finite (no NaN or inf)")
    return arr


def as_points(points: np.ndarray, dims: int) -> np.ndarray:
    """A C-contiguous float64 view (or copy) of an (M, dims) query array."""
    arr = np.ascontiguousarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != dims:
        raise ValueError(f"points must be an (M, {dims}) array; got shape {arr.shape}")
    return arr


class NearestSite(abc.ABC):
    """A nearest-site search structure over a fixed set of sites.

    Subclasses set ``name`` (the ``nn.method`` value that selects them) and ``exact``.
    """

    name: ClassVar[str]
    exact: ClassVar[bool]

    @abc.abstractmethod
    def build(self, sites: np.ndarray) -> NearestSite:
        """Index ``sites`` ((N, D) float64, N >= 1); return ``self``. Replaces any earlier build."""

    @abc.abstractmethod
    def query(self, points: np.ndarray) -> np.ndarray:
        """(M,) int64 index of the nearest site of each of the (M, D) ``points``."""

    @property
    @abc.abstractmethod
    def nbytes(self) -> int:
        """Bytes held by the built structure (its arrays, including its copy of the sites)."""

    @property
    def n_sites(self) -> int:
        return int(self._sites.shape[0])

    @property
    def dims(self) -> int:
        return int(self._sites.shape[1])

    @property
    def sites(self) -> np.ndarray:
        """The (N, D) sites as indexed (read-only view)."""
        view = self._sites.view()
        view.flags.writeable = False
        return view

    def _require_built(self) -> None:
        if getattr(self, "_sites", None) is None:
            raise RuntimeError(f"{type(self).__name__}.query called before build(sites)")
