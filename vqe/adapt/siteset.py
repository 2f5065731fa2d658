"""The site set an adaptive controller hands to the runner when it changes the VQEs.

A :class:`SiteSet` replaces the value store's sites, Q rows, origins and stages at once, between
two kernel chunks. ``keep`` says where each new row came from, so the runner can carry per-row
data it owns (visit counts) and the controller can rename rows it has carried.
:func:`appended` is the set an addition makes: the rows kept, then the VQEs it added.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vqe.result import ORIGIN_ADDED

from .compiled.site_rows import added_rows


@dataclass
class SiteSet:
    """sites: (S, D) float64 in observation units; q: (S, A) float64 Q rows; origin: (S,) int8
    vqe.result ORIGIN_* codes; stage: (S,) int16 adaptation stage that created the site
    (0 = the temporary lattice); keep: (S,) int64 row of the previous set each row continues,
    -1 for a new row (added, or merged from two rows)."""

    sites: np.ndarray
    q: np.ndarray
    origin: np.ndarray
    stage: np.ndarray
    keep: np.ndarray

    def __post_init__(self):
        self.sites = np.ascontiguousarray(self.sites, np.float64)
        self.q = np.ascontiguousarray(self.q, np.float64)
        self.origin = np.ascontiguousarray(self.origin, np.int8)
        self.stage = np.ascontiguousarray(self.stage, np.int16)
        self.keep = np.ascontiguousarray(self.keep, np.int64)
        s = self.sites.shape[0]
        if not (self.q.shape[0] == self.origin.shape[0] == self.stage.shape[0]
                == self.keep.shape[0] == s):
            raise ValueError("SiteSet arrays must all have one row per site")

    def __len__(self) -> int:
        return int(self.sites.shape[0])

    def old_to_new(self, n_old: int) -> np.ndarray:
        """(n_old,) new row of each old row, -1 when it was removed or merged."""
        out = np.full(n_old, -1, np.int64)
        kept = self.keep >= 0
        out[self.keep[kept]] = np.flatnonzero(kept)
        return out

    def carry(self, per_row_old: np.ndarray, fill=0) -> np.ndarray:
        """Per-row data of the old set carried to the new rows (``fill`` for new rows)."""
        per_row_old = np.asarray(per_row_old)
        out = np.full((len(self),) + per_row_old.shape[1:], fill, per_row_old.dtype)
        kept = self.keep >= 0
        out[kept] = per_row_old[self.keep[kept]]
        return out


def appended(sites, q, origin, stage, keep, new_sites, new_q, new_stage: int,
             fast: bool = True) -> SiteSet:
    """The site set of rows ``sites``, ``q``, ``origin``, ``stage``, ``keep`` (as a SiteSet's)
    with the VQEs ``new_sites`` (K, D) and their Q rows ``new_q`` (K, A) appended (origin
    ORIGIN_ADDED, stage ``new_stage``, keep -1). fast: the arrays by
    ``vqe.adapt.compiled.site_rows.added_rows`` (copies: exact), else by its twin
    :func:`appended_reference`."""
    if not fast:
        return appended_reference(sites, q, origin, stage, keep, new_sites, new_q, new_stage)
    return SiteSet(*added_rows(np.ascontiguousarray(sites, np.float64),
                               np.ascontiguousarray(q, np.float64),
                               np.ascontiguousarray(origin, np.int8),
                               np.ascontiguousarray(stage, np.int16),
                               np.ascontiguousarray(keep, np.int64),
                               np.ascontiguousarray(new_sites, np.float64),
                               np.ascontiguousarray(new_q, np.float64), int(new_stage)))


def appended_reference(sites, q, origin, stage, keep, new_sites, new_q,
                       new_stage: int) -> SiteSet:
    """numpy twin of :func:`appended`."""
    k = new_sites.shape[0]
    return SiteSet(np.concatenate([sites, new_sites]), np.concatenate([q, new_q]),
                   np.concatenate([origin, np.full(k, ORIGIN_ADDED, np.int8)]),
                   np.concatenate([stage, np.full(k, new_stage, np.int16)]),
                   np.concatenate([keep, np.full(k, -1, np.int64)]))
