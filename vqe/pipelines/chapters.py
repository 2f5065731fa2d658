"""The chapter pipelines by name: each module has CHAPTER, EXPERIMENTS, score(df) and plot(df)."""

from __future__ import annotations

import importlib
from types import ModuleType

NAMES = ("ch2", "ch3", "ch4", "ch5", "ch6", "ch7", "beyond")  # beyond: no thesis claim


def module(name: str) -> ModuleType:
    """The pipeline module of one chapter (``ch2`` ... ``ch7``, ``beyond``)."""
    if name not in NAMES:
        raise ValueError(f"unknown chapter {name!r}: choose one of {', '.join(NAMES)} or all")
    return importlib.import_module(f".{name}", __package__)


def modules() -> list[ModuleType]:
    """Every chapter module, in chapter order."""
    return [module(n) for n in NAMES]
