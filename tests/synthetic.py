"""Synthetic records with known answers, in the documented layout: the tests' fixture for the
pipelines (loader, claims, figures, partitions, notebooks) before or without real sweeps.

``effect=True`` builds every experiment of docs/model.md §8 so that each claim C1-C10 holds with a
clear margin (and the thesis's absolute levels: about 1500 and 2000 rewards per episode);
``effect=False`` builds the same sweeps with the claimed pattern absent (flat sweeps, equal
methods, Q-Table running in every dimension). Nothing here simulates the agent: rewards follow
``level x (1 - exp(-episode / tau))`` plus per-trial and per-episode Gaussian noise.

``write_records(frame, root)`` writes any records frame as
``runs/experiment=<id>/<run_key>.parquet`` and ``write_snapshots`` adds
``snapshots/experiment=<id>/<run_key>/trial-<k>.npz`` for the 2-D experiments, so the loader
and the partition pictures can be exercised before real sweeps exist. Each point's
``run_key`` is the project's own (:func:`run_key`: vqe.sweep.points.Point, key rule 2 of
vqe.records.keys) of a valid configuration: the experiment's fixed settings
(:data:`SETTINGS`), the point's parameters and the budget's name.

From a checkout: ``PYTHONPATH=tests python -c "import synthetic; synthetic.write_all('/tmp/fake')"``
(then ``python -m pipelines all --results /tmp/fake``).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipelines.derive import fold_offset
from vqe.records.keys import config_from_params
from vqe.sweep.points import Point

RADII = (0.03, 0.04, 0.044, 0.045, 0.05, 0.053, 0.06, 0.07, 0.075, 0.08, 0.085, 0.09)
MODEL1_BOX = (np.zeros(2), np.ones(2))
MODEL2_BOX = (np.full(2, -100.0), np.full(2, 100.0))


# what each experiment fixes besides its swept parameters (conf/experiment/<id>.yaml and its
# env group): enough for a valid configuration of the same world
_MODEL1 = {"env.name": "model1", "env.n_actions": 3}
_BAIT2 = {"env.name": "baitworld", "env.n_actions": 3, "env.n_baits": 2}
SETTINGS = {
    "ch2_qblock": {"env.name": "baitworld", "env.n_actions": 3},
    "ch3_nn": {},
    "ch4_lattice": _BAIT2, "ch4_radius": _BAIT2,
    "ch5_m1_noise": _MODEL1, "ch5_m1_rotation": _MODEL1,
    "ch5_m2_noise": {"env.name": "model2"}, "ch5_m2_rotation": {"env.name": "model2"},
    "ch5_m2_rotation360": {"env.name": "model2"},
    "ch6_m1_addition": _MODEL1, "ch6_m2_addition": {"env.name": "model2"},
    "ch7_integration": {**_MODEL1, "env.random_step": True, "env.step_min": 2.0,
                        "env.step_max": 5.0},
}
TRIAL_FNS = {"ch3_nn": "vqe.nn.bench:run_trial"}  # the experiments' hydra.launcher.trial_fn


def run_key(experiment: str, params: dict, budget: str = "thesis") -> str:
    """The point's run key as a sweep makes it (vqe.sweep.points.Point: the keys its trial
    reads at non-default values), of the configuration SETTINGS[experiment] + ``params`` with
    budget.name ``budget``."""
    return _run_key(experiment, tuple(sorted(params.items())), budget)


@functools.cache
def _run_key(experiment: str, params: tuple, budget: str) -> str:
    cfg = config_from_params({**SETTINGS[experiment], **dict(params), "experiment": experiment,
                              "budget.name": budget})
    return Point(cfg, trial_fn=TRIAL_FNS.get(experiment)).run_key


def _points(effect: bool, angle_step: int) -> list[tuple[str, dict, dict]]:
    """(experiment, params, model) for every sweep point; model holds level/tau/states/seconds."""
    pts: list[tuple[str, dict, dict]] = []
    e = effect

    def add(exp, params, level, tau=2.0, states=100, seconds=1.0, status="ok", grow=None):
        pts.append((exp, params, dict(level=level, tau=tau, states=states, seconds=seconds,
                                      status=status, grow=grow)))

    for k in range(1, 21):
        d = 2 * k
        cells = 10.0**d
        refused = e and d > 8
        add("ch2_qblock", {"store.name": "lattice", "env.n_baits": k, "env.name": "baitworld"},
            300.0, states=cells, seconds=1.0 + 0.1 * d, status="refused" if refused else "ok")
        add("ch2_qblock", {"store.name": "qblock", "env.n_baits": k, "env.name": "baitworld"},
            300.0 if e else 210.0, states=min(cells, 2000.0 * d),
            seconds=(2.0 if e else 1.0) * (1.0 + 0.1 * d))
    for n in (10, 15):
        add("ch4_lattice", {"store.name": "lattice", "store.n": n},
            1500.0 if e else 600.0, tau=(1.0 if n == 10 else 4.0) if e else 2.0, states=n**4)
    add("ch4_radius", {"store.name": "lattice", "store.n": 15}, 1500.0, tau=2.0, states=15**4)
    for r in RADII:
        level = (2000.0 - 8e5 * (r - 0.045) ** 2) if e else 1500.0
        add("ch4_radius", {"store.name": "radius", "store.radius": r}, level, tau=2.0,
            states=(4000.0 * (0.045 / r) ** 2) if e else 15**4)
    for n in (10, 20):
        for noise in (0.0, 0.01, 0.02, 0.03, 0.04, 0.05):
            add("ch5_m1_noise", {"store.name": "vqe", "store.n": n, "store.noise": noise,
                                 "env.name": "model1"},
                800.0 * (1 - 4 * noise) if e else 800.0, states=n * n)
        for noise in (0.0, 1.0, 2.0, 3.0, 4.0, 5.0):
            add("ch5_m2_noise", {"store.name": "vqe", "store.n": n, "store.noise": noise,
                                 "env.name": "model2"},
                900.0, tau=(1.0 + 1.5 * noise) if e else 2.0, states=n * n)
    for angle in range(0, 91, angle_step):
        add("ch5_m1_rotation", {"store.name": "vqe", "store.n": 20, "store.angle": angle,
                                "env.name": "model1"},
            800.0 - (200.0 * np.sin(np.radians(2 * angle)) ** 2 if e else 0.0), states=400)
    for n in (10, 20):
        for n_act in (3, 4, 6):
            for v in range(0, 91, angle_step):
                for a in range(0, 91, angle_step):
                    off = float(fold_offset(v, a, n_act))
                    level = 500.0 + (150.0 * off / (180.0 / n_act) if e else 0.0)
                    add("ch5_m2_rotation", {"store.name": "vqe", "store.n": n, "store.angle": v,
                                            "env.action_angle": a, "env.n_actions": n_act,
                                            "env.name": "model2"}, level, states=n * n)
        for v in range(0, 361, angle_step):
            off = float(fold_offset(v, 45, 4))
            add("ch5_m2_rotation360", {"store.name": "vqe", "store.n": n, "store.angle": v,
                                       "env.action_angle": 45, "env.n_actions": 4,
                                       "env.name": "model2"},
                500.0 + (150.0 * off / 45.0 if e else 0.0), states=n * n)
    for n_act in (3, 4, 6, 7):
        add("ch6_m2_addition", {"store.name": "vqe", "store.n": 14, "env.n_actions": n_act,
                                "env.name": "model2"}, 1000.0, states=196)
        add("ch6_m2_addition", {"store.name": "addition", "env.n_actions": n_act,
                                "env.name": "model2"}, 1080.0 if e else 1000.0,
            states=196, grow=(n_act, 196))
    for moving in (False, True):
        base = 700.0 if moving else 900.0
        add("ch6_m1_addition", {"store.name": "vqe", "store.n": 13, "env.moving": moving,
                                "env.name": "model1"}, base, states=169)
        factor = (0.9 if moving else 1.05) if e else 1.0
        add("ch6_m1_addition", {"store.name": "addition", "env.moving": moving,
                                "env.name": "model1"}, base * factor, states=169,
            grow=(3, 169))
    add("ch7_integration", {"store.name": "vqe", "store.n": 13, "env.name": "model1"},
        900.0, states=169)
    add("ch7_integration", {"store.name": "addition", "env.name": "model1"}, 920.0 if e else 900.0,
        states=169, grow=(3, 169))
    add("ch7_integration", {"store.name": "integration", "env.name": "model1",
                            "store.adapt.merge_min_added": 300},
        1000.0 if e else 900.0, states=169, grow=(3, 320 if e else 169))
    return pts


def make_records(effect: bool = True, trials: int = 5, episodes: int = 12, budget: str = "thesis",
                 seed: int = 0, angle_step: int = 15, experiments=None) -> pd.DataFrame:
    """The records frame of every experiment (or those named) with a known effect or none."""
    rng = np.random.default_rng(seed)
    rows = []
    for exp, params, model in _points(effect, angle_step):
        if experiments is not None and exp not in experiments:
            continue
        key = run_key(exp, params, budget)
        for t in range(trials):
            trial_seed = int(rng.integers(2**31))
            if model["status"] != "ok":
                rows.append({"experiment": exp, "run_key": key, "trial": t, "seed": trial_seed,
                             "episode": 0, "status": model["status"], "budget": budget,
                             "message": f"Q-Table needs {model['states'] * 24:.3g} bytes",
                             **params})
                continue
            offset = rng.normal(0, 0.02)
            for ep in range(episodes):
                level = model["level"] * (1 - np.exp(-(ep + 1) / model["tau"]))
                reward = max(0.0, level * (1 + offset + rng.normal(0, 0.03)))
                states = _states(model, ep, episodes)
                rows.append({
                    "experiment": exp, "run_key": key, "trial": t, "seed": trial_seed,
                    "episode": ep, "rewards": int(round(reward)),
                    "wall_hits": int(rng.integers(50, 150)), "n_states": int(states),
                    "store_bytes": int(states * 8 * 4),
                    "seconds": model["seconds"] * (1 + rng.normal(0, 0.03)),
                    "status": "ok", "message": "", "budget": budget, **params})
    if experiments is None or "ch3_nn" in experiments:
        rows += _nn_rows(rng, trials, budget)
    return pd.DataFrame(rows)


def _states(model: dict, ep: int, episodes: int) -> float:
    if model["grow"] is None:
        return model["states"]
    n_act, peak = model["grow"]
    final = model["states"]
    rise = min(1.0, (ep + 1) / max(1, episodes // 2))
    if ep < episodes // 2 or peak == final:
        return n_act + (peak - n_act) * rise
    return peak - (peak - final) * (ep - episodes // 2 + 1) / (episodes - episodes // 2)


def _nn_rows(rng, trials: int, budget: str) -> list[dict]:
    """ch3_nn rows with the columns of docs/nn.md (a subset of its sweep)."""
    rows = []
    for method in ("brute", "kdtree", "grid", "lsh"):
        for arrangement in ("lattice", "uniform"):
            for n_sites in (100, 1000, 10000, 100000):
                for dims in (2, 4, 8, 16, 40):
                    params = {"nn.method": method, "nn.arrangement": arrangement,
                              "nn.n_sites": n_sites, "nn.dims": dims, "nn.query_kind": "uniform"}
                    key = run_key("ch3_nn", params, budget)
                    for t in range(trials):
                        cost = {"brute": n_sites * dims,
                                "kdtree": np.log2(n_sites) * 2 ** min(dims, 12),
                                "grid": 5 * 3 ** min(dims, 8), "lsh": 20 * dims}[method]
                        recall = 1.0 if method != "lsh" else max(0.2, 0.98 - 0.015 * dims)
                        rows.append({
                            "experiment": "ch3_nn", "run_key": key, "trial": t, "seed": t,
                            "method": method, "arrangement": arrangement, "n_sites": n_sites,
                            "dims": dims, "query_kind": "uniform", "n_queries": 200,
                            "build_s": 1e-7 * n_sites * dims * (1 + rng.normal(0, 0.05)),
                            "query_s": 1e-8 * cost * (1 + rng.normal(0, 0.05)),
                            "bytes": 8 * n_sites * dims, "recall": recall, "status": "ok",
                            "message": "", "budget": budget, **params})
    return rows


def write_records(frame: pd.DataFrame, root: str | Path) -> list[Path]:
    """Write a records frame as the Parquet dataset of docs/design.md, one file per run point."""
    paths = []
    for (exp, key), g in frame.groupby(["experiment", "run_key"], sort=True):
        folder = Path(root) / "runs" / f"experiment={exp}"
        folder.mkdir(parents=True, exist_ok=True)
        table = pa.Table.from_pandas(g.dropna(axis=1, how="all").reset_index(drop=True),
                                     preserve_index=False)
        pq.write_table(table, folder / f"{key}.parquet")
        paths.append(folder / f"{key}.parquet")
    return paths


def _arranged(n: int, box, angle: float, noise: float, rng) -> np.ndarray:
    low, high = box
    centres = (np.arange(n) + 0.5) / n
    xy = np.stack(np.meshgrid(centres, centres, indexing="xy"), -1).reshape(-1, 2)
    xy = low + xy * (high - low)
    mid = (low + high) / 2
    t = np.radians(angle)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    xy = (xy - mid) @ rot.T + mid
    return xy + rng.uniform(-noise, noise, size=xy.shape)


def _q(sites: np.ndarray, model1: bool, n_act: int, action_angle: float, rng) -> np.ndarray:
    """Plausible Q rows: Model II heads for the origin; Model I turns toward the reward."""
    if model1:
        u = sites[:, 1]
        q = np.zeros((len(sites), 3))
        q[:, 0] = 1 - np.abs(u - 0.5) * 8
        q[:, 1] = 0.5 - u
        q[:, 2] = u - 0.5
    else:
        dirs = np.radians(action_angle + 360.0 * np.arange(n_act) / n_act)
        to_goal = np.arctan2(-sites[:, 1], -sites[:, 0])
        q = np.cos(to_goal[:, None] - dirs[None, :])
    return q + rng.normal(0, 0.01, q.shape)


def write_snapshots(frame: pd.DataFrame, root: str | Path, seed: int = 0) -> list[Path]:
    """Snapshots (Snapshot.arrays() keys) for every 2-D run point and trial in ``frame``."""
    from vqe.result import ORIGIN_ADDED, ORIGIN_ARRANGED, ORIGIN_MERGED

    rng = np.random.default_rng(seed)
    paths = []
    runs = frame[frame["experiment"].str.startswith(("ch5", "ch6", "ch7"))]
    for (exp, key), g in runs.groupby(["experiment", "run_key"], sort=True):
        row = g.iloc[0]
        model1 = _get(row, "env.name", "") == "model1"
        box = MODEL1_BOX if model1 else MODEL2_BOX
        n_act = 3 if model1 else int(_get(row, "env.n_actions", 4))
        act_angle = float(_get(row, "env.action_angle", 0.0))
        name = _get(row, "store.name", "vqe")
        for t in sorted(g["trial"].unique()):
            if name in ("addition", "integration"):
                sites, origin, stage = _adaptive_sites(box, n_act, act_angle, model1,
                                                       name == "integration", rng)
                origin = np.where(origin == 1, ORIGIN_ADDED, ORIGIN_MERGED)
            else:
                sites = _arranged(int(_get(row, "store.n", 10)), box,
                                  float(_get(row, "store.angle", 0.0)),
                                  float(_get(row, "store.noise", 0.0)), rng)
                origin = np.full(len(sites), ORIGIN_ARRANGED)
                stage = np.zeros(len(sites))
            q = _q(sites, model1, n_act, act_angle, rng)
            folder = Path(root) / "snapshots" / f"experiment={exp}" / key
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"trial-{int(t)}.npz"
            np.savez(path, sites=sites.astype(float), q=q, origin=origin.astype(np.int8),
                     visits=rng.integers(0, 1000, len(sites)).astype(np.int64),
                     stage=stage.astype(np.int16), obs_low=box[0], obs_high=box[1])
            paths.append(path)
    return paths


def _get(row: pd.Series, key: str, default):
    value = row.get(key, default)
    return default if value is None or (isinstance(value, float) and np.isnan(value)) else value


def _adaptive_sites(box, n_act: int, act_angle: float, model1: bool, merged: bool, rng):
    """First-stage wedge sites (stage 1) around the goal plus later additions (stages 2-4)."""
    low, high = box
    span = high - low
    if model1:
        first = np.column_stack([np.full(n_act, 0.3), 0.5 + 0.3 * np.array([0.0, -1.0, 1.0])])
    else:
        dirs = np.radians(act_angle + 360.0 * np.arange(n_act) / n_act)
        first = -40.0 * np.column_stack([np.cos(dirs), np.sin(dirs)])
    later = low + span * rng.uniform(0.05, 0.95, size=(60, 2))
    sites = np.vstack([first, later])
    stage = np.concatenate([np.ones(n_act), rng.integers(2, 5, len(later))])
    origin = np.ones(len(sites), int)
    if merged:
        origin[-15:] = 2
    return sites, origin, stage


def write_all(root: str | Path, effect: bool = True, **kw) -> pd.DataFrame:
    """Records and snapshots of every experiment under ``root``; returns the records frame."""
    frame = make_records(effect=effect, **kw)
    write_records(frame, root)
    write_snapshots(frame, root)
    return frame
