"""Chapter 2 (thesis 2.8): Q-Table vs Q-Block in the bait world as the dimension grows; claim C1.

Experiment ``ch2_qblock``: dims 2, 4, ..., 40 (env.n_baits = dims / 2) x {Q-Table (store.name
lattice), Q-Block (qblock)}, n = 10 divisions per dimension. A Q-Table trial that the memory
budget refuses is recorded with a status other than "ok".
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import claims, figures
from .derive import param, with_dims
from .load import OK, REFUSED, experiment_frame, ok_rows
from .stats import per_trial, select

CHAPTER = "ch2"
EXPERIMENT = "ch2_qblock"
EXPERIMENTS = (EXPERIMENT,)
STORES = {"lattice": "Q-Table", "qblock": "Q-Block"}
TABLE_LIMIT_DIMS = 8  # thesis: "Q-Table cannot perform execution over 8-dimensions"
QBLOCK_DIMS = 40  # thesis: "Q-Block can apply to 40-dimensions"
EQUIV_MARGIN = 0.10  # "equivalent" reward counts: within +-10 %
TIME_BAND = (1.5, 2.5)  # "about twice the time"

STATEMENT = ("Q-Table cannot run above 8 dimensions (memory); Q-Block runs up to 40; where both "
             "run, their reward counts are equivalent; Q-Block takes about twice the time.")


def frame(df: pd.DataFrame, budget: str | None = None) -> tuple[pd.DataFrame, str]:
    """The experiment's rows with ``dims`` and ``store`` (lattice | qblock) columns."""
    sub, used = experiment_frame(df, EXPERIMENT, budget)
    if sub.empty:
        return sub, used
    sub = with_dims(sub)
    sub["store"] = param(sub, "store_name", "lattice").astype(str)
    return sub, used


def ran_dims(sub: pd.DataFrame) -> pd.DataFrame:
    """Per (store, dims): trials attempted, that ran ("ok"), that were refused (memory)."""
    per = sub.groupby(["store", "dims", "run_key", "trial"])["status"].agg(
        lambda s: s.iloc[0] if (s == s.iloc[0]).all() else "mixed").rename("status").reset_index()
    per["ok"] = per["status"] == OK
    per["refused"] = per["status"] == REFUSED
    return per.groupby(["store", "dims"]).agg(attempted=("ok", "size"), ran=("ok", "sum"),
                                              refused=("refused", "sum")).reset_index()


def score(df: pd.DataFrame, budget: str | None = None) -> list[claims.Claim]:
    """Claim C1 from the ch2_qblock records."""
    sub, used = frame(df, budget)
    defs = {
        "table_limit": ("ch2_qblock, Q-Table: which dims have trials that ran (status ok) vs "
                        "refused"),
        "qblock_40": "ch2_qblock, Q-Block: every attempted dims ran, up to 40",
        "equivalent": ("ch2_qblock: per dims where both stores ran, per-trial mean reward over the "
                       "last 25 % of episodes; Q-Block vs Q-Table relative difference"),
        "time_2x": ("ch2_qblock: per-trial wall time (sum of episode seconds), ratio of means "
                    "Q-Block / Q-Table, geometric mean over the dims where both ran"),
    }
    if sub.empty:
        checks = [claims.not_run(k, v) for k, v in defs.items()]
        return [claims.Claim("C1", CHAPTER, STATEMENT, EXPERIMENTS, checks, used)]
    dims = ran_dims(sub)
    table = dims[dims["store"] == "lattice"]
    qblock = dims[dims["store"] == "qblock"]
    checks = []
    if table.empty:
        checks.append(claims.not_run("table_limit", defs["table_limit"]))
    else:
        ran_ok = table[table["ran"] > 0]["dims"]
        above = table[table["dims"] > TABLE_LIMIT_DIMS]
        below = table[table["dims"] <= TABLE_LIMIT_DIMS]
        failed = int((table["attempted"] - table["ran"] - table["refused"]).sum())
        max_ran = int(ran_ok.max()) if len(ran_ok) else 0
        holds = None if above.empty or failed else bool(
            (above["refused"] == above["attempted"]).all()
            and (below["ran"] == below["attempted"]).all())
        detail = (f"Q-Table ran up to {max_ran} dims; refused (memory) at "
                  f"{sorted(int(d) for d in table[table['refused'] > 0]['dims'])}")
        if failed:
            detail += f"; {failed} trial(s) failed for another reason, so the records cannot tell"
        if above.empty:
            detail += f"; no sweep point above {TABLE_LIMIT_DIMS} dims"
        checks.append(claims.exact("table_limit", defs["table_limit"], holds, detail))
    if qblock.empty:
        checks.append(claims.not_run("qblock_40", defs["qblock_40"]))
    else:
        failures = int((qblock["ran"] < qblock["attempted"]).sum())
        reached = int(qblock[qblock["ran"] > 0]["dims"].max()) if (qblock["ran"] > 0).any() else 0
        holds = False if failures else (True if reached >= QBLOCK_DIMS else None)
        detail = f"Q-Block ran up to {reached} dims; dims with failed trials: {failures}"
        if holds is None:
            detail += f" (the sweep stops below {QBLOCK_DIMS} dims)"
        checks.append(claims.exact("qblock_40", defs["qblock_40"], holds, detail))

    rewards = per_trial(sub, ["store", "dims"], "rewards", "last25")
    both = sorted(set(rewards[rewards["store"] == "lattice"]["dims"])
                  & set(rewards[rewards["store"] == "qblock"]["dims"]))
    pairs = [(select(rewards, store="qblock", dims=d), select(rewards, store="lattice", dims=d))
             for d in both]
    checks.append(claims.equivalence("equivalent", defs["equivalent"], pairs, EQUIV_MARGIN,
                                     claims.SHARES_BAITS))

    secs = per_trial(sub, ["store", "dims"], "seconds", "all", how="sum")
    groups = [np.asarray(select(secs, store=store, dims=d)) for d in both
              for store in ("qblock", "lattice")]

    def ratio(m):
        logs = [np.log(np.asarray(m[2 * i]) / np.asarray(m[2 * i + 1])) for i in range(len(both))]
        return np.exp(np.mean(np.stack(logs), axis=0))

    if both:
        checks.append(claims.band("time_2x", defs["time_2x"], groups, ratio, *TIME_BAND, 2.0,
                                  "x (Q-Block / Q-Table)", used, needs_thesis_budget=False))
    else:
        checks.append(claims.not_run("time_2x", defs["time_2x"]))
    reasons = {"time_2x": "wall time depends on the implementation (a compiled dense array vs a "
                          "compiled hash table), not only on the method",
               "equivalent": "Q-Block creates cells on first visit with fresh random Q values; "
                             "in high dimensions few cells are revisited"}
    return [claims.Claim("C1", CHAPTER, STATEMENT, EXPERIMENTS, checks, used, reasons=reasons)]


def plot(df: pd.DataFrame, out, results=None, budget: str | None = None) -> list[figures.Figure]:
    """Reward, time, memory and state count against dimension for both stores."""
    sub, used = frame(df, budget)
    exp = EXPERIMENT
    specs = [
        ("rewards_vs_dims", "rewards", "last25", "mean", "rewards per episode (last 25 %)",
         "Fig. 2.8 (thesis 2.8.1): reward count vs dimension, Q-Table vs Q-Block", False),
        ("time_vs_dims", "seconds", "all", "sum", "wall time per trial (s)",
         "Thesis 2.8.1: time per trial vs dimension", True),
        ("memory_vs_dims", "store_bytes", "last", "mean", "value-store memory at the end (bytes)",
         "Thesis 2.8.1: memory of the value store vs dimension", True),
        ("states_vs_dims", "n_states", "last", "mean", "number of states at the end",
         "Thesis 2.8.1: number of states vs dimension", True),
    ]
    out_figs = []
    for name, metric, window, how, ylabel, title, logy in specs:
        fig, axes = figures.new()
        ax = axes[0, 0]
        if sub.empty:
            figures.empty_axes(ax, f"{exp}: not run")
        else:
            table = per_trial(sub, ["store", "dims"], metric, window, how)
            figures.sweep_curve(ax, table, "dims", "store", label=lambda s: STORES.get(s, s),
                                xlabel="dimensions of the observation", ylabel=ylabel, logy=logy)
            refused = ran_dims(sub)
            refused = refused[refused["refused"] > 0]
            if len(refused):
                ax.plot(refused["dims"], np.zeros(len(refused)) if not logy else
                        np.full(len(refused), ax.get_ylim()[0]), "x", color=figures.LINE_COLOURS[0],
                        ms=7, clip_on=False, label="Q-Table refused (memory)")
                ax.legend(loc="best", frameon=False)
        cap = figures.caption(exp, used or "-", sub if not sub.empty else ok_rows(sub),
                              "bars: 95 % bootstrap CI over trials")
        out_figs.append(figures.save(fig, out, CHAPTER, name, title, cap))
    return out_figs
