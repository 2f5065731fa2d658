"""A world's parameter record built from overrides, every field checked: one-line errors.

Each classic-control world keeps its parameters in a ``typing.NamedTuple`` (``Params``: named
float and int fields, Gymnasium's constants as defaults) and declares a :class:`Rule` per
field that has a range. :func:`build` makes the record from keyword overrides, or raises a
one-line ``ValueError`` naming ``<world>.<field>``: an unknown name, a value of the wrong kind
(an int field takes integral numbers and bools; a float field any real number, no bools), a
value that is not finite, out of its rule's range, or breaking a relation between fields.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from typing import NamedTuple


class Rule(NamedTuple):
    """A field's range: ``test(value)`` holds for allowed values; ``says`` tells which."""

    test: Callable[[float], bool]
    says: str


POSITIVE = Rule(lambda v: v > 0, "must be > 0")
NONNEGATIVE = Rule(lambda v: v >= 0, "must be >= 0")
FLAG = Rule(lambda v: v in (0, 1), "must be 0 or 1")


# the relation of the worlds whose reset draws from [init_low, init_high)
INIT_ORDER = (lambda p: p.init_low <= p.init_high, "init_low: must be <= init_high")


def at_least(n: int) -> Rule:
    """An integer of at least ``n``."""
    return Rule(lambda v: v >= n, f"must be >= {n}")


def _coerce(world: str, name: str, default, value):
    """``value`` as the kind of ``default`` (int or float), or a ValueError naming the field."""
    if isinstance(default, int):
        integral = isinstance(value, numbers.Integral) or (
            isinstance(value, numbers.Real) and float(value).is_integer())
        if not integral:
            raise ValueError(f"{world}.{name}: must be an integer, got {value!r}")
        return int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{world}.{name}: must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{world}.{name}: must be finite, got {value!r}")
    return value


def build(world: str, cls, rules: dict[str, Rule], overrides: dict,
          relations: tuple[tuple[Callable, str], ...] = ()):
    """``cls`` (a world's ``Params``) from its defaults and ``overrides``, every field checked
    against ``rules`` and the record against ``relations`` ((test(params), message) pairs)."""
    unknown = sorted(set(overrides) - set(cls._fields))
    if unknown:
        raise ValueError(f"{world}.{unknown[0]}: unknown parameter (known: "
                         f"{', '.join(cls._fields)})")
    values = {}
    for name in cls._fields:
        default = cls._field_defaults[name]
        value = _coerce(world, name, default, overrides.get(name, default))
        rule = rules.get(name)
        if rule is not None and not rule.test(value):
            raise ValueError(f"{world}.{name}: {rule.says}, got {value!r}")
        values[name] = value
    params = cls(**values)
    for test, message in relations:
        if not test(params):
            raise ValueError(f"{world}.{message}")
    return params
