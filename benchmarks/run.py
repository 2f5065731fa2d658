"""``make bench``: every benchmark of the project, written to ``results/bench.json``.

``python -m benchmarks --out results/bench.json [--repeats 3] [--only NAME ...]`` runs

- the turn loop's cases, its twin ratio and the turned lattice against the aligned one
  (:mod:`benchmarks.turns`),
- the compiled episodic loop on MountainCar against ``model2_lattice10``, and the peers'
  ratios and learning curves from ``results/peers.json`` (:mod:`benchmarks.episodic`),
- the adaptive stores against their fixed references, ``ADAPTIVE_REPEATS`` rounds
  (:mod:`benchmarks.adaptive`),
- the sweep driver's overhead (:mod:`benchmarks.sweep_overhead`),
- the generic Gymnasium path's agent cost per step on a no-op env (:mod:`benchmarks.gym_agent`,
  ``gym_agent_overhead_us``),

(``--only``: those turn-loop and episodic cases and nothing else) and replaces the file with
the new run, keeping what people wrote in it: ``notes`` (how to read the numbers on this
machine) as they are, and ``history`` (earlier runs, oldest first) with a summary of the run
it replaces appended (:func:`summary`). The run itself carries ``commit`` (the checkout's
short hash, ``+dirty`` with uncommitted changes) and ``date``. The file is written aside and
renamed into place: an interrupted run leaves the previous file whole.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

from benchmarks import adaptive, episodic, gym_agent, sweep_overhead, turns

# rounds of the adaptive cases (0.1-0.4 s a trial): their ratios are the target, and a median
# of 3 moved by +-0.05 from run to run on this machine
ADAPTIVE_REPEATS = 7
ROTATED_REPEATS = 5  # interleaved rounds of the turned and the aligned lattice (~2 s each)
KEPT = ("notes", "history")  # written by people; every run keeps them
ROOT = Path(__file__).resolve().parents[1]


def machine() -> dict:
    return {"python": sys.version.split()[0], "platform": platform.platform(),
            "cpus": os.cpu_count(), "load_average": os.getloadavg()}


def commit(root: Path = ROOT) -> str | None:
    """The checkout's short commit hash, ``+dirty`` when tracked files have uncommitted
    changes; None outside a git checkout."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              check=True).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def summary(run: dict) -> dict:
    """A run as one ``history`` entry: its commit and date, each case's median turns per
    second, and the ratios (twin, turned lattice, adaptive paired, sweep overhead with its steal
    share)."""
    out = {"commit": run.get("commit"), "date": run.get("date"),
           "turns_per_s": {k: v["turns_per_s"] for k, v in run.get("cases", {}).items()}}
    if "twin_ratio" in run:
        out["twin_ratio"] = run["twin_ratio"]
    if "peer_ratio" in run:
        out["peer_ratio"] = {k: v for k, v in run["peer_ratio"].items()
                             if k in ("mushroom_qlearning", "plain_gymnasium")}
    if "rotated_ratio" in run:
        out["rotated_ratio"] = run["rotated_ratio"]["paired"]
    if "adaptive_ratio" in run:
        out["adaptive_ratio"] = run["adaptive_ratio"]["paired"]
    if "sweep" in run:
        out["sweep_overhead"] = run["sweep"]["ratio"]
        out["steal_fraction"] = run["sweep"].get("steal_fraction")
    if "gym_agent_overhead_us" in run:
        out["gym_agent_overhead_us"] = run["gym_agent_overhead_us"]
    return out


def with_history(new: dict, old: dict | None) -> dict:
    """``new`` with ``old``'s notes and history, the old run summarised at the history's end
    (nothing appended when ``old`` holds no run)."""
    old = old or {}
    history = list(old.get("history", []))
    if old.get("cases"):
        history.append(summary(old))
    return {**new, "notes": list(old.get("notes", [])), "history": history}


def read(path: Path) -> dict | None:
    """The bench file at ``path``, None if there is none. Raises ValueError for a file that is
    not a JSON object (overwriting it would lose its notes and history)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not JSON ({err}); fix it or move it aside") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a JSON object; fix it or move it aside")
    return data


def write(path: Path, result: dict) -> None:
    """Write ``result`` to ``path`` aside, then rename it into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    tmp.replace(path)


def run_all(repeats: int, only: set[str] | None, results: Path | None = None) -> dict:
    """Every benchmark (or the turn-loop and episodic cases in ``only``) as the run's dict;
    ``commit`` and ``date`` are taken first (the code measured is the checkout's as the run
    starts). ``results``: the folder whose ``peers.json`` (``make peers``) gives the peer
    ratios, and where ``figures/bench/peers.png`` goes."""
    result = {"commit": commit(), "date": time.strftime("%Y-%m-%d")}
    result.update(cases=turns.kernel_cases(repeats, only), machine=machine(), repeats=repeats)
    if not only or set(episodic.CASES) & only:
        reference = result["cases"].get(episodic.REFERENCE_CASE, {}).get("turns_per_s")
        result["cases"].update(episodic.episodic_cases(repeats, reference, only))
    if only:
        return result
    peers = episodic.read_peers((results or Path("results")) / "peers.json")
    ours = result["cases"]["mountaincar_lattice20"]["turns_per_s"]
    if peers is not None:
        result["peer_ratio"] = {**episodic.peer_ratios(peers, ours),
                                "goal": episodic.PEER_GOAL, "ours_steps_per_s": ours,
                                "peers_date": peers.get("date"),
                                "peers_load_average": peers.get("machine", {}).get(
                                    "load_average")}
        episodic.peer_figure(peers, (results or Path("results")) / "figures" / "bench" /
                             "peers.png")
    result.update(turns.twin_ratio())
    print(f"twin_ratio         {result['twin_ratio']:8.1f} (target >= 30)", flush=True)
    result["rotated_ratio"] = turns.rotated_ratio(max(repeats, ROTATED_REPEATS))
    print(f"rotated_ratio      {result['rotated_ratio']['paired']:8.3f} of the aligned lattice "
          f"(interleaved; target >= {turns.ROTATED_TARGET})", flush=True)
    runs = adaptive.rounds(repeats=max(repeats, ADAPTIVE_REPEATS))
    for name, values in runs.items():
        value = statistics.median(values)
        result["cases"][name] = {"turns_per_s": value, "runs": values}
        print(f"{name:18s} {value / 1e6:8.2f} M turns/s", flush=True)
    rates = {k: v["turns_per_s"] for k, v in result["cases"].items() if k in runs}
    result["adaptive_ratio"] = {"of_medians": adaptive.ratios(rates),
                                "paired": adaptive.paired_ratios(runs), "target": 0.5}
    for name, value in result["adaptive_ratio"]["paired"].items():
        print(f"{name:18s} {value:8.3f} of its fixed store (paired; target >= 0.5)", flush=True)
    result["sweep"] = sweep_overhead.measure()  # its numbers, the VM's steal time among them
    result["sweep_overhead"] = result["sweep"]["ratio"]
    print(f"sweep overhead     {result['sweep_overhead']} (without the VM's steal time, "
          f"{result['sweep']['steal_fraction']} of the cores: "
          f"{result['sweep']['ratio_without_steal']})", flush=True)
    result["gym_agent"] = gym_agent.measure()
    result["gym_agent_overhead_us"] = result["gym_agent"]["gym_agent_overhead_us"]
    print(f"gym agent overhead {result['gym_agent_overhead_us']:8.3f} us/step (CPU time, no-op "
          "env; target <= 2)", flush=True)
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/bench.json")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", nargs="*", help="turn-loop case names to run (default: all)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    try:
        old = read(out)  # first: a broken file stops the run before its minutes of work
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    result = run_all(args.repeats, set(args.only) if args.only else None, results=out.parent)
    write(out, with_history(result, old))
    print(f"wrote {out}")
    return 0
