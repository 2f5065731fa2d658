"""Columns the pipelines derive from the swept parameters (one definition each, used everywhere).

- ``dims``: observation dimensions of a bait-world run, 2 x env.n_baits (docs/model.md §3.5).
- ``method``: the store family compared in chapters 4, 6, 7: "lattice" (Q-Table, Q-Block or a
  VQE lattice), "radius", "addition", "integration".
- ``offset``: chapter 5's misalignment between the VQE lattice and the action directions,
  |VQE angle - action angle| folded into [0, 180 / N] with the period 360 / N of the N action
  directions (an action set turned by 360 / N is the same set), so that the thesis's "45 degrees
  out of alignment" (N = 4), "60" (N = 3) and "30" (N = 6) are all the largest offset.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

LATTICE_STORES = ("lattice", "qblock", "vqe")


def param(df: pd.DataFrame, key: str, default=np.nan) -> pd.Series:
    """A parameter column, or ``default`` everywhere when the sweep did not vary it."""
    if key in df:
        return df[key]
    return pd.Series(default, index=df.index)


def with_dims(df: pd.DataFrame) -> pd.DataFrame:
    """Add ``dims`` (bait world: 2 per bait area; default one bait area -> 2)."""
    out = df.copy()
    if "dims" not in out or out["dims"].isna().all():
        out["dims"] = 2 * pd.to_numeric(param(df, "env_n_baits", 1), errors="coerce").fillna(1)
    return out


def method_of(store_name) -> str:
    """The store family of a ``store.name`` value."""
    name = str(store_name)
    return "lattice" if name in LATTICE_STORES else name


def with_method(df: pd.DataFrame) -> pd.DataFrame:
    """Add ``method`` from ``store.name`` (absent: "lattice")."""
    out = df.copy()
    out["method"] = param(df, "store_name", "lattice").map(method_of)
    return out


def fold_offset(vqe_angle, action_angle, n_actions) -> np.ndarray:
    """|VQE angle - action angle| folded into [0, 180 / N] (degrees)."""
    period = 360.0 / np.asarray(n_actions, float)
    d = np.mod(np.asarray(vqe_angle, float) - np.asarray(action_angle, float), period)
    return np.round(np.minimum(d, period - d), 6)


def with_offset(df: pd.DataFrame) -> pd.DataFrame:
    """Add ``offset`` from store.angle, env.action_angle and env.n_actions (defaults 0, 0, 4)."""
    out = df.copy()
    out["offset"] = fold_offset(param(df, "store_angle", 0.0).astype(float),
                                param(df, "env_action_angle", 0.0).astype(float),
                                param(df, "env_n_actions", 4).astype(float))
    return out
