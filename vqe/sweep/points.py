"""A sweep point: one validated configuration, its ``run_key`` and the keys its sweep set."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from vqe.config import RunConfig
from vqe.reads import NOT_KEYS, read_keys
from vqe.records.keys import canonical_json, column_params, key_of, key_params, leaf_params
from vqe.validation import validate

# Config groups whose choice (``store=vqe``) lands in the group's ``name`` field.
NAMED_GROUPS = ("env", "store", "learner", "budget")


@dataclass
class Point:
    """One configuration of a sweep, all its trials, as run by ``trial_fn`` (None: the default
    trial; its declared reads make the key, vqe.reads). ``reads``: the keys the trial reads;
    ``params``: their values (the parameter columns); ``key_json``: what run_key hashes;
    ``swept``: dotted keys its overrides set."""

    cfg: RunConfig
    overrides: tuple[str, ...] = ()
    trial_fn: str | Callable | None = field(default=None, repr=False)
    reads: frozenset[str] = field(init=False, repr=False)
    run_key: str = field(init=False)
    params: dict = field(init=False, repr=False)
    key_json: str = field(init=False, repr=False)
    swept: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        validate(self.cfg)
        self.reads = read_keys(self.cfg, self.trial_fn)
        self.params = column_params(self.cfg, self.reads)
        hashed = key_params(self.cfg, self.reads)
        self.key_json = canonical_json(hashed)
        self.run_key = key_of(hashed)
        self.swept = swept_keys(self.overrides, self.params)

    @property
    def experiment(self) -> str:
        return self.cfg.experiment

    @property
    def config_json(self) -> str:
        """Every leaf of the resolved configuration (provenance: ``vqe.config`` metadata)."""
        return canonical_json(leaf_params(self.cfg))

    @property
    def turns(self) -> int:
        """Turns of one trial: episodes x turns per episode."""
        return self.cfg.budget.episodes * self.cfg.budget.turns


def override_key(line: str) -> str:
    """The dotted key an override line sets: ``+store.n=3`` is ``store.n``, a group choice
    ``store=vqe`` is ``store.name``."""
    key = line.split("=", 1)[0].lstrip("+~").split("@", 1)[0]
    return f"{key}.name" if key in NAMED_GROUPS else key


def swept_keys(overrides: Iterable[str], params: dict) -> tuple[str, ...]:
    """The read dotted keys that ``overrides`` set (``store=vqe`` counts as ``store.name``;
    ``+experiment=<id>`` picks the experiment, it is not a swept parameter)."""
    keys = []
    for line in overrides:
        key = override_key(line)
        if key in params and key not in NOT_KEYS and key != "experiment" and key not in keys:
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
