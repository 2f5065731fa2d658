"""The claims report: one row per claim C1-C10 with effect, interval, test, verdict and budget.

``evaluate(df)`` runs every chapter's ``score`` over the tidy frame; ``write(claims, out)``
renders ``report.md`` and ``report.html``. Verdicts come from pipelines.claims; this module only
lays them out. The report holds no timestamp, so the same records give the same bytes.
"""

from __future__ import annotations

import html
import os
import re
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from . import chapters, claims
from .load import experiment_frame, ok_rows, summary

VERDICT_COLOURS = {claims.REPRODUCED: "#1a7f37", claims.NOT_REPRODUCED: "#cf222e",
                   claims.INCONCLUSIVE: "#9a6700", claims.NOT_RUN: "#6e7781"}
CLAIM_IDS = tuple(f"C{i}" for i in range(1, 11))


def trials_per_point(df: pd.DataFrame, experiments: Sequence[str], budget: str) -> int:
    """Fewest trials that ran at a run point of these experiments at this budget (0: none)."""
    counts = []
    for exp in experiments:
        sub, _ = experiment_frame(df, exp, budget or None)
        if len(sub):
            counts.append(int(ok_rows(sub).groupby("run_key")["trial"].nunique().min()))
    return min(counts, default=0)


def evaluate(df: pd.DataFrame, budget: str | None = None) -> list[claims.Claim]:
    """Every claim C1-C10, in order, with the trial counts filled in."""
    out = []
    for mod in chapters.modules():
        for claim in mod.score(df, budget):
            claim.trials = trials_per_point(df, claim.experiments, claim.budget)
            out.append(claim)
    return sorted(out, key=lambda c: int(c.cid[1:]))


def headline(claim: claims.Claim) -> claims.Check:
    """The check shown in the summary row: the first whose verdict is the claim's."""
    return next((c for c in claim.checks if c.verdict == claim.verdict), claim.checks[0])


def table(claim_list: Sequence[claims.Claim]) -> pd.DataFrame:
    """The summary rows as a frame (one row per claim), for notebooks."""
    rows = []
    for c in claim_list:
        h = headline(c)
        rows.append({"claim": c.cid, "chapter": c.chapter, "verdict": c.verdict,
                     "headline check": h.name, "effect [95 % CI]": h.effect_text(),
                     "test": h.test, "p": h.p_text(), "budget": c.budget, "trials": c.trials})
    return pd.DataFrame(rows)


def _why(claim: claims.Claim, check: claims.Check, judged: bool = True) -> str:
    parts = [check.note] if check.note else []
    if check.pairing:
        parts.append("paired " + check.pairing)
    failed = check.verdict in (claims.NOT_REPRODUCED, claims.INCONCLUSIVE)
    if judged and failed and check.name in claim.reasons:
        parts.append("likely reason: " + claim.reasons[check.name])
    return "; ".join(parts)


PAIRING_TEXT = ("Where two compared groups share trial seeds (trial k of every point is seeded "
                "from (sweep seed, k): common random numbers), a check is analysed both paired "
                "(trial k against trial k: whole trials resampled, paired tests) and unpaired "
                "(each group's trials resampled on their own, Welch); the check's pairing, named "
                "in its note, says which gives the verdict, and the other follows in a row "
                "marked ↳. What each pairing shares: docs/interpretations.md, \"Common random "
                "numbers\".")


def check_rows(claim: claims.Claim) -> list[tuple[str, claims.Check, str, str]]:
    """(label, check, verdict text, note) per row of a claim's table: each check as judged,
    then, where it was analysed both ways, the analysis that did not give the verdict."""
    rows = []
    for k in claim.checks:
        rows.append((k.name, k, k.verdict, _why(claim, k)))
        if k.other is not None:
            how = "paired" if k.other.pairing else "unpaired"
            rows.append((f"↳ {k.name}, {how}", k.other, f"{k.other.verdict} (not judged)",
                         _why(claim, k.other, judged=False)))
    return rows


def pairing_changes(claim_list: Sequence[claims.Claim]) -> list[tuple[str, claims.Check]]:
    """(claim id, check) of every check whose two analyses give different verdicts."""
    return [(c.cid, k) for c in claim_list for k in c.checks
            if k.other is not None and k.other.verdict != k.verdict]


def _pairing_md(claim_list: Sequence[claims.Claim]) -> list[str]:
    changed = pairing_changes(claim_list)
    lines = ["## Paired and unpaired analyses", ""]
    if not changed:
        return lines + ["No check's verdict depends on the analysis.", ""]
    lines += ["Checks whose verdict depends on the analysis (the judged one first):", "",
              "| claim | check | judged analysis: effect [95 % CI], p | verdict | other analysis: "
              "effect [95 % CI], p | its verdict |", "|---|---|---|---|---|---|"]
    for cid, k in changed:
        o = k.other
        lines.append(f"| {cid} | {_md(k.name)} | {'paired' if k.pairing else 'unpaired'}: "
                     f"{_md(k.effect_text())}, p {k.p_text()} | {k.verdict} | "
                     f"{'paired' if o.pairing else 'unpaired'}: {_md(o.effect_text())}, "
                     f"p {o.p_text()} | {o.verdict} |")
    return lines + [""]


def _budget_note(claim_list) -> list[str]:
    quick = sorted(c.cid for c in claim_list if c.budget and c.budget != "thesis")
    if not quick:
        return []
    return [f"**Reduced budget** for {', '.join(quick)}: those verdicts describe short runs "
            "(fewer turns, episodes and trials than the thesis) and say nothing yet about the "
            "thesis-budget result; absolute reward levels are not judged there.", ""]


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown(claim_list: Sequence[claims.Claim], records: pd.DataFrame, results: str,
             figure_list: Sequence = (), base: Path | None = None) -> str:
    """The report as Markdown."""
    lines = ["# Claims report: does the thesis reproduce?", "",
             f"Records: `{results}`. Every number is computed from the records by `pipelines` "
             "(definitions: docs/interpretations.md, figures and claims); verdict rules are in "
             "`pipelines/claims.py`. Intervals are 95 % bootstrap intervals over trials.", "",
             PAIRING_TEXT, "",
             *_budget_note(claim_list),
             "| claim | chapter | thesis says | headline check | effect [95 % CI] | test | p | "
             "verdict | budget | trials |", "|---|---|---|---|---|---|---|---|---|---|"]
    for c in claim_list:
        h = headline(c)
        lines.append(f"| {c.cid} | {c.chapter} | {_md(c.statement)} | {_md(h.name)} | "
                     f"{_md(h.effect_text())} | {_md(h.test or '-')} | {h.p_text()} | "
                     f"**{c.verdict}** | {c.budget or '-'} | {c.trials or '-'} |")
    counts = pd.Series([c.verdict for c in claim_list]).value_counts()
    lines += ["", "Verdicts: " + ", ".join(f"{v}: {int(counts.get(v, 0))}"
                                          for v in claims.VERDICTS), ""]
    for c in claim_list:
        lines += [f"## {c.cid} ({c.chapter}): {c.verdict}", "", f"> {c.statement}", "",
                  f"Experiments: {', '.join(c.experiments)}; budget: {c.budget or '-'}; "
                  f"trials per point: {c.trials or '-'}.", "",
                  "| check | records and episodes used | effect [95 % CI] | test | p | n | "
                  "verdict | note |", "|---|---|---|---|---|---|---|---|"]
        for label, k, verdict, why in check_rows(c):
            used = _md(k.records) if label == k.name else "as above"
            lines.append(f"| {_md(label)} | {used} | {_md(k.effect_text())} | "
                         f"{_md(k.test or '-')} | {k.p_text()} | {k.n or '-'} | {verdict} | "
                         f"{_md(why) or '-'} |")
        lines.append("")
    lines += _pairing_md(claim_list)
    lines += ["## Records", "", _frame_md(summary(records)), ""]
    if figure_list:
        lines += ["## Figures", ""]
        for f in figure_list:
            rel = _rel(f.png, base)
            lines.append(f"- [{f.chapter}/{f.name}]({rel}): {f.caption}")
        lines.append("")
    return "\n".join(lines)


def _rel(path: Path, base: Path | None) -> str:
    return os.path.relpath(path, base) if base is not None else str(path)


def _frame_md(frame: pd.DataFrame) -> str:
    if frame.empty:
        return "No records found."
    head = "| " + " | ".join(frame.columns) + " |"
    rule = "|" + "---|" * len(frame.columns)
    rows = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *rows])


def _badge(verdict: str) -> str:
    return (f'<span class="v" style="background:{VERDICT_COLOURS.get(verdict, "#555")}">'
            f"{html.escape(verdict)}</span>")


def to_html(claim_list: Sequence[claims.Claim], records: pd.DataFrame, results: str,
            figure_list: Sequence = (), base: Path | None = None) -> str:
    """The report as a standalone HTML page (same content as the Markdown, plus thumbnails)."""
    e = html.escape
    rows = []
    for c in claim_list:
        h = headline(c)
        rows.append(f"<tr><td><a href='#{c.cid}'>{c.cid}</a></td><td>{c.chapter}</td>"
                    f"<td>{e(c.statement)}</td><td>{e(h.name)}</td><td>{e(h.effect_text())}</td>"
                    f"<td>{e(h.test or '-')}</td><td>{h.p_text()}</td><td>{_badge(c.verdict)}</td>"
                    f"<td>{c.budget or '-'}</td><td>{c.trials or '-'}</td></tr>")
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>Claims report</title>",
             "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:1em 0;font-size:14px}td,th{border:1px solid "
             "#ccc;padding:4px 6px;vertical-align:top}th{background:#f3f3f3}.v{color:#fff;"
             "padding:1px 6px;border-radius:4px;white-space:nowrap}figure{display:inline-block;"
             "width:360px;margin:6px;vertical-align:top;font-size:12px}figure img{width:100%}"
             "</style></head><body>",
             "<h1>Claims report: does the thesis reproduce?</h1>",
             f"<p>Records: <code>{e(str(results))}</code>. Every number is computed from the "
             "records by <code>pipelines</code>; verdict rules are in "
             "<code>pipelines/claims.py</code>. Intervals are 95 % bootstrap intervals over "
             f"trials.</p><p>{e(PAIRING_TEXT)}</p>", *[f"<p>{e(t).replace('**', '')}</p>" for t in
                               _budget_note(claim_list) if t],
             "<table><tr><th>claim</th><th>chapter</th><th>thesis says</th><th>headline check"
             "</th><th>effect [95 % CI]</th><th>test</th><th>p</th><th>verdict</th><th>budget"
             "</th><th>trials</th></tr>", *rows, "</table>"]
    for c in claim_list:
        parts.append(f"<h2 id='{c.cid}'>{c.cid} ({c.chapter}) {_badge(c.verdict)}</h2>"
                     f"<blockquote>{e(c.statement)}</blockquote><p>Experiments: "
                     f"{e(', '.join(c.experiments))}; budget {c.budget or '-'}; trials per point "
                     f"{c.trials or '-'}.</p><table><tr><th>check</th><th>records and episodes "
                     "used</th><th>effect [95 % CI]</th><th>test</th><th>p</th><th>n</th>"
                     "<th>verdict</th><th>note</th></tr>")
        for label, k, verdict, why in check_rows(c):
            judged = label == k.name
            parts.append(f"<tr><td>{e(label)}</td><td>{e(k.records) if judged else 'as above'}"
                         f"</td><td>{e(k.effect_text())}</td><td>{e(k.test or '-')}</td>"
                         f"<td>{k.p_text()}</td><td>{k.n or '-'}</td><td>"
                         f"{_badge(verdict) if judged else e(verdict)}</td>"
                         f"<td>{e(why) or '-'}</td></tr>")
        parts.append("</table>")
    changed = pairing_changes(claim_list)
    parts.append("<h2>Paired and unpaired analyses</h2><table><tr><th>claim</th><th>check</th>"
                 "<th>judged analysis</th><th>verdict</th><th>other analysis</th><th>its verdict"
                 "</th></tr>" if changed else "<h2>Paired and unpaired analyses</h2><p>No "
                 "check's verdict depends on the analysis.</p>")
    for cid, k in changed:
        o = k.other
        parts.append(f"<tr><td>{cid}</td><td>{e(k.name)}</td><td>"
                     f"{'paired' if k.pairing else 'unpaired'}: {e(k.effect_text())}, p "
                     f"{k.p_text()}</td><td>{_badge(k.verdict)}</td><td>"
                     f"{'paired' if o.pairing else 'unpaired'}: {e(o.effect_text())}, p "
                     f"{o.p_text()}</td><td>{_badge(o.verdict)}</td></tr>")
    if changed:
        parts.append("</table>")
    table = summary(records)
    parts.append("<h2>Records</h2>" + (table.to_html(index=False, border=0) if len(table)
                                        else "<p>No records found.</p>"))
    if figure_list:
        parts.append("<h2>Figures</h2>")
        for f in figure_list:
            rel = e(_rel(f.png, base))
            parts.append(f"<figure><a href='{rel}'><img src='{rel}' alt='{e(f.name)}'></a>"
                         f"<figcaption><b>{e(f.chapter)}/{e(f.name)}</b>: {e(f.caption)}"
                         "</figcaption></figure>")
    parts.append("</body></html>")
    return re.sub(r"\n{3,}", "\n\n", "\n".join(parts))


def write(claim_list: Sequence[claims.Claim], records: pd.DataFrame, out: str | Path,
          results: str = "results", figure_list: Sequence = ()) -> tuple[Path, Path]:
    """Write ``<out>/report.md`` and ``<out>/report.html``; returns both paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md, page = out / "report.md", out / "report.html"
    md.write_text(markdown(claim_list, records, results, figure_list, out))
    page.write_text(to_html(claim_list, records, results, figure_list, out))
    return md, page
