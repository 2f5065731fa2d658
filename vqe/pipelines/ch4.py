"""Chapter 4 (thesis 4.5): the 4-D bait world; lattice sizes and VQE with radius; claims C2, C3.

Experiments: ``ch4_lattice`` (Q-Table, store.n in {10, 15}) and ``ch4_radius`` (VQE with radius,
store.radius swept, against the 15 x 15 lattice; the lattice rows are those of ch4_radius with
store.name lattice/qblock/vqe, or, if that experiment has none, the n = 15 rows of ch4_lattice at
the same budget).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import claims, figures
from .derive import param, with_method
from .load import experiment_frame
from .stats import per_trial, select

CHAPTER = "ch4"
EXPERIMENTS = ("ch4_lattice", "ch4_radius")
RADIUS = 0.045  # the thesis's "proper" radius
LATTICE_N = 15
FINAL_1500 = (1125.0, 1875.0)  # "about 1500": within +-25 %
FINAL_2000 = (1500.0, 2500.0)  # "about 2000": within +-25 %
MARGIN = 0.05  # smallest effect that counts as "more": 5 % of the reference

C2 = ("In the 4-D world the 10x10 lattice learns faster than 15x15 (more rewards early); final "
      "reward counts reach about 1500 per episode.")
C3 = ("VQE with radius 0.045 collects more rewards than the 15x15 lattice (about 2000) with fewer "
      "states.")


def lattice_frame(df, budget=None):
    """ch4_lattice rows with a ``store_n`` column."""
    return experiment_frame(df, "ch4_lattice", budget)


def radius_frame(df, budget=None):
    """ch4_radius rows plus the n = 15 lattice reference, with a ``method`` column."""
    sub, used = experiment_frame(df, "ch4_radius", budget)
    if sub.empty:
        return sub, used
    sub = with_method(sub)
    if not (sub["method"] == "lattice").any():
        lat, _ = experiment_frame(df, "ch4_lattice", used)
        lat = with_method(lat)
        lat = lat[param(lat, "store_n") == LATTICE_N]
        sub = pd.concat([sub, lat], ignore_index=True)
    return sub, used


def score(df: pd.DataFrame, budget: str | None = None) -> list[claims.Claim]:
    """Claims C2 and C3."""
    return [_c2(df, budget), _c3(df, budget)]


def _c2(df, budget):
    sub, used = lattice_frame(df, budget)
    d_early = ("ch4_lattice: per-trial mean reward over the first 25 % of episodes; "
               "n=10 minus n=15")
    d_final = ("ch4_lattice: per-trial mean reward over the last 25 % of episodes, mean over "
               "both lattice sizes (equal weight)")
    if sub.empty or "store_n" not in sub:
        checks = [claims.not_run("10x10 faster", d_early), claims.not_run("about 1500", d_final)]
        return claims.Claim("C2", CHAPTER, C2, ("ch4_lattice",), checks, used)
    early = per_trial(sub, ["store_n"], "rewards", "first25")
    final = per_trial(sub, ["store_n"], "rewards", "last25")
    checks = [claims.directional("10x10 faster", d_early, select(early, store_n=10),
                                 select(early, store_n=15), MARGIN, pairing=claims.SHARES_BAITS)]
    groups = [np.asarray(g) for g in (select(final, store_n=10), select(final, store_n=15))
              if len(g)]
    checks.append(claims.band("about 1500", d_final, groups,
                              lambda m: np.mean(np.stack([np.asarray(x) for x in m]), axis=0),
                              *FINAL_1500, 1500.0, "rewards/episode", used))
    reasons = {"about 1500": "absolute reward counts depend on pinned details the thesis leaves "
                             "open (step length, bait size, relocation rule)"}
    return claims.Claim("C2", CHAPTER, C2, ("ch4_lattice",), checks, used,
                        reasons=reasons)


def _c3(df, budget):
    sub, used = radius_frame(df, budget)
    d_more = ("ch4_radius: per-trial mean reward over the last 25 % of episodes; radius 0.045 "
              "minus the 15x15 lattice")
    d_states = ("ch4_radius: per-trial number of states at the last episode; 15x15 lattice "
                "minus radius 0.045")
    d_level = "ch4_radius: radius 0.045, per-trial mean reward over the last 25 % of episodes"
    names = ("radius > lattice", "fewer states", "about 2000")
    if sub.empty:
        checks = [claims.not_run(n, d) for n, d in zip(names, (d_more, d_states, d_level),
                                                        strict=True)]
        return claims.Claim("C3", CHAPTER, C3, ("ch4_radius",), checks, used)
    rad = sub[(sub["method"] == "radius") & np.isclose(param(sub, "store_radius", -1.0), RADIUS)]
    lat = sub[sub["method"] == "lattice"]
    r_final, l_final = (select(per_trial(g, [], "rewards", "last25")) for g in (rad, lat))
    r_states, l_states = (select(per_trial(g, [], "n_states", "last")) for g in (rad, lat))
    checks = [claims.directional(names[0], d_more, r_final, l_final, MARGIN,
                                 pairing=claims.SHARES_BAITS),
              claims.directional(names[1], d_states, l_states, r_states, MARGIN, unit="states",
                                 pairing=claims.SHARES_BAITS),
              claims.band(names[2], d_level, [np.asarray(r_final)], lambda m: np.asarray(m[0]),
                          *FINAL_2000, 2000.0, "rewards/episode", used)]
    reasons = {names[0]: "a radius store creates states on demand; with the pinned relocation "
                         "rule it may need more episodes than the lattice to catch up",
               names[2]: "absolute reward counts depend on pinned details the thesis leaves open"}
    return claims.Claim("C3", CHAPTER, C3, ("ch4_radius",), checks, used,
                        reasons=reasons)


def plot(df: pd.DataFrame, out, results=None, budget: str | None = None) -> list[figures.Figure]:
    """Figs. 4.9-4.12 and the radius sweep."""
    figs = []
    lat, used = lattice_frame(df, budget)
    band = "band: 95 % CI of the mean over trials"
    for name, metric, title in (
            ("fig4_9_rewards", "rewards", "Fig. 4.9: rewards per episode, 10x10 vs 15x15 lattice"),
            ("fig4_10_states", "n_states", "Fig. 4.10: states, 10x10 vs 15x15 lattice")):
        fig, axes = figures.new(width=6.0)
        if lat.empty:
            figures.empty_axes(axes[0, 0], "ch4_lattice: not run")
        else:
            figures.learning_curves(axes[0, 0], lat, "store_n", metric,
                                    label=lambda n: f"{int(n)}x{int(n)} lattice")
        figs.append(figures.save(fig, out, CHAPTER, name, title,
                                 figures.caption("ch4_lattice", used or "-", lat, band)))
    rad, used = radius_frame(df, budget)
    sel = rad.iloc[0:0]
    if not rad.empty:
        rad = rad.assign(curve=np.where(rad["method"] == "lattice", f"{LATTICE_N}x{LATTICE_N} "
                                        "lattice", "radius " + param(rad, "store_radius").map(
                                            lambda r: f"{r:g}")))
        sel = rad[(rad["method"] == "lattice") | np.isclose(param(rad, "store_radius", -1),
                                                            RADIUS)]
    for name, metric, title in (
            ("fig4_11_rewards", "rewards", "Fig. 4.11: rewards, VQE radius 0.045 vs 15x15 lattice"),
            ("fig4_12_states", "n_states", "Fig. 4.12: states, VQE radius 0.045 vs 15x15 lattice")):
        fig, axes = figures.new(width=6.0)
        if sel.empty:
            figures.empty_axes(axes[0, 0], "ch4_radius: not run")
        else:
            figures.learning_curves(axes[0, 0], sel, "curve", metric)
        figs.append(figures.save(fig, out, CHAPTER, name, title,
                                 figures.caption("ch4_radius", used or "-", sel, band)))
    fig, axes = figures.new(ncols=2, width=4.8)
    if rad.empty:
        for ax in axes[0]:
            figures.empty_axes(ax, "ch4_radius: not run")
    else:
        radius_only = rad[rad["method"] == "radius"]
        lattice = rad[rad["method"] == "lattice"]
        for ax, metric, window, ylabel in ((axes[0, 0], "rewards", "last25",
                                            "rewards per episode (last 25 %)"),
                                           (axes[0, 1], "n_states", "last", "states at the end")):
            table = per_trial(radius_only, ["store_radius"], metric, window)
            figures.sweep_curve(ax, table, "store_radius", xlabel="VQE radius r",
                                ylabel=ylabel)
            ref = per_trial(lattice, [], metric, window)["value"]
            if len(ref):
                ax.axhline(ref.mean(), color="#d62728", ls="--", lw=1.2,
                           label=f"{LATTICE_N}x{LATTICE_N} lattice (mean)")
                ax.legend(loc="best", frameon=False)
    figs.append(figures.save(fig, out, CHAPTER, "radius_sweep",
                             "Thesis 4.5: final rewards and states against the VQE radius",
                             figures.caption("ch4_radius", used or "-", rad,
                                             "bars: 95 % bootstrap CI over trials")))
    return figs
