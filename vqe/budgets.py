"""The budget label of a run (``budget.name``): a named budget only at that budget's sizes.

``budget=thesis`` (or ``quick``) takes episodes and turns from the experiment's ``budgets``
row of that name (conf/config.yaml, conf/experiment/<id>.yaml). A run whose episodes or turns
differ from the row, or whose command line changed the row itself (``budgets.thesis.turns=``),
is labelled ``custom``: the records, the report and the figures never call a shortened run
"thesis" (docs/interpretations.md, "Sweeps and records"). Trials do not enter the label (they
are rows of a point). A configuration without the row (a RunConfig built in Python) keeps
its label.
"""

from __future__ import annotations

from collections.abc import Iterable

from vqe.config import RunConfig

CUSTOM = "custom"


def _row_overridden(name: str, overrides: Iterable[str]) -> bool:
    """Whether an override line sets the sizes of the ``name`` row (or the rows wholesale)."""
    touched = {"budgets", f"budgets.{name}", f"budgets.{name}.episodes", f"budgets.{name}.turns"}
    return any(line.split("=", 1)[0].lstrip("+~") in touched for line in overrides)


def budget_label(cfg: RunConfig, overrides: Iterable[str] = ()) -> str:
    """``cfg.budget.name`` when its sizes are the named row's and no override set the row,
    else :data:`CUSTOM`."""
    name, b = cfg.budget.name, cfg.budget
    row = cfg.budgets.get(name) if isinstance(cfg.budgets, dict) else None
    if not isinstance(row, dict):
        return name
    same = row.get("episodes") == b.episodes and row.get("turns") == b.turns
    return name if same and not _row_overridden(name, overrides) else CUSTOM


def relabel(cfg: RunConfig, overrides: Iterable[str] = ()) -> RunConfig:
    """Set ``cfg.budget.name`` by :func:`budget_label` (in place); returns ``cfg``."""
    cfg.budget.name = budget_label(cfg, overrides)
    return cfg
