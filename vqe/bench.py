"""``make bench``: turns per second of the compiled kernel, its twin ratio, and the sweep and
adaptive-method benchmarks, written to ``results/bench.json``.

Each case runs one trial in this process (one core), after a warm-up that pays the compile,
and reports the median of ``--repeats`` timed runs (``runs`` holds them all). Usage:
``python -m vqe.bench --out results/bench.json [--repeats 3] [--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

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
# rounds of the adaptive cases (vqe.adapt.bench; 0.1-0.4 s a trial): their ratios are the
# target, and a median of 3 moved by +-0.05 from run to run on this machine
ADAPTIVE_REPEATS = 7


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


def optional(module: str, func: str):
    """Benchmarks other parts of the project provide (adaptive methods, sweep overhead)."""
    try:
        mod = __import__(module, fromlist=[func])
    except ImportError:
        return None
    return getattr(mod, func, None)


def machine() -> dict:
    return {"python": sys.version.split()[0], "platform": platform.platform(),
            "cpus": os.cpu_count(), "load_average": os.getloadavg()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/bench.json")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", nargs="*", help="case names to run (default: all)")
    args = ap.parse_args(argv)
    only = set(args.only) if args.only else None
    result = {"cases": kernel_cases(args.repeats, only), "machine": machine(),
              "repeats": args.repeats, "date": time.strftime("%Y-%m-%d")}
    if not only:
        result.update(twin_ratio())
        print(f"twin_ratio         {result['twin_ratio']:8.1f} (target >= 30)", flush=True)
        adaptive = optional("vqe.adapt.bench", "rounds")
        if adaptive is not None:
            from vqe.adapt.bench import paired_ratios, ratios

            runs = adaptive(repeats=max(args.repeats, ADAPTIVE_REPEATS))
            for name, values in runs.items():
                value = statistics.median(values)
                result["cases"][name] = {"turns_per_s": value, "runs": values}
                print(f"{name:18s} {value / 1e6:8.2f} M turns/s", flush=True)
            rates = {k: v["turns_per_s"] for k, v in result["cases"].items() if k in runs}
            result["adaptive_ratio"] = {"of_medians": ratios(rates),
                                        "paired": paired_ratios(runs), "target": 0.5}
            for name, value in result["adaptive_ratio"]["paired"].items():
                print(f"{name:18s} {value:8.3f} of its fixed store (paired; target >= 0.5)",
                      flush=True)
        sweep = optional("vqe.sweep.bench", "measure")
        if sweep is not None:
            result["sweep"] = sweep()  # its numbers, the VM's steal time among them
            result["sweep_overhead"] = result["sweep"]["ratio"]
            print(f"sweep overhead     {result['sweep_overhead']} (without the VM's steal "
                  f"time, {result['sweep']['steal_fraction']} of the cores: "
                  f"{result['sweep']['ratio_without_steal']})", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
