"""Turns per second of the compiled turn loop on the thesis's usual stores (issue 2's targets),
and its speed against the plain-Python twin.

Each case of :data:`CASES` runs one trial in this process (one core), after a warm-up that
pays the compile, and reports the median of ``repeats`` timed runs (``runs`` holds them all).
:func:`twin_ratio` times the compiled loop and ``vqe.twin`` on the same 10^5 turns (Model II,
10 x 10 Q-Table). Run by ``python -m benchmarks`` (``make bench``).
"""

from __future__ import annotations

import statistics
import time

from vqe.config import BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.trial import TrialRunner

# name -> (env, store, turns timed, target turns/s from issue 2)
CASES = {
    "model2_lattice10": (EnvConfig(name="model2", n_actions=4),
                         StoreConfig(name="lattice", n=10), 20_000_000, 25e6),
    "model2_rot30_n20": (EnvConfig(name="model2", n_actions=4),
                         StoreConfig(name="vqe", n=20, angle=30.0), 10_000_000, 10e6),
    "model1_vqe20": (EnvConfig(name="model1", n_actions=3),
                     StoreConfig(name="vqe", n=20), 10_000_000, 8e6),
    "bait4_radius045": (EnvConfig(name="baitworld", n_actions=3, n_baits=2),
                        StoreConfig(name="radius", radius=0.045), 40_000_000, 2e6),
    "bait40_qblock": (EnvConfig(name="baitworld", n_actions=3, n_baits=20),
                      StoreConfig(name="qblock", n=10), 2_000_000, 0.5e6),
}
GROWING = {"bait4_radius045"}  # timed from an empty store: the sites grow during the run
TWIN_TURNS = 100_000


def time_case(env: EnvConfig, store: StoreConfig, turns: int, fresh: bool) -> float:
    """Seconds for `turns` turns of one trial (fresh store, or after a 1e5-turn warm-up)."""
    cfg = RunConfig(env=env, store=store, budget=BudgetConfig(episodes=1, turns=turns))
    runner = TrialRunner(cfg, 0)
    if not fresh:
        runner.run(100_000)
    start = time.perf_counter()
    runner.run(turns)
    return time.perf_counter() - start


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
        print(f"{name:18s} {out[name]['turns_per_s'] / 1e6:8.2f} M turns/s "
              f"(target {target / 1e6:g})", flush=True)
    return out
