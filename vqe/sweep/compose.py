"""From Hydra's composed configs to validated sweep points, fast enough for thousands of jobs.

Hydra composes one config per job by replaying the whole defaults list (about 0.1-0.4 s a job
here); ch5_m2_rotation has 2166 jobs. Jobs that differ only in plain value overrides
(``store.angle=35``) share their config-group choices, so:

1. each distinct set of group choices (``+experiment=...``, ``store=vqe``, ...) is composed
   once by Hydra and resolved once into a plain mapping;
2. a job's value overrides are then written into a copy of that mapping, converted to the
   schema's field type the way OmegaConf converts them (int -> float, ...).

Step 2 is used only where it is exactly what Hydra would do: the key is a scalar leaf of the
schema, the value converts cleanly, and no interpolation of the config mentions the key (so
nothing else depends on it). Anything else (``budget.name=...``, ``budgets.quick.turns=...``,
``+key=...``, a value that needs OmegaConf's conversion or error message) takes Hydra's path:
the composed config, ``OmegaConf.update`` in order, then resolution.
tests/test_app_compose.py checks that both paths give the same configuration.

Two rules of what a point is apply here, on both paths: the budget label (``custom`` when an
override changed the named budget's sizes, vqe.budgets), and the refusal of an override that no
point of the sweep reads (``store.angle=5`` with ``store=lattice``: :func:`refuse_unread`).
"""

from __future__ import annotations

import copy
import functools
import re
from collections.abc import Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

from vqe.budgets import relabel
from vqe.config import ConfigError, RunConfig, field_types, from_dict
from vqe.reads import readers
from vqe.records.keys import param_types
from vqe.sweep.points import Point, override_key
from vqe.validation import validate, validate_sweep

_INTERP = re.compile(r"\$\{[^}]*\}?")
_NAME = re.compile(r"[A-Za-z_]\w*")


def to_run_config(cfg: DictConfig, overrides: Sequence[str] = ()) -> RunConfig:
    """The validated RunConfig of a composed config (its ``hydra`` node is ignored), budget
    labelled after ``overrides`` (the lines it was composed with, vqe.budgets).

    Raises ConfigError (vqe.validation.validate: every key of every group), or OmegaConf
    errors for unresolvable interpolations."""
    if "hydra" in cfg:
        cfg = OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"])
    data = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    return relabel(validate(from_dict(data)), overrides)


@functools.cache
def leaf_types() -> dict[str, type]:
    """``{dotted key: int | float | str | bool}`` of every scalar leaf of the schema."""
    return {k: t for k, t in field_types().items() if t in (int, float, str, bool)}


_NO = object()


def _copy(data: Any) -> Any:
    """Copy of a plain resolved container (dicts, lists, scalars): cheaper than deepcopy."""
    if isinstance(data, dict):
        return {k: _copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_copy(v) for v in data]
    return data


def _convert(value: Any, typ: type) -> Any:
    """``value`` as OmegaConf would store it in a ``typ`` field, or _NO if unsure."""
    if isinstance(value, bool):
        return value if typ is bool else _NO
    if typ is float and isinstance(value, int | float):
        return float(value)
    if typ is int and isinstance(value, int):
        return value
    if typ is str and isinstance(value, str):
        return value
    return _NO


class Composer:
    """Composes jobs of one sweep (see the module docstring); caches per group choices.
    ``trial_fn``: the sweep's trial function (its declared reads make the points' keys)."""

    def __init__(self, loader, master: DictConfig, trial_fn=None) -> None:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        self.loader, self.master, self.trial_fn = loader, master, trial_fn
        self.parser = OverridesParser.create(config_loader=loader)
        self._parsed: dict[str, Any] = {}
        self._is_plain: dict[str, bool] = {}
        self._bases: dict[tuple[str, ...], tuple[DictConfig, dict, set]] = {}

    def _parse(self, line: str):
        if line not in self._parsed:
            o = self.parser.parse_overrides([line])[0]
            self._parsed[line] = o
            self._is_plain[o.input_line] = self._plain(o)
        return self._parsed[line]

    def _plain(self, o) -> bool:
        from hydra.core.override_parser.types import OverrideType

        return (o.type == OverrideType.CHANGE and o.package is None
                and not o.is_sweep_override() and not o.key_or_group.startswith("hydra.")
                and not self.loader.repository.group_exists(o.key_or_group))

    def _base(self, structural: tuple[str, ...]) -> tuple[DictConfig, dict, set]:
        if structural not in self._bases:
            cfg = self.loader.load_sweep_config(self.master, list(structural))
            with open_dict(cfg):
                del cfg["hydra"]
            raw = OmegaConf.to_container(cfg, resolve=False)
            interps = set(_NAME.findall(" ".join(_INTERP.findall(repr(raw)))))
            resolved = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
            self._bases[structural] = (cfg, resolved, interps)
        return self._bases[structural]

    def point(self, overrides: Sequence[str]) -> Point:
        parsed = [self._parse(line) for line in overrides]
        plain = [o for o in parsed if self._is_plain[o.input_line]]
        structural = tuple(o.input_line for o in parsed if not self._is_plain[o.input_line])
        cfg, resolved, interps = self._base(structural)
        data = self._fast(resolved, interps, plain)
        if data is not None:
            run_cfg = relabel(validate(from_dict(data)), overrides)
        else:
            cfg = copy.deepcopy(cfg)
            for o in plain:
                OmegaConf.update(cfg, o.key_or_group, o.value(), merge=True)
            run_cfg = to_run_config(cfg, overrides)
        return Point(run_cfg, tuple(overrides), self.trial_fn)

    @staticmethod
    def _fast(resolved: dict, interps: set, plain: list) -> dict | None:
        types = leaf_types()
        data = None
        for o in plain:
            key = o.key_or_group
            typ = types.get(key)
            value = _convert(o.value(), typ) if typ is not None else _NO
            if value is _NO or key.split(".")[-1] in interps:
                return None
            if data is None:
                data = _copy(resolved)
            node = data
            *parents, leaf = key.split(".")
            for p in parents:
                node = node[p]
            node[leaf] = value
        return data if data is not None else _copy(resolved)


def compose_points(loader, master: DictConfig, job_overrides: Sequence[Sequence[str]],
                   trial_fn=None) -> list[Point]:
    """One validated Point per job (raises on the first job that does not compose or validate,
    when the jobs do not share what a sweep can have only one of (results_dir, ...), or on an
    override no point reads)."""
    composer = Composer(loader, master, trial_fn)
    points = [composer.point(job) for job in job_overrides]
    validate_sweep([p.cfg for p in points])
    refuse_unread(points, job_overrides)
    return points


def refuse_unread(points: Sequence[Point], job_overrides: Sequence[Sequence[str]]) -> None:
    """ConfigError naming the first override of a configuration key that no point reads
    (vqe.reads): it would change nothing, and a user who typed it expects it to."""
    read = set().union(*(p.reads for p in points))
    keys = param_types()
    for job in job_overrides:
        for line in job:
            key = override_key(line)
            if key in keys and key not in read:
                ran = sorted({f"env={p.cfg.env.name} store={p.cfg.store.name}" for p in points})
                raise ConfigError(f"{key}: no point of this sweep reads it ({'; '.join(ran)}); "
                                  f"it is read with {readers(key)}")
