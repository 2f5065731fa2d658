"""Drawing helpers shared by the chapter pipelines: curves with bands, sweeps, heat maps, saving.

Every figure is written as ``<out>/<chapter>/<name>.png`` and ``.svg`` with a title (what it
shows, which thesis figure) and a caption line naming the experiment, the budget and the number
of trials, so that a figure separated from the report still says where it came from.
"""

from __future__ import annotations

import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:  # scripts and tests draw off-screen; notebooks keep inline
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from . import stats  # noqa: E402
from .load import ok_rows  # noqa: E402

# Distinct colours for actions (Model I: straight red, right blue, left green as thesis Fig. 4.4)
ACTION_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
                  "#17becf")
LINE_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
                "#7f7f7f", "#bcbd22", "#17becf")
plt.rcParams.update({"font.size": 10, "axes.titlesize": 10, "legend.fontsize": 8,
                     "figure.dpi": 100, "savefig.dpi": 130, "svg.hashsalt": "vqe"})


@dataclass
class Figure:
    """A written figure: where it is and what its caption says."""

    chapter: str
    name: str
    png: Path
    svg: Path
    caption: str


def trials_text(df: pd.DataFrame) -> str:
    """"N trials" (or "N-M trials per point") over the run points in ``df`` that ran."""
    if df.empty or "status" not in df:
        return "0 trials"
    counts = ok_rows(df).groupby("run_key")["trial"].nunique()
    if counts.empty:
        return "0 trials"
    lo, hi = int(counts.min()), int(counts.max())
    return f"{lo} trials per point" if lo == hi else f"{lo}-{hi} trials per point"


def caption(experiment: str, budget: str, df: pd.DataFrame, extra: str = "") -> str:
    """The caption line: experiment, budget, trials, and what the band / bars mean."""
    parts = [f"experiment {experiment}", f"budget {budget}", trials_text(df)]
    if extra:
        parts.append(extra)
    return " | ".join(parts)


def new(ncols: int = 1, nrows: int = 1, width: float = 5.2, height: float = 3.8, **kw):
    """A figure with a grid of axes (always a 2-D array of axes)."""
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows),
                             squeeze=False, **kw)
    return fig, axes


def save(fig, out: str | Path, chapter: str, name: str, title: str, cap: str) -> Figure:
    """Title, caption, tight layout; write PNG and SVG; close the figure."""
    width = fig.get_figwidth()
    title = textwrap.fill(title, width=int(width * 11))
    wrapped = textwrap.fill(cap, width=int(width * 17))
    n_title, n_cap = title.count("\n") + 1, wrapped.count("\n") + 1
    height = fig.get_figheight()
    fig.suptitle(title, fontsize=11)
    fig.text(0.5, 0.005, wrapped, ha="center", va="bottom", fontsize=7.5, color="#333333")
    fig.tight_layout(rect=(0, min(0.3, 0.16 * n_cap / height), 1,
                           1 - min(0.3, 0.2 * n_title / height)))
    folder = Path(out) / chapter
    folder.mkdir(parents=True, exist_ok=True)
    png, svg = folder / f"{name}.png", folder / f"{name}.svg"
    fig.savefig(png)
    fig.savefig(svg, metadata={"Date": None})
    plt.close(fig)
    return Figure(chapter, name, png, svg, cap)


def empty_axes(ax, text: str) -> None:
    """Mark a panel whose records are missing, so the figure still exists and says why."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=9,
            color="#777777", wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def learning_curves(ax, df: pd.DataFrame, hue: str, metric: str = "rewards",
                    label=lambda v: str(v), order=None, ylabel: str | None = None) -> None:
    """Mean ``metric`` per episode for each level of ``hue``, with a 95 % band over trials."""
    df = ok_rows(df)
    if df.empty or hue not in df:
        empty_axes(ax, "no records")
        return
    levels = order if order is not None else sorted(df[hue].dropna().unique())
    for i, level in enumerate(levels):
        sub = df[df[hue] == level]
        if sub.empty:
            continue
        wide = sub.pivot_table(index="trial", columns="episode", values=metric, aggfunc="mean")
        m, lo, hi = stats.mean_ci(wide.to_numpy(float), axis=0)
        x = wide.columns.to_numpy(float) + 1
        colour = LINE_COLOURS[i % len(LINE_COLOURS)]
        ax.plot(x, m, color=colour, lw=1.6, label=f"{label(level)} (n={len(wide)})")
        if np.isfinite(lo).any():
            ax.fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel or {"rewards": "rewards per episode",
                             "n_states": "number of states"}.get(metric, metric))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", frameon=False)


def sweep_curve(ax, table: pd.DataFrame, x: str, hue: str | None = None,
                label=lambda v: str(v), xlabel: str | None = None, ylabel: str = "",
                logx: bool = False, logy: bool = False, order=None, legend: bool = True) -> None:
    """Mean per-trial value against ``x`` with 95 % bootstrap intervals, one line per ``hue``.

    ``table`` is a pipelines.stats.per_trial table (one value per trial); ``order`` fixes the
    hue levels (and so their colours) across panels.
    """
    if table.empty:
        empty_axes(ax, "no records")
        return
    hues = [None] if hue is None else (order if order is not None
                                       else sorted(table[hue].dropna().unique()))
    for i, level in enumerate(hues):
        sub = table if level is None else table[table[hue] == level]
        if sub.empty:
            continue
        xs, ms, los, his = [], [], [], []
        for xv, g in sub.groupby(x, sort=True):
            v = g["value"].to_numpy(float)
            est, lo, hi, _ = stats.bootstrap([v], lambda m: np.asarray(m[0]), n_boot=2000)
            xs.append(float(xv))
            ms.append(est)
            los.append(lo)
            his.append(hi)
        xs, ms = np.array(xs), np.array(ms)
        err = np.vstack([ms - np.array(los), np.array(his) - ms])
        colour = LINE_COLOURS[i % len(LINE_COLOURS)]
        ax.errorbar(xs, ms, yerr=err, color=colour, marker="o", ms=4, lw=1.4, capsize=3,
                    label=None if level is None else label(level))
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(ylabel)
    from matplotlib.ticker import LogLocator, NullLocator

    for set_scale, axis, log in ((ax.set_xscale, ax.xaxis, logx), (ax.set_yscale, ax.yaxis, logy)):
        if log:
            set_scale("log")
            axis.set_major_locator(LogLocator(numticks=6))
            axis.set_minor_locator(NullLocator())
    ax.grid(alpha=0.3)
    if hue is not None and legend:
        ax.legend(loc="best", frameon=False)


def heatmap(ax, table: pd.DataFrame, x: str, y: str, xlabel: str, ylabel: str,
            vmin=None, vmax=None, cbar_label: str = ""):
    """Mean per-trial value on an (x, y) grid; returns the image for a shared colour bar."""
    if table.empty:
        empty_axes(ax, "no records")
        return None
    grid = table.groupby([y, x])["value"].mean().unstack(x).sort_index().sort_index(axis=1)
    xs, ys = grid.columns.to_numpy(float), grid.index.to_numpy(float)
    dx = np.diff(xs).min() if len(xs) > 1 else 1.0
    dy = np.diff(ys).min() if len(ys) > 1 else 1.0
    im = ax.imshow(grid.to_numpy(float), origin="lower", aspect="auto", cmap="viridis",
                   extent=(xs[0] - dx / 2, xs[-1] + dx / 2, ys[0] - dy / 2, ys[-1] + dy / 2),
                   vmin=vmin, vmax=vmax, interpolation="nearest")
    ax.set_xticks(xs[:: max(1, int(np.ceil(len(xs) / 7)))])
    ax.set_yticks(ys[:: max(1, int(np.ceil(len(ys) / 7)))])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if cbar_label:
        ax.figure.colorbar(im, ax=ax, label=cbar_label, shrink=0.9)
    return im
