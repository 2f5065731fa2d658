"""Value stores: Q-Table, Q-Block, VQE site sets (fixed, radius) and the grid index."""

from vqe.stores.build import (
    grow,
    n_states,
    qblock_store,
    radius_store,
    sites_store,
    snapshot,
    store_nbytes,
)
from vqe.stores.lattice import lattice_store
from vqe.stores.memory import MemoryBudgetError, lattice_bytes

__all__ = [
    "MemoryBudgetError", "grow", "lattice_bytes", "lattice_store", "n_states", "qblock_store",
    "radius_store", "sites_store", "snapshot", "store_nbytes",
]
