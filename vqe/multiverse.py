"""The multiverse of readings (issue 17): each claim's experiment under the open choices.

The thesis leaves details open (docs/interpretations.md; docs/model.md §3.6, §4.4, §6.10 list
the pinned values). A *choice* is one such detail with its pinned value and a few plausible
alternatives; a *reading* is a value for every choice. The pinned reading is the config
defaults (the report's reading); around it run

- the **one-at-a-time** readings: one choice moved to one alternative, the rest pinned;
- a seeded **joint** sample: every choice drawn at once (uniform over its values, the pinned
  one included; :data:`JOINT_SEED`), so interactions show;
- the **calibrated** reading (:data:`CALIBRATED`): world details chosen so that the baseline
  lattices of chapter 4 collect what the thesis reports for them, calibrated on that level
  only, never on a compared effect (the search: ``results/multiverse/calibration.json``).

A reading becomes Hydra override lines per experiment (:func:`overrides`), and each
(reading, experiment) is an ordinary ``python -m vqe -m +experiment=<id> ...`` sweep, recorded
like every other run in its own results dir ``<root>/<budget>/<reading id>/`` (experiment ids
unchanged, so ``python -m pipelines report --results <that dir>`` reads it as it reads any).
A choice that no point of an experiment reads adds no line there: that experiment is not rerun
under that reading, and its claims keep the pinned reading's verdict (pipelines.robustness).

Budgets (:data:`BUDGETS`): ``reduced`` (the default) is short runs of each claim's points only
(:data:`GRIDS`), sized so the whole multiverse runs in well under 30 minutes on 2 idle cores;
``thesis`` is each experiment's thesis budget (episodes, turns, trials) on the same narrowed
grids. Command line::

    python -m vqe.multiverse run [--budget reduced|thesis] [--root results/multiverse]
                                 [--jobs N] [--only ID[,ID]] [--claims C2,C3]
                                 [--set launcher.backend=serial ...]
    python -m vqe.multiverse list [--lines]  # the readings (and their override lines)
    python -m vqe.multiverse calibrate       # the calibrated reading's search (chapter 4)
    python -m pipelines.robustness           # then: the table, the figure, multiverse.md

``make multiverse`` runs the first and the last (``BUDGET=thesis``, ``JOBS=2``).

Never point ``--root`` into ``results/thesis`` (the shipped records).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEFAULT_ROOT = "results/multiverse"
JOINT_SEED = 17  # the joint sample's generator seed (issue 17)
N_JOINT = 6  # readings in the joint sample


@dataclass(frozen=True)
class Experiment:
    """What a reading needs to know of an experiment: its world, its stores, its switches."""

    world: str  # env.name
    stores: tuple[str, ...]  # store.name values of its grid
    random_step: bool = False  # chapter 7: step lengths drawn from [step_min, step_max)


EXPERIMENTS = {  # conf/experiment/<id>.yaml (tests/test_multiverse.py composes them)
    "ch2_qblock": Experiment("baitworld", ("lattice", "qblock")),
    "ch4_lattice": Experiment("baitworld", ("lattice",)),
    "ch4_radius": Experiment("baitworld", ("radius",)),
    "ch5_m1_noise": Experiment("model1", ("vqe",)),
    "ch5_m1_rotation": Experiment("model1", ("vqe",)),
    "ch5_m2_noise": Experiment("model2", ("vqe",)),
    "ch5_m2_rotation": Experiment("model2", ("vqe",)),
    "ch6_m2_addition": Experiment("model2", ("addition", "lattice")),
    "ch6_m1_addition": Experiment("model1", ("addition", "lattice")),
    "ch7_integration": Experiment("model1", ("lattice", "addition", "integration"), True),
}
# the experiments each claim's checks read (pipelines/ch*.py; C3's lattice reference is
# ch4_lattice's n = 15 point; C7's 360-degree repeat is left out: its checks are optional)
CLAIMS = {
    "C1": ("ch2_qblock",), "C2": ("ch4_lattice",), "C3": ("ch4_radius", "ch4_lattice"),
    "C4": ("ch5_m1_noise",), "C5": ("ch5_m1_rotation",), "C6": ("ch5_m2_noise",),
    "C7": ("ch5_m2_rotation",), "C8": ("ch6_m2_addition",), "C9": ("ch6_m1_addition",),
    "C10": ("ch7_integration",),
}
# Each claim's points only: the levels its checks compare (same grid at both budgets). A key
# here overrides the experiment's grid key (Hydra sweep syntax); the other grid keys stay.
GRIDS = {
    "ch2_qblock": ("env.n_baits=1,2,3,5,20",),  # 5 refuses the Q-Table, 20 is Q-Block's 40-D
    "ch4_lattice": ("store.n=10,15",),
    "ch4_radius": ("store.radius=0.045",),
    "ch5_m1_noise": ("store.noise=0,0.025,0.05",),
    "ch5_m1_rotation": ("store.angle=0,20,45,70,90",),
    "ch5_m2_noise": ("store.noise=0,5",),
    # offsets |VQE - action angle| folded by 360/N: N=4 0..45, N=3 0..60, N=6 0..30
    "ch5_m2_rotation": ("store.n=10", "store.angle=0,15,30,45,60", "env.action_angle=0"),
    "ch6_m2_addition": (),
    "ch6_m1_addition": (),
    "ch7_integration": (),
}


@dataclass(frozen=True)
class Budget:
    """Sizes of one multiverse budget: per experiment (episodes, turns), trials per point."""

    name: str
    base: str  # the budget= group the sweep composes (its label when sizes are unchanged)
    sizes: dict[str, tuple[int, int]]  # experiment -> (episodes, turns); absent: the base row's
    trials: int | None  # None: the base budget's trials


# reduced: 4 trials a point (MIN_TRIALS is 3); episodes x turns per trial from measured
# per-trial times (docs/interpretations.md, "The multiverse of readings"), so that the reduced
# multiverse runs well under 30 minutes on 2 cores. Chapter 7 needs ~3 10^5 turns before
# integration has added its 300 VQEs and merged (shipped thesis records: episode 3 of 160).
BUDGETS = {
    "reduced": Budget("reduced", "quick", {
        "ch2_qblock": (3, 5000), "ch4_lattice": (20, 50000), "ch4_radius": (20, 50000),
        "ch5_m1_noise": (10, 50000), "ch5_m1_rotation": (10, 50000),
        "ch5_m2_noise": (10, 50000), "ch5_m2_rotation": (10, 50000),
        "ch6_m2_addition": (10, 50000), "ch6_m1_addition": (10, 50000),
        "ch7_integration": (8, 50000)}, 4),
    "thesis": Budget("thesis", "thesis", {}, None),
}

# ---- the choices ------------------------------------------------------------------------


@dataclass(frozen=True)
class Choice:
    """One open detail: its pinned value, the alternatives read, and where it comes from.

    ``lines(value, exp, reading)`` gives the override lines for one experiment (empty when no
    point of it reads the detail)."""

    id: str  # short stable id, used in reading ids and folder names
    name: str  # what the report calls it
    pinned: object
    options: tuple  # the alternatives (never the pinned value)
    source: str  # docs/model.md section or docs/interpretations.md entry
    lines: Callable[[object, Experiment, dict], list[str]]

    @property
    def values(self) -> tuple:
        """Pinned value first, then the alternatives."""
        return (self.pinned, *self.options)


def _all(key: str) -> Callable:
    return lambda v, exp, r: [f"{key}={v}"]


def _step(v, exp: Experiment, r) -> list[str]:
    if exp.random_step:  # chapter 7 draws U[2, 5): the same range scaled by v / 5
        return [f"env.step_min={2.0 * v / 5.0:g}", f"env.step_max={v:g}"]
    return [f"env.step={v:g}"]


def _bait(v, exp: Experiment, r) -> list[str]:
    return [f"env.bait_half={v:g}"] if exp.world != "model2" else []


def _disc(v, exp: Experiment, r) -> list[str]:
    return [f"env.reward_radius={v:g}"] if exp.world == "model2" else []


def _epsilon(v, exp, r) -> list[str]:
    return [f"learner.epsilon={v:g}"] if r.get("policy", "egreedy") == "egreedy" else []


def _adaptive(key: str, worlds: tuple[str, ...] = ("model1", "model2", "baitworld"),
              stores: tuple[str, ...] = ("addition", "integration")) -> Callable:
    def lines(v, exp: Experiment, r) -> list[str]:
        if exp.world in worlds and set(exp.stores) & set(stores):
            return [f"store.adapt.{key}={v}"]
        return []
    return lines


# Table 6.2's ratio per number of actions (conf/experiment/ch6_m2_addition.yaml), scaled with
# the Model I ratio (0.8) by the choice's value / 0.8
_RATIO_BY_ACTIONS = {"3": 0.5, "4": 0.5, "6": 1.0, "7": 0.8}


def _ratio(v, exp: Experiment, r) -> list[str]:
    if not set(exp.stores) & {"addition", "integration"}:
        return []
    if exp.world == "model2":
        return [f"store.adapt.ratio_by_actions.{k}={q * v / 0.8:g}"
                for k, q in _RATIO_BY_ACTIONS.items()]
    return [f"store.adapt.ratio={v:g}"]


def _sizes(v, exp, r) -> list[str]:
    return []  # episodes x turns: applied to the budget lines by overrides()


CHOICES: tuple[Choice, ...] = (
    Choice("step", "step length (arena units)", 5.0, (3.0, 8.0),
           "docs/model.md §3.6 (th. Table 4.1 'velocity 5'; chapter 7: U[2, 5) scaled)", _step),
    Choice("bait", "reward-area size: bait half-width (Model I, bait world)", 5.0, (3.0, 8.0),
           "docs/model.md §2.3, §3.6 (pinned: the thesis gives no bait size)", _bait),
    Choice("disc", "reward-area size: disc radius (Model II)", 5.0, (3.0, 8.0),
           "docs/model.md §3.6 (th. Table 6.2: 5)", _disc),
    Choice("policy", "action selection", "egreedy", ("softmax",),
           "docs/model.md §4.2 (softmax T = 0.1, th. 2.5.3)", _all("learner.policy")),
    Choice("epsilon", "epsilon (e-greedy)", 0.3, (0.1,),
           "docs/model.md §4.4 (th. 4.2.3)", _epsilon),
    Choice("alpha", "learning rate", 0.1, (0.05, 0.3), "docs/model.md §4.4",
           _all("learner.alpha")),
    Choice("gamma", "discount", 0.9, (0.8, 0.99), "docs/model.md §4.4", _all("learner.gamma")),
    Choice("q_init", "initial Q values U[0, q_init)", 0.01, (0.0, 1.0),
           "docs/model.md §4.3 (th. Table 4.1 '0 <= Q <= 0.01')", _all("learner.q_init")),
    Choice("terminal", "entry terminal for the update", False, (True,),
           "docs/model.md §2.4; docs/interpretations.md (turn order)",
           lambda v, exp, r: [f"env.terminal={str(v).lower()}"]),
    # same turns per trial, cut into twice (or half) as many episodes: the windows move
    Choice("episodes", "episode count x, length / x (same turns)", 1.0, (2.0, 0.5),
           "docs/model.md §8.1 (th. Table 4.1 vs the text for chapter 4)", _sizes),
    Choice("stv_batch", "STVs per grouping (adaptive)", 1000, (500, 2000),
           "docs/model.md §6.10 (th. 6.3.1)", _adaptive("stv_batch")),
    Choice("ratio", "minimum-distance ratio (adaptive; Model II: Table 6.2 scaled)", 0.8,
           (0.5, 1.2), "docs/model.md §6.7, §6.10 (th. Table 6.2: 0.5..1.2)", _ratio),
    Choice("blocks", "blocks per side (Model II addition)", 30, (20, 45),
           "docs/model.md §6.5 (th. 6.3.3)", _adaptive("blocks", ("model2",))),
    Choice("lbg_threshold", "LBG stop threshold (Model I adaptive)", 0.1, (0.05, 0.2),
           "docs/model.md §6.6 (th. 6.4.2)", _adaptive("lbg_threshold", ("model1", "baitworld"))),
    Choice("merge_stable", "turns of unchanged greedy action before a merge", 10000,
           (5000, 20000), "docs/model.md §6.8 (th. 7.2)",
           _adaptive("merge_stable_turns", stores=("integration",))),
)
CHOICE = {c.id: c for c in CHOICES}
# Open details that are not configuration keys yet, so the multiverse cannot move them:
NOT_VARIED = {
    "relocation rule": "uniform in the arena outside every reward area, new heading uniform "
                       "(docs/model.md §2.3); another rule needs the compiled turn loop, its "
                       "plain-Python twin and the Gymnasium wrappers changed together",
    "wall rule": "a move beyond the arena is cancelled with reward -1 (docs/model.md §2.1)",
}

# ---- readings ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Reading:
    """A value for every choice (absent: pinned), with a stable id and its kind."""

    id: str
    kind: str  # pinned | one | joint | calibrated
    values: dict  # choice id -> value, only where not pinned

    def value(self, choice: str):
        return self.values.get(choice, CHOICE[choice].pinned)

    def label(self) -> str:
        """``choice=value, ...`` of what it moves (the pinned one: its id)."""
        if not self.values:
            return self.id
        text = ", ".join(f"{k}={_text(v)}" for k, v in self.values.items())
        return f"calibrated: {text}" if self.kind == "calibrated" else text


def _text(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v)


# Chosen by the calibration search (python -m vqe.multiverse calibrate; its table is in
# results/multiverse/calibration.json and .md): the ch4_lattice baseline (both sizes, last
# 25 % of episodes, thesis budget) at about 1500 rewards per episode. Only world details, only
# the baseline level: no compared effect entered the choice.
CALIBRATED: dict = {"bait": 1.5}


def readings(n_joint: int = N_JOINT, seed: int = JOINT_SEED) -> list[Reading]:
    """Pinned, one-at-a-time (choice order, then option order), the joint sample, calibrated."""
    out = [Reading("pinned", "pinned", {})]
    for c in CHOICES:
        for v in c.options:
            out.append(Reading(f"{c.id}_{_text(v)}", "one", {c.id: v}))
    rng = np.random.default_rng(seed)
    for i in range(n_joint):
        picks = {}
        for c in CHOICES:
            v = c.values[int(rng.integers(len(c.values)))]
            if v != c.pinned:
                picks[c.id] = v
        out.append(Reading(f"joint_{i + 1:02d}", "joint", picks))
    out.append(Reading("calibrated", "calibrated", dict(CALIBRATED)))
    return out


def overrides(reading: Reading, experiment: str) -> list[str]:
    """The reading's override lines for one experiment (no budget lines): empty when no point
    of the experiment reads any choice the reading moves."""
    exp = EXPERIMENTS[experiment]
    lines: list[str] = []
    for cid, v in reading.values.items():
        lines += CHOICE[cid].lines(v, exp, reading.values)
    return lines


def moves(reading: Reading, experiment: str) -> bool:
    """Whether the reading changes what this experiment computes."""
    return reading.kind == "pinned" or bool(overrides(reading, experiment)) or (
        reading.value("episodes") != 1.0)


def budget_lines(budget: Budget, experiment: str, reading: Reading,
                 base_rows: dict | None = None) -> list[str]:
    """``budget=...`` and the sizes: the budget's (episodes, turns) for the experiment (else
    its base row, ``base_rows[experiment]``), episodes x f and turns / f for the reading's
    episode factor f; trials."""
    lines = [f"budget={budget.base}"]
    size = budget.sizes.get(experiment) or (base_rows or {}).get(experiment)
    f = float(reading.value("episodes"))
    if size is not None and (experiment in budget.sizes or f != 1.0):
        episodes, turns = size
        lines += [f"budget.episodes={max(1, round(episodes * f))}",
                  f"budget.turns={max(1, round(turns / f))}"]
    if budget.trials is not None:
        lines.append(f"trials={budget.trials}")
    return lines


def results_dir(root: str | Path, budget: str, reading: Reading) -> Path:
    """Where one reading's records go: ``<root>/<budget>/<reading id>``."""
    return Path(root) / budget / reading.id


def base_row(experiment: str, budget: str) -> tuple[int, int]:
    """(episodes, turns) of the experiment's ``budgets.<budget>`` row in its YAML file."""
    import yaml

    from vqe.app import CONF_DIR

    data = yaml.safe_load((Path(CONF_DIR) / "experiment" / f"{experiment}.yaml").read_text())
    row = data["budgets"][budget]
    return int(row["episodes"]), int(row["turns"])


def plan(budget: str = "reduced", root: str | Path = DEFAULT_ROOT, claims: Sequence[str] = (),
         only: Sequence[str] = (), jobs: int = 1, tracking: bool = True,
         reading_list: Sequence[Reading] | None = None, extra: Sequence[str] = ()
         ) -> list[tuple[Reading, str, list[str]]]:
    """(reading, experiment, argv of ``python -m vqe``) for every sweep of the multiverse;
    ``extra``: further override lines for every sweep (``launcher.backend=serial``, ...)."""
    b = BUDGETS[budget]
    wanted = set(claims or CLAIMS)
    exps = list(dict.fromkeys(e for c, es in CLAIMS.items() if c in wanted for e in es))
    rows = {e: base_row(e, b.base) for e in exps}
    root = Path(root)
    _refuse_thesis(root)
    out = []
    for r in reading_list or readings():
        if only and r.id not in only:
            continue
        for e in exps:
            if not moves(r, e):
                continue
            argv = ["-m", f"experiment={e}", *budget_lines(b, e, r, rows), *GRIDS[e],
                    *overrides(r, e), f"results_dir={results_dir(root, budget, r)}",
                    f"launcher.n_jobs={jobs}"]
            if tracking:
                argv.append(f"mlflow_uri=sqlite:///{(root / budget / 'mlflow.db').resolve()}")
            else:
                argv.append("launcher.tracking=false")
            out.append((r, e, [*argv, *extra]))
    return out


def _refuse_thesis(root: Path) -> None:
    """The shipped thesis records (``results/thesis`` here or beside the package) are never
    written to."""
    here = Path(root).resolve()
    for shipped in (Path(DEFAULT_ROOT).resolve().parent / "thesis",
                    Path(__file__).resolve().parents[1] / "results" / "thesis"):
        if here == shipped or shipped in here.parents:
            raise SystemExit(f"vqe.multiverse: error: --root {root} is inside the shipped "
                             f"records ({shipped}); choose another folder")


def run(budget: str = "reduced", root: str | Path = DEFAULT_ROOT, claims: Sequence[str] = (),
        only: Sequence[str] = (), jobs: int = 1, tracking: bool = True,
        reading_list: Sequence[Reading] | None = None, quiet: bool = False,
        extra: Sequence[str] = ()) -> dict:
    """Run every sweep of :func:`plan` in this process (``vqe.app.main``), in order; returns
    ``{"sweeps": n, "seconds": {reading id: {experiment: wall s}}, "failed": [...]}`` and
    writes it to ``<root>/<budget>/timings.json`` (merged with earlier runs)."""
    from vqe.app import main

    todo = plan(budget, root, claims, only, jobs, tracking, reading_list, extra)
    seconds: dict[str, dict[str, float]] = {}
    failed = []
    t_all, cpu0, load0 = time.perf_counter(), _cpu(), os.getloadavg()
    for i, (r, e, argv) in enumerate(todo, 1):
        if not quiet:
            print(f"== multiverse {i}/{len(todo)}: {r.id} / {e}", flush=True)
        t0 = time.perf_counter()
        status = main(argv)
        seconds.setdefault(r.id, {})[e] = round(time.perf_counter() - t0, 2)
        if status != 0:
            failed.append({"reading": r.id, "experiment": e, "status": status})
            if status == 2:  # a configuration mistake: every later sweep would repeat it
                break
    total, cpu = time.perf_counter() - t_all, _cpu() - cpu0
    out = Path(root) / budget / "timings.json"
    old = json.loads(out.read_text()) if out.is_file() else {}
    merged = old.get("seconds", {})
    for rid, per in seconds.items():
        merged.setdefault(rid, {}).update(per)
    out.parent.mkdir(parents=True, exist_ok=True)
    last = {"wall_s": round(total, 1), "cpu_s": round(cpu, 1), "sweeps": len(todo),
            "jobs": jobs, "extra": list(extra),
            "load_average": [round(x, 2) for x in (*load0, *os.getloadavg())]}
    out.write_text(json.dumps({"seconds": merged, "last_run": last}, indent=1,
                              sort_keys=True) + "\n")
    return {"sweeps": len(todo), "seconds": seconds, "failed": failed, "total_s": total,
            "cpu_s": cpu}


def _cpu() -> float:
    """CPU seconds of this process and its finished children (serial backend: every trial)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


# ---- calibration -------------------------------------------------------------------------
# Calibrated on the chapter 4 baseline only: ch4_lattice's Q-Tables (n = 10, 15), their
# last-25 % reward per episode averaged over both sizes (C2's "about 1500" statistic), at the
# thesis's turns per episode. Searched: the bait half-width, which the thesis never states
# (the step, "velocity 5", it does). No compared effect enters the choice.
CALIBRATION_TARGET = 1500.0
CALIBRATION_GRID = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0)  # env.bait_half
CALIBRATION_EPISODES = 60  # of 10^5 turns: the pinned level settles by episode ~50 (of 400)
CALIBRATION_TRIALS = 3
CALIBRATION_RADIUS_TRIALS = 5  # C3's check under the calibrated reading (thesis budget)


def calibration_level(df) -> dict[float, dict[str, float]]:
    """Per bait half-width: the last-25 % mean reward per episode of each lattice size (mean
    over trials) and their mean (C2's band statistic, pipelines/ch4.py)."""
    from vqe.pipelines.stats import per_trial

    out: dict[float, dict[str, float]] = {}
    df = df.assign(bait=df["env_bait_half"].fillna(5.0).astype(float))
    for bait, sub in df.groupby("bait"):
        t = per_trial(sub, ["store_n"], "rewards", "last25")
        by_n = t.groupby("store_n")["value"].mean()
        out[float(bait)] = {**{f"n={int(n)}": round(float(v), 1) for n, v in by_n.items()},
                            "level": round(float(by_n.mean()), 1)}
    return out


def calibrate(root: str | Path = DEFAULT_ROOT, jobs: int = 1, tracking: bool = True,
              extra: Sequence[str] = (), verify: bool = True) -> dict:
    """Run the search (an ordinary sweep of ch4_lattice over env.bait_half, recorded under
    ``<root>/calibration/``), pick the half-width whose level is nearest the target, with
    ``verify`` run it at the thesis budget too, and write ``<root>/calibration.json`` and
    ``.md``; returns the JSON's content."""
    from vqe.app import main as vqe_main
    from vqe.pipelines.load import load_records

    root = Path(root)
    _refuse_thesis(root)
    folder = root / "calibration"
    where = [f"results_dir={folder}", f"launcher.n_jobs={jobs}",
             f"mlflow_uri=sqlite:///{(folder / 'mlflow.db').resolve()}" if tracking
             else "launcher.tracking=false", *extra]
    argv = ["-m", "experiment=ch4_lattice", "budget=thesis",
            f"budget.episodes={CALIBRATION_EPISODES}", f"trials={CALIBRATION_TRIALS}",
            "store.n=10,15", "env.bait_half=" + ",".join(f"{b:g}" for b in CALIBRATION_GRID),
            *where]
    status = vqe_main(argv)
    if status != 0:
        raise SystemExit(status)
    records = load_records(folder, "ch4_lattice")
    levels = calibration_level(records[records["budget"] != "thesis"])
    chosen = min(levels, key=lambda b: abs(levels[b]["level"] - CALIBRATION_TARGET))
    check = None
    if verify:  # the chosen width at the thesis budget itself (400 episodes, 10 trials)
        argv_v = ["-m", "experiment=ch4_lattice", "budget=thesis", "store.n=10,15",
                  f"env.bait_half={chosen:g}", *where]
        # and C3 under it: VQE with radius 0.045 against that 15 x 15 lattice (fewer trials:
        # a radius trial at 4 10^7 turns is the longest of chapter 4)
        argv_r = ["-m", "experiment=ch4_radius", "budget=thesis", "store.radius=0.045",
                  f"env.bait_half={chosen:g}", f"trials={CALIBRATION_RADIUS_TRIALS}", *where]
        if vqe_main(argv_v) != 0 or vqe_main(argv_r) != 0:
            raise SystemExit(1)
        records = load_records(folder)
        at_thesis = records[records["budget"] == "thesis"]
        check = calibration_level(at_thesis[at_thesis["experiment"] == "ch4_lattice"])[
            float(chosen)]
        from vqe.pipelines import ch4

        for claim in ch4.score(at_thesis, "thesis"):
            check[claim.cid] = claim.verdict
            check[f"{claim.cid} checks"] = "; ".join(
                f"{k.name}: {k.verdict} ({k.effect_text()})" for k in claim.checks)
    data = {"target": CALIBRATION_TARGET, "key": "env.bait_half", "choice": "bait",
            "statistic": "ch4_lattice, Q-Table n = 10 and 15: per-trial mean reward per episode "
                         "over the last 25 % of episodes, mean over trials, then over both sizes",
            "budget": {"episodes": CALIBRATION_EPISODES, "turns": 100000,
                       "trials": CALIBRATION_TRIALS},
            "search": [{"bait_half": b, **v} for b, v in sorted(levels.items())],
            "chosen": {"bait": chosen}, "thesis_budget_check": check,
            # trial seconds from the records (sum of episode seconds), whatever run made them
            "trial_seconds": {b: round(float(records[records["budget"] == b]["seconds"].sum()),
                                       1) for b in sorted(set(records["budget"]))},
            "command": argv[:-len(where)]}
    (root / "calibration.json").write_text(json.dumps(data, indent=1) + "\n")
    lines = ["# Calibrated reading (issue 17)", "",
             f"Target: the chapter 4 baseline lattices at about {CALIBRATION_TARGET:g} rewards "
             "per episode (thesis 4.3.2). Calibrated on that baseline level only, never on a "
             "compared effect: the search looks at ch4_lattice's Q-Tables alone.",
             f"Statistic: {data['statistic']}. Budget: {CALIBRATION_EPISODES} episodes x 10^5 "
             f"turns (the thesis's episode length; the level settles by episode ~50), "
             f"{CALIBRATION_TRIALS} trials. Searched: env.bait_half (not stated by the thesis; "
             "the step length, 'velocity 5', is).", "",
             "| env.bait_half | " + " | ".join(k for k in next(iter(levels.values()))) + " |",
             "|---|" + "---|" * len(next(iter(levels.values())))]
    for b, v in sorted(levels.items()):
        mark = " (chosen)" if b == chosen else ""
        lines.append(f"| {b:g}{mark} | " + " | ".join(f"{x:g}" for x in v.values()) + " |")
    if check is not None:
        lines += ["", f"At the thesis budget itself (400 episodes x 10^5 turns, 10 trials, "
                  f"`budget=thesis env.bait_half={chosen:g}`): " + ", ".join(
                      f"{k} {v:g}" for k, v in check.items() if not k.startswith("C")) + ".",
                  "", f"C2 under the calibrated reading at the thesis budget: **{check['C2']}** "
                  f"({check['C2 checks']}). Its level check holds by construction (it is the "
                  "calibration target); the 10x10-faster check is a test.", "",
                  f"C3 under the calibrated reading at the thesis budget "
                  f"({CALIBRATION_RADIUS_TRIALS} radius trials against the 10 lattice trials "
                  f"above): **{check['C3']}** ({check['C3 checks']}). Nothing of C3 entered "
                  "the calibration."]
    lines += ["", "Trial seconds (sum of the records' episode seconds, one worker): " + ", ".join(
        f"{b} {v:g} s" for b, v in data["trial_seconds"].items()) + " (`custom`: the search; "
        "`thesis`: the check at the thesis budget)."]
    lines += ["", f"Chosen: env.bait_half = {chosen:g} (Model I and the bait world; Model II's "
              "disc radius stays at th. Table 6.2's 5). The reading `calibrated` in "
              "`vqe/multiverse.py` (CALIBRATED) holds it.", ""]
    (root / "calibration.md").write_text("\n".join(lines))
    return data


def describe() -> list[dict]:
    """Every reading with its overrides per experiment (for ``list`` and the report)."""
    rows = []
    for r in readings():
        rows.append({"id": r.id, "kind": r.kind, "label": r.label(),
                     "overrides": {e: overrides(r, e) for e in EXPERIMENTS if moves(r, e)}})
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m vqe.multiverse",
                                 description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p_run = sub.add_parser("run", help="run the multiverse's sweeps (resumable)")
    p_run.add_argument("--budget", default="reduced", choices=tuple(BUDGETS))
    p_run.add_argument("--root", default=DEFAULT_ROOT)
    p_run.add_argument("--jobs", type=int, default=1, help="launcher.n_jobs (default 1)")
    p_run.add_argument("--only", default="", help="reading ids, comma-separated")
    p_run.add_argument("--claims", default="", help="claim ids, comma-separated (default all)")
    p_run.add_argument("--no-tracking", action="store_true", help="no MLflow")
    p_run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="a further override for every sweep (launcher.backend=serial)")
    p_list = sub.add_parser("list", help="print the readings (--lines: their overrides)")
    p_list.add_argument("--lines", action="store_true",
                        help="each reading's override lines per experiment it reruns")
    p_cal = sub.add_parser("calibrate", help="the calibrated reading's search (ch4_lattice)")
    p_cal.add_argument("--root", default=DEFAULT_ROOT)
    p_cal.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args(argv)
    if args.cmd == "list":
        for row in describe():
            print(f"{row['id']:<22} {row['kind']:<10} {row['label']}")
            for e, lines in row["overrides"].items() if args.lines else ():
                print(f"    {e:<18} {' '.join(lines) or '(budget lines only)'}")
        for name, why in NOT_VARIED.items():
            print(f"(not varied) {name}: {why}")
        return 0
    if args.cmd == "calibrate":
        data = calibrate(args.root, args.jobs)
        print(json.dumps(data["search"]), "chosen:", data["chosen"])
        return 0
    split = [s for s in args.only.split(",") if s]
    claims = [s for s in args.claims.split(",") if s]
    unknown = [c for c in claims if c not in CLAIMS] + [
        s for s in split if s not in {r.id for r in readings()}]
    if unknown:
        print(f"vqe.multiverse: error: unknown claim or reading {unknown[0]!r}", file=sys.stderr)
        return 2
    out = run(args.budget, args.root, claims, split, args.jobs, not args.no_tracking,
              extra=args.set)
    print(f"multiverse: {out['sweeps']} sweeps in {out['total_s']:.0f} s; failed: "
          f"{len(out['failed'])}")
    return 1 if out["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())

