"""The identity of a sweep point: its parameters and ``run_key`` (key rule version 2).

``run_key`` is the first 16 hex digits of the SHA-256 of ``"vqe-run-key-v2\\n"`` followed by
the canonical JSON of the point's *key parameters*: the keys its trial reads
(:func:`vqe.reads.read_keys`: by world, store kind, policy and trial function) whose value is
not the schema default. So

- a key no trial of that kind reads (``nn.*`` in a Q-Table run, ``store.angle`` with
  ``store=lattice``) never changes the key: identical computations share one record;
- a field added to the schema with a default leaves every existing key as it was (records are
  reused across features); the flip side: changing a schema *default* silently keeps the keys
  of records made at the old default, so it needs a new :data:`KEY_VERSION` and a migration
  (docs/interpretations.md, "Sweeps and records"; tests/test_keys.py pins the defaults);
- execution keys (:data:`vqe.config.EXECUTION_KEYS`) and ``trials`` never enter it (trials are
  rows of one point: asking for more trials extends a point);
- the record keys ``experiment, seed, budget.name, budget.episodes, budget.turns`` always may
  (thesis, quick and custom records never merge, even where their sizes agree).

Values are canonical: an int in a float field is that float (``store.angle=5`` is ``5.0``), a
mapping or list is its canonical JSON text. No timestamps, no process state: the same
configuration gives the same key in any process, on any machine. The rule of version 1 (every
leaf, defaults included) is :func:`vqe.records.migrate.legacy_key`.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import typing
from collections.abc import Callable, Iterable
from typing import Any

from vqe.config import RunConfig, from_dict
from vqe.reads import NOT_KEYS, leaves, read_keys

KEY_VERSION = 2
_PREFIX = f"vqe-run-key-v{KEY_VERSION}\n"


def _leaf(value: Any) -> Any:
    """Scalars as they are; mappings and sequences as canonical JSON text."""
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _canonical(value: Any, hint: Any) -> Any:
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)  # 5 and 5.0 are one configuration
    return _leaf(value)


def _default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _flatten(cfg: Any) -> dict[str, tuple[Any, Any]]:
    """``{dotted key: (canonical value, canonical schema default)}`` of every leaf of ``cfg``
    except NOT_KEYS. Defaults are those of the holding object's own dataclass (a subclass's
    too)."""
    out: dict[str, tuple[Any, Any]] = {}
    for dotted, f, value, owner in leaves(cfg):
        hint = _hints(type(owner))[f.name]
        out[dotted] = (_canonical(value, hint), _canonical(_default(f), hint))
    return out


def leaf_params(cfg: RunConfig) -> dict[str, Any]:
    """Every leaf of ``cfg`` except NOT_KEYS as ``{dotted key: canonical value}``, sorted: the
    full resolved configuration (the records' ``vqe.config`` metadata)."""
    return {k: v for k, (v, _) in sorted(_flatten(cfg).items())}


def default_params(cfg: RunConfig) -> dict[str, Any]:
    """The canonical schema default of every leaf of ``cfg`` (as :func:`leaf_params`)."""
    return {k: d for k, (_, d) in sorted(_flatten(cfg).items())}


def column_params(cfg: RunConfig, reads: Iterable[str]) -> dict[str, Any]:
    """The read keys with their values, defaults included, sorted: the Parquet parameter
    columns of the point (readers rely on ``store.n`` being there at its default)."""
    wanted = set(reads)
    return {k: v for k, (v, _) in sorted(_flatten(cfg).items()) if k in wanted}


def key_params(cfg: RunConfig, reads: Iterable[str]) -> dict[str, Any]:
    """The read keys whose value is not the schema default, sorted: what ``run_key`` hashes."""
    wanted = set(reads)
    return {k: v for k, (v, d) in sorted(_flatten(cfg).items())
            if k in wanted and (v != d or type(v) is not type(d))}


def canonical_json(params: dict[str, Any]) -> str:
    """Sorted-key, whitespace-free JSON; floats by ``repr`` (the shortest round-trip form)."""
    return json.dumps(params, sort_keys=True, separators=(",", ":"), allow_nan=False)


def key_of(params: dict[str, Any]) -> str:
    """run_key of a :func:`key_params` mapping (rule :data:`KEY_VERSION`)."""
    text = _PREFIX + canonical_json(params)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def run_key(cfg: RunConfig, trial_fn: str | Callable | None = None) -> str:
    """The stable 16-hex-digit id of the sweep point ``cfg`` run by ``trial_fn`` (default:
    vqe.trial:run_trial); see the module docstring."""
    return key_of(key_params(cfg, read_keys(cfg, trial_fn)))


@functools.cache
def param_hints() -> dict[str, Any]:
    """The schema type hint of every leaf but NOT_KEYS (cached: treat it as read-only)."""
    out: dict[str, Any] = {}

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            dotted = f"{prefix}{f.name}"
            if dotted in NOT_KEYS:
                continue
            if dataclasses.is_dataclass(hints[f.name]):
                walk(hints[f.name], f"{dotted}.")
            else:
                out[dotted] = hints[f.name]

    walk(RunConfig, "")
    return dict(sorted(out.items()))


@functools.cache
def param_types() -> dict[str, type]:
    """Python type (int, float, str, bool) of every leaf that can be a parameter column
    (a mapping or list field is its canonical JSON text: str)."""
    return {k: h if h in (int, float, str, bool) else str for k, h in param_hints().items()}


def config_from_params(params: dict[str, Any]) -> RunConfig:
    """The RunConfig of a :func:`leaf_params` mapping (the inverse; a key it lacks keeps its
    schema default). Raises ConfigError for a key that is not in the schema."""
    hints = param_hints()
    data: dict[str, Any] = {}
    for dotted, value in params.items():
        if dotted in hints and hints[dotted] not in (int, float, str, bool) \
                and isinstance(value, str):
            value = json.loads(value)  # a mapping or list field, stored as its JSON text
        node = data
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return from_dict(data)
