"""The identity of a sweep point: its hashed parameters and ``run_key``.

``run_key`` is the first 16 hex digits of the SHA-256 of the canonical JSON of every leaf of the
resolved :class:`~vqe.config.RunConfig`, except the keys that say where or how a run executes
(:data:`vqe.config.EXECUTION_KEYS`) and the trial count (trials are rows of one point: asking for
more trials extends a point, it does not make a new one). The budget's label ``budget.name``
is hashed, so thesis and quick records never merge even where their sizes agree. No timestamps,
no process state: the same configuration gives the same key in any process, on any machine.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import typing
from typing import Any

from vqe.config import EXECUTION_KEYS, RunConfig

# Dotted keys left out of the hash (and therefore out of the Parquet parameter columns).
UNHASHED = frozenset(EXECUTION_KEYS) | {"trials"}


def _leaf(value: Any) -> Any:
    """Scalars as they are; mappings and sequences as canonical JSON text."""
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        dotted = f"{prefix}{f.name}"
        if dotted in UNHASHED:
            continue
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_flatten(value, f"{dotted}."))
        elif hints[f.name] is float and isinstance(value, int) and not isinstance(value, bool):
            out[dotted] = float(value)  # 5 and 5.0 are one configuration
        else:
            out[dotted] = _leaf(value)
    return out


def hashed_params(cfg: RunConfig) -> dict[str, Any]:
    """Every hashed leaf of ``cfg`` as ``{dotted key: value}``, sorted by key. Scalars keep
    their type; a mapping or list field (e.g. ``store.adapt.ratio_by_actions``) is its
    canonical JSON text."""
    return dict(sorted(_flatten(cfg).items()))


def canonical_json(params: dict[str, Any]) -> str:
    """Sorted-key, whitespace-free JSON; floats by ``repr`` (the shortest round-trip form)."""
    return json.dumps(params, sort_keys=True, separators=(",", ":"), allow_nan=False)


def key_of(params: dict[str, Any]) -> str:
    """run_key of a :func:`hashed_params` mapping."""
    return hashlib.sha256(canonical_json(params).encode("utf-8")).hexdigest()[:16]


def run_key(cfg: RunConfig) -> str:
    """The stable 16-hex-digit id of the sweep point ``cfg`` (see the module docstring)."""
    return key_of(hashed_params(cfg))


@functools.cache
def param_types() -> dict[str, type]:
    """Python type (int, float, str, bool) of every hashed leaf, from the schema dataclasses
    (cached: treat the mapping as read-only)."""
    out: dict[str, type] = {}

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            dotted = f"{prefix}{f.name}"
            if dotted in UNHASHED:
                continue
            hint = hints[f.name]
            if dataclasses.is_dataclass(hint):
                walk(hint, f"{dotted}.")
            else:
                out[dotted] = hint if hint in (int, float, str, bool) else str

    walk(RunConfig, "")
    return dict(sorted(out.items()))
