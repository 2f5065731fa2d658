"""Command line: draw a chapter's figures (or all) and the claims report from the records.

    python -m pipelines <ch2|...|ch7|beyond|all|report> [--results results] [--budget B]

Figures go to ``<results>/figures/<chapter>/<figure>.png`` (+ .svg), the report to
``<results>/report.md`` and ``.html``; every path written is printed. The report always covers
all ten claims (a claim whose experiment has no records reads "not run").
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import chapters, report, robustness
from .load import load_records


def run(target: str, results: str | Path = "results", budget: str | None = None,
        out: str | Path | None = None, quiet: bool = False,
        multiverse: str | Path | None = None) -> dict:
    """Draw ``target``'s figures (none for "report") and write the report; returns the paths.
    The report's robustness section reads ``multiverse`` (default ``<results>/multiverse``,
    written by ``make multiverse``) when it holds an evaluated multiverse."""
    results = Path(results)
    out = Path(out) if out else results / "figures"
    names = chapters.NAMES if target == "all" else (() if target == "report" else (target,))
    for name in names:
        chapters.module(name)  # fail early on an unknown chapter
    df = load_records(results)
    figs = []
    for name in names:
        t0 = time.perf_counter()
        made = chapters.module(name).plot(df, out, results, budget)
        figs += made
        if not quiet:
            print(f"{name}: {len(made)} figures in {out / name} ({time.perf_counter() - t0:.1f} s)")
            for f in made:
                print(f"  {f.png}")
    claim_list = report.evaluate(df, budget)
    root = Path(multiverse) if multiverse else results / "multiverse"
    md, page = report.write(claim_list, df, results, str(results), figs,
                            robustness.section_md(root, results),
                            robustness.section_html(root, results))
    if not quiet:
        for c in claim_list:
            print(f"  {c.cid:>3}  {c.verdict:<15} ({c.budget or '-'})")
        print(f"report: {md}  {page}")
    attached = attach(results, names, figs, (md, page), budget)
    if not quiet:
        for line in attached:
            print(line)
    return {"figures": figs, "report": (md, page), "claims": claim_list, "mlflow": attached}


def attach(results: Path, names, figs, report_files, budget: str | None) -> list[str]:
    """Attach each chapter's figures (``figures/<name>.png``, ``.svg``) and the report
    (``report.md``, ``.html``) to the latest sweep run of each of the chapter's
    experiments in the MLflow store of ``results``, if it has one (vqe.records.tracking
    .attach_to_parents); one line per experiment."""
    from vqe.records.tracking import attach_to_parents

    files: dict[str, dict[str, Path]] = {}
    chosen = names or chapters.NAMES  # "report": the report goes to every chapter's runs
    for name in chosen:
        mod = chapters.module(name)
        mine = {f"figures/{f.png.name}": f.png for f in figs if f.chapter == name}
        mine.update({f"figures/{f.svg.name}": f.svg for f in figs if f.chapter == name})
        mine.update({Path(r).name: Path(r) for r in report_files})
        for exp in mod.EXPERIMENTS:
            files.setdefault(exp, {}).update(mine)
    return attach_to_parents(results, files, budget)


def main(argv=None) -> int:
    """Parse arguments and run."""
    ap = argparse.ArgumentParser(prog=f"python -m {__package__}",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("target", help=f"{' | '.join(chapters.NAMES)} | all | report")
    ap.add_argument("--results", default="results", help="results directory (default: results)")
    ap.add_argument("--budget", default=None, choices=("thesis", "full", "quick"),
                    help="budget to read (default: thesis, or full (beyond_*), where "
                    "recorded, else quick)")
    ap.add_argument("--out", default=None, help="figure root (default: <results>/figures)")
    ap.add_argument("--multiverse", default=None,
                    help="multiverse root for the robustness section (default: "
                         "<results>/multiverse)")
    args = ap.parse_args(argv)
    try:
        run(args.target, args.results, args.budget, args.out, multiverse=args.multiverse)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
