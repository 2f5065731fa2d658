"""Chapter 7: integration of VQEs (Delaunay neighbours with the same greedy action); claim C10.

Experiment ``ch7_integration`` (Model I): {13x13 lattice, addition, integration}, 160 episodes.
"At the same state count (169)" is read as the last 25 % of the episodes, by which time the
integration has merged down to its target; "reduces the number of states" as the integration
run's peak state count minus its final one, within each trial. If integration never started (no
episode of any integration trial merged a VQE, per the extra ``merged``; without that column, no
episode-end state count reached ``store.adapt.merge_min_added``: the run is too short), every
check is inconclusive.
"""

from __future__ import annotations

import pandas as pd

from . import claims, figures, partition
from .derive import with_method
from .load import experiment_frame
from .stats import per_trial, select

CHAPTER = "ch7"
EXPERIMENT = "ch7_integration"
EXPERIMENTS = (EXPERIMENT,)
MARGIN = 0.05
C10 = ("Integration collects more rewards than the lattice and the addition method at the same "
       "state count (169) and reduces the number of states.")
LABELS = {"lattice": "13x13 lattice", "addition": "addition", "integration": "integration"}
ORDER = ("lattice", "addition", "integration")


def _frame(df, budget):
    sub, used = experiment_frame(df, EXPERIMENT, budget)
    return (with_method(sub) if not sub.empty else sub), used


def score(df: pd.DataFrame, budget: str | None = None) -> list[claims.Claim]:
    """Claim C10."""
    sub, used = _frame(df, budget)
    d_more = ("ch7_integration: per-trial mean reward over the last 25 % of episodes; "
              "(integration - {other}) / {other}")
    d_red = ("ch7_integration, integration runs: per trial, the largest state count over the "
             "episodes minus the state count at the last episode")
    names = ("more than lattice", "more than addition", "reduces states")
    if sub.empty:
        checks = [claims.not_run(names[0], d_more.format(other="lattice")),
                  claims.not_run(names[1], d_more.format(other="addition")),
                  claims.not_run(names[2], d_red)]
        return [claims.Claim("C10", CHAPTER, C10, EXPERIMENTS, checks, used)]
    runs = sub[sub["method"] == "integration"]
    peak = per_trial(runs, [], "n_states", "all", how="max")
    note = _never_started(runs, peak)
    if note:
        checks = [claims.Check(n, d, claims.INCONCLUSIVE, note=note) for n, d in (
            (names[0], d_more.format(other="lattice")),
            (names[1], d_more.format(other="addition")), (names[2], d_red))]
        return [claims.Claim("C10", CHAPTER, C10, EXPERIMENTS, checks, used)]
    final = per_trial(sub, ["method"], "rewards", "last25")
    integ = select(final, method="integration")
    checks = [claims.directional(names[0], d_more.format(other="lattice"), integ,
                                 select(final, method="lattice"), MARGIN, relative=True,
                                 pairing=claims.SHARES_NOTHING),
              claims.directional(names[1], d_more.format(other="addition"), integ,
                                 select(final, method="addition"), MARGIN, relative=True,
                                 pairing=claims.SHARES_UNTIL_TARGET)]
    last = per_trial(runs, [], "n_states", "last")
    both = peak.merge(last, on=["run_key", "trial"], suffixes=("_peak", "_last"))
    checks.append(claims.paired_reduction(names[2], d_red, both["value_peak"].to_numpy(float),
                                          both["value_last"].to_numpy(float), MARGIN, "states"))
    reasons = {names[0]: "over-integration (thesis Fig. 7.5): merged cells can take a greedy "
                         "action that is wrong for part of their area",
               names[1]: "over-integration (thesis Fig. 7.5), see fig7_5_before_after"}
    return [claims.Claim("C10", CHAPTER, C10, EXPERIMENTS, checks, used, reasons=reasons)]


def _never_started(runs: pd.DataFrame, peak: pd.DataFrame) -> str:
    """Why integration never started, or "" if it did (or the records cannot tell).

    The per-episode extra ``merged`` (VQEs merged in the episode) decides where recorded: the
    state count is recorded at episode ends only, and a run can add up to
    store.adapt.merge_min_added and merge back within one episode (ch7's thesis records: peak
    299 at an episode end, 131 merged per trial). Without it, no episode-end count reaching
    merge_min_added is read as never started."""
    if "extra_merged" in runs and runs["extra_merged"].notna().any():
        if (runs["extra_merged"].fillna(0) > 0).any():
            return ""
        return ("integration never started: no episode of any trial merged a VQE (extra_merged); "
                "the run is too short")
    start = _start_threshold(runs)
    if len(peak) and start is not None and (peak["value"] < start).all():
        return (f"integration never started: no trial reached store.adapt.merge_min_added = "
                f"{start:g} states (peak {peak['value'].max():g}); the run is too short")
    return ""


def _start_threshold(runs: pd.DataFrame) -> float | None:
    """The state count at which integration may start (store.adapt.merge_min_added), if known."""
    col = "store_adapt_merge_min_added"
    if col not in runs or runs[col].isna().all():
        return None
    return float(runs[col].dropna().iloc[0])


def plot(df: pd.DataFrame, out, results=None, budget: str | None = None) -> list[figures.Figure]:
    """Fig. 7.4 (rewards and states of the three methods) and the integration partitions."""
    sub, used = _frame(df, budget)
    band = "band: 95 % CI of the mean over trials"
    figs = []
    for name, metric, title in (("fig7_4_rewards", "rewards", "Fig. 7.4: rewards per episode of "
                                 "the three methods (Model I)"),
                                ("fig7_4_states", "n_states", "Fig. 7.4 (states): number of "
                                 "states of the three methods (Model I)")):
        fig, axes = figures.new(width=6.4)
        if sub.empty:
            figures.empty_axes(axes[0, 0], f"{EXPERIMENT}: not run")
        else:
            order = [m for m in ORDER if m in set(sub["method"])] + sorted(
                set(sub["method"]) - set(ORDER))
            figures.learning_curves(axes[0, 0], sub, "method", metric,
                                    label=lambda m: LABELS.get(m, m), order=order)
            if metric == "n_states":
                axes[0, 0].axhline(169, color="#777777", ls=":", lw=1)
        figs.append(figures.save(fig, out, CHAPTER, name, title,
                                 figures.caption(EXPERIMENT, used or "-", sub, band)))
    if results is not None:
        figs += partition.integration_figures(df, results, out, CHAPTER, budget)
    return figs
