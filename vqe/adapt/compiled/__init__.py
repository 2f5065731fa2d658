"""Compiled passes of the adaptive methods (numba), one module per concept, one call per chunk
or per grouping step:

- :mod:`vqe.adapt.compiled.stv_pipe`: STV extraction, acceptance and Model II's block votes of
  a chunk's trace (``StvPipe``);
- :mod:`vqe.adapt.compiled.block_votes`: block counting's votes, candidates, minimum-distance
  acceptance and grouping;
- :mod:`vqe.adapt.compiled.lbg_passes`: LBG's assignment, refinement and growth loop;
- :mod:`vqe.adapt.compiled.merge_scans`: the nearest-site scans of the integration method's
  merges;
- :mod:`vqe.adapt.compiled.merge_edges`: the Delaunay edges of a merge round (from qhull's
  simplices) and the round's choice of pairs among them;
- :mod:`vqe.adapt.compiled.site_rows`: the rows of the adaptive methods' site-set changes (the
  grown set, the merged set, the greedy tracker's rows);
- :mod:`vqe.adapt.compiled.chunk_loop`: ``drive``, the chunk loop of an adaptive trial.

Each kernel has a plain-numpy twin in vqe.adapt (blocks, stv, lbg, integrate, siteset, runner)
that stays the reference: the tests hold the pairs to the same bytes (tests/test_adapt_fast.py).

Exactness: every distance is summed over dimensions in increasing order, one term at a time,
and every accumulation runs in input order, as numpy does for the twins' reductions over at
most 8 dimensions (numpy switches to pairwise summation beyond 8 terms, so the callers use the
twins when ``dim > MAX_DIM``). Numba compiles without fastmath, so each operation is the same
IEEE operation as its numpy counterpart.

Compiled functions here call each other across these modules and call the turn loops of
vqe.kernels.turns; numba's cache checks only the file that defines a function, so the cache
directory is keyed on all of them (vqe.kernels.cache: every module that imports numba and
every package module those import): an edit of any recompiles what depends on it.
"""

MAX_DIM = 7  # numpy sums < 8 terms sequentially (8 and more pairwise); beyond: the twins
