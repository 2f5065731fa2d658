"""What one trial returns: a per-episode table and a final snapshot of the value store.

Workers return these small objects; only the sweep driver writes records (Parquet, MLflow).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Where a state (a Q row) came from; stored in Snapshot.origin (int8).
ORIGIN_CELL = 0  # a lattice cell (Q-Table or Q-Block); its "site" is the cell centre
ORIGIN_ARRANGED = 1  # a VQE placed by the arrangement (lattice / rotated / jittered / random)
ORIGIN_RADIUS = 2  # created by the radius rule (thesis 4.3)
ORIGIN_TEMPORARY = 3  # a temporary lattice point of the addition method (thesis 6.3.1)
ORIGIN_ADDED = 4  # added by the addition method (chapter 6)
ORIGIN_MERGED = 5  # produced by integration (chapter 7)
ORIGIN_NAMES = ("cell", "arranged", "radius", "temporary", "added", "merged")

# Columns of TrialResult.episodes, in order, with their dtypes.
EPISODE_COLUMNS = {
    "episode": np.int32,  # 0-based episode index
    "rewards": np.int64,  # entries into a reward area during the episode (thesis "rewards")
    "wall_hits": np.int64,  # moves cancelled by the wall
    "n_states": np.int64,  # states (Q rows) held at the end of the episode
    "store_bytes": np.int64,  # bytes held by the value store's arrays at the end of the episode
    "seconds": np.float64,  # wall-clock seconds of the episode (the only non-deterministic column)
}


@dataclass
class Snapshot:
    """The value store at the end of a trial, for partition pictures (docs/model.md §10).

    sites: (S, D) float64 in observation units (for lattice stores, the centres of the cells held);
    q: (S, A) float64 Q rows; visits: (S,) int64 turns spent in each state; origin: (S,) int8
    ORIGIN_* codes; stage: (S,) int16 adaptation stage that created the site (0 = initial).
    """

    sites: np.ndarray
    q: np.ndarray
    visits: np.ndarray
    origin: np.ndarray
    stage: np.ndarray
    obs_low: np.ndarray  # (D,) lower corner of the observation space
    obs_high: np.ndarray  # (D,) upper corner

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "sites": self.sites, "q": self.q, "visits": self.visits, "origin": self.origin,
            "stage": self.stage, "obs_low": self.obs_low, "obs_high": self.obs_high,
        }


@dataclass
class TrialResult:
    """Per-episode table (EPISODE_COLUMNS) and final snapshot of one trial."""

    trial: int
    seed: int  # the trial's derived seed (see vqe.seeding)
    episodes: dict[str, np.ndarray]
    snapshot: Snapshot
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # per-episode extras, e.g. merges

    def equals(self, other: TrialResult) -> bool:
        """Bit-identical outputs, ignoring the timing column."""
        keys = [k for k in self.episodes if k != "seconds"]
        same = all(np.array_equal(self.episodes[k], other.episodes[k]) for k in keys)
        a, b = self.snapshot.arrays(), other.snapshot.arrays()
        return same and all(np.array_equal(a[k], b[k]) for k in a)
