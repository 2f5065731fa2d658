"""Partition pictures (docs/model.md §10): Voronoi cells of a snapshot coloured by greedy action.

The picture is an exact raster of "nearest site" over the observation box: every pixel centre
is assigned to its nearest site (Euclidean, ties to the lowest index, as the stores do), filled
with the colour of that site's greedy action (argmax of its Q row, ties to the lowest action);
pixels whose neighbour belongs to another site draw the cell boundaries, and the sites are marked
by origin (vqe.result.ORIGIN_*). Only 2-D observations can be drawn.

Run one from the command line::

    python -m pipelines.partition <run_key> [--trial K] [--results results] [--out file.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from vqe.records.paths import RecordPaths
from vqe.records.regenerate import command as regenerate_command
from vqe.records.schema import config_keys

from . import figures
from .derive import param
from .load import (
    experiment_frame,
    find_snapshots,
    load_records,
    load_snapshot,
    param_columns,
    run_params,
)

ORIGIN_MARKERS = {0: ("s", "cell"), 1: ("o", "arranged"), 2: ("^", "radius"),
                  3: ("x", "temporary"), 4: ("D", "added"), 5: ("*", "merged")}
MODEL1_ACTIONS = ("straight", "right turn", "left turn")
RESOLUTION = 400


def greedy(q: np.ndarray) -> np.ndarray:
    """Greedy action of each Q row (ties to the lowest action index)."""
    return np.argmax(np.asarray(q, float), axis=1)


def raster(sites: np.ndarray, low, high, resolution: int = RESOLUTION) -> np.ndarray:
    """(resolution, resolution) index of the nearest site at each pixel centre (row 0 = low y)."""
    sites = np.asarray(sites, float)
    low, high = np.asarray(low, float), np.asarray(high, float)
    xs = low[0] + (np.arange(resolution) + 0.5) * (high[0] - low[0]) / resolution
    ys = low[1] + (np.arange(resolution) + 0.5) * (high[1] - low[1]) / resolution
    px, py = np.meshgrid(xs, ys, indexing="xy")
    pts = np.column_stack([px.ravel(), py.ravel()])
    if len(sites) == 1:
        return np.zeros((resolution, resolution), np.int64)
    _, idx = cKDTree(sites).query(pts, k=2)
    # exact tie rule: recompute both candidates' squared distances, keep the lower index on a tie
    d0 = ((pts - sites[idx[:, 0]]) ** 2).sum(axis=1)
    d1 = ((pts - sites[idx[:, 1]]) ** 2).sum(axis=1)
    out = np.where((d1 < d0) | ((d1 == d0) & (idx[:, 1] < idx[:, 0])), idx[:, 1], idx[:, 0])
    return out.reshape(resolution, resolution)


def boundaries(labels: np.ndarray) -> np.ndarray:
    """Pixels that touch a pixel of another cell (right or upper neighbour)."""
    edge = np.zeros(labels.shape, bool)
    edge[:, :-1] |= labels[:, :-1] != labels[:, 1:]
    edge[:-1, :] |= labels[:-1, :] != labels[1:, :]
    return edge


def changed_fraction(a: dict, b: dict, resolution: int = 200) -> float:
    """Fraction of the observation box whose greedy action differs between two snapshots."""
    ga = greedy(a["q"])[raster(a["sites"], a["obs_low"], a["obs_high"], resolution)]
    gb = greedy(b["q"])[raster(b["sites"], b["obs_low"], b["obs_high"], resolution)]
    return float(np.mean(ga != gb))


def action_labels(env_name: str, n_actions: int, action_angle: float = 0.0) -> list[str]:
    """Legend text of each action: Model I by name, Model II by direction, an episodic task
    (any other name) by number."""
    if env_name in ("model1", "baitworld") and n_actions == 3:
        return list(MODEL1_ACTIONS)
    if env_name not in ("model2", ""):
        return [f"action {k}" for k in range(n_actions)]
    return [f"action {k}: {round((action_angle + 360.0 * k / n_actions) % 360, 1):g} deg"
            for k in range(n_actions)]


def _lighten(hex_colour: str, amount: float = 0.45) -> np.ndarray:
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)]) / 255
    return rgb + (1 - rgb) * amount


def draw(ax, snap: dict, env_name: str = "", action_angle: float = 0.0, keep=None,
         resolution: int = RESOLUTION, legend: bool = True) -> None:
    """Draw one snapshot's partition on ``ax``; ``keep`` is an optional boolean mask of sites."""
    sites, q = np.asarray(snap["sites"], float), np.asarray(snap["q"], float)
    origin = np.asarray(snap.get("origin", np.ones(len(sites))), int)
    if keep is not None:
        sites, q, origin = sites[keep], q[keep], origin[keep]
    if sites.ndim != 2 or sites.shape[1] != 2 or len(sites) == 0:
        dims = sites.shape[1] if sites.ndim == 2 else "?"
        figures.empty_axes(ax, f"partition pictures need 2-D observations (this has {dims})")
        return
    low, high = np.asarray(snap["obs_low"], float), np.asarray(snap["obs_high"], float)
    env_name = env_name or ("model1" if np.allclose(high - low, 1) else "model2")
    n_act = q.shape[1]
    act = greedy(q)
    labels = raster(sites, low, high, resolution)
    palette = np.array([_lighten(figures.ACTION_COLOURS[a % len(figures.ACTION_COLOURS)])
                        for a in range(n_act)])
    img = palette[act[labels]]
    img[boundaries(labels)] = (0.15, 0.15, 0.15)
    ax.imshow(img, origin="lower", extent=(low[0], high[0], low[1], high[1]),
              interpolation="nearest", aspect="equal")
    size = float(np.clip(1600 / len(sites), 6, 60))
    handles = []
    for code, (marker, name) in ORIGIN_MARKERS.items():
        sel = origin == code
        if not sel.any():
            continue
        colours = [figures.ACTION_COLOURS[a % len(figures.ACTION_COLOURS)] for a in act[sel]]
        kw = {"edgecolors": "black", "linewidths": 0.6} if marker != "x" else {}
        ax.scatter(sites[sel, 0], sites[sel, 1], s=size, marker=marker, c=colours, zorder=3,
                   clip_on=True, **kw)
        handles.append(ax.scatter([], [], s=30, marker=marker, c="white" if marker != "x"
                                  else "black", label=f"site: {name}", **kw))
    from matplotlib.patches import Patch

    names = action_labels(env_name, n_act, action_angle)
    used = sorted(set(act.tolist()))
    handles = [Patch(facecolor=palette[a], edgecolor="#333333", label=names[a]) for a in used] \
        + handles
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    if env_name == "model1":
        ax.set_xlabel("d: distance to the reward area (normalised)")
        ax.set_ylabel("u: angle to the reward area (normalised)")
    else:
        ax.set_xlabel("x")
        ax.set_ylabel("y")
    if legend:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                  title="greedy action / site origin", title_fontsize=8)


def _env(params: dict) -> tuple[str, float]:
    name = params.get("env_name", "")
    angle = params.get("env_action_angle", 0.0)
    return (str(name) if isinstance(name, str) else ""), float(angle)


def pick(df: pd.DataFrame, results, experiment: str, where: dict, budget=None):
    """The first run point (by run_key) of ``experiment`` matching ``where`` that has a snapshot.

    ``where`` maps a parameter to a value, or to "min" / "max" (the smallest / largest level
    recorded). Returns (snapshot, params, run_key, trial), or a one-line reason when there is
    none: no matching run, or how to regenerate the first matching run's snapshot (records may
    be kept without snapshots, like results/thesis: vqe.records.regenerate reruns one trial).
    """
    sub, _ = experiment_frame(df, experiment, budget)
    if sub.empty:
        return f"{experiment}: no run recorded"
    for key, value in where.items():
        col = param(sub, key)
        if value in ("min", "max"):
            value = col.min() if value == "min" else col.max()
        sub = sub[col == value] if not isinstance(value, float) else sub[np.isclose(col, value)]
    for run_key in sorted(sub["run_key"].unique()):
        snaps = find_snapshots(results, run_key)
        if len(snaps):
            first = snaps.sort_values("trial").iloc[0]
            return (load_snapshot(first["path"]), run_params(sub, run_key), run_key,
                    int(first["trial"]))
    ok = sub[sub["status"] == "ok"]
    if ok.empty:
        return f"{experiment}: no run recorded"
    first = ok.sort_values(["run_key", "trial"]).iloc[0]
    return (f"{experiment}: no snapshot kept; regenerate one: "
            f"{regenerate_command(results, first['run_key'], int(first['trial']))}")


def _one(out, chapter, name, title, found, experiment, keep=None, budget="-"):
    fig, axes = figures.new(width=7.4, height=5.0)
    if isinstance(found, str):
        figures.empty_axes(axes[0, 0], found.replace("; ", ";\n"))
        cap = f"experiment {experiment} | budget {budget} | {found}"
    else:
        snap, params, run_key, trial = found
        env, angle = _env(params)
        mask = keep(snap) if keep is not None else None
        draw(axes[0, 0], snap, env, angle, keep=mask)
        cap = (f"experiment {experiment} | budget {params.get('budget', budget)} | run "
               f"{run_key} trial {trial} (final snapshot, 1 trial)")
    return figures.save(fig, out, chapter, name, title, cap)


def arrangement_figures(df, results, out, chapter="ch5", budget=None) -> list:
    """Figs. 5.1-5.9: lattice, jittered and rotated arrangements from the chapter 5 snapshots."""
    specs = [
        ("fig5_1_lattice", "Fig. 5.1: Model I, 10x10 lattice of VQEs", "ch5_m1_noise",
         {"store_n": 10, "store_noise": "min"}),
        ("fig5_2_jittered", "Fig. 5.2: Model I, 10x10 lattice with the largest noise",
         "ch5_m1_noise", {"store_n": 10, "store_noise": "max"}),
        ("fig5_4_lattice20", "Fig. 5.4: Model I, 20x20 lattice", "ch5_m1_rotation",
         {"store_angle": "min"}),
        ("fig5_5_rotated45", "Fig. 5.5: Model I, 20x20 lattice rotated by 45 degrees",
         "ch5_m1_rotation", {"store_angle": 45.0}),
        ("fig5_8_lattice_m2", "Fig. 5.8: Model II, 10x10 lattice", "ch5_m2_noise",
         {"store_n": 10, "store_noise": "min"}),
        ("fig5_9_jittered_m2", "Fig. 5.9: Model II, 10x10 lattice with the largest noise",
         "ch5_m2_noise", {"store_n": 10, "store_noise": "max"}),
    ]
    return [_one(out, chapter, name, title, pick(df, results, exp, where, budget), exp)
            for name, title, exp, where in specs]


def _first_stage(snap: dict) -> np.ndarray:
    """Sites of the earliest adaptation stage >= 1 (the addition method's first stage)."""
    from vqe.result import ORIGIN_TEMPORARY

    stage, origin = np.asarray(snap["stage"]), np.asarray(snap["origin"])
    real = origin != ORIGIN_TEMPORARY
    staged = real & (stage >= 1)
    if not staged.any():
        return real
    return staged & (stage == stage[staged].min())


def addition_figures(df, results, out, chapter="ch6", budget=None) -> list:
    """Fig. 6.5 (first-stage wedges, N = 7 or the most actions recorded), final additions."""
    figs = [_one(out, chapter, "fig6_5_first_stage",
                 "Fig. 6.5: first-stage VQEs of the addition method (Model II): the N wedges",
                 pick(df, results, "ch6_m2_addition", {"store_name": "addition",
                                                      "env_n_actions": "max"}, budget),
                 "ch6_m2_addition", keep=_first_stage)]
    figs.append(_one(out, chapter, "fig6_8_addition_final",
                     "Fig. 6.8: VQEs after the addition method (Model II), final snapshot",
                     pick(df, results, "ch6_m2_addition", {"store_name": "addition",
                                                          "env_n_actions": "max"}, budget),
                     "ch6_m2_addition"))
    figs.append(_one(out, chapter, "fig6_17_addition_m1",
                     "Fig. 6.17: VQEs after the addition method (Model I, LBG), final snapshot",
                     pick(df, results, "ch6_m1_addition", {"store_name": "addition",
                                                          "env_moving": False}, budget),
                     "ch6_m1_addition"))
    return figs


def integration_figures(df, results, out, chapter="ch7", budget=None) -> list:
    """Fig. 7.2 (after integration) and before/after with the changed-action area (Fig. 7.5)."""
    after = pick(df, results, "ch7_integration", {"store_name": "integration"}, budget)
    before = pick(df, results, "ch7_integration", {"store_name": "addition"}, budget)
    figs = [_one(out, chapter, "fig7_2_integration",
                 "Fig. 7.2: greedy actions on the VQEs after integration (Model I)", after,
                 "ch7_integration")]
    fig, axes = figures.new(ncols=2, width=5.4, height=4.6)
    if isinstance(before, str) or isinstance(after, str):
        for ax in axes[0]:
            figures.empty_axes(ax, "ch7_integration: snapshots of addition and integration "
                                   "runs needed")
        cap = "experiment ch7_integration | " + " | ".join(
            x for x in (before, after) if isinstance(x, str))
    else:
        for ax, (snap, params, _, _), label in ((axes[0, 0], before, "before: addition"),
                                                (axes[0, 1], after, "after: integration")):
            env, angle = _env(params)
            draw(ax, snap, env, angle, legend=ax is axes[0, 1])
            ax.set_title(f"{label} ({len(snap['sites'])} VQEs)")
        frac = changed_fraction(before[0], after[0])
        cap = (f"experiment ch7_integration | budget {after[1].get('budget', '-')} | runs "
               f"{before[2]} / {after[2]}, trials {before[3]} / {after[3]} | greedy action "
               f"differs on {100 * frac:.1f} % of the state space")
    figs.append(figures.save(fig, out, chapter, "fig7_5_before_after",
                             "Fig. 7.5: partition before and after integration (over-integration)",
                             cap))
    return figs


def _pick_file(results, run_key: str, trial: int | None):
    snaps = find_snapshots(results, run_key)
    if snaps.empty:
        raise FileNotFoundError(f"no snapshot for run_key {run_key} under {results}/snapshots"
                                f"{_regenerate_hint(results, run_key, trial)}")
    if trial is None:
        return snaps.sort_values("trial").iloc[0]
    if not (snaps["trial"] == trial).any():
        raise FileNotFoundError(f"run_key {run_key} has no snapshot for trial {trial}: "
                                f"trials {sorted(snaps['trial'])}"
                                f"{_regenerate_hint(results, run_key, trial)}")
    return snaps[snaps["trial"] == trial].iloc[0]


def _regenerate_hint(results, run_key: str, trial: int | None) -> str:
    """``; regenerate it: <command>`` when ``run_key`` has records (else nothing)."""
    if not any(f.stem == run_key for _, f in RecordPaths.of(results).point_files()):
        return ""
    return f"; regenerate it: {regenerate_command(results, run_key, trial or 0)}"


def show(results, run_key: str, trial: int | None = None, resolution: int = RESOLUTION):
    """Draw one run's partition and return the open matplotlib figure (for notebooks)."""
    row = _pick_file(results, run_key, trial)
    params = run_params(load_records(results, row["experiment"]), run_key)
    env, angle = _env(params)
    fig, axes = figures.new(width=7.4, height=5.0)
    draw(axes[0, 0], load_snapshot(row["path"]), env, angle, resolution=resolution)
    axes[0, 0].set_title(f"{row['experiment']} | run {run_key} | trial {int(row['trial'])}")
    fig.tight_layout()
    return fig


def figure_for_run(results, run_key: str, trial: int | None = None, out=None,
                   resolution: int = RESOLUTION) -> Path:
    """Draw the partition of one run's snapshot; returns the PNG path (SVG alongside)."""
    row = _pick_file(results, run_key, trial)
    df = load_records(results, row["experiment"])
    params = run_params(df, run_key)
    env, angle = _env(params)
    fig, axes = figures.new(width=7.4, height=5.0)
    draw(axes[0, 0], load_snapshot(row["path"]), env, angle, resolution=resolution)
    out = Path(out) if out else (Path(results) / "figures" / "partitions"
                                 / f"{run_key}-trial-{int(row['trial'])}.png")
    keys = config_keys()  # shown as the configuration keys a user types
    swept = ", ".join(f"{keys[k]}={v}" for k, v in params.items() if k in param_columns(df))
    cap = (f"experiment {row['experiment']} | budget {params.get('budget', '-')} | run {run_key} "
           f"trial {int(row['trial'])} | {swept}")
    fig_info = figures.save(fig, out.parent, "", out.stem, "Partition by greedy action", cap)
    return fig_info.png


def main(argv=None) -> int:
    """Command line: draw the partition of one run point's snapshot."""
    ap = argparse.ArgumentParser(prog=f"python -m {__package__}.partition",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("run_key")
    ap.add_argument("--trial", type=int, default=None, help="trial index (default: the first)")
    ap.add_argument("--results", default="results", help="results directory (default results)")
    ap.add_argument("--out", default=None, help="PNG path (default results/figures/partitions/)")
    args = ap.parse_args(argv)
    try:
        path = figure_for_run(args.results, args.run_key, args.trial, args.out)
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"partition: {path} (and {path.with_suffix('.svg')})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
