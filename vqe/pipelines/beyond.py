"""Beyond the thesis (issue 15, item 5): the stores compared on Gymnasium's classic control.

Experiments ``beyond_mountaincar``, ``beyond_cartpole``, ``beyond_acrobot``,
``beyond_pendulum`` (conf/experiment/beyond_*.yaml, ``make beyond``): the Q-Table, a VQE set
(MountainCar: the lattice rotated by 30 degrees; the others: uniform random sites) and tile
coding, each at several sizes (``store.n``), and the adaptive stores, addition and integration,
one point per grouping (LBG, block counting), budgets ``full`` and ``quick``. Figures per task:

- ``<task>_curves``: the return per episode (mean over trials in blocks of episodes, with the
  95 % interval of the mean over trials), one panel per store, one curve per size (per
  grouping for an adaptive store);
- ``<task>_tradeoff``: the final return (mean of the last 25 % of episodes, per trial) against
  the number of states held at the end (log scale), one line per store, 95 % bootstrap
  intervals over trials;

and ``mountaincar_partitions``: the final partitions of MountainCar's observation box (position,
velocity) coloured by greedy action (push left, none, push right), the Q-Table's and the VQE
set's at n = 20 (tile coding has no partition of its own: its tilings overlap).

No claim of the thesis is scored here (:func:`score` returns none); :func:`section` is the
report's section comparing the stores (one table row per task, store and size).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import figures, partition
from .derive import param
from .load import experiment_frame, ok_rows
from .stats import per_trial

CHAPTER = "beyond"
TASKS = ("mountaincar", "cartpole", "acrobot", "pendulum")
EXPERIMENTS = tuple(f"beyond_{t}" for t in TASKS)
STORES = ("lattice", "vqe", "tiles", "addition", "integration")
ADAPTIVE = ("addition", "integration")
STORE_LABELS = {"lattice": "Q-Table", "vqe": "VQE", "tiles": "tile coding",
                "addition": "addition", "integration": "integration"}
GROUPING = "store_adapt_grouping"
GROUPING_LABELS = {"lbg": "LBG", "auto": "LBG", "blocks": "block counting"}
TASK_TITLES = {"mountaincar": "MountainCar-v0", "cartpole": "CartPole-v1",
               "acrobot": "Acrobot-v1", "pendulum": "Pendulum-v1 (5 torques)"}
RETURN = "extra_episode_return"
BLOCKS = 50  # points of a learning curve: episodes averaged in this many blocks
PARTITION_N = 20
MC_ACTIONS = ("push left", "no push", "push right")


def task_frame(df: pd.DataFrame, task: str, budget: str | None = None):
    """The rows of one task's experiment at one budget (full before quick), and the budget."""
    return experiment_frame(df, f"beyond_{task}", budget)


def score(df: pd.DataFrame, budget: str | None = None) -> list:
    """No thesis claim is scored beyond the thesis."""
    return []


def _blocked(sub: pd.DataFrame) -> pd.DataFrame:
    """Episodes replaced by the first episode of their block (BLOCKS blocks a run), so that a
    learning curve averages each trial's returns within a block."""
    n_ep = int(sub["episode"].max()) + 1
    width = max(1, -(-n_ep // BLOCKS))
    return sub.assign(episode=(sub["episode"] // width) * width + (width - 1) / 2.0)


def with_grouping(sub: pd.DataFrame) -> pd.DataFrame:
    """``sub`` with the column ``grouping``: an adaptive store's grouping label (LBG, block
    counting), "-" for a fixed store (which does not read it)."""
    names = param(sub, "store_name")
    labels = param(sub, GROUPING, "auto").fillna("auto").map(GROUPING_LABELS)
    return sub.assign(grouping=labels.where(names.isin(ADAPTIVE), "-"))


def _curves(sub, used, out, task):
    stores = [s for s in STORES if (param(sub, "store_name") == s).any()]
    fig, axes = figures.new(ncols=max(1, len(stores)), width=4.2, height=3.4, sharey=True)
    if sub.empty or RETURN not in sub:
        figures.empty_axes(axes[0, 0], f"beyond_{task}: not run")
    for ax, store in zip(axes[0], stores, strict=False):
        part = _blocked(ok_rows(sub[param(sub, "store_name") == store]))
        if store in ADAPTIVE:
            figures.learning_curves(ax, with_grouping(part), "grouping", RETURN,
                                    ylabel="return per episode")
        else:
            figures.learning_curves(ax, part, "store_n", RETURN, ylabel="return per episode",
                                    label=lambda n: f"n = {int(n)}")
        ax.set_title(STORE_LABELS[store], fontsize=10)
    return figures.save(fig, out, CHAPTER, f"{task}_curves",
                        f"{TASK_TITLES[task]}: return per episode by store and size",
                        figures.caption(f"beyond_{task}", used or "-", sub,
                                        f"mean of blocks of episodes ({BLOCKS} a run); band: "
                                        "95 % CI of the mean over trials"))


def tradeoff_table(sub: pd.DataFrame) -> pd.DataFrame:
    """Per trial: store, n (null for an adaptive store), grouping (:func:`with_grouping`),
    ``variant`` (the store's label, with its grouping for an adaptive store), its final return
    (last 25 % of episodes) and ``states``, the mean number of states its run point held at the
    end."""
    by = ["store_name", "store_n", "grouping"]
    if sub.empty or RETURN not in sub:
        return pd.DataFrame(columns=by + ["variant", "run_key", "trial", "value", "states"])
    sub = with_grouping(sub).assign(store_n=param(sub, "store_n"))
    final = per_trial(sub, by, RETURN, "last25")
    states = per_trial(sub, by, "n_states", "last")
    mean_states = states.groupby("run_key")["value"].mean()
    variant = [STORE_LABELS.get(s, s) + ("" if g == "-" else f" ({g})")
               for s, g in zip(final["store_name"], final["grouping"], strict=True)]
    return final.assign(states=final["run_key"].map(mean_states), variant=variant)


def _variant_order(table: pd.DataFrame) -> list[str]:
    """The variants of a trade-off table in the order of STORES, then grouping."""
    rank = {s: i for i, s in enumerate(STORES)}
    pairs = table[["store_name", "grouping", "variant"]].drop_duplicates()
    pairs = pairs.assign(rank=pairs["store_name"].map(rank))
    return list(pairs.sort_values(["rank", "grouping"], kind="stable")["variant"])


def _tradeoff(sub, used, out, task):
    fig, axes = figures.new(width=5.6, height=3.8)
    table = tradeoff_table(sub)
    if table.empty:
        figures.empty_axes(axes[0, 0], f"beyond_{task}: not run")
    else:
        figures.sweep_curve(axes[0, 0], table, "states", hue="variant",
                            order=_variant_order(table), label=str, logx=True,
                            xlabel="states held at the end (rows)",
                            ylabel="final return (last 25 % of episodes)")
    return figures.save(fig, out, CHAPTER, f"{task}_tradeoff",
                        f"{TASK_TITLES[task]}: final return against the number of states",
                        figures.caption(f"beyond_{task}", used or "-", sub,
                                        "bars: 95 % bootstrap CI over trials"))


def _partitions(df, results, out, budget):
    fig, axes = figures.new(ncols=2, width=5.2, height=3.9)
    used = "-"
    for ax, store in zip(axes[0], ("lattice", "vqe"), strict=True):
        found = (partition.pick(df, results, "beyond_mountaincar",
                                {"store_name": store, "store_n": PARTITION_N}, budget)
                 if results is not None else "no results folder")
        if isinstance(found, str):
            figures.empty_axes(ax, found.replace("; ", ";\n"))
            continue
        snap, params, run_key, trial = found
        used = params.get("budget", used)
        partition.draw(ax, snap, "task", legend=False)
        ax.set_aspect("auto")
        ax.set_xlabel("position")
        ax.set_ylabel("velocity")
        ax.set_title(f"{STORE_LABELS[store]} n = {PARTITION_N} (run {run_key[:8]}, trial "
                     f"{trial})", fontsize=9)
    from matplotlib.patches import Patch

    palette = [partition._lighten(figures.ACTION_COLOURS[a]) for a in range(3)]
    axes[0, 1].legend(handles=[Patch(facecolor=palette[a], edgecolor="#333333",
                                     label=MC_ACTIONS[a]) for a in range(3)],
                      loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                      title="greedy action", title_fontsize=8)
    return figures.save(fig, out, CHAPTER, "mountaincar_partitions",
                        "MountainCar-v0: final partitions coloured by greedy action",
                        f"experiment beyond_mountaincar | budget {used} | final snapshot of "
                        "one trial each")


def plot(df: pd.DataFrame, out, results=None, budget: str | None = None) -> list:
    """Every figure of the chapter (module docstring)."""
    figs = []
    for task in TASKS:
        sub, used = task_frame(df, task, budget)
        figs.append(_curves(sub, used, out, task))
        figs.append(_tradeoff(sub, used, out, task))
    figs.append(_partitions(df, results, out, budget))
    return figs


def section(df: pd.DataFrame, budget: str | None = None) -> list[str]:
    """The report's section comparing the stores: per task, store and size, the final return
    (mean over trials, with its 95 % interval) and the states held; markdown lines, none when
    no beyond_* experiment has records."""
    from .stats import mean_ci

    rows = []
    for task in TASKS:
        sub, used = task_frame(df, task, budget)
        table = tradeoff_table(sub)
        for variant in _variant_order(table):
            of_variant = table[table["variant"] == variant]
            for n, g in of_variant.groupby("store_n", sort=True, dropna=False):
                values = g["value"].to_numpy(float)
                m, lo, hi = mean_ci(values[:, None], axis=0)
                rows.append((task, used, variant, "-" if pd.isna(n) else str(int(n)),
                             float(m[0]), float(lo[0]), float(hi[0]),
                             float(g["states"].mean()), len(values)))
    if not rows:
        return []
    lines = ["## Beyond the thesis: the stores on classic control", "",
             "Tabular Q-learning (alpha 0.1, gamma 0.99, epsilon 0.1) on Gymnasium's classic "
             "control (compiled twins, bit-equal to Gymnasium), experiments beyond_<task> "
             "(figures in figures/beyond/). Final return: mean over trials of each trial's "
             "mean return over the last 25 % of episodes, with the 95 % interval of the mean; "
             "states: rows held at the end.", "",
             "| task | budget | store | n | final return [95 % CI] | states | trials |",
             "|---|---|---|---:|---|---:|---:|"]
    for task, used, store, n, m, lo, hi, states, k in rows:
        ci = f"[{lo:.1f}, {hi:.1f}]" if np.isfinite(lo) else ""
        lines.append(f"| {TASK_TITLES[task]} | {used} | {store} | {n} | {m:.1f} {ci} | "
                     f"{states:.0f} | {k} |")
    return lines + [""]
