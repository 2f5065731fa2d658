"""Per-trial summaries and the statistics the figures and the claims report use.

The unit of replication is the trial (one seed): every interval is over trials, never over
episodes of one trial (episodes of a trial are not independent). Following rliable, a claim is a
number with an interval: a bootstrap percentile interval, resampling trials within each group
independently, from a fixed seed so that the report is the same bytes on every run.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd
from scipy import stats as sps

from .load import ok_rows

WINDOWS = ("all", "first25", "last25", "last")
BOOT = 5000  # bootstrap resamples
SEED = 20240601  # fixed: the report must not change between runs on the same records
LEVEL = 0.95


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
    ran (status "ok") count. Columns: ``by`` + ``run_key``, ``trial``, ``value``; rows ordered
    by ``by``, trial and value, never by run_key, so that a bootstrap over a group pooling
    several run points draws the same resamples whatever the keys are (vqe.records.keys).
    """
    df = ok_rows(df)
    by = list(by)
    if df.empty:
        return pd.DataFrame(columns=by + ["run_key", "trial", "value"])
    parts = []
    for _, run in df.groupby("run_key", sort=False):
        n_ep = int(run["episode"].max()) + 1
        parts.append(run[window_mask(run["episode"], n_ep, window)])
    kept = pd.concat(parts)
    out = (kept.groupby(by + ["run_key", "trial"], dropna=False)[metric].agg(how)
           .rename("value").reset_index())
    return out.sort_values(by + ["trial", "value"], kind="stable").reset_index(drop=True)


def groups_of(table: pd.DataFrame, key: str) -> dict:
    """Per-trial values of a per_trial table split by one column: {level: array}."""
    return {k: g["value"].to_numpy(float) for k, g in table.groupby(key, sort=True)}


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
              n_boot: int = BOOT, seed: int = SEED, level: float = LEVEL) -> tuple:
    """Point estimate and percentile interval of ``stat`` of the groups' means.

    ``stat`` receives a list with one array of means per group (shape () for the estimate,
    (n_boot,) for the resamples) and returns the statistic; each group's trials are resampled
    with replacement independently.
    """
    rng = np.random.default_rng(seed)
    groups = [np.asarray(g, float) for g in groups]
    est = float(stat([g.mean() for g in groups]))
    boots = []
    for g in groups:
        idx = rng.integers(0, len(g), size=(n_boot, len(g)))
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
