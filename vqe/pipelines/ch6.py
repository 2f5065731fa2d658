"""Chapter 6: the addition method against a lattice of the same size; claims C8, C9.

Experiments: ``ch6_m2_addition`` (Model II, N in {3, 4, 6, 7} x {addition, 14x14 lattice}) and
``ch6_m1_addition`` (Model I, {stationary, moving} reward area x {addition (LBG), 13x13
lattice}). "Learning efficiency" is read as the area under the learning curve: the per-trial
mean reward over all episodes.
"""

from __future__ import annotations

import pandas as pd

from . import claims, figures, partition
from .derive import param, with_method
from .load import experiment_frame
from .stats import per_trial, select

CHAPTER = "ch6"
EXPERIMENTS = ("ch6_m2_addition", "ch6_m1_addition")
ACTIONS = (3, 4, 6, 7)
SLIGHT = 0.01  # "slightly better": the smallest effect that counts is 1 % of the lattice
MARGIN = 0.05
FIG_M2 = {7: "fig6_11_N7", 6: "fig6_12_N6", 4: "fig6_13_N4", 3: "fig6_14_N3"}

C8 = ("Model II: the addition method is slightly better than the 14x14 lattice for 3, 4, 6 "
      "and 7 actions.")
C9 = ("Model I: addition (LBG) is slightly better than the 13x13 lattice with a stationary reward "
      "area and worse with a moving one.")
BAND = "band: 95 % CI of the mean over trials"


def _moving(sub: pd.DataFrame) -> pd.Series:
    return param(sub, "env_moving", False).map(lambda v: str(v).lower() in ("true", "1", "1.0"))


def _frame(df, exp, budget):
    sub, used = experiment_frame(df, exp, budget)
    return (with_method(sub) if not sub.empty else sub), used


def score(df: pd.DataFrame, budget: str | None = None) -> list[claims.Claim]:
    """Claims C8 and C9."""
    return [_c8(df, budget), _c9(df, budget)]


def _c8(df, budget):
    sub, used = _frame(df, "ch6_m2_addition", budget)
    d = ("ch6_m2_addition, N = {N}: per-trial mean reward over all episodes; (addition - 14x14 "
         "lattice) / lattice")
    checks = []
    for N in ACTIONS:
        part = sub[param(sub, "env_n_actions", 4) == N] if not sub.empty else sub
        if part.empty:
            checks.append(claims.not_run(f"N={N}", d.format(N=N)))
            continue
        table = per_trial(part, ["method"], "rewards", "all")
        checks.append(claims.directional(f"N={N}", d.format(N=N), select(table, method="addition"),
                                         select(table, method="lattice"), SLIGHT, relative=True,
                                         pairing=claims.SHARES_NOTHING))
    reasons = {f"N={N}": "the STV reading of the addition method (docs/model.md §6) is an "
                         "interpretation; the thesis gives no ratio or threshold for every N"
               for N in ACTIONS}
    return claims.Claim("C8", CHAPTER, C8, ("ch6_m2_addition",), checks, used, reasons=reasons)


def _c9(df, budget):
    sub, used = _frame(df, "ch6_m1_addition", budget)
    d = ("ch6_m1_addition, {which} reward area: per-trial mean reward over all episodes; "
         "{sign} / lattice")
    specs = ((False, "stationary: addition better", SLIGHT, "(addition - 13x13 lattice)"),
             (True, "moving: addition worse", MARGIN, "(13x13 lattice - addition)"))
    checks = []
    for moving, name, margin, sign in specs:
        desc = d.format(which="moving" if moving else "stationary", sign=sign)
        part = sub[_moving(sub) == moving] if not sub.empty else sub
        if part.empty:
            checks.append(claims.not_run(name, desc))
            continue
        table = per_trial(part, ["method"], "rewards", "all")
        a, lat = select(table, method="addition"), select(table, method="lattice")
        first, second = (lat, a) if moving else (a, lat)
        check = claims.directional(name, desc, first, second, margin, relative=True,
                                   pairing=claims.SHARES_NOTHING)
        checks.append(check)
    return claims.Claim("C9", CHAPTER, C9, ("ch6_m1_addition",), checks, used)


def plot(df: pd.DataFrame, out, results=None, budget: str | None = None) -> list[figures.Figure]:
    """Figs. 6.11-6.14, 6.23, 6.24, state counts, and the addition partitions."""
    figs = []
    sub, used = _frame(df, "ch6_m2_addition", budget)
    for N in sorted(FIG_M2, reverse=True):
        part = sub[param(sub, "env_n_actions", 4) == N] if not sub.empty else sub
        fig, axes = figures.new(ncols=2, width=5.0)
        if part.empty:
            for ax in axes[0]:
                figures.empty_axes(ax, f"ch6_m2_addition, N={N}: not run")
        else:
            figures.learning_curves(axes[0, 0], part, "method", label=_label_m2)
            figures.learning_curves(axes[0, 1], part, "method", "n_states", label=_label_m2)
        figs.append(figures.save(fig, out, CHAPTER, FIG_M2[N],
                                 f"Fig. 6.{11 + sorted(FIG_M2, reverse=True).index(N)}: Model II, "
                                 f"{N} actions, addition vs 14x14 lattice (rewards, states)",
                                 figures.caption("ch6_m2_addition", used or "-", part, BAND)))
    sub, used = _frame(df, "ch6_m1_addition", budget)
    for moving, name, title in ((False, "fig6_23_stationary", "Fig. 6.23: Model I, stationary "
                                 "reward area, addition (LBG) vs 13x13 lattice"),
                                (True, "fig6_24_moving", "Fig. 6.24: Model I, moving reward "
                                 "area, addition (LBG) vs 13x13 lattice")):
        part = sub[_moving(sub) == moving] if not sub.empty else sub
        fig, axes = figures.new(ncols=2, width=5.0)
        if part.empty:
            for ax in axes[0]:
                figures.empty_axes(ax, "ch6_m1_addition: not run")
        else:
            figures.learning_curves(axes[0, 0], part, "method", label=_label_m1)
            figures.learning_curves(axes[0, 1], part, "method", "n_states", label=_label_m1)
        figs.append(figures.save(fig, out, CHAPTER, name, title,
                                 figures.caption("ch6_m1_addition", used or "-", part, BAND)))
    if results is not None:
        figs += partition.addition_figures(df, results, out, CHAPTER, budget)
    return figs


def _label_m2(method):
    return {"lattice": "14x14 lattice", "addition": "addition"}.get(method, method)


def _label_m1(method):
    return {"lattice": "13x13 lattice", "addition": "addition (LBG)"}.get(method, method)



