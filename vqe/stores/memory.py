"""What the value stores cost in bytes, and their refusal above ``store.memory_budget``.

Two moments (docs/sweeps.md, "What is checked when"):

- a store whose size follows from the configuration alone -- a VQE set of n^D sites, the
  adaptive stores' temporary lattice, block votes and trace -- is refused at composition
  (``vqe.validation``: a ConfigError naming store.n or store.adapt.* and store.memory_budget,
  before anything runs), from :func:`sites_bytes`, :func:`votes_bytes`, :func:`trace_bytes`;
- a store that grows while it runs (Q-Block, VQE with radius) checks each growth step before
  allocating (``vqe.stores.build.grow``) and raises :class:`MemoryBudgetError`: the trial is
  recorded as ``refused``, a deterministic result. The Q-Table refuses the same way when it is
  built (:func:`lattice_bytes`), because its refusal is a result of the thesis (2.7, 2.8:
  ``ch2_qblock`` records which dimensions it cannot hold).

Bytes are the arrays a store keeps (``vqe.stores.build.store_nbytes``) plus, for site sets, the
copies of the coordinates their set-up holds at once.
"""

from __future__ import annotations

from vqe.config import ConfigError
from vqe.stores.index import GRID_MAX_DIM, MAX_BUCKETS

GIB = 2**30
# a site's fixed-size fields besides its coordinates and Q row: visits (int64), origin (int8),
# stage (int16)
SITE_FIELD_BYTES = 8 + 1 + 2
BUCKETS_PER_SITE = 4  # a fixed set's grid (vqe.stores.build.sites_store): about 4 per site
# candidate-list slots per site of a fixed set's grid in D <= GRID_MAX_DIM dimensions, at most
# CANDIDATES_PER_ORTHANT * 2^D (measured: 11-16 in 2-D, 78-91 in 4-D, lattices to random
# sets); above GRID_MAX_DIM one bucket lists every site once
CANDIDATES_PER_ORTHANT = 8
# copies of the coordinates alive at once while a set is built: lattice_sites' integer grid
# and two float temporaries, then lattice_of's check beside the caller's array
SETUP_COPIES = 4


class MemoryBudgetError(ConfigError):
    """A store would need more memory than ``store.memory_budget`` allows (thesis 2.7): raised
    where it would allocate, so the trial is recorded as ``refused`` (vqe.sweep.work)."""

    def __init__(self, needed_bytes: int, budget: int, needs: str, hint: str):
        self.needed_bytes = int(needed_bytes)
        self.budget = int(budget)
        super().__init__(over_budget(needs, budget, hint))


def gib(n_bytes: int) -> str:
    """``298 GiB``: bytes in GiB, three significant digits."""
    return f"{n_bytes / GIB:.3g} GiB"


def over_budget(needs: str, budget: int, hint: str) -> str:
    """The one-line refusal: ``<needs>, over store.memory_budget=B bytes (G GiB): <hint>``,
    ``needs`` saying what needs how much (``store=vqe needs 183 GiB (... bytes) for ...``)."""
    return f"{needs}, over store.memory_budget={int(budget)} bytes ({gib(budget)}): {hint}"


def lattice_bytes(n: int, dim: int, n_actions: int) -> int:
    """Bytes a dense n^D x A Q-Table plus its visit counts would take."""
    cells = float(n) ** dim
    return int(cells * (n_actions * 8 + 8))


def sites_bytes(count: int, dim: int, n_actions: int) -> int:
    """Upper bound of the bytes of a fixed VQE set of ``count`` sites in ``dim`` dimensions
    with ``n_actions`` actions (``vqe.stores.build.sites_store``): per site its coordinates
    (8 D), Q row (8 A) and SITE_FIELD_BYTES; the grid's bucket starts (8 bytes a bucket, about
    BUCKETS_PER_SITE a site, at most MAX_BUCKETS) and candidate lists (8 bytes a slot); and
    SETUP_COPIES more coordinate copies while it is built. The grid build's own working set
    (chunks of at most 65536 buckets, vqe.stores.index) is not counted."""
    count, dim = int(count), int(dim)
    if dim <= GRID_MAX_DIM:
        buckets = min(BUCKETS_PER_SITE * count, MAX_BUCKETS)
        slots = CANDIDATES_PER_ORTHANT * 2**dim * count
    else:
        buckets, slots = 1, count
    per_site = 8 * dim * (1 + SETUP_COPIES) + 8 * int(n_actions) + SITE_FIELD_BYTES
    return count * per_site + 8 * (buckets + 1) + 8 * slots


def votes_bytes(blocks: int, dim: int, n_actions: int) -> int:
    """Bytes of block counting's votes (``vqe.adapt.blocks.BlockVotes`` and the compiled
    pipe's scratch, ``vqe.adapt.compiled.stv_pipe.StvPipe``): blocks^D x A groups, each with a
    count, a serial (int64) and three D-vectors of float64 (sums and two scratch rows)."""
    groups = int(blocks) ** int(dim) * int(n_actions)
    return groups * (8 + 8 + 3 * 8 * int(dim))


def trace_bytes(chunk: int, dim: int) -> int:
    """Bytes of the adaptive stores' per-chunk trace (``vqe.adapt.runner.AdaptiveRun``): per
    turn two observations (8 D each), the action and the row (int64), the event (int8)."""
    return int(chunk) * (16 * int(dim) + 8 + 8 + 1)
