"""The Q-Table (thesis 2.6): a dense n^D x A array allocated up front, within a memory budget.

Refusing above the budget, with the memory it would need, is the curse of dimensionality the
thesis demonstrates (2.7, 2.8: no Q-Table run above 8 dimensions).
"""

from __future__ import annotations

import numpy as np

from vqe.kernels.stores import KIND_LATTICE, RowParams, StoreArrays, empty_fields
from vqe.stores.memory import MemoryBudgetError, gib, lattice_bytes


def lattice_store(n: int, lo, hi, n_actions: int, q_init: float,
                  memory_budget: int) -> StoreArrays:
    """Dense Q-Table of n^D cells; refuses (MemoryBudgetError) above memory_budget bytes."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    dim = lo.shape[0]
    need = lattice_bytes(n, dim, n_actions)
    if need > memory_budget:
        raise MemoryBudgetError(need, memory_budget, f"store=lattice needs {gib(need)} for "
                                f"{float(n) ** dim:.3g} cells in {dim} dimensions",
                                "use store=qblock or a smaller store.n")
    cells = n**dim
    a = empty_fields(dim, n_actions)
    a.update(count=np.array([cells], dtype=np.int64), q=np.zeros((cells, n_actions)),
             visits=np.zeros(cells, dtype=np.int64), lo=lo.copy(), inv_w=n / (hi - lo),
             n=np.array([n], dtype=np.int64), params=RowParams(float(q_init)))
    return StoreArrays(kind=KIND_LATTICE, **a)
