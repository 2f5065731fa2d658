"""The sweep driver's overhead (issue 3, item 7): does a sweep of many short points keep every
core busy?

:func:`measure` runs ``points`` sweep points (Model II, 10 x 10 Q-Table, distinct seeds, so the
same work each) of ``trials`` trials in a fresh temporary ``results_dir`` with the default
records (Parquet, snapshots, MLflow) and returns

    ratio = wall seconds / (sum of the trials' compute seconds / workers)

where a trial's compute seconds is the CPU time its worker process spent in the run_trial call
(not its wall time, which grows when the driver or anything else competes for the cores and
would flatter the ratio). 1.0 is perfect; the target is <= 1.2. The worker pool is warmed up
first (numba's cached kernels load once per process, about a second; that is not per-sweep
overhead); MLflow's store creation for the new results_dir is inside the measured wall time.

``driver_cpu_ms_per_point`` (CPU time of the driver process, its MLflow thread included, per
point) does not depend on what else the machine runs; the wall-clock ratio does: on a machine
shared with other work, read both, with ``load_average``. ``ratio_cpu_bound`` = (trial CPU +
driver CPU) / trial CPU is the ratio the sweep would reach with the cores to itself.
``steal_fraction`` is the share of the machine's CPU time a hypervisor gave to other guests
during the sweep (Linux /proc/stat; 8-48 % on this 2-core VM with both cores busy, against
0-1 % with one), and ``ratio_without_steal`` the ratio against the core time left, ratio x
(1 - steal_fraction).
Defaults: 300 points x 2 trials of 10^7 turns (about 0.5-0.7 s of CPU a trial here).
``python -m benchmarks.sweep_overhead`` prints them as JSON.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from vqe.config import RunConfig
from vqe.sweep.driver import run_sweep
from vqe.sweep.points import Point


def cpu_ticks(path: str = "/proc/stat") -> list[int] | None:
    """The machine's CPU time so far, all cores, in clock ticks: user, nice, system, idle,
    iowait, irq, softirq, steal (Linux's /proc/stat); None where there is no such file."""
    try:
        with open(path) as f:
            fields = f.readline().split()
    except OSError:
        return None
    return [int(v) for v in fields[1:9]] if fields and fields[0] == "cpu" else None


def steal_fraction(before: list[int] | None, after: list[int] | None) -> float | None:
    """Share of the CPU time between two :func:`cpu_ticks` readings that the hypervisor gave
    to other guests (steal), in [0, 1]; None without readings."""
    if before is None or after is None:
        return None
    total = sum(after) - sum(before)
    return (after[7] - before[7]) / total if total > 0 else 0.0


def _points(results_dir: str, n: int, trials: int, episodes: int, turns: int, first_seed=0):
    out = []
    for seed in range(first_seed, first_seed + n):
        cfg = RunConfig(experiment="bench_overhead", trials=trials, seed=seed,
                        results_dir=results_dir)
        cfg.budget.episodes, cfg.budget.turns = episodes, turns
        cfg.launcher.progress = False
        out.append(Point(cfg, (f"seed={seed}",)))
    return out


def measure(points: int = 300, trials: int = 2, episodes: int = 5, turns: int = 2_000_000,
            backend: str = "loky", n_jobs: int = -1, tracking: bool = True) -> dict:
    """Run the benchmark sweep; return its numbers (seconds, ratio, per-point overhead)."""
    with tempfile.TemporaryDirectory(prefix="vqe-bench-") as tmp:
        warm = _points(str(Path(tmp, "warm")), 4, 1, 1, 1000, first_seed=10**6)
        run_sweep(warm, backend=backend, n_jobs=n_jobs, tracking=tracking)
        pts = _points(str(Path(tmp, "results")), points, trials, episodes, turns)
        start, cpu, ticks = time.perf_counter(), time.process_time(), cpu_ticks()
        summary = run_sweep(pts, backend=backend, n_jobs=n_jobs, tracking=tracking)
        wall, driver_cpu = time.perf_counter() - start, time.process_time() - cpu
        steal = steal_fraction(ticks, cpu_ticks())
    if not summary.success:
        raise RuntimeError("benchmark sweep failed: " + "; ".join(summary.lines()))
    ideal = summary.cpu_seconds / summary.workers
    return {
        "points": points, "trials": trials, "turns_per_trial": episodes * turns,
        "workers": summary.workers, "backend": backend, "tracking": tracking,
        # microseconds: a short sweep's compute is a few hundredths of a second, which
        # rounding to milliseconds would shift by percents against the ratio
        "wall_s": round(wall, 6), "compute_s": round(summary.cpu_seconds, 6),
        "trial_wall_s": round(summary.compute_seconds, 6),
        "ratio": round(wall / ideal, 4),
        "overhead_ms_per_point": round(1000 * (wall - ideal) * summary.workers / points, 2),
        "turns_per_s": round(summary.turns / wall),
        "driver_cpu_s": round(driver_cpu, 3),
        "driver_cpu_ms_per_point": round(1000 * driver_cpu / points, 2),
        # the ratio if the cores ran nothing but this sweep, perfectly packed
        "ratio_cpu_bound": round((summary.cpu_seconds + driver_cpu) / summary.cpu_seconds, 4),
        # a VM's hypervisor may take a share of the cores (steal): the ratio against the
        # core time the sweep was given, wall x workers x (1 - steal)
        "steal_fraction": None if steal is None else round(steal, 4),
        "ratio_without_steal": None if steal is None else round(wall / ideal * (1 - steal), 4),
        "load_average": round(os.getloadavg()[0], 2),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(measure(), indent=2))
