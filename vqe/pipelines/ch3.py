"""Chapter 3 (thesis 3.3): nearest-neighbour search methods; query time, build time and recall.

Experiment ``ch3_nn`` (docs/nn.md): one row per (method, arrangement, n_sites, dims,
query_kind, trial) with ``build_s`` (median seconds to build), ``query_s`` (median seconds per
query), ``bytes`` (the structure's own bytes) and ``recall`` (fraction of queries answered at
the exact nearest distance). Time and memory are drawn for one reference slice (uniform sites,
uniform queries, when recorded) against the number of sites, one panel per dimension; recall
against dimensions, one panel per site arrangement, at the largest site count. The thesis
states no claim for this chapter, so ``score`` returns none; the figures are the result.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import claims, figures
from .load import experiment_frame, ok_rows

CHAPTER = "ch3"
EXPERIMENT = "ch3_nn"
EXPERIMENTS = (EXPERIMENT,)
MAX_PANELS = 4
REFERENCE = {"arrangement": "uniform", "query_kind": "uniform"}


def frame(df: pd.DataFrame, budget: str | None = None) -> tuple[pd.DataFrame, str]:
    """The ch3_nn rows that ran (status ok), with the sweep driver's ``nn_*`` parameter and
    ``extra_*`` measurement columns under their bare names (method, query_s, ...)."""
    sub, used = experiment_frame(df, EXPERIMENT, budget)
    if sub.empty:
        return sub, used
    bare = {c: c.split("_", 1)[1] for c in sub.columns if c.startswith(("nn_", "extra_"))}
    sub = sub.drop(columns=[b for b in bare.values() if b in sub.columns]).rename(columns=bare)
    return sub[sub["status"] == "ok"].copy(), used


def reference_slice(sub: pd.DataFrame, keys=("arrangement", "query_kind")) -> tuple:
    """Rows of the reference arrangement / query kind (or the first recorded), and its text."""
    text = []
    for key in keys:
        if key in sub and sub[key].notna().any():
            levels = sorted(sub[key].dropna().unique())
            level = REFERENCE[key] if REFERENCE[key] in levels else levels[0]
            sub = sub[sub[key] == level]
            text.append(f"{key} {level}")
    return sub, ", ".join(text)


def score(df: pd.DataFrame, budget: str | None = None) -> list[claims.Claim]:
    """No thesis claim belongs to chapter 3."""
    return []


def _table(sub: pd.DataFrame, metric: str, extra=()) -> pd.DataFrame:
    """One value per (method, n_sites, dims, trial): the shape pipelines.figures expects."""
    cols = ["method", "n_sites", "dims", *extra, "trial"]
    return sub.groupby(cols)[metric].mean().rename("value").reset_index()


def _panels(values) -> list:
    values = sorted(values)
    if len(values) <= MAX_PANELS:
        return values
    idx = np.unique(np.linspace(0, len(values) - 1, MAX_PANELS).round().astype(int))
    return [values[i] for i in idx]


def plot(df: pd.DataFrame, out, results=None, budget: str | None = None) -> list[figures.Figure]:
    """Query time, build time and memory against sites (panels: dims); recall against dims."""
    sub, used = frame(df, budget)
    figs = []
    specs = [("query_time", "query_s", "seconds per query", True,
              "Thesis 3.3: query time per method vs number of sites"),
             ("build_time", "build_s", "seconds to build", True,
              "Thesis 3.3: build time per method vs number of sites"),
             ("memory", "bytes", "bytes of the structure", True,
              "Thesis 3.3: index memory per method vs number of sites")]
    ref, ref_text = reference_slice(sub) if not sub.empty else (sub, "")
    methods = sorted(sub["method"].dropna().unique()) if "method" in sub else []
    for name, metric, ylabel, logy, title in specs:
        if ref.empty or metric not in ref:
            fig, axes = figures.new()
            figures.empty_axes(axes[0, 0], f"{EXPERIMENT}: not run")
        else:
            levels = _panels(ref["dims"].dropna().unique())
            fig, axes = figures.new(ncols=len(levels), width=3.6, height=3.4, sharey=True)
            table = _table(ref, metric)
            for ax, level in zip(axes[0], levels, strict=True):
                figures.sweep_curve(ax, table[table["dims"] == level], "n_sites", "method",
                                    order=methods, legend=ax is axes[0, 0],
                                    xlabel="number of sites",
                                    ylabel=ylabel if ax is axes[0, 0] else "", logx=True,
                                    logy=logy)
                ax.set_title(f"{int(level)} dimensions")
        cap = figures.caption(EXPERIMENT, used or "-", ref if not ref.empty else ok_rows(sub),
                              f"{ref_text}; bars: 95 % bootstrap CI over trials".lstrip("; "))
        figs.append(figures.save(fig, out, CHAPTER, name, title, cap))
    figs.append(_recall(sub, used, methods, out))
    return figs


def _recall(sub, used, methods, out):
    if sub.empty or "recall" not in sub:
        fig, axes = figures.new()
        figures.empty_axes(axes[0, 0], f"{EXPERIMENT}: not run")
        part, text = sub, ""
    else:
        part, text = reference_slice(sub, ("query_kind",))
        part = part[part["n_sites"] == part["n_sites"].max()]
        text = f"{text}, {int(part['n_sites'].max())} sites".lstrip(", ")
        arr = sorted(part["arrangement"].dropna().unique()) if "arrangement" in part else [None]
        arr = arr[:5]
        fig, axes = figures.new(ncols=len(arr), width=3.4, height=3.4, sharey=True)
        extra = ("arrangement",) if arr != [None] else ()
        table = _table(part, "recall", extra)
        for ax, level in zip(axes[0], arr, strict=True):
            sel = table if level is None else table[table["arrangement"] == level]
            figures.sweep_curve(ax, sel, "dims", "method", order=methods,
                                legend=ax is axes[0, 0], xlabel="dimensions",
                                ylabel="recall (exact nearest found)" if ax is axes[0, 0] else "")
            ax.set_ylim(0, 1.05)
            if level is not None:
                ax.set_title(f"{level} sites")
    cap = figures.caption(EXPERIMENT, used or "-", part if len(part) else ok_rows(sub),
                          f"{text}; bars: 95 % bootstrap CI over trials".lstrip("; "))
    return figures.save(fig, out, CHAPTER, "recall", "Thesis 3.3: recall per method vs "
                        "dimensions", cap)
