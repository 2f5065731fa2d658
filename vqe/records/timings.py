"""Wall seconds per experiment of one ``make thesis`` run: ``<results_dir>/timings.json``.

``make thesis`` (and ``make demo``, at the quick budget) starts the file anew, then runs every
experiment through :func:`run`, which adds the experiment's wall seconds as it finishes::

    {"machine": {"cpu": ..., "cpus": 2, "platform": ..., "python": ...},
     "date": "2026-12-25T06:00:00Z", "budget": "thesis", "commit": "1e97bd3",
     "experiments": {"ch2_qblock": 181.2, ...}, "total_s": 3400.5,
     "load_average": {"ch2_qblock": [1.9, 2.1, 2.0], ...}}

``experiments`` holds wall seconds (``time.perf_counter`` around the whole sweep command:
composition, every trial, the records), ``total_s`` their sum, ``load_average`` the machine's
1-, 5- and 15-minute load averages as each experiment ended (other work on a shared machine
inflates wall times: read them against it). A chapter target run alone adds to the file
(starting one if there is none); a sweep that fails adds nothing. Text only: the file sits
beside the records (for the shipped run, ``timings.json`` in results/thesis).

``python -m vqe.records.timings start FILE [--budget B]`` and ``python -m vqe.records.timings
run FILE ID -- COMMAND ...`` (the Makefile's calls).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path

from vqe.records.atomic import write_bytes
from vqe.records.provenance import tags


def machine() -> dict:
    """The CPU model (``/proc/cpuinfo``), core count, platform and Python of this machine."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "cpus": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version()}


def read(path: Path) -> dict | None:
    """The timings file at ``path``; None when there is none or it is not a JSON object."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write(path: Path, data: dict) -> None:
    """Write ``data`` to ``path`` whole (aside, then renamed into place)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, (json.dumps(data, indent=2, sort_keys=False) + "\n").encode())


def start(path: Path, budget: str | None = None) -> dict:
    """A new run's file: this machine, now (UTC), the checkout's commit, no experiment yet."""
    commit = tags().get("git.commit", "unknown")
    data = {"machine": machine(), "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "budget": budget, "commit": commit[:7] if commit != "unknown" else commit,
            "experiments": {}, "total_s": 0.0, "load_average": {}}
    write(path, data)
    return data


def add(path: Path, experiment: str, wall_s: float) -> dict:
    """Record ``experiment``'s wall seconds (replacing an earlier entry) and the new total."""
    data = read(path) or start(path)
    data.setdefault("experiments", {})[experiment] = round(float(wall_s), 1)
    data.setdefault("load_average", {})[experiment] = [round(v, 2) for v in os.getloadavg()]
    data["total_s"] = round(sum(data["experiments"].values()), 1)
    write(path, data)
    return data


def run(path: Path, experiment: str, command: list[str]) -> int:
    """Run ``command`` (stdin, stdout and stderr this process's), add its wall seconds under
    ``experiment`` when it succeeds; its exit status. A SIGTERM reaches the command too (a
    sweep stops cleanly on it, docs/sweeps.md); Ctrl-C reaches it from the terminal, and this
    process waits for it to stop."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(command)

    def forward(signum, _frame):
        if signum == signal.SIGTERM:
            proc.send_signal(signum)

    old = {sig: signal.signal(sig, forward) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        status = proc.wait()
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if status == 0:
        add(path, experiment, time.perf_counter() - t0)
    return status if status >= 0 else 128 - status


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vqe.records.timings",
                                 description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    s = sub.add_parser("start", help="start the file of a new run")
    s.add_argument("file", type=Path)
    s.add_argument("--budget", default=None)
    r = sub.add_parser("run", help="run a command, add its wall seconds")
    r.add_argument("file", type=Path)
    r.add_argument("experiment")
    r.add_argument("command", nargs=argparse.REMAINDER)
    args = ap.parse_args(argv)
    if args.what == "start":
        start(args.file, args.budget)
        return 0
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        ap.error("run: no command given (… run FILE ID -- COMMAND ...)")
    return run(args.file, args.experiment, command)


if __name__ == "__main__":
    sys.exit(main())
