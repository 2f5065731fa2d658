"""The chunk loop of an adaptive trial, compiled: turns, then the STV pipe, the greedy
tracker and the merge clock, without returning to Python between chunks that change nothing.

:func:`drive`'s reference is the Python loop ``AdaptiveRun.run_episode_reference``
(vqe.adapt.runner) with the controllers' ``observe``; the tests hold the two to the same trial
results (tests/test_adapt_fast.py, tests/test_kernel_cache.py). Exactness: vqe.adapt.compiled.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.kernels.stores import KIND_SITES
from vqe.kernels.turns import WORLD_BUGPOS, kernel, run_site_turns

from .stv_pipe import M_BATCH, M_VOTE, S_NPATH, S_QUEUED, pipe_chunk

# Model II's turn loop on a VQE set with 4 actions, which drive calls directly
_M2_SITES_4 = kernel(WORLD_BUGPOS, KIND_SITES, 2, 4)
# reasons drive() returns to Python
R_TURNS, R_GROUP, R_MERGE, R_ROOM = 0, 1, 2, 3


@njit(cache=True)
def drive(ctl, world, wp, geo, lp, policy, st, rng, pos, clock, counts, trace, pipe, greedy,
          since):
    """The chunk loop of an adaptive trial: chunks of ``store.adapt.chunk`` turns back to back,
    each the turn kernel (``vqe.kernels.turns.run_site_turns``, with a trace) followed by what the
    controllers do with a chunk that cannot change the site set -- the STV pipe (extraction,
    acceptance, Model II's block votes), the integration method's greedy tracker
    (``GreedyTracker.update``) and its round clock -- until the first chunk end at which a
    controller has something to decide:

    - ``R_GROUP``: a grouping is due (a batch with candidates was voted, or a batch is queued
      for the first stage / LBG);
    - ``R_MERGE``: a merge round is due (integration, addition stopped, round time reached);
    - ``R_ROOM``: the pipe's buffers need room before the next chunk (nothing ran);
    - ``R_TURNS``: the turns asked for are done.

    Chunk boundaries, the order of every step and the arrays are those of the Python loop
    (``AdaptiveRun.run_episode_reference`` with the controllers' ``observe``), the reference;
    the tests hold the two to the same trial results. It saves the per-chunk Python work (tens
    of microseconds, as much as the chunk's turns). world, wp, geo, lp, policy, rng, pos, clock:
    the TrialRunner's; st: its StoreArrays (a fixed VQE set); counts: int64[2] += (rewards,
    wall hits); trace: the five chunk-sized trace arrays; pipe: ``StvPipe.arrays()``; greedy,
    since: the GreedyTracker's arrays (one per row; unused without integration).

    ``ctl`` (int64): [0] chunk, [1] turns left (updated), [2] next merge round turn (updated),
    [3] merge_every, [4] integration 0/1, [5] addition stopped 0/1, [6] reason (out),
    [7] turns run (out).
    """
    obs, nobs, act, event, row = trace
    (p_start, p_end, p_act, p_row, state, mode, low, width, pts, qact, blow, bhigh, vcount,
     vsums, vcrossed, tmp, qgrp, recip) = pipe
    chunk, left = ctl[0], ctl[1]
    integration, add_done = ctl[4] == 1, ctl[5] == 1
    q = st.q
    n_actions = q.shape[1]
    ran = 0
    reason = R_TURNS
    while left > 0:
        k = min(chunk, left)
        if not add_done:
            need = state[S_NPATH] + k + 1
            if need > p_act.shape[0] or need + state[S_QUEUED] > qact.shape[0]:
                reason = R_ROOM
                break
        if world == WORLD_BUGPOS and n_actions == 4:
            # Model II's loop called directly: run_site_turns would pass the 35 arrays on
            # once more (a reference-count round trip each, per chunk)
            _M2_SITES_4(k, world, wp, geo, lp, policy, st.kind, st.count, st.q, st.visits,
                        st.lo, st.inv_w, st.n, st.keys, st.table, st.sites, st.origin,
                        st.stage, st.glo, st.gh, st.ginv, st.gdims, st.gstride, st.cstart,
                        st.cand, st.fill, st.params, rng, pos, clock, counts, obs[:k],
                        nobs[:k], act[:k], event[:k], row[:k])
        else:
            run_site_turns(k, world, wp, geo, lp, policy, st.kind, st.count, st.q, st.visits,
                           st.lo, st.inv_w, st.n, st.keys, st.table, st.sites, st.origin,
                           st.stage, st.glo, st.gh, st.ginv, st.gdims, st.gstride, st.cstart,
                           st.cand, st.fill, st.params, rng, pos, clock, counts, obs[:k],
                           nobs[:k], act[:k], event[:k], row[:k])
        left -= k
        ran += k
        turn = clock[0]
        n = st.count[0]
        if integration:  # GreedyTracker.update: argmax (ties -> lowest), dated to this end
            for i in range(n):
                g = 0
                for b in range(1, n_actions):
                    if q[i, b] > q[i, g]:
                        g = b
                if g != greedy[i]:
                    since[i] = turn
                greedy[i] = g
        if not add_done:
            stop = pipe_chunk(obs[:k], nobs[:k], act[:k], event[:k], row[:k], p_start, p_end,
                              p_act, p_row, state, mode, low, width, st.sites[:n], pts, qact,
                              blow, bhigh, vcount, vsums, vcrossed, tmp, qgrp, recip)
            if stop == 1 or (mode[M_VOTE] == 0 and state[S_QUEUED] >= mode[M_BATCH]):
                reason = R_GROUP
                break
        if integration and turn >= ctl[2]:
            if add_done:
                reason = R_MERGE
                break
            ctl[2] = (turn // ctl[3] + 1) * ctl[3]
    ctl[1] = left
    ctl[6] = reason
    ctl[7] = ran


def empty_tracker() -> tuple[np.ndarray, np.ndarray]:
    """Stand-ins for the tracker arrays of :func:`drive` without integration."""
    z = np.zeros(0, np.int64)
    return z, z.copy()
