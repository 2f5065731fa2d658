"""Exact answers for the pipelines' statistics and verdict rules (pipelines.stats, .claims)."""

import numpy as np
import pandas as pd
import pytest

from pipelines import claims, stats
from pipelines.derive import fold_offset


def _frame(values: dict[int, list[list[float]]]) -> pd.DataFrame:
    """Records of one experiment: {level: [[episode values of trial 0], [trial 1], ...]}."""
    rows = []
    for level, trials in values.items():
        for t, eps in enumerate(trials):
            for e, v in enumerate(eps):
                rows.append({"experiment": "x", "run_key": f"k{level}", "trial": t, "episode": e,
                             "rewards": v, "status": "ok", "level": level})
    return pd.DataFrame(rows)


def test_windows_keep_the_first_and_last_quarter():
    ep = pd.Series(range(20))
    assert list(ep[stats.window_mask(ep, 20, "first25")]) == [0, 1, 2, 3, 4]
    assert list(ep[stats.window_mask(ep, 20, "last25")]) == [15, 16, 17, 18, 19]
    assert list(ep[stats.window_mask(ep, 20, "last")]) == [19]
    three = pd.Series(range(3))
    assert list(three[stats.window_mask(three, 3, "last25")]) == [2]  # at least one episode
    with pytest.raises(ValueError, match="window"):
        stats.window_mask(ep, 20, "middle")


def test_per_trial_means_over_the_window_and_skips_failed_trials():
    df = _frame({1: [[0, 0, 4, 8], [2, 2, 2, 2]]})
    df.loc[len(df)] = {"experiment": "x", "run_key": "k1", "trial": 2, "episode": 0,
                       "rewards": np.nan, "status": "refused", "level": 1}
    out = stats.per_trial(df, ["level"], "rewards", "last25")
    assert out["trial"].tolist() == [0, 1]
    assert out["value"].tolist() == [8.0, 2.0]
    assert stats.per_trial(df, ["level"], "rewards", "all")["value"].tolist() == [3.0, 2.0]


def test_bootstrap_of_constant_groups_is_exact():
    est, lo, hi, _ = stats.bootstrap([np.full(5, 3.0), np.full(4, 1.0)],
                                     lambda m: np.asarray(m[0]) - np.asarray(m[1]))
    assert (est, lo, hi) == (2.0, 2.0, 2.0)


def test_bootstrap_is_deterministic():
    g = [np.arange(10.0), np.arange(10.0) * 2]
    a = stats.bootstrap(g, lambda m: np.asarray(m[1]) - np.asarray(m[0]))[:3]
    b = stats.bootstrap(g, lambda m: np.asarray(m[1]) - np.asarray(m[0]))[:3]
    assert a == b
    assert a[1] < 4.5 < a[2]


def test_slope_stat_equals_least_squares_over_trials():
    rng = np.random.default_rng(3)
    levels = [0.0, 1.0, 2.5, 4.0]
    groups = [rng.normal(10 - 2 * x, 1, size=n) for x, n in zip(levels, (3, 5, 4, 6), strict=True)]
    x = np.concatenate([[lv] * len(g) for lv, g in zip(levels, groups, strict=True)])
    expected = np.polyfit(x, np.concatenate(groups), 1)[0]
    got = stats.slope_stat(levels, [len(g) for g in groups])([g.mean() for g in groups])
    assert got == pytest.approx(expected, rel=1e-12)


def test_tests_on_constant_groups():
    assert stats.welch_p(np.ones(3), np.ones(3)) == 1.0
    assert stats.welch_p(np.ones(3), np.full(3, 2.0)) == 0.0
    assert np.isnan(stats.welch_p(np.ones(1), np.ones(3)))
    assert stats.tost_p(np.array([1.0, 1.1, 0.9]), np.array([1.0, 1.05, 0.95]), 5.0) < 0.001
    assert stats.tost_p(np.array([10.0, 11, 9]), np.array([1.0, 1.5, 0.5]), 0.5) > 0.5


def test_offset_folds_by_the_action_period():
    assert fold_offset(45, 0, 4) == 45
    assert fold_offset(90, 0, 4) == 0  # four actions turned by 90 are the same set
    assert fold_offset(0, 60, 4) == 30
    assert fold_offset(60, 0, 3) == 60
    assert fold_offset(90, 0, 3) == 30  # 90 mod 120 = 90 -> 120 - 90
    assert fold_offset(30, 0, 6) == 30
    assert fold_offset(85, 10, 6) == 15


RNG = np.random.default_rng(7)
BASE = RNG.normal(100, 2, size=10)


def test_directional_known_effect_is_reproduced():
    c = claims.directional("a>b", "", BASE + 20, BASE[::-1], 0.05)
    assert c.verdict == claims.REPRODUCED
    assert c.lo > 0 and c.p < 0.05
    assert c.effect == pytest.approx(20 + BASE.mean() - BASE.mean())


def test_directional_no_effect_is_not_reproduced_or_inconclusive():
    same = claims.directional("a>b", "", BASE, BASE[::-1], 0.05)
    assert same.verdict in (claims.NOT_REPRODUCED, claims.INCONCLUSIVE)
    assert claims.directional("a>b", "", BASE - 20, BASE, 0.05).verdict == claims.NOT_REPRODUCED
    few = claims.directional("a>b", "", BASE[:2] + 20, BASE[:2], 0.05)
    assert few.verdict == claims.INCONCLUSIVE and "trial" in few.note
    assert claims.directional("a>b", "", np.array([]), BASE, 0.05).verdict == claims.NOT_RUN


def test_equivalence_band_trend_extremal_and_exact():
    eq = claims.equivalence("eq", "", [(BASE, BASE[::-1] + 0.5)], 0.10)
    assert eq.verdict == claims.REPRODUCED
    assert claims.equivalence("eq", "", [(BASE, BASE * 1.5)], 0.10).verdict == \
        claims.NOT_REPRODUCED
    mean = lambda m: np.asarray(m[0])  # noqa: E731
    assert claims.band("b", "", [BASE], mean, 90, 110, 100, "", "thesis").verdict == \
        claims.REPRODUCED
    assert claims.band("b", "", [BASE], mean, 150, 250, 200, "", "thesis").verdict == \
        claims.NOT_REPRODUCED
    quick = claims.band("b", "", [BASE], mean, 90, 110, 100, "", "quick")
    assert quick.verdict == claims.INCONCLUSIVE and "thesis budget" in quick.note
    levels = [0, 1, 2, 3]
    falling = [BASE - 10 * lv for lv in levels]
    assert claims.trend("t", "", levels, falling, -1, 0.05).verdict == claims.REPRODUCED
    assert claims.trend("t", "", levels, falling, +1, 0.05).verdict == claims.NOT_REPRODUCED
    angles = [0, 15, 30, 45, 60, 75, 90]
    dip = [BASE - 30 * np.sin(np.radians(2 * a)) ** 2 for a in angles]
    assert claims.extremal("e", "", angles, dip, 45, 5, -1, 0.05, "").verdict == \
        claims.REPRODUCED
    assert claims.extremal("e", "", angles, dip, 0, 5, -1, 0.05, "").verdict == \
        claims.NOT_REPRODUCED
    assert claims.exact("x", "", True, "").verdict == claims.REPRODUCED
    assert claims.exact("x", "", False, "").verdict == claims.NOT_REPRODUCED
    assert claims.exact("x", "", None, "").verdict == claims.INCONCLUSIVE


def test_combine_rules():
    R, N, I, X = claims.REPRODUCED, claims.NOT_REPRODUCED, claims.INCONCLUSIVE, claims.NOT_RUN
    assert claims.combine([R, R]) == R
    assert claims.combine([R, N, I]) == N
    assert claims.combine([R, I]) == I
    assert claims.combine([R, X]) == I
    assert claims.combine([X, X]) == X
    assert claims.combine([]) == X
