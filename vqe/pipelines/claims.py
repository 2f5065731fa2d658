"""Claims C1-C10 (docs/model.md §9) as computed checks, and the rules that turn them into verdicts.

A claim is one or more *checks*. Each check compares per-trial values (see pipelines.stats) and
yields an effect oriented so that a positive value supports the thesis, a bootstrap 95 % interval
over trials, a test and its p-value, and a verdict computed by one of the rules below. Nothing
here is typed in by hand: every verdict is a function of the records.

Verdict rules (alpha = 0.05; "margin" is the smallest effect the claim could mean, per check):
- directional ("A more than B"): reproduced if the interval lies above 0 and p < alpha; not
  reproduced if the interval's upper end is below +margin (the claimed effect, or any effect
  larger than negligible, is ruled out); otherwise inconclusive.
- equivalence ("A about equal to B", relative difference within +-margin): reproduced if the
  interval lies inside (-margin, margin) and the TOST p < alpha; not reproduced if it lies wholly
  outside; otherwise inconclusive.
- band ("about X"): reproduced if the interval lies inside the band, not reproduced if it lies
  wholly outside, otherwise inconclusive. Absolute levels are only judged at the thesis budget:
  a shorter budget cannot reach them, so it gives inconclusive.
- exact (a yes/no fact of the records, e.g. which runs were refused): reproduced / not
  reproduced as the fact holds, inconclusive if the records cannot tell.
Any check with fewer than MIN_TRIALS trials in a group is inconclusive; a check whose records are
missing is "not run". A claim is not run if all its checks are; otherwise it is not reproduced if
any check is, reproduced if all are, and inconclusive else.

Pairing (common random numbers, docs/interpretations.md): a comparison builder given a
:class:`Pairing` analyses its groups both ways, unpaired (each group's trials resampled on their
own, Welch / TOST / Spearman) and paired by (sweep seed, trial) (whole trials resampled, the
paired t-test, a paired TOST, per-trial slopes), when pipelines.stats.pair lines the groups up;
the pairing declares which of the two gives the verdict (``judge``) and the other is kept in
``Check.other`` for the report. Groups that do not pair (a trial missing, a seed that differs)
are judged unpaired, and the note says why.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import stats

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
INCONCLUSIVE = "inconclusive"
NOT_RUN = "not run"
VERDICTS = (REPRODUCED, NOT_REPRODUCED, INCONCLUSIVE, NOT_RUN)
ALPHA = 0.05
MIN_TRIALS = 3  # a bootstrap over fewer trials per group cannot support a decision


@dataclass
class Check:
    """One computed comparison behind a claim."""

    name: str  # short label, e.g. "n=10 > n=15 early"
    records: str  # which records and episodes it uses (the exact definition)
    verdict: str
    effect: float = float("nan")  # oriented: > 0 supports the thesis
    lo: float = float("nan")
    hi: float = float("nan")
    unit: str = ""
    test: str = ""
    p: float = float("nan")
    n: int = 0  # smallest number of trials in a compared group
    note: str = ""  # why a check could not decide, or a likely reason when it fails
    pairing: str = ""  # paired analyses: "by (sweep seed, trial) ...: shares ..."; "" unpaired
    other: Check | None = None  # the same comparison analysed the other way (not judged)

    def effect_text(self) -> str:
        """"effect [lo, hi] unit" with sensible rounding, or a dash."""
        if math.isnan(self.effect):
            return "-"
        ci = "" if math.isnan(self.lo) else f" [{_fmt(self.lo)}, {_fmt(self.hi)}]"
        return f"{_fmt(self.effect)}{ci} {self.unit}".strip()

    def p_text(self) -> str:
        """The p-value, or a dash."""
        if math.isnan(self.p):
            return "-"
        return "< 0.001" if self.p < 0.001 else f"{self.p:.3f}"


@dataclass
class Claim:
    """A claim of docs/model.md §9 with its checks; the verdict is derived, never stored."""

    cid: str
    chapter: str
    statement: str
    experiments: tuple[str, ...]
    checks: list[Check]
    budget: str = ""
    trials: int = 0  # fewest trials of a run point in the claim's experiments (set by report)
    reasons: dict[str, str] = field(default_factory=dict)  # likely reasons, by check name

    @property
    def verdict(self) -> str:
        """Combine the checks' verdicts (rules in the module docstring)."""
        return combine([c.verdict for c in self.checks])


def combine(verdicts: Sequence[str]) -> str:
    """A claim's verdict from its checks' verdicts."""
    if not verdicts or all(v == NOT_RUN for v in verdicts):
        return NOT_RUN
    if any(v == NOT_REPRODUCED for v in verdicts):
        return NOT_REPRODUCED
    if all(v == REPRODUCED for v in verdicts):
        return REPRODUCED
    return INCONCLUSIVE


def _fmt(x: float) -> str:
    if x == 0 or (abs(x) >= 0.01 and abs(x) < 1e5):
        return f"{x:.3g}" if abs(x) < 100 else f"{x:.0f}"
    return f"{x:.2e}"


@dataclass(frozen=True)
class Pairing:
    """A comparison's declared pairing: what trial k of its groups shares, and whether the
    paired analysis gives the verdict (False where the groups share no random draw: pairing
    then buys nothing and costs degrees of freedom, so it is only shown)."""

    shares: str
    judge: bool = True


# What trial k of two points shares, per kind of comparison (docs/interpretations.md, "Common
# random numbers", says it per stream and why).
SHARES_BAITS = Pairing("the bait positions; the kernel streams differ from the start (different "
                       "numbers of initial Q values)")
SHARES_START = Pairing("the initial Q values, the start state and the kernel stream until the "
                       "runs first draw differently")
SHARES_JITTER = Pairing(SHARES_START.shares + "; the jitter, the same uniforms times the noise")
SHARES_UNTIL_TARGET = Pairing("every random draw until the addition run holds its target number "
                              "of VQEs (up to then the integration run is the addition run)")
SHARES_NOTHING = Pairing("no random draw (different numbers of initial Q values part the kernel "
                         "streams at the start; the world has no setup draws)", judge=False)


def _join(*notes: str) -> str:
    return "; ".join(n for n in notes if n)


def _analyses(build: Callable[[list, bool], Check], groups: Sequence,
              pairing: Pairing | None) -> Check:
    """``build(groups, paired)`` unpaired and, if declared and possible, paired; the declared
    one is returned with the other in ``other``."""
    unpaired = build([np.asarray(g, float) for g in groups], False)
    if pairing is None or unpaired.verdict == NOT_RUN:
        return unpaired
    try:
        cols = stats.pair(groups)
    except stats.Unpaired as err:
        unpaired.note = _join(unpaired.note, f"not paired: {err}")
        return unpaired
    paired = build(list(cols.T), True)
    r = stats.correlation(cols[:, 0], cols[:, 1]) if cols.shape[1] == 2 else float("nan")
    corr = "" if math.isnan(r) else f", r = {r:.2f}"
    paired.pairing = f"by (sweep seed, trial), {len(cols)} pairs{corr}: shares {pairing.shares}"
    first, second = (paired, unpaired) if pairing.judge else (unpaired, paired)
    first.other = second
    return first


def not_run(name: str, records: str, what: str = "") -> Check:
    """A check whose records are absent."""
    return Check(name, records, NOT_RUN, note=what or "no records for this comparison")


def _few(groups: Sequence[np.ndarray]) -> int:
    return min((len(g) for g in groups), default=0)


def directional(name: str, records: str, a, b, margin_rel: float,
                unit: str = "rewards/episode", relative: bool = False,
                pairing: Pairing | None = None) -> Check:
    """Claim "mean(a) > mean(b)"; effect mean(a) - mean(b) (or relative to mean(b)).

    ``a``, ``b``: per-trial values (arrays, or pipelines.stats.Trials to pair them). Unpaired:
    Welch t-test; paired: the paired t-test on the trial-by-trial differences."""
    return _analyses(lambda g, paired: _directional(name, records, g[0], g[1], margin_rel, unit,
                                                    relative, paired), [a, b], pairing)


def _directional(name, records, a, b, margin_rel, unit, relative, paired) -> Check:
    test = "paired t-test (two-sided)" if paired else "Welch t-test (two-sided)"
    if len(a) == 0 or len(b) == 0:
        return not_run(name, records)
    ref = abs(float(np.mean(b))) or 1.0

    def stat(m):
        d = np.asarray(m[0]) - np.asarray(m[1])
        return d / np.abs(np.asarray(m[1])) if relative else d

    if not np.any(a) and not np.any(b):
        return Check(name, records, INCONCLUSIVE, 0.0, unit=unit, test=test,
                     n=_few([a, b]), note="every value is 0 in both groups (nothing learned yet: "
                                          "the budget is too short to compare)")
    est, lo, hi, _ = stats.bootstrap([a, b], stat, paired=paired)
    margin = margin_rel if relative else margin_rel * ref
    p = stats.paired_p(a, b) if paired else stats.welch_p(a, b)
    n = _few([a, b])
    return Check(name, records, _directional_verdict(lo, hi, p, margin, n), est, lo, hi,
                 "(relative)" if relative else unit, test, p, n, _few_note(n))


def _directional_verdict(lo: float, hi: float, p: float, margin: float, n: int) -> str:
    if n < MIN_TRIALS or math.isnan(lo):
        return INCONCLUSIVE
    if lo > 0 and p < ALPHA:
        return REPRODUCED
    if hi < margin:
        return NOT_REPRODUCED
    return INCONCLUSIVE


def _few_note(n: int) -> str:
    return f"only {n} trial(s) per group; at least {MIN_TRIALS} needed" if n < MIN_TRIALS else ""


def equivalence(name: str, records: str, pairs: Sequence[tuple], margin_rel: float,
                pairing: Pairing | None = None) -> Check:
    """Claim "mean(a) about equals mean(b)" in every pair; effect: the largest |relative diff|.

    Per pair, the relative difference (a - b) / |b| of the means and its bootstrap interval
    [lo_i, hi_i]; the interval of the largest |difference| is the envelope of those: from the
    largest distance of an interval from 0 (0 if it holds 0) to the largest |end|. (The
    bootstrap distribution of a maximum of absolute values is not centred on the estimate:
    each resample's maximum picks up the noise of every pair, so its percentile interval can
    lie wholly above the estimate.) The estimate lies in the envelope whenever each pair's
    estimate lies in its own interval. The test is TOST at +-margin_rel * |mean(b)| per pair
    (Welch, or the paired t on the differences), p the largest (intersection-union).
    """
    pairs = [(a, b) for a, b in pairs if len(a) and len(b)]
    if not pairs:
        return not_run(name, records)
    return _analyses(lambda g, paired: _equivalence(name, records, g, margin_rel, paired),
                     [g for pair in pairs for g in pair], pairing)


def _relative_difference(m):
    return (np.asarray(m[0]) - np.asarray(m[1])) / np.abs(np.asarray(m[1]))


def _equivalence(name, records, groups, margin_rel, paired) -> Check:
    pairs = [(groups[2 * i], groups[2 * i + 1]) for i in range(len(groups) // 2)]
    ests, lows, highs = [], [], []
    for a, b in pairs:
        e, low, high, _ = stats.bootstrap([a, b], _relative_difference, paired=paired)
        ests.append(abs(e))
        lows.append(0.0 if low <= 0.0 <= high else min(abs(low), abs(high)))
        highs.append(max(abs(low), abs(high)))
    est, lo, hi = max(ests), max(lows), max(highs)
    tost = stats.paired_tost_p if paired else stats.tost_p
    p = max(tost(a, b, margin_rel * abs(b.mean())) for a, b in pairs)
    n = _few(groups)
    if n < MIN_TRIALS:
        verdict = INCONCLUSIVE
    elif hi < margin_rel and p < ALPHA:
        verdict = REPRODUCED
    elif lo > margin_rel:
        verdict = NOT_REPRODUCED
    else:
        verdict = INCONCLUSIVE
    return Check(name, records, verdict, est, lo, hi, f"(max |relative diff|, margin {margin_rel})",
                 f"TOST, {'paired t' if paired else 'Welch'} (intersection over pairs)", p, n,
                 _few_note(n))


def band(name: str, records: str, groups: Sequence[np.ndarray], stat: Callable[[list], np.ndarray],
         low: float, high: float, target: float, unit: str, budget: str,
         needs_thesis_budget: bool = True) -> Check:
    """Claim "the statistic is about ``target``", i.e. inside [low, high]."""
    groups = [np.asarray(g, float) for g in groups]
    if not groups or any(len(g) == 0 for g in groups):
        return not_run(name, records)
    est, lo, hi, dist = stats.bootstrap(groups, stat)
    p = stats.bootstrap_p(dist, target)
    n = _few(groups)
    test = f"bootstrap interval vs band [{_fmt(low)}, {_fmt(high)}]; p for = {_fmt(target)}"
    note = _few_note(n)
    if needs_thesis_budget and budget != "thesis":
        verdict, note = INCONCLUSIVE, f"absolute level only judged at the thesis budget ({budget})"
    elif n < MIN_TRIALS:
        verdict = INCONCLUSIVE
    elif low <= lo and hi <= high:
        verdict = REPRODUCED
    elif hi < low or lo > high:
        verdict = NOT_REPRODUCED
    else:
        verdict = INCONCLUSIVE
    return Check(name, records, verdict, est, lo, hi, unit, test, p, n, note)


def trend(name: str, records: str, levels: Sequence[float], groups: Sequence, sign: int,
          margin_rel: float, pairing: Pairing | None = None) -> Check:
    """Claim "the value falls (sign=-1) / rises (+1) with the level".

    Effect: sign x OLS slope x (level range) / mean at the first level, i.e. the relative change
    across the sweep, oriented; test: Spearman rank correlation over all trials, or, paired,
    the one-sample t-test of the per-trial slopes (trial k's values against the levels).
    """
    pairs = [(lv, g) for lv, g in zip(levels, groups, strict=True) if len(g)]
    if len(pairs) < 2:
        return not_run(name, records, "fewer than two levels recorded")
    lv = [p[0] for p in pairs]
    return _analyses(lambda g, paired: _trend(name, records, lv, g, sign, margin_rel, paired),
                     [p[1] for p in pairs], pairing)


def _trend(name, records, lv, gs, sign, margin_rel, paired) -> Check:
    slope = stats.slope_stat(lv, [len(g) for g in gs])
    span = max(lv) - min(lv)

    def stat(m):
        return sign * slope(m) * span / np.abs(np.asarray(m[0]))

    est, lo, hi, _ = stats.bootstrap(gs, stat, paired=paired)
    if paired:
        p = stats.one_sample_p(stats.slope_stat(lv, [1] * len(gs))(gs))
        test = "t-test of the per-trial slopes"
    else:
        x = np.concatenate([[level] * len(g) for level, g in zip(lv, gs, strict=True)])
        _, p = stats.spearman_p(x, np.concatenate(gs))
        test = "Spearman rank correlation"
    n = _few(gs)
    if math.isnan(p):
        p = 1.0
    return Check(name, records, _directional_verdict(lo, hi, p, margin_rel, n), est, lo, hi,
                 "(relative change across the sweep)", test, p, n, _few_note(n))


def extremal(name: str, records: str, levels: Sequence, groups: Sequence, target,
             tolerance: float, sign: int, margin_rel: float, unit: str,
             pairing: Pairing | None = None) -> Check:
    """Claim "the value is highest (sign=+1) / lowest (-1) at ``target``".

    Effect: sign x (mean at target - the most extreme mean among levels farther than
    ``tolerance`` from target); test: Welch (paired: paired) t-test of the target group against
    that competitor (chosen on the observed means, so the p-value is optimistic).
    """
    pairs = [(lv, g) for lv, g in zip(levels, groups, strict=True) if len(g)]
    tgt = [g for lv, g in pairs if lv == target]
    others = [(lv, g) for lv, g in pairs if abs(lv - target) > tolerance]
    if not tgt or not others:
        return not_run(name, records, f"level {target} or its competitors not recorded")
    rivals = [lv for lv, _ in others]
    return _analyses(lambda g, paired: _extremal(name, records, rivals, g, sign, margin_rel, unit,
                                                 paired), [tgt[0]] + [g for _, g in others],
                     pairing)


def _extremal(name, records, rivals, gs, sign, margin_rel, unit, paired) -> Check:
    tgt, others = gs[0], list(zip(rivals, gs[1:], strict=True))

    def stat(m):
        rest = np.stack([np.asarray(x) for x in m[1:]])
        best = rest.max(axis=0) if sign > 0 else rest.min(axis=0)
        return sign * (np.asarray(m[0]) - best)

    est, lo, hi, _ = stats.bootstrap(gs, stat, paired=paired)
    means = [g.mean() for _, g in others]
    comp = others[int(np.argmax(means) if sign > 0 else np.argmin(means))]
    p = stats.paired_p(tgt, comp[1]) if paired else stats.welch_p(tgt, comp[1])
    n = _few(gs)
    margin = margin_rel * abs(float(tgt.mean()) or 1.0)
    return Check(name, records, _directional_verdict(lo, hi, p, margin, n), est, lo, hi, unit,
                 f"{'paired' if paired else 'Welch'} t-test vs the best competitor "
                 f"(level {comp[0]})", p, n, _few_note(n))


def paired_reduction(name: str, records: str, before: np.ndarray, after: np.ndarray,
                     margin_rel: float, unit: str) -> Check:
    """Claim "after < before" within each trial; effect mean(before - after) over trials."""
    before, after = np.asarray(before, float), np.asarray(after, float)
    if len(before) == 0:
        return not_run(name, records)
    d = before - after
    est, lo, hi, _ = stats.bootstrap([d], lambda m: np.asarray(m[0]))
    p = stats.one_sample_p(d)
    n = len(d)
    margin = margin_rel * abs(float(before.mean()) or 1.0)
    return Check(name, records, _directional_verdict(lo, hi, p, margin, n), est, lo, hi, unit,
                 "paired t-test (two-sided)", p, n, _few_note(n))


def exact(name: str, records: str, holds: bool | None, detail: str, n: int = 0) -> Check:
    """A yes/no fact of the records (no sampling): reproduced iff it holds."""
    verdict = INCONCLUSIVE if holds is None else (REPRODUCED if holds else NOT_REPRODUCED)
    return Check(name, records, verdict, test="exact (no sampling)", n=n, note=detail)
