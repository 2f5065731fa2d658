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


# Paired comparisons (issue 17): trial k of two points shares its seed.

def _table(values: dict, seeds=None, sweep_seed=0) -> pd.DataFrame:
    """A per_trial table: {run_key: [value of trial 0, trial 1, ...]}, seeds per trial."""
    rows = []
    for key, vals in values.items():
        for t, v in enumerate(vals):
            seed = (seeds or {}).get((key, t), 1000 + t)
            rows.append({"run_key": key, "trial": t, "value": float(v),
                         "sweep_seed": sweep_seed, "seed": seed})
    return pd.DataFrame(rows)


def test_paired_p_is_scipys_ttest_rel():
    from scipy.stats import ttest_rel
    rng = np.random.default_rng(11)
    a = rng.normal(10, 3, size=9)
    b = a + rng.normal(0.8, 1, size=9)
    assert stats.paired_p(a, b) == pytest.approx(ttest_rel(a, b).pvalue, rel=1e-12)
    assert stats.paired_p(a, a + 2.0) == 0.0  # every difference the same: exact
    assert stats.paired_p(a, a) == 1.0
    with pytest.raises(ValueError, match="unequal"):
        stats.paired_p(a, b[:-1])


def test_paired_tost_by_hand():
    # d = a - b = (1, 2, 3): mean 2, sd 1, se 1/sqrt(3), 2 degrees of freedom
    a, b = np.array([11.0, 12, 13]), np.full(3, 10.0)
    from scipy.stats import t
    se = 1 / np.sqrt(3)
    expected = max(t.sf((2 + 5) / se, 2), t.cdf((2 - 5) / se, 2))
    assert stats.paired_tost_p(a, b, 5.0) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(t.cdf(-3 * np.sqrt(3), 2), rel=1e-12)  # the upper side
    assert stats.paired_tost_p(a, b, 1.0) > 0.5  # mean 2 is outside +-1
    assert stats.paired_tost_p(b + 0.5, b, 1.0) == 0.0 and stats.paired_tost_p(b + 2, b, 1) == 1.0


def test_paired_bootstrap_resamples_whole_trials():
    a, b = np.array([5.0, 9.0, 1.0]), np.array([4.0, 6.0, 2.0])
    _, lo, hi, dist = stats.bootstrap([a, b], lambda m: np.asarray(m[0]) - np.asarray(m[1]),
                                      paired=True)
    idx = np.random.default_rng(stats.SEED).integers(0, 3, size=(stats.BOOT, 3))
    assert np.array_equal(dist, a[idx].mean(axis=1) - b[idx].mean(axis=1))  # same trials in both
    # brute force: the 27 equally likely resamples of 3 trials give these means of d = (1, 3, -1)
    d = a - b
    exact = {}
    for i in range(3):
        for j in range(3):
            for k in range(3):
                m = round((d[i] + d[j] + d[k]) / 3, 9)
                exact[m] = exact.get(m, 0) + 1 / 27
    seen = pd.Series(np.round(dist, 9)).value_counts(normalize=True)
    assert set(seen.index) <= set(exact)
    for m, prob in exact.items():  # 5000 draws: 4 standard errors at most
        assert abs(seen.get(m, 0.0) - prob) < 4 * np.sqrt(prob * (1 - prob) / stats.BOOT)
    shifted = stats.bootstrap([b + 3, b], lambda m: np.asarray(m[0]) - np.asarray(m[1]),
                              paired=True)
    assert shifted[:3] == pytest.approx((3.0, 3.0, 3.0), abs=1e-12)  # no spread when paired
    with pytest.raises(ValueError, match="equal length"):
        stats.bootstrap([a, b[:2]], lambda m: m[0], paired=True)


def test_per_trial_keeps_the_pairing_keys():
    df = _frame({1: [[0, 0, 4, 8], [2, 2, 2, 2]]}).assign(sweep_seed=7, seed=lambda f: 50 + f.trial)
    out = stats.per_trial(df, ["level"], "rewards", "last25")
    assert out[["sweep_seed", "seed"]].to_numpy().tolist() == [[7, 50], [7, 51]]
    assert stats.per_trial(_frame({1: [[1, 2]]}), ["level"])["seed"].isna().all()


def test_pair_lines_groups_up_and_refuses_when_seeds_differ():
    table = _table({"p": [1, 2, 3], "q": [10, 20, 30]})
    p, q = stats.select(table, run_key="p"), stats.select(table, run_key="q")
    assert stats.pair([p, q]).tolist() == [[1, 10], [2, 20], [3, 30]]
    bad = _table({"p": [1, 2, 3], "q": [10, 20, 30]}, seeds={("q", 1): 99})
    with pytest.raises(stats.Unpaired, match=r"seeds differ at \(sweep seed, trial\) \(0, 1\)"):
        stats.pair([stats.select(bad, run_key="p"), stats.select(bad, run_key="q")])
    other = _table({"q": [10, 20, 30]}, sweep_seed=1)
    with pytest.raises(stats.Unpaired, match="different"):
        stats.pair([p, stats.select(other, run_key="q")])
    with pytest.raises(stats.Unpaired, match="different"):
        stats.pair([p, stats.select(table[table["trial"] < 2], run_key="q")])
    with pytest.raises(stats.Unpaired, match="sweep_seed"):
        stats.pair([p, stats.Trials.of(table.drop(columns="sweep_seed"))])
    with pytest.raises(stats.Unpaired):
        stats.pair([p, np.array([1.0, 2.0, 3.0])])


def test_pooled_groups_pair_by_their_mean_per_trial():
    table = _table({"a1": [1, 2, 3], "a2": [3, 4, 5], "b": [0, 0, 1]})
    pooled = stats.Trials.of(table[table["run_key"] != "b"])
    assert len(pooled) == 6 and pooled.blocks["value"].tolist() == [2.0, 3.0, 4.0]
    assert stats.pair([pooled, stats.select(table, run_key="b")]).tolist() == [
        [2, 0], [3, 0], [4, 1]]
    uneven = stats.Trials.of(table[(table["run_key"] != "b") & ~(
        (table["run_key"] == "a2") & (table["trial"] == 2))])
    assert uneven.blocks is None and "different trials" in uneven.why


def test_directional_judged_on_the_declared_pairing():
    rng = np.random.default_rng(5)
    shared = rng.normal(0, 50, size=10)  # the common random numbers: a large per-trial effect
    table = _table({"a": 100 + shared + 3 + rng.normal(0, 1, 10),
                    "b": 100 + shared + rng.normal(0, 1, 10)})
    a, b = stats.select(table, run_key="a"), stats.select(table, run_key="b")
    c = claims.directional("a>b", "", a, b, 0.01, pairing=claims.SHARES_BAITS)
    assert c.verdict == claims.REPRODUCED and c.test.startswith("paired") and c.n == 10
    assert c.pairing.startswith("by (sweep seed, trial), 10 pairs, r = 1.00: shares the bait")
    assert c.other.verdict == claims.INCONCLUSIVE and c.other.test.startswith("Welch")
    d = np.asarray(a) - np.asarray(b)
    assert c.p == pytest.approx(stats.one_sample_p(d)) and c.effect == pytest.approx(d.mean())
    shown = claims.directional("a>b", "", a, b, 0.01, pairing=claims.SHARES_NOTHING)
    assert shown.verdict == claims.INCONCLUSIVE and not shown.pairing  # judged unpaired
    assert shown.other.pairing and shown.other.verdict == claims.REPRODUCED
    plain = claims.directional("a>b", "", np.asarray(a), np.asarray(b), 0.01)
    assert plain.other is None and plain.verdict == claims.INCONCLUSIVE
    bad = _table({"a": np.asarray(a), "b": np.asarray(b)}, seeds={("b", 3): 7})
    refused = claims.directional("a>b", "", stats.select(bad, run_key="a"),
                                 stats.select(bad, run_key="b"), 0.01, pairing=claims.SHARES_BAITS)
    assert refused.other is None and refused.test.startswith("Welch")
    assert "not paired: trial seeds differ" in refused.note


def test_paired_trend_tests_the_per_trial_slopes():
    rng = np.random.default_rng(9)
    levels = [0.0, 0.1, 0.2, 0.4]
    shared = rng.normal(0, 30, size=8)
    table = _table({f"k{lv}": 100 + shared - 20 * lv + rng.normal(0, 1, 8) for lv in levels})
    groups = [stats.select(table, run_key=f"k{lv}") for lv in levels]
    c = claims.trend("t", "", levels, groups, -1, 0.01, claims.SHARES_JITTER)
    slopes = [np.polyfit(levels, [np.asarray(g)[k] for g in groups], 1)[0] for k in range(8)]
    assert c.p == pytest.approx(stats.one_sample_p(np.array(slopes)), rel=1e-9)
    assert c.test == "t-test of the per-trial slopes" and c.other.test.startswith("Spearman")


def test_equivalence_estimate_lies_in_its_interval():
    # four equal pairs: the largest |relative difference| of the means is small, but each
    # resample's largest one picks up the noise of all four pairs (C1 reported 0.0102
    # [0.0156, 0.118]); the interval must hold the estimate
    rng = np.random.default_rng(2)
    pairs = [(rng.normal(100, 15, 10), rng.normal(100, 15, 10)) for _ in range(4)]
    pairs = [(a - a.mean() + 100 + 0.3 * i, b - b.mean() + 100) for i, (a, b) in enumerate(pairs)]
    c = claims.equivalence("eq", "", pairs, 0.10)
    assert c.effect == pytest.approx(0.009, rel=1e-9)
    assert c.lo <= c.effect <= c.hi
    one = [stats.bootstrap([a, b], lambda m: (np.asarray(m[0]) - m[1]) / np.abs(m[1]))
           for a, b in pairs]
    assert c.hi == pytest.approx(max(max(abs(lo), abs(hi)) for _, lo, hi, _ in one))
