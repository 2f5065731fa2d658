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
from vqe.kernels.turns import LOOPS, WORLD_BAITVIEW, WORLD_BUGPOS, Trace
from vqe.worlds.spec import WORLD_MODULES

from .stv_pipe import M_BATCH, M_VOTE, S_NPATH, S_QUEUED, pipe_chunk

# reasons drive() returns to Python
R_TURNS, R_GROUP, R_MERGE, R_ROOM = 0, 1, 2, 3
# per world: the VQE-set loop of the usual shape (dimensions, actions) its drive calls when the
# store has that shape, else the general one. Module globals, not closure variables of drive:
# numba keys a closure's cache entry on its variables' pickles, which for a compiled function
# differ in every process.
SITE_LOOPS = {WORLD_BUGPOS: (2, 4), WORLD_BAITVIEW: (2, 3)}
_BUGPOS_USUAL = LOOPS[(WORLD_BUGPOS, KIND_SITES, 2, 4)]
_BUGPOS_GENERAL = LOOPS[(WORLD_BUGPOS, KIND_SITES, 0, 0)]
_BAITVIEW_USUAL = LOOPS[(WORLD_BAITVIEW, KIND_SITES, 2, 3)]
_BAITVIEW_GENERAL = LOOPS[(WORLD_BAITVIEW, KIND_SITES, 0, 0)]


def drive_name(world: int) -> str:
    """The name of one world's chunk loop, e.g. ``drive_bugpos``: its own cache entry and
    machine-code symbol (as the turn loops', vqe.kernels.turns.loop_name)."""
    return f"drive_{WORLD_MODULES[world].NAME}"


def _compile_drive(world: int):
    """The chunk loop :func:`drive` of one world, calling that world's VQE-set loops (the
    branch on the world code, a constant, is compiled away: only that world's loops are
    typed)."""
    dim_usual, actions_usual = SITE_LOOPS[world]
    code = world

    def drive(ctl, world, geo, learner, st, state, trace, pipe, greedy, since):
        obs, nobs, act, event, row = trace
        (p_start, p_end, p_act, p_row, pstate, mode, low, width, pts, qact, blow, bhigh,
         vcount, vsums, vcrossed, tmp, qgrp, recip) = pipe
        clock = state.clock
        chunk, left = ctl[0], ctl[1]
        integration, add_done = ctl[4] == 1, ctl[5] == 1
        q = st.q
        n_actions = q.shape[1]
        is_usual = st.lo.shape[0] == dim_usual and n_actions == actions_usual
        ran = 0
        reason = R_TURNS
        while left > 0:
            k = min(chunk, left)
            if not add_done:
                need = pstate[S_NPATH] + k + 1
                if need > p_act.shape[0] or need + pstate[S_QUEUED] > qact.shape[0]:
                    reason = R_ROOM
                    break
            tr = Trace(obs[:k], nobs[:k], act[:k], event[:k], row[:k])
            if code == WORLD_BUGPOS:
                if is_usual:
                    _BUGPOS_USUAL(k, world, geo, learner, st, state, tr)
                else:
                    _BUGPOS_GENERAL(k, world, geo, learner, st, state, tr)
            elif is_usual:
                _BAITVIEW_USUAL(k, world, geo, learner, st, state, tr)
            else:
                _BAITVIEW_GENERAL(k, world, geo, learner, st, state, tr)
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
                stop = pipe_chunk(obs[:k], nobs[:k], act[:k], event[:k], row[:k], p_start,
                                  p_end, p_act, p_row, pstate, mode, low, width, st.sites[:n],
                                  pts, qact, blow, bhigh, vcount, vsums, vcrossed, tmp, qgrp,
                                  recip)
                if stop == 1 or (mode[M_VOTE] == 0 and pstate[S_QUEUED] >= mode[M_BATCH]):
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

    drive.__name__ = drive.__qualname__ = drive_name(world)
    drive.__doc__ = _DRIVE_DOC
    return njit(cache=True)(drive)


_DRIVE_DOC = """The chunk loop of an adaptive trial: chunks of ``store.adapt.chunk`` turns
    back to back, each the turn kernel (the world's VQE-set loop, ``vqe.kernels.turns``, with a
    trace) followed by what the controllers do with a chunk that cannot change the site set --
    the STV pipe (extraction, acceptance, Model II's block votes), the integration method's
    greedy tracker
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
    of microseconds, as much as the chunk's turns). world, geo, learner: the TrialRunner's world
    Params, geometry and LearnerParams; st: its StoreArrays (a fixed VQE set); state: its
    TurnState (counts += (rewards, wall hits)); trace: a chunk-sized Trace; pipe:
    ``StvPipe.arrays()``; greedy, since: the GreedyTracker's arrays (one per row; unused
    without integration).

    ``ctl`` (int64): [0] chunk, [1] turns left (updated), [2] next merge round turn (updated),
    [3] merge_every, [4] integration 0/1, [5] addition stopped 0/1, [6] reason (out),
    [7] turns run (out).
    """

# every world's chunk loop, by world code
DRIVES = {world: _compile_drive(world) for world in SITE_LOOPS}


def drive(ctl, world_spec, learner, st, state, trace, pipe, greedy, since):
    """The chunk loop of the world of ``world_spec`` (a WorldSpec): see ``_DRIVE_DOC``."""
    DRIVES[world_spec.kind](ctl, world_spec.params, world_spec.geo, learner, st, state, trace,
                            pipe, greedy, since)


def empty_tracker() -> tuple[np.ndarray, np.ndarray]:
    """Stand-ins for the tracker arrays of :func:`drive` without integration."""
    z = np.zeros(0, np.int64)
    return z, z.copy()
