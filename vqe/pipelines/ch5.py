"""Chapter 5: how the arrangement of the VQEs changes learning (2-D); claims C4-C7.

Experiments: ``ch5_m1_noise`` (Model I, n x noise), ``ch5_m1_rotation`` (Model I 20x20, angle),
``ch5_m2_noise`` (Model II, n x noise), ``ch5_m2_rotation`` (Model II, n x VQE angle x action
angle x N), ``ch5_m2_rotation360`` (Model II, 4 actions at 45 degrees, VQE angle 0-360).
The thesis plots "the average number of rewards" of a run: the per-trial mean over all episodes.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import claims, figures, partition
from .derive import param, with_offset
from .load import experiment_frame
from .stats import EMPTY, groups_of, per_trial

CHAPTER = "ch5"
EXPERIMENTS = ("ch5_m1_noise", "ch5_m1_rotation", "ch5_m2_noise", "ch5_m2_rotation",
               "ch5_m2_rotation360")
MARGIN = 0.05
TOLERANCE = 5.0  # degrees: neighbours of the claimed angle on the 5-degree grid are not rivals
BEST_OFFSET = {3: 60.0, 4: 45.0, 6: 30.0}  # thesis: best misalignment per number of actions
# Every chapter-5 comparison is between VQE sets of one size n in one world: trial k of each
# point draws the same initial Q values and start state (docs/interpretations.md, "Common
# random numbers"); jittered sets also share the jitter's uniforms.
PAIRED = claims.SHARES_START
PAIRED_JITTER = claims.SHARES_JITTER

C4 = "Model I: reward counts fall as lattice noise grows (10x10 and 20x20)."
C5 = "Model I: rotating the 20x20 lattice lowers reward counts most at 45 degrees."
C6 = "Model II: jittered (random) arrangements learn more slowly than the lattice."
C7 = ("Model II: with 4 actions, reward counts are highest when VQE angle and action angle differ "
      "by 45 degrees and lowest when equal; with 3 actions best at 60, with 6 actions at 30.")
BAND = "band: 95 % CI of the mean over trials"
BARS = "bars: 95 % bootstrap CI over trials"


def _levels(table: pd.DataFrame, col: str):
    """The sorted levels of ``col`` and their groups (pipelines.stats.Trials, which pair)."""
    by = groups_of(table, col)
    return list(by), list(by.values())


def _sizes(sub: pd.DataFrame) -> list:
    return sorted(param(sub, "store_n", 0).dropna().unique())


def score(df: pd.DataFrame, budget: str | None = None) -> list[claims.Claim]:
    """Claims C4-C7."""
    return [_c4(df, budget), _c5(df, budget), _c6(df, budget), _c7(df, budget)]


def _c4(df, budget):
    sub, used = experiment_frame(df, "ch5_m1_noise", budget)
    d = ("ch5_m1_noise, store.n = {n}: per-trial mean reward over all episodes against "
         "store.noise; relative change across the noise range")
    if sub.empty:
        checks = [claims.not_run(f"falls with noise, n={n}", d.format(n=n)) for n in (10, 20)]
        return claims.Claim("C4", CHAPTER, C4, ("ch5_m1_noise",), checks, used)
    sub = sub.assign(**{"store_n": param(sub, "store_n", 0), "store_noise": param(
        sub, "store_noise", 0.0)})
    checks = []
    for n in _sizes(sub):
        table = per_trial(sub[sub["store_n"] == n], ["store_noise"], "rewards", "all")
        levels, groups = _levels(table, "store_noise")
        checks.append(claims.trend(f"falls with noise, n={int(n)}", d.format(n=int(n)), levels,
                                   groups, -1, MARGIN, PAIRED_JITTER))
    return claims.Claim("C4", CHAPTER, C4, ("ch5_m1_noise",), checks, used)


def _c5(df, budget):
    sub, used = experiment_frame(df, "ch5_m1_rotation", budget)
    d_drop = ("ch5_m1_rotation: per-trial mean reward over all episodes; angle 0 minus angle 45")
    d_min = ("ch5_m1_rotation: per-trial mean reward over all episodes; the lowest mean among "
             "angles more than 5 degrees from 45, minus the mean at 45")
    if sub.empty:
        checks = [claims.not_run("45 below 0", d_drop), claims.not_run("lowest at 45", d_min)]
        return claims.Claim("C5", CHAPTER, C5, ("ch5_m1_rotation",), checks, used)
    table = per_trial(sub.assign(angle=param(sub, "store_angle", 0.0)), ["angle"], "rewards",
                      "all")
    levels, groups = _levels(table, "angle")
    by = dict(zip(levels, groups, strict=True))
    checks = [claims.directional("45 below 0", d_drop, by.get(0.0, EMPTY), by.get(45.0, EMPTY),
                                 MARGIN, pairing=PAIRED),
              claims.extremal("lowest at 45", d_min, levels, groups, 45.0, TOLERANCE, -1, MARGIN,
                              "rewards/episode", PAIRED)]
    return claims.Claim("C5", CHAPTER, C5, ("ch5_m1_rotation",), checks, used)


def _c6(df, budget):
    sub, used = experiment_frame(df, "ch5_m2_noise", budget)
    d = ("ch5_m2_noise, store.n = {n}: per-trial mean reward over the first 25 % of episodes; "
         "lattice (noise 0) minus the largest noise")
    if sub.empty:
        checks = [claims.not_run(f"lattice faster, n={n}", d.format(n=n)) for n in (10, 20)]
        return claims.Claim("C6", CHAPTER, C6, ("ch5_m2_noise",), checks, used)
    sub = sub.assign(**{"store_n": param(sub, "store_n", 0), "store_noise": param(
        sub, "store_noise", 0.0)})
    checks = []
    for n in _sizes(sub):
        table = per_trial(sub[sub["store_n"] == n], ["store_noise"], "rewards", "first25")
        levels, groups = _levels(table, "store_noise")
        lattice = groups[0] if levels and levels[0] == 0 else EMPTY
        jitter = groups[-1] if levels and levels[-1] > 0 else EMPTY
        checks.append(claims.directional(f"lattice faster, n={int(n)}", d.format(n=int(n)),
                                         lattice, jitter, MARGIN, pairing=PAIRED_JITTER))
    return claims.Claim("C6", CHAPTER, C6, ("ch5_m2_noise",), checks, used)


def _c7(df, budget):
    """From ch5_m2_rotation (N = 3, 4, 6); the N = 4 part also from ch5_m2_rotation360 (the
    lattice turned all the way round against actions at 45 degrees), when it ran."""
    sub, used = experiment_frame(df, "ch5_m2_rotation", budget)
    full, used360 = experiment_frame(df, "ch5_m2_rotation360", budget)
    sources = ("ch5_m2_rotation", "ch5_m2_rotation360")
    checks = []
    if sub.empty:
        checks += [claims.not_run(f"N={N}", _C7_CONTRAST.format(
            exp="ch5_m2_rotation", N=N, n="10, 20", b=int(b))) for N, b in BEST_OFFSET.items()]
    else:
        checks += _c7_checks(sub, "ch5_m2_rotation", BEST_OFFSET)
    if not full.empty:
        checks += _c7_checks(full, "ch5_m2_rotation360", {4: BEST_OFFSET[4]}, " (360)")
    return claims.Claim("C7", CHAPTER, C7, sources, checks, used or used360)


_C7_CONTRAST = ("{exp}, N = {N}, store.n = {n}: per-trial mean reward over all episodes, pooled "
                "by offset = |VQE angle - action angle| folded by 360/N; offset {b} minus offset 0")
_C7_BEST = ("{exp}, N = {N}, store.n = {n}: as above; mean at offset {b} minus the highest mean "
            "among offsets more than 5 degrees away")
_C7_LOW = ("{exp}, N = 4, store.n = {n}: as above; the lowest mean among offsets above 5 "
           "degrees minus the mean at offset 0")


def _c7_checks(sub, exp, best_by_n, tag=""):
    """C7's checks on one experiment's records: per N and lattice size, the claimed offset
    against offset 0, the claimed offset highest, and (N = 4) offset 0 lowest."""
    sub = with_offset(sub).assign(**{"store_n": param(sub, "store_n", 0),
                                     "env_n_actions": param(sub, "env_n_actions", 4)})
    checks = []
    for N, best in best_by_n.items():
        for n in _sizes(sub):
            part = sub[(sub["env_n_actions"] == N) & (sub["store_n"] == n)]
            fmt = dict(exp=exp, N=N, n=int(n), b=int(best))
            if part.empty:
                checks.append(claims.not_run(f"N={N}, n={int(n)}: {int(best)} > 0{tag}",
                                             _C7_CONTRAST.format(**fmt)))
                continue
            table = per_trial(part, ["offset"], "rewards", "all")
            levels, groups = _levels(table, "offset")
            by = dict(zip(levels, groups, strict=True))
            checks.append(claims.directional(f"N={N}, n={int(n)}: {int(best)} > 0{tag}",
                                             _C7_CONTRAST.format(**fmt), by.get(best, EMPTY),
                                             by.get(0.0, EMPTY), MARGIN, pairing=PAIRED))
            checks.append(claims.extremal(f"N={N}, n={int(n)}: highest at {int(best)}{tag}",
                                          _C7_BEST.format(**fmt), levels, groups, best, TOLERANCE,
                                          +1, MARGIN, "rewards/episode", PAIRED))
            if N == 4:
                checks.append(claims.extremal(f"N=4, n={int(n)}: lowest at 0{tag}",
                                              _C7_LOW.format(**fmt), levels, groups, 0.0,
                                              TOLERANCE, -1, MARGIN, "rewards/episode", PAIRED))
    return checks


def plot(df: pd.DataFrame, out, results=None, budget: str | None = None) -> list[figures.Figure]:
    """Figs. 5.3, 5.6, 5.10, 5.13-5.15, and the arrangement pictures 5.1-5.9 from snapshots."""
    figs = []
    for exp, name, title in (
            ("ch5_m1_noise", "fig5_3_m1_noise", "Fig. 5.3: Model I, mean rewards vs lattice noise"),
            ("ch5_m2_noise", "fig5_10_m2_noise_sweep",
             "Fig. 5.10 (sweep): Model II, mean rewards vs lattice noise")):
        sub, used = experiment_frame(df, exp, budget)
        fig, axes = figures.new(width=5.6)
        if sub.empty:
            figures.empty_axes(axes[0, 0], f"{exp}: not run")
        else:
            sub = sub.assign(**{"store_n": param(sub, "store_n", 0),
                                "store_noise": param(sub, "store_noise", 0.0)})
            table = per_trial(sub, ["store_n", "store_noise"], "rewards", "all")
            figures.sweep_curve(axes[0, 0], table, "store_noise", "store_n",
                                label=lambda n: f"{int(n)}x{int(n)} VQEs",
                                xlabel="noise (0 = lattice)", ylabel="mean rewards per episode")
        figs.append(figures.save(fig, out, CHAPTER, name, title,
                                 figures.caption(exp, used or "-", sub, BARS)))
    figs.append(_rotation(df, budget, out))
    figs.append(_m2_noise_curves(df, budget, out))
    figs += _heatmaps(df, budget, out)
    figs.append(_offset(df, budget, out))
    figs.append(_rotation360(df, budget, out))
    if results is not None:
        figs += partition.arrangement_figures(df, results, out, CHAPTER, budget)
    return figs


def _rotation(df, budget, out):
    sub, used = experiment_frame(df, "ch5_m1_rotation", budget)
    fig, axes = figures.new(width=5.6)
    if sub.empty:
        figures.empty_axes(axes[0, 0], "ch5_m1_rotation: not run")
    else:
        table = per_trial(sub.assign(angle=param(sub, "store_angle", 0.0)), ["angle"], "rewards")
        figures.sweep_curve(axes[0, 0], table, "angle", xlabel="rotation of the 20x20 lattice "
                            "(degrees)", ylabel="mean rewards per episode")
        axes[0, 0].set_xticks(np.arange(0, 91, 15))
    return figures.save(fig, out, CHAPTER, "fig5_6_m1_rotation",
                        "Fig. 5.6: Model I, mean rewards vs rotation of the 20x20 lattice",
                        figures.caption("ch5_m1_rotation", used or "-", sub, BARS))


def _m2_noise_curves(df, budget, out):
    sub, used = experiment_frame(df, "ch5_m2_noise", budget)
    sizes = _sizes(sub) if not sub.empty else [None]
    fig, axes = figures.new(ncols=len(sizes), width=5.0, sharey=True)
    for ax, n in zip(axes[0], sizes, strict=True):
        if n is None:
            figures.empty_axes(ax, "ch5_m2_noise: not run")
            continue
        part = sub[param(sub, "store_n", 0) == n].assign(noise=lambda f: param(f, "store_noise",
                                                                               0.0))
        figures.learning_curves(ax, part, "noise", label=lambda v: "lattice" if v == 0 else
                                f"noise {v:g}")
        ax.set_title(f"{int(n)}x{int(n)} VQEs")
    return figures.save(fig, out, CHAPTER, "fig5_10_m2_noise",
                        "Fig. 5.10: Model II, learning curves of lattice and jittered VQEs",
                        figures.caption("ch5_m2_noise", used or "-", sub, BAND))


def _heatmaps(df, budget, out):
    sub, used = experiment_frame(df, "ch5_m2_rotation", budget)
    figs = []
    for n, name in ((10, "fig5_13_heatmap_n10"), (20, "fig5_14_heatmap_n20")):
        part = sub[param(sub, "store_n", 0) == n] if not sub.empty else sub
        counts = sorted(param(part, "env_n_actions", 4).dropna().unique()) if len(part) else []
        fig, axes = figures.new(ncols=max(1, len(counts)), width=4.2, height=3.8)
        if not counts:
            figures.empty_axes(axes[0, 0], f"ch5_m2_rotation, n={n}: not run")
        for ax, N in zip(axes[0], counts, strict=False):
            sel = part[param(part, "env_n_actions", 4) == N]
            table = per_trial(sel.assign(v=param(sel, "store_angle", 0.0),
                                         a=param(sel, "env_action_angle", 0.0)),
                              ["v", "a"], "rewards")
            figures.heatmap(ax, table, "a", "v", "action angle (degrees)",
                            "VQE angle (degrees)", cbar_label="mean rewards per episode")
            ax.set_title(f"{int(N)} actions")
        figs.append(figures.save(
            fig, out, CHAPTER, name,
            f"Fig. 5.{13 if n == 10 else 14}: Model II, {n}x{n} VQEs, mean rewards over VQE "
            "angle x action angle", figures.caption("ch5_m2_rotation", used or "-", part,
                                                    "cell: mean over trials")))
    return figs


def _offset(df, budget, out):
    sub, used = experiment_frame(df, "ch5_m2_rotation", budget)
    counts = sorted(param(sub, "env_n_actions", 4).dropna().unique()) if len(sub) else []
    fig, axes = figures.new(ncols=max(1, len(counts)), width=4.2)
    if not counts:
        figures.empty_axes(axes[0, 0], "ch5_m2_rotation: not run")
    sub = with_offset(sub) if len(sub) else sub
    for ax, N in zip(axes[0], counts, strict=False):
        sel = sub[param(sub, "env_n_actions", 4) == N]
        table = per_trial(sel.assign(n=param(sel, "store_n", 0)), ["n", "offset"], "rewards")
        figures.sweep_curve(ax, table, "offset", "n", label=lambda v: f"{int(v)}x{int(v)} VQEs",
                            xlabel=f"offset |VQE - action angle| folded by {360 / N:g} (deg)",
                            ylabel="mean rewards per episode")
        best = BEST_OFFSET.get(int(N))
        if best is not None:
            ax.axvline(best, color="#777777", ls=":", lw=1)
        ax.set_title(f"{int(N)} actions (thesis best: {best:g})" if best else f"{int(N)} actions")
    return figures.save(fig, out, CHAPTER, "fig5_13_14_offset",
                        "Figs. 5.13-5.14 summarised: mean rewards vs folded angle offset",
                        figures.caption("ch5_m2_rotation", used or "-", sub, BARS))


def _rotation360(df, budget, out):
    sub, used = experiment_frame(df, "ch5_m2_rotation360", budget)
    fig, axes = figures.new(width=6.4)
    if sub.empty:
        figures.empty_axes(axes[0, 0], "ch5_m2_rotation360: not run")
    else:
        table = per_trial(sub.assign(n=param(sub, "store_n", 0), v=param(sub, "store_angle", 0.0)),
                          ["n", "v"], "rewards")
        figures.sweep_curve(axes[0, 0], table, "v", "n", label=lambda v: f"{int(v)}x{int(v)} VQEs",
                            xlabel="VQE angle (degrees); action angle 45",
                            ylabel="mean rewards per episode")
        axes[0, 0].set_xticks(np.arange(0, 361, 45))
    return figures.save(fig, out, CHAPTER, "fig5_15_rotation360",
                        "Fig. 5.15: Model II, 4 actions at 45 degrees, mean rewards vs VQE angle",
                        figures.caption("ch5_m2_rotation360", used or "-", sub, BARS))
