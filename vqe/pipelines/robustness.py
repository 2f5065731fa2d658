"""Robustness of each claim's verdict across the readings of vqe.multiverse (issue 17).

Each reading's records are an ordinary results dir (``<root>/<budget>/<reading id>/``); a
claim's verdict under a reading is computed from those records exactly as the report computes
it (the chapter's ``score``, pipelines/claims.py rules). A reading that moves nothing a claim's
experiments read (an adaptive threshold for C2, say) did not rerun them: the claim keeps the
pinned reading's verdict there and the reading is not counted for it.

Per claim the table gives: the pinned verdict; in how many of the readings that apply it
reproduces (and is not reproduced, inconclusive, not run); which one-at-a-time readings flip
it (a verdict other than the pinned one); its verdict under the calibrated reading. The figure
is the verdict of every claim under every reading. ``python -m pipelines.robustness`` writes
``<root>/<budget>/robustness.csv``, ``robustness.png`` / ``.svg`` and ``<root>/multiverse.md``;
the claims report adds the section when ``<results>/multiverse`` holds them
(:func:`section_md`, :func:`section_html`).
"""

from __future__ import annotations

import argparse
import html
import json
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from vqe import multiverse as mv

from . import chapters, claims
from .load import load_records

CHAPTER_OF = {"C1": "ch2", "C2": "ch4", "C3": "ch4", "C4": "ch5", "C5": "ch5", "C6": "ch5",
              "C7": "ch5", "C8": "ch6", "C9": "ch6", "C10": "ch7"}
COLUMNS = ["reading", "kind", "label", "claim", "verdict", "ran", "checks"]
SHORT = {claims.REPRODUCED: "R", claims.NOT_REPRODUCED: "N", claims.INCONCLUSIVE: "I",
         claims.NOT_RUN: "-"}


def applies(reading: mv.Reading, claim: str) -> bool:
    """Whether the reading reran the claim's experiments (else it inherits pinned's verdict)."""
    return any(mv.moves(reading, e) for e in mv.CLAIMS[claim])


def claim_verdicts(df: pd.DataFrame, wanted: Sequence[str]) -> dict[str, claims.Claim]:
    """The Claim objects of ``wanted`` (ids) scored from one reading's records."""
    out: dict[str, claims.Claim] = {}
    for name in dict.fromkeys(CHAPTER_OF[c] for c in wanted):
        for claim in chapters.module(name).score(df, None):
            if claim.cid in wanted:
                out[claim.cid] = claim
    return out


def verdict_table(root: str | Path, budget: str = "reduced",
                  reading_list: Sequence[mv.Reading] | None = None,
                  claim_ids: Sequence[str] = ()) -> pd.DataFrame:
    """One row per (reading, claim): the verdict, whether the reading ran it (``ran``), and
    the checks' verdicts ("name: verdict; ..."). A reading whose records folder is missing is
    left out (not run yet), unless it moves none of the claims; a claim a reading does not move
    copies the pinned row (``ran`` False)."""
    wanted = list(claim_ids or mv.CLAIMS)
    rows = []
    pinned: dict[str, tuple[str, str]] = {}
    for r in reading_list or mv.readings():
        folder = mv.results_dir(root, budget, r)
        mine = [c for c in wanted if r.kind == "pinned" or applies(r, c)]
        if mine and not folder.is_dir():
            continue  # not run (yet)
        with np.errstate(divide="ignore", invalid="ignore"):  # a group of zeros: 0 / 0
            scored = claim_verdicts(load_records(folder), mine) if mine else {}
        for c in wanted:
            if c in scored:
                k = scored[c]
                checks = "; ".join(f"{x.name}: {x.verdict}" for x in k.checks)
                verdict, ran = k.verdict, True
                if r.kind == "pinned":
                    pinned[c] = (verdict, checks)
            else:
                verdict, checks = pinned.get(c, (claims.NOT_RUN, ""))
                ran = False
            rows.append({"reading": r.id, "kind": r.kind, "label": r.label(), "claim": c,
                         "verdict": verdict, "ran": ran, "checks": checks})
    return pd.DataFrame(rows, columns=COLUMNS)


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per claim: pinned verdict, counts over the readings that apply (pinned included), the
    one-at-a-time readings that flip it, the calibrated verdict."""
    rows = []
    for cid in dict.fromkeys(table["claim"]):
        t = table[table["claim"] == cid]
        pin = t[t["kind"] == "pinned"]["verdict"]
        pinned = pin.iloc[0] if len(pin) else claims.NOT_RUN
        counted = t[t["ran"]]
        n = len(counted)
        flips = t[(t["kind"] == "one") & t["ran"] & (t["verdict"] != pinned)]
        cal = t[t["kind"] == "calibrated"]
        cal_text = "-" if cal.empty else cal["verdict"].iloc[0] + (
            "" if bool(cal["ran"].iloc[0]) else " (not rerun: = pinned)")
        rows.append({
            "claim": cid, "pinned": pinned, "readings": n,
            "reproduced": int((counted["verdict"] == claims.REPRODUCED).sum()),
            "not reproduced": int((counted["verdict"] == claims.NOT_REPRODUCED).sum()),
            "inconclusive": int((counted["verdict"] == claims.INCONCLUSIVE).sum()),
            "not run": int((counted["verdict"] == claims.NOT_RUN).sum()),
            "flipped by (one at a time)": "; ".join(
                f"{lab} -> {v}" for lab, v in zip(flips["label"], flips["verdict"],
                                                  strict=True)) or "none",
            "calibrated": cal_text})
    return pd.DataFrame(rows)


def figure(table: pd.DataFrame, out: str | Path, budget: str):
    """The verdict of every claim (rows) under every reading (columns): PNG and SVG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from . import figures
    from .report import VERDICT_COLOURS

    order = list(dict.fromkeys(table["reading"]))
    cids = list(dict.fromkeys(table["claim"]))
    codes = {v: i for i, v in enumerate(claims.VERDICTS)}
    grid = [[codes[table[(table["reading"] == r) & (table["claim"] == c)]["verdict"].iloc[0]]
             for r in order] for c in cids]
    ran = [[bool(table[(table["reading"] == r) & (table["claim"] == c)]["ran"].iloc[0])
            for r in order] for c in cids]
    fig, ax = plt.subplots(figsize=(max(8.0, 0.3 * len(order) + 2.5), 0.42 * len(cids) + 3.2))
    cmap = ListedColormap([VERDICT_COLOURS[v] for v in claims.VERDICTS])
    ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(claims.VERDICTS) - 0.5, aspect="auto")
    for i, row in enumerate(ran):
        for j, did in enumerate(row):
            if not did:  # inherited from pinned: not rerun under this reading
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=True, fc="white",
                                           alpha=0.6, ec="none"))
    ax.set_yticks(range(len(cids)), cids)
    labels = {r: table[table["reading"] == r]["label"].iloc[0] for r in order}
    ax.set_xticks(range(len(order)), [labels[r] if len(labels[r]) < 28 else r for r in order],
                  rotation=90, fontsize=7)
    ax.set_xticks([x - 0.5 for x in range(len(order) + 1)], minor=True)
    ax.set_yticks([y - 0.5 for y in range(len(cids) + 1)], minor=True)
    ax.grid(which="minor", color="white", linewidth=1)
    ax.tick_params(which="minor", length=0)
    ax.legend(handles=[Patch(color=VERDICT_COLOURS[v], label=v) for v in claims.VERDICTS],
              loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    cap = (f"Multiverse at the {budget} budget: each column a reading (pinned, one choice "
           "moved, the seeded joint sample, the calibrated reading), each row a claim, the "
           "colour its verdict from that reading's records (pipelines/claims.py rules). Pale "
           "cells: the reading moves nothing the claim's experiments read, so they were not "
           "rerun and the pinned verdict stands.")
    return figures.save(fig, out, "", f"robustness_{budget}",
                        "Claims across readings of the thesis (issue 17)", cap)


def _md_frame(frame: pd.DataFrame) -> list[str]:
    head = "| " + " | ".join(frame.columns) + " |"
    rule = "|" + "---|" * len(frame.columns)
    body = ["| " + " | ".join(str(v).replace("|", "\\|") for v in row) + " |"
            for row in frame.itertuples(index=False)]
    return [head, rule, *body]


def matrix(table: pd.DataFrame) -> pd.DataFrame:
    """Readings (rows) x claims (columns), verdict letters (R, N, I, -; lower case: pinned's
    verdict inherited, not rerun)."""
    rows = []
    for r in dict.fromkeys(table["reading"]):
        t = table[table["reading"] == r]
        row = {"reading": r, "choices": t["label"].iloc[0]}
        for c, v, did in zip(t["claim"], t["verdict"], t["ran"], strict=True):
            row[c] = SHORT[v] if did else SHORT[v].lower()
        rows.append(row)
    return pd.DataFrame(rows)


def budget_md(table: pd.DataFrame, budget: str, figure_rel: str | None = None) -> list[str]:
    """The robustness section of one budget (Markdown lines)."""
    lines = [f"### Budget: {budget}", "",
             "Counts are over the readings that rerun the claim's experiments, the pinned one "
             "included.", "", *_md_frame(summary(table)), ""]
    if figure_rel:
        lines += [f"![verdicts across readings]({figure_rel})", ""]
    lines += ["Per reading (R reproduced, N not reproduced, I inconclusive, - not run; lower "
              "case: not rerun, the pinned verdict):", "", *_md_frame(matrix(table)), ""]
    return lines


INTRO = ("Each claim's experiment rerun under other readings of the details the thesis leaves "
         "open (`vqe/multiverse.py`: one choice at a time around the pinned reading, a seeded "
         "joint sample, and a calibrated reading), as ordinary sweeps recorded under "
         "`{root}/<budget>/<reading>/`. The **calibrated** reading sets world details so that "
         "the chapter 4 baseline lattices collect what the thesis reports for them (about 1500 "
         "rewards per episode); it was calibrated on that baseline level only, never on a "
         "compared effect (the search: `{root}/calibration.md`). Not varied (not configuration "
         "keys yet): {not_varied}. At a budget other than the thesis's, absolute levels are "
         "not judged (C2, C3 at most inconclusive), the claims' windows are shorter, and 4 "
         "trials a point decide only large effects.")


def calibration_lines(root: Path) -> list[str]:
    """The calibrated reading at the thesis budget (``<root>/calibration.json``: C2, C3)."""
    f = Path(root) / "calibration.json"
    if not f.is_file():
        return []
    data = json.loads(f.read_text())
    check = data.get("thesis_budget_check") or {}
    chosen = ", ".join(f"{k}={v:g}" for k, v in data["chosen"].items())
    lines = [f"**Calibrated reading** ({chosen}, `{data['key']}`), searched on the chapter 4 "
             f"baseline level only (target {data['target']:g} rewards per episode; "
             f"`{Path(root) / 'calibration.md'}`)."]
    if "level" in check:
        lines[0] += (f" At the thesis budget the baseline collects {check['level']:g} "
                     "(the calibrated quantity, so C2's level check holds by construction); "
                     "the claims tested there under it:")
        lines += [""] + [f"- {c}: **{check[c]}** ({check[c + ' checks']})"
                         for c in ("C2", "C3") if c in check]
    return [*lines, ""]


def _stored(root: Path) -> list[tuple[str, pd.DataFrame]]:
    out = []
    for b in mv.BUDGETS:
        f = root / b / "robustness.csv"
        if f.is_file():
            out.append((b, pd.read_csv(f, keep_default_na=False,
                                       dtype={"ran": bool, "label": str, "checks": str})))
    return out


def section_md(root: str | Path, base: Path | None = None) -> list[str]:
    """The report's robustness section from ``<root>/<budget>/robustness.csv``; empty when
    the multiverse has not been evaluated there."""
    root = Path(root)
    stored = _stored(root)
    if not stored:
        return []
    lines = ["## Robustness across readings (the multiverse)", "",
             INTRO.format(root=root, not_varied="; ".join(mv.NOT_VARIED)), "",
             *calibration_lines(root)]
    for b, table in stored:
        png = root / b / f"robustness_{b}.png"
        rel = os.path.relpath(png, base) if base is not None else str(png)
        lines += budget_md(table, b, rel if png.is_file() else None)
    return lines


def section_html(root: str | Path, base: Path | None = None) -> str:
    """The same section as HTML (tables and the figure)."""
    root = Path(root)
    stored = _stored(root)
    if not stored:
        return ""
    e = html.escape
    intro = e(INTRO.format(root=root, not_varied="; ".join(mv.NOT_VARIED)))
    intro = re.sub(r"`([^`]*)`", r"<code>\1</code>", intro.replace("**", ""))
    parts = ["<h2>Robustness across readings (the multiverse)</h2>", f"<p>{intro}</p>"]
    cal = calibration_lines(root)
    if cal:
        items = "".join(f"<li>{e(x[2:])}</li>" for x in cal if x.startswith("- "))
        parts.append(f"<p>{e(cal[0]).replace('**', '')}</p><ul>{items}</ul>")
    for b, table in stored:
        parts.append(f"<h3>Budget: {e(b)}</h3>")
        parts.append(summary(table).to_html(index=False, border=0))
        png = root / b / f"robustness_{b}.png"
        if png.is_file():
            rel = e(os.path.relpath(png, base) if base is not None else str(png))
            parts.append(f"<p><a href='{rel}'><img src='{rel}' style='max-width:100%' "
                         "alt='verdicts across readings'></a></p>")
        parts.append(matrix(table).to_html(index=False, border=0))
    return "\n".join(parts)


def write(root: str | Path = mv.DEFAULT_ROOT, budget: str = "reduced",
          reading_list: Sequence[mv.Reading] | None = None,
          claim_ids: Sequence[str] = ()) -> dict[str, Path]:
    """Evaluate every reading recorded under ``<root>/<budget>`` and write the CSV, the figure
    and ``<root>/multiverse.md``; returns the paths."""
    root = Path(root)
    table = verdict_table(root, budget, reading_list, claim_ids)
    folder = root / budget
    folder.mkdir(parents=True, exist_ok=True)
    csv = folder / "robustness.csv"
    table.to_csv(csv, index=False)
    if len(table):
        figure(table, folder, budget)  # chapter "": beside the CSV
    md = root / "multiverse.md"
    lines = ["# The multiverse of readings (issue 17)", "",
             INTRO.format(root=root, not_varied="; ".join(mv.NOT_VARIED)), "",
             *calibration_lines(root),
             "Readings (`python -m vqe.multiverse list --lines` prints their override lines per "
             "experiment; a joint reading's epsilon is not read where it also picks softmax):", "",
             *_md_frame(pd.DataFrame([{"reading": r.id, "kind": r.kind, "choices": r.label()}
                                      for r in (reading_list or mv.readings())])), ""]
    for b, t in _stored(root):
        png = root / b / f"robustness_{b}.png"
        lines += budget_md(t, b, os.path.relpath(png, root) if png.is_file() else None)
        timing = root / b / "timings.json"
        last = json.loads(timing.read_text()).get("last_run") if timing.is_file() else None
        if last:
            lines += [f"Last `python -m vqe.multiverse run` at this budget: {last['sweeps']} "
                      f"sweeps, {last['wall_s']:g} s wall, {last['cpu_s']:g} s CPU of that "
                      f"process and its finished children, launcher.n_jobs={last['jobs']} "
                      f"{' '.join(last['extra'])}, load average (1, 5, 15 min) "
                      f"{last['load_average'][:3]} at the start and "
                      f"{last['load_average'][3:]} at the end (`{b}/timings.json`).", ""]
    md.write_text("\n".join(lines))
    return {"csv": csv, "md": md, "png": folder / f"robustness_{budget}.png"}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipelines.robustness [--root results/multiverse] [--budget reduced]``."""
    ap = argparse.ArgumentParser(prog="python -m pipelines.robustness",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default=mv.DEFAULT_ROOT)
    ap.add_argument("--budget", default="reduced", choices=tuple(mv.BUDGETS))
    args = ap.parse_args(argv)
    paths = write(args.root, args.budget)
    for b, table in _stored(Path(args.root)):
        if b == args.budget and len(table):
            print(summary(table).to_string(index=False))
    for p in paths.values():
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
