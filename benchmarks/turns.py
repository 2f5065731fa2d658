"""Turns per second of the compiled turn loop on the thesis's usual stores (issue 2's targets),
and its speed against the plain-Python twin.

Each case of :data:`CASES` runs one trial in this process (one core), after a warm-up that
pays the compile, and reports the median of ``repeats`` timed runs (``runs`` holds them all).
:func:`twin_ratio` times the compiled loop and ``vqe.twin`` on the same 10^5 turns (Model II,
10 x 10 Q-Table); :func:`rotated_ratio` the turned lattice against the aligned one,
interleaved. Run by ``python -m benchmarks`` (``make bench``).
"""

from __future__ import annotations

import statistics
import time

from vqe.config import BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.trial import TrialRunner

# name -> (env, store, turns timed, target turns/s from issue 2; None: a reference)
CASES = {
    "model2_lattice10": (EnvConfig(name="model2", n_actions=4),
                         StoreConfig(name="lattice", n=10), 20_000_000, 25e6),
    "model2_rot30_n20": (EnvConfig(name="model2", n_actions=4),
                         StoreConfig(name="vqe", n=20, angle=30.0), 10_000_000, 10e6),
    "model2_vqe20": (EnvConfig(name="model2", n_actions=4),
                     StoreConfig(name="vqe", n=20), 10_000_000, None),
    "model1_vqe20": (EnvConfig(name="model1", n_actions=3),
                     StoreConfig(name="vqe", n=20), 10_000_000, 8e6),
    "bait4_radius045": (EnvConfig(name="baitworld", n_actions=3, n_baits=2),
                        StoreConfig(name="radius", radius=0.045), 40_000_000, 2e6),
    "bait40_qblock": (EnvConfig(name="baitworld", n_actions=3, n_baits=20),
                      StoreConfig(name="qblock", n=10), 2_000_000, 0.5e6),
}
GROWING = {"bait4_radius045"}  # timed from an empty store: the sites grow during the run
# issue 17: the turned lattice (vqe.kernels.rotated) at >= 0.9 x the aligned one, in one run
ROTATED_PAIR = ("model2_rot30_n20", "model2_vqe20")
ROTATED_TARGET = 0.9
TWIN_TURNS = 100_000


def time_case(env: EnvConfig, store: StoreConfig, turns: int, fresh: bool,
              clock=time.perf_counter) -> float:
    """Seconds for `turns` turns of one trial (fresh store, or after a 1e5-turn warm-up), by
    ``clock`` (wall time; ``time.process_time``: this process's CPU time)."""
    cfg = RunConfig(env=env, store=store, budget=BudgetConfig(episodes=1, turns=turns))
    runner = TrialRunner(cfg, 0)
    if not fresh:
        runner.run(100_000)
    start = clock()
    runner.run(turns)
    return clock() - start


def rotated_ratio(repeats: int = 7, turns: int = 5_000_000) -> dict:
    """The turned 20 x 20 lattice's speed over the aligned one's (ROTATED_PAIR), timed
    interleaved -- rotated, aligned, rotated, ... -- by CPU time, ``repeats`` rounds after a
    compiling warm-up: ``{"paired": median of the rounds' ratios, "runs": the ratios,
    "target": ROTATED_TARGET}``. The aligned Model II VQE lattice takes the candidate grid;
    the turned one its certified cell (``vqe.kernels.rotated``)."""
    cases = [CASES[name] for name in ROTATED_PAIR]
    for env, store, _, _ in cases:
        time_case(env, store, 200_000, fresh=False)
    runs = []
    for _ in range(repeats):
        rot, aligned = (turns / time_case(env, store, turns, False, time.process_time)
                        for env, store, _, _ in cases)
        runs.append(rot / aligned)
    return {"paired": statistics.median(runs), "runs": runs, "target": ROTATED_TARGET}


def twin_ratio() -> dict:
    """Compiled over plain-Python speed on the same work (Model II, 10x10 Q-Table)."""
    from vqe.trial import run_trial
    from vqe.twin import run_trial_twin

    cfg = RunConfig(env=CASES["model2_lattice10"][0], store=CASES["model2_lattice10"][1],
                    budget=BudgetConfig(episodes=1, turns=TWIN_TURNS), trials=1)
    run_trial(cfg, 0)  # compile
    start = time.perf_counter()
    run_trial(cfg, 0)
    kernel = time.perf_counter() - start
    start = time.perf_counter()
    run_trial_twin(cfg, 0)
    twin = time.perf_counter() - start
    return {"twin_ratio": twin / kernel, "twin_turns_per_s": TWIN_TURNS / twin,
            "kernel_turns_per_s": TWIN_TURNS / kernel}


def kernel_cases(repeats: int, only: set[str] | None) -> dict:
    """``{case: {turns_per_s (median), target, runs, turns}}`` of the CASES (or those in
    ``only``), each after a compiling warm-up; prints a line per case."""
    out = {}
    for name, (env, store, turns, target) in CASES.items():
        if only and name not in only:
            continue
        time_case(env, store, 200_000, fresh=False)  # compile and warm the caches
        runs = [turns / time_case(env, store, turns, fresh=name in GROWING)
                for _ in range(repeats)]
        out[name] = {"turns_per_s": statistics.median(runs), "target": target,
                     "runs": runs, "turns": turns}
        aim = "a reference" if target is None else f"target {target / 1e6:g}"
        print(f"{name:18s} {out[name]['turns_per_s'] / 1e6:8.2f} M turns/s ({aim})",
              flush=True)
    return out
