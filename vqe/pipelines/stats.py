"""Per-trial summaries and the statistics the figures and the claims report use.

The unit of replication is the trial (one seed): every interval is over trials, never over
episodes of one trial (episodes of a trial are not independent). Following rliable, a claim is a
number with an interval: a bootstrap percentile interval, resampling trials within each group
independently, from a fixed seed so that the report is the same bytes on every run.

Paired comparisons (common random numbers): trial k of every point of a sweep is seeded from
(sweep seed, k) alone (vqe.seeding), so trial k of two points shares its setup draws (which
ones: docs/interpretations.md, "Common random numbers"). :class:`Trials` carries a group's
per-trial values with those keys; :func:`pair` lines groups up by (sweep seed, trial), checking
that the recorded trial seeds agree, and refuses (:class:`Unpaired`) when they do not; a paired
bootstrap then resamples whole trials (the same k in every group) and the tests are the paired
t-test and a paired TOST.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats as sps

from .load import ok_rows

WINDOWS = ("all", "first25", "last25", "last")
BOOT = 5000  # bootstrap resamples
SEED = 20240601  # fixed: the report must not change between runs on the same records
LEVEL = 0.95
PAIR_KEYS = ("sweep_seed", "trial")  # what trial k of two points shares (vqe.seeding.trial_seed)


def window_mask(episode: pd.Series, n_episodes: int, window: str) -> pd.Series:
    """Which episodes a window keeps, for a run of ``n_episodes`` episodes (0-based index).

    all: every episode; first25 / last25: the first / last ceil(25 %) of the episodes (at least
    one); last: the final episode.
    """
    k = max(1, math.ceil(0.25 * n_episodes))
    if window == "all":
        return episode >= 0
    if window == "first25":
        return episode < k
    if window == "last25":
        return episode >= n_episodes - k
    if window == "last":
        return episode == n_episodes - 1
    raise ValueError(f"window={window!r}: allowed {', '.join(WINDOWS)}")


def per_trial(df: pd.DataFrame, by: Sequence[str], metric: str = "rewards",
              window: str = "all", how: str = "mean") -> pd.DataFrame:
    """One value per (by..., trial): ``how`` (mean | max | sum) of ``metric`` over ``window``.

    The window is taken per run point, from that point's number of episodes. Only trials that
    ran (status "ok") count. Columns: ``by`` + ``run_key``, ``trial``, ``value``, and the
    trial's ``sweep_seed`` and ``seed`` (null where the records lack them) that pair it
    (:func:`pair`); rows ordered by ``by``, trial and value, never by run_key, so that a
    bootstrap over a group pooling several run points draws the same resamples whatever the
    keys are (vqe.records.keys).
    """
    df = ok_rows(df)
    by = list(by)
    if df.empty:
        return pd.DataFrame(columns=by + ["run_key", "trial", "value", "sweep_seed", "seed"])
    parts = []
    for _, run in df.groupby("run_key", sort=False):
        n_ep = int(run["episode"].max()) + 1
        parts.append(run[window_mask(run["episode"], n_ep, window)])
    kept = pd.concat(parts)
    kept = kept.assign(**{c: kept[c] if c in kept else np.nan for c in ("sweep_seed", "seed")})
    out = (kept.groupby(by + ["run_key", "trial"], dropna=False)
           .agg(value=(metric, how), sweep_seed=("sweep_seed", "first"), seed=("seed", "first"))
           .reset_index())
    return out.sort_values(by + ["trial", "value"], kind="stable").reset_index(drop=True)


class Unpaired(ValueError):
    """Two groups cannot be compared trial by trial; the message says why."""


@dataclass(frozen=True)
class Trials:
    """One compared group: its per-trial values and the keys that pair them.

    ``values`` holds one value per (run point, trial), what an unpaired analysis resamples.
    ``blocks`` holds one row per pairing key (sweep_seed, trial), indexed by it: ``value``, the
    mean over the group's run points of that trial (one point: its value), and ``seed``, the
    trial's recorded seed; None when the group cannot be paired, ``why`` says why (a key not
    recorded, or run points holding different trials, so that a block mean would average
    different points).
    """

    values: np.ndarray
    blocks: pd.DataFrame | None = None
    why: str = "no pairing keys"

    def __len__(self) -> int:
        return len(self.values)

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.values, dtype=dtype)

    @classmethod
    def of(cls, table: pd.DataFrame) -> Trials:
        """The group of the rows of a :func:`per_trial` table."""
        values = table["value"].to_numpy(float)
        if table.empty:
            return cls(values, None, "no records")
        missing = [c for c in (*PAIR_KEYS, "seed") if c not in table or table[c].isna().any()]
        if missing:
            return cls(values, None, f"{', '.join(missing)} not recorded")
        points = table.groupby("run_key", sort=False)
        keysets = {tuple(sorted(zip(g["sweep_seed"], g["trial"], strict=True))) for _, g in points}
        if len(keysets) > 1:
            return cls(values, None, "the group's run points hold different trials")
        seeds = table.groupby(list(PAIR_KEYS))["seed"].nunique()
        if (seeds > 1).any():
            return cls(values, None, f"trial seeds differ within (sweep seed, trial) "
                                     f"{seeds[seeds > 1].index[0]}")
        blocks = table.groupby(list(PAIR_KEYS), sort=True).agg(value=("value", "mean"),
                                                                seed=("seed", "first"))
        return cls(values, blocks, "")


EMPTY = Trials(np.zeros(0), None, "no records")


def groups_of(table: pd.DataFrame, key: str) -> dict:
    """The groups of a per_trial table split by one column: {level: Trials}, levels sorted.

    The one way the chapters cut a per_trial table into compared groups, so that every group
    keeps the keys :func:`pair` needs (``np.asarray(group)`` is its values)."""
    return {k: Trials.of(g) for k, g in table.groupby(key, sort=True)}


def select(table: pd.DataFrame, **where) -> Trials:
    """The group of the rows of a per_trial table whose columns equal the given values (numbers
    compared with np.isclose): ``select(table, store="qblock", dims=4)``."""
    mask = np.ones(len(table), dtype=bool)
    for col, value in where.items():
        if isinstance(value, int | float | np.number) and not isinstance(value, bool):
            mask &= np.isclose(pd.to_numeric(table[col], errors="coerce").to_numpy(float), value)
        else:
            mask &= (table[col] == value).to_numpy()
    return Trials.of(table[mask])


def pair(groups: Sequence[Trials]) -> np.ndarray:
    """The groups lined up trial by trial: an (n_pairs, n_groups) array, rows in key order.

    Raises :class:`Unpaired` unless every group has blocks over the same (sweep seed, trial)
    keys and, at every key, the same recorded trial seed (equal keys give equal seeds,
    vqe.seeding.trial_seed; a mismatch means the records do not share their random setup)."""
    for g in groups:
        if not isinstance(g, Trials) or g.blocks is None:
            raise Unpaired(getattr(g, "why", "") or "no pairing keys")
    first = groups[0].blocks
    for g in groups[1:]:
        if not g.blocks.index.equals(first.index):
            raise Unpaired("the groups hold different (sweep seed, trial) keys")
        bad = g.blocks["seed"].to_numpy() != first["seed"].to_numpy()
        if bad.any():
            raise Unpaired(f"trial seeds differ at (sweep seed, trial) "
                           f"{tuple(int(v) for v in first.index[int(np.argmax(bad))])}")
    return np.column_stack([g.blocks["value"].to_numpy(float) for g in groups])


def mean_ci(values: np.ndarray, axis: int = 0, level: float = LEVEL) -> tuple:
    """Mean and Student-t interval of the mean along ``axis`` (NaN bounds for one value)."""
    values = np.asarray(values, float)
    n = np.sum(~np.isnan(values), axis=axis)
    m = np.nanmean(values, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        se = np.nanstd(values, axis=axis, ddof=1) / np.sqrt(n)
        half = sps.t.ppf(0.5 + level / 2, np.maximum(n - 1, 1)) * se
    half = np.where(n > 1, half, np.nan)
    return m, m - half, m + half


def bootstrap(groups: Sequence[np.ndarray], stat: Callable[[list], np.ndarray],
              n_boot: int = BOOT, seed: int = SEED, level: float = LEVEL,
              paired: bool = False) -> tuple:
    """Point estimate and percentile interval of ``stat`` of the groups' means.

    ``stat`` receives a list with one array of means per group (shape () for the estimate,
    (n_boot,) for the resamples) and returns the statistic; each group's trials are resampled
    with replacement independently, or, ``paired``, the groups being lined up trial by trial
    (:func:`pair`), the same trials in every group (a resample of whole trials).
    """
    rng = np.random.default_rng(seed)
    groups = [np.asarray(g, float) for g in groups]
    est = float(stat([g.mean() for g in groups]))
    if paired and len({len(g) for g in groups}) > 1:
        raise ValueError("a paired bootstrap needs groups of equal length (pipelines.stats.pair)")
    boots = []
    shared = rng.integers(0, len(groups[0]), size=(n_boot, len(groups[0]))) if paired else None
    for g in groups:
        idx = shared if paired else rng.integers(0, len(g), size=(n_boot, len(g)))
        boots.append(g[idx].mean(axis=1))
    dist = np.asarray(stat(boots), float)
    lo, hi = np.nanpercentile(dist, [50 * (1 - level), 50 * (1 + level)])
    return est, float(lo), float(hi), dist


def welch_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Welch t-test p-value of mean(a) == mean(b); exact 0/1 when both are constant."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    if np.var(a) == 0 and np.var(b) == 0:
        return 1.0 if a.mean() == b.mean() else 0.0
    with warnings.catch_warnings():  # near-constant groups: scipy warns, the p-value is fine
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(sps.ttest_ind(a, b, equal_var=False).pvalue)


def one_sample_p(d: np.ndarray, mu: float = 0.0) -> float:
    """Two-sided one-sample t-test p-value of mean(d) == mu (paired differences)."""
    d = np.asarray(d, float)
    if len(d) < 2:
        return float("nan")
    if np.var(d) == 0:
        return 1.0 if d.mean() == mu else 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(sps.ttest_1samp(d, mu).pvalue)


def paired_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided paired t-test p-value of mean(a - b) == 0, a and b lined up trial by trial
    (scipy.stats.ttest_rel; exact 0/1 when every difference is the same)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"paired values of unequal lengths {len(a)} and {len(b)}")
    return one_sample_p(a - b)


def paired_tost_p(a: np.ndarray, b: np.ndarray, margin: float) -> float:
    """Two one-sided paired t-tests of |mean(a - b)| < margin (absolute): the larger p.

    On the differences d = a - b (n - 1 degrees of freedom): H0 mean(d) <= -margin against
    mean(d) > -margin, and H0 mean(d) >= margin against mean(d) < margin."""
    d = np.asarray(a, float) - np.asarray(b, float)
    if len(d) < 2:
        return float("nan")
    se = d.std(ddof=1) / math.sqrt(len(d))
    if se == 0:
        return 0.0 if abs(d.mean()) < margin else 1.0
    p_low = sps.t.sf((d.mean() + margin) / se, len(d) - 1)
    p_high = sps.t.cdf((d.mean() - margin) / se, len(d) - 1)
    return float(max(p_low, p_high))


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of paired values: how much the pairing removes (NaN if constant)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 3 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def tost_p(a: np.ndarray, b: np.ndarray, margin: float) -> float:
    """Two one-sided Welch tests of |mean(a) - mean(b)| < margin (absolute): the larger p."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    diff = a.mean() - b.mean()
    se = math.sqrt(va + vb)
    if se == 0:
        return 0.0 if abs(diff) < margin else 1.0
    dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    p_low = sps.t.sf((diff + margin) / se, dof)  # H0: diff <= -margin
    p_high = sps.t.cdf((diff - margin) / se, dof)  # H0: diff >= +margin
    return float(max(p_low, p_high))


def spearman_p(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Spearman rank correlation of y with x and its two-sided p-value."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.all(y == y[0]) or np.all(x == x[0]):
        return float("nan"), float("nan")
    res = sps.spearmanr(x, y)
    return float(res.statistic), float(res.pvalue)


def bootstrap_p(dist: np.ndarray, target: float) -> float:
    """Two-sided bootstrap p-value of "the statistic equals target" (percentile method)."""
    dist = np.asarray(dist, float)
    dist = dist[~np.isnan(dist)]
    if dist.size == 0:
        return float("nan")
    tail = min(np.mean(dist <= target), np.mean(dist >= target))
    return float(min(1.0, max(2 * tail, 1 / dist.size)))


def slope_stat(levels: Sequence[float], counts: Sequence[int]) -> Callable[[list], np.ndarray]:
    """OLS slope of per-trial values on a level (noise, angle), as a function of level means.

    With the number of trials per level fixed, the slope over all trial points equals the
    count-weighted regression of the level means on the levels.
    """
    x = np.asarray(levels, float)
    w = np.asarray(counts, float)
    xc = x - np.sum(w * x) / np.sum(w)
    denom = np.sum(w * xc**2)

    def stat(means: list) -> np.ndarray:
        return sum(wi * xi * np.asarray(m) for wi, xi, m in zip(w, xc, means, strict=True)) / denom

    return stat
