"""A sweep point: one validated configuration, its ``run_key`` and the keys its sweep set."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from vqe.config import RunConfig, validate
from vqe.records.keys import UNHASHED, canonical_json, hashed_params, key_of

# Config groups whose choice (``store=vqe``) lands in the group's ``name`` field.
NAMED_GROUPS = ("env", "store", "learner", "budget")


@dataclass
class Point:
    """One configuration of a sweep, all its trials. ``swept``: dotted keys its overrides set."""

    cfg: RunConfig
    overrides: tuple[str, ...] = ()
    run_key: str = field(init=False)
    params: dict = field(init=False, repr=False)
    swept: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        validate(self.cfg)
        self.params = hashed_params(self.cfg)
        self.run_key = key_of(self.params)
        self.swept = swept_keys(self.overrides, self.params)

    @property
    def experiment(self) -> str:
        return self.cfg.experiment

    @property
    def config_json(self) -> str:
        return canonical_json(self.params)

    @property
    def turns(self) -> int:
        """Turns of one trial: episodes x turns per episode."""
        return self.cfg.budget.episodes * self.cfg.budget.turns


def swept_keys(overrides: Iterable[str], params: dict) -> tuple[str, ...]:
    """The hashed dotted keys that ``overrides`` set (``store=vqe`` counts as ``store.name``;
    ``+experiment=<id>`` picks the experiment, it is not a swept parameter)."""
    keys = []
    for line in overrides:
        key = line.split("=", 1)[0].lstrip("+~").split("@", 1)[0]
        if key in NAMED_GROUPS:
            key = f"{key}.name"
        if key in params and key not in UNHASHED and key != "experiment" and key not in keys:
            keys.append(key)
    return tuple(sorted(keys))


def dedupe(points: Sequence[Point]) -> list[Point]:
    """Drop repeated run_keys (``store.noise=0`` and ``=0.0`` are one point), first one kept."""
    seen: dict[str, Point] = {}
    for p in points:
        if p.run_key in seen:
            first = seen[p.run_key]
            first.swept = tuple(sorted(set(first.swept) | set(p.swept)))
            first.cfg.trials = max(first.cfg.trials, p.cfg.trials)
        else:
            seen[p.run_key] = p
    return list(seen.values())
