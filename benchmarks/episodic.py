"""Steps per second of the compiled episodic loop on MountainCar (issue 15's cases), against
the turn loop's ``model2_lattice10`` in the same run, and against the peers of ``make peers``.

Each case of :data:`CASES` runs one trial of ``env=mountaincar`` (``vqe.classic_trial``: the
compiled world and agent in one call) with the peers' learner (:data:`LEARNER`: alpha 0.1,
gamma 0.99, epsilon 0.1, Q values from 0), continued after a warm-up of ``WARM_EPISODES``
episodes that pays the compile, and reports the median of ``repeats`` timed runs of
``episodes`` episodes each, as ``turns_per_s`` (a step is a turn). ``ratio_to`` is the case's
speed over ``model2_lattice10``'s (target 0.5), the median of ratios paired run by run.

:func:`peer_ratios` reads ``results/peers.json`` (benchmarks/peers/README.md): our
``mountaincar_lattice20`` steps per second over each peer's (goal 100), and :func:`peer_figure`
draws the peers' learning curves beside ours (the same learner on ``env=mountaincar`` with a
20 x 20 lattice, ``CURVE_TRIALS`` trials) into ``figures/bench/peers.png``; a peer recorded as
unavailable is left out of both, with a line saying so.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from vqe.config import BudgetConfig, EnvConfig, LearnerConfig, RunConfig, StoreConfig

LEARNER = LearnerConfig(alpha=0.1, gamma=0.99, epsilon=0.1, q_init=0.0)
# name -> (store, episodes timed)
CASES = {
    "mountaincar_lattice20": (StoreConfig(name="lattice", n=20), 20_000),
    "mountaincar_vqe20": (StoreConfig(name="vqe", n=20), 10_000),
}
TARGET_RATIO = 0.5  # of model2_lattice10 in the same run (issue 15, item 6)
REFERENCE_CASE = "model2_lattice10"
WARM_EPISODES = 500
PAIRED_TURNS = 5_000_000  # the reference run before each timed run
PEER_GOAL = 100.0
CURVE_TRIALS = 5


def config(store: StoreConfig, episodes: int) -> RunConfig:
    """One MountainCar trial's configuration with the peers' learner."""
    return RunConfig(env=EnvConfig(name="mountaincar"), store=store, learner=LEARNER,
                     budget=BudgetConfig(episodes=episodes), trials=1)


def time_case(store: StoreConfig, episodes: int) -> float:
    """Steps per second of ``episodes`` episodes of one trial, after the warm-up."""
    from vqe.classic_trial import ClassicRunner

    runner = ClassicRunner(config(store, WARM_EPISODES + episodes), 0)
    runner.run(WARM_EPISODES)
    steps = runner.steps_done
    start = time.perf_counter()
    runner.run(WARM_EPISODES + episodes)
    return (runner.steps_done - steps) / (time.perf_counter() - start)


def reference_rate(turns: int = PAIRED_TURNS) -> float:
    """Turns per second of ``model2_lattice10`` (benchmarks.turns) over ``turns`` turns."""
    from benchmarks import turns as turn_cases

    env, store, _, _ = turn_cases.CASES[REFERENCE_CASE]
    return turns / turn_cases.time_case(env, store, turns, fresh=False)


def episodic_cases(repeats: int, reference: float | None, only: set[str] | None = None) -> dict:
    """``{case: {turns_per_s (median), runs, episodes, ratio_to}}`` of the CASES (or those in
    ``only``); prints a line a case. Each timed run follows a run of ``model2_lattice10``
    (PAIRED_TURNS turns): ``ratio_to`` holds the median of those paired ratios (this machine's
    speed moves from minute to minute) and ``of_medians``, the case's median over
    ``reference``'s (the run's own ``model2_lattice10`` case), when given."""
    out = {}
    reference_rate(200_000)  # compile
    for name, (store, episodes) in CASES.items():
        if only and name not in only:
            continue
        time_case(store, 100)  # compile
        runs, paired = [], []
        for _ in range(repeats):
            ref = reference_rate()
            runs.append(time_case(store, episodes))
            paired.append(runs[-1] / ref)
        value = statistics.median(runs)
        ratio = statistics.median(paired)
        out[name] = {"turns_per_s": value, "runs": runs, "episodes": episodes,
                     "ratio_to": {REFERENCE_CASE: ratio, "paired": paired,
                                  "target": TARGET_RATIO}}
        if reference:
            out[name]["ratio_to"]["of_medians"] = value / reference
        print(f"{name:22s} {value / 1e6:8.2f} M steps/s ({ratio:.2f} of {REFERENCE_CASE}, "
              f"paired; target {TARGET_RATIO})", flush=True)
    return out


def read_peers(path: Path) -> dict | None:
    """The peers' file, or None (with a line saying so) when ``make peers`` has not made it."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        print(f"peers: no {path} (run make peers): peer_ratio left out", flush=True)
        return None


def peer_ratios(peers: dict, ours: float) -> dict:
    """``{peer: our steps/s over theirs}`` for every available peer (goal PEER_GOAL)."""
    out = {}
    for name, entry in peers.get("peers", {}).items():
        if not entry.get("available"):
            print(f"peers: {name} unavailable ({entry.get('reason')}): left out", flush=True)
            continue
        out[name] = ours / entry["steps_per_s"]
        print(f"peer_ratio.{name:18s} {out[name]:8.1f} (goal >= {PEER_GOAL:g}; theirs "
              f"{entry['steps_per_s']:.0f} steps/s)", flush=True)
    return out


def our_curves(episodes: int, trials: int = CURVE_TRIALS):
    """Returns of ``episodes`` episodes of ``trials`` trials (episodes, trials) of the compiled
    MountainCar with a 20 x 20 lattice and the peers' learner."""
    import numpy as np

    from vqe.classic_trial import run_classic_trial

    cfg = config(CASES["mountaincar_lattice20"][0], episodes)
    return np.stack([run_classic_trial(cfg, t).extra["episode_return"]
                     for t in range(trials)], axis=1)


def peer_figure(peers: dict, out: Path, window: int = 50) -> Path | None:
    """The learning curves (return per episode, moving mean over ``window`` episodes) of the
    available peers and of ours (mean of CURVE_TRIALS trials), side by side; None when no
    peer has a curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    curves = {name: np.asarray(entry["curve"]["returns"])
              for name, entry in peers.get("peers", {}).items()
              if entry.get("available") and entry.get("curve")}
    if not curves:
        print("peers: no peer curve: figure left out", flush=True)
        return None
    episodes = max(len(c) for c in curves.values())
    ours = our_curves(episodes)
    panels = {"vqe (compiled, lattice 20x20, mean of "
              f"{ours.shape[1]} trials)": ours.mean(axis=1), **curves}
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), sharey=True)
    kernel = np.ones(window) / window
    for ax, (name, ret) in zip(np.atleast_1d(axes), panels.items(), strict=True):
        ax.plot(np.arange(len(ret)), ret, lw=0.4, alpha=0.35, color="tab:gray")
        if len(ret) >= window:
            ax.plot(np.arange(window - 1, len(ret)), np.convolve(ret, kernel, "valid"),
                    color="tab:blue")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("episode")
    np.atleast_1d(axes)[0].set_ylabel(f"return (moving mean of {window})")
    fig.suptitle("MountainCar-v0, tabular Q-learning, alpha 0.1, gamma 0.99, epsilon 0.1",
                 fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"peers: figure {out}", flush=True)
    return out
