"""The compiled episodic loop: whole episodes of a classic-control world with a value store.

``vqe.episodes`` (docs/model.md §13) defines what an episodic trial computes (the seeds,
the order of every random draw, observing, selecting, the update, termination against
truncation, the records); this loop computes exactly that, bit for bit, for the compiled
twins of Gymnasium's classic control (``vqe.worlds.classic``: ``env=mountaincar|cartpole|
acrobot|pendulum``), without leaving compiled code between steps or episodes. An episode:

1. reset: the world's ``N_RESET_DRAWS`` doubles from the episode's own PCG64 stream
   (``vqe.kernels.pcg.reset_draws``: Gymnasium's ``env.reset(seed=episode_seed(s, e))``),
   the world's reset, its observation;
2. observe: each coordinate clipped to the box [low, high] (counted), scaled to the unit box,
   ``(x - low) / (high - low)``; its row looked up (created, with its Q values drawn, in a
   growing store); the action selected (epsilon-greedy, ties to the lowest action);
3. step: the world's step; steps, return, rewards (steps with r > 0) counted; truncated at
   ``max_steps``; if not terminated the next observation's row is looked up (2.) and
   bootstraps the update, else the target is r alone; the update; the episode ends at
   termination or truncation, else the next action is selected and 3. repeats.

The world is picked by the type of its ``Params`` (``vqe.worlds.classic.dispatch``): each
store kind has one loop (``loop_name``: ``episodes_<kind>``, its own name to numba, as the turn
loops of ``vqe.kernels.turns``), compiled once per world as a signature of that loop, with the
world's step, reset and observation inlined at one call site each. The Q-Table's and a VQE
set's lookups are written out in the loop (the benchmarked cases); Q-Block, VQE with radius
and tile coding call the generic path's own lookups (``vqe.kernels.lookup``). A loop stops
early, before a lookup that might create a row, when a growing store (Q-Block, radius) has no
room for it: its state between calls (``ctl``, ``acc``, the world's state, the pending
observation) lets the caller grow the store (``vqe.stores.grow``) and call again to resume,
with the same result as an uninterrupted run.

Arguments: ``end`` (run episodes until ctl[C_EPISODE] == end); ``p`` (a world's Params);
``max_steps``; ``seeds`` uint64[2] (the trial's seed, STREAM_ENV); ``lp`` (alpha, gamma,
epsilon); ``low``, ``high`` (D,) the observation box; the StoreArrays fields in order
(``kind`` first); ``rng`` uint64[4] (the kernel stream); ``wstate`` (N_STATE,), ``obs``
(N_OBS,), ``u`` (D,) float64; ``ctl`` int64[N_CTL]; ``acc`` float64[N_ACC]; tiles only
(int64): ``key`` (1 + D,) scratch, ``rows`` and ``nxt`` (tilings,) the current rows and the
next ones; per-episode outputs (episodes,): return (float64), steps, terminated (int8),
clipped, rewards, n_states (int64); the trace of the episode (the adaptive stores,
vqe.adapt.episodic; empty arrays: none): ``tr_u`` (max_steps + 1, D) float64 the unit-box
observation after each step (row 0: the reset's), ``tr_a`` and ``tr_row`` (max_steps,) int64
each step's action and row. Returns the number of steps run.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.kernels.index import bucket_coord, list_room
from vqe.kernels.lookup import qblock_row, radius_row, tiles_rows
from vqe.kernels.pcg import reset_draws
from vqe.kernels.rng import step as xstep
from vqe.kernels.stores import KIND_LATTICE, KIND_QBLOCK, KIND_RADIUS, KIND_SITES
from vqe.worlds.classic.dispatch import (
    world_observe,
    world_reset,
    world_reset_draws,
    world_shape,
    world_step,
)

KIND_TILES = 4  # vqe.stores.tiles.KIND_TILES

# ctl: the loop's integer state between calls
(C_EPISODE, C_PHASE, C_STEPS, C_ROW, C_ACTION, C_CLIPPED, C_REWARDS, C_TOTAL) = range(8)
N_CTL = 8
# acc: its float state: the episode's return, the reward of a step whose lookup is pending
(A_RETURN, A_REWARD) = range(2)
N_ACC = 2
# phases: an episode to start; a lookup pending after the reset / after a step; a step to take
PHASE_START, PHASE_RESET_LOOKUP, PHASE_STEP_LOOKUP, PHASE_STEP = range(4)

KIND_NAMES = {KIND_LATTICE: "lattice", KIND_QBLOCK: "qblock", KIND_SITES: "sites",
              KIND_RADIUS: "radius", KIND_TILES: "tiles"}


# a VQE lattice's shortcut: u at least this many cell widths inside its cell's faces (the
# sites are the centres within 1e-12 cell widths, LATTICE_TOLERANCE, distances exact to 1e-15)
CELL_MARGIN = 1e-6


def loop_name(kind: int) -> str:
    """The name of a store kind's loop, e.g. ``episodes_lattice``: numba keys its cache files
    and machine-code symbols on it (vqe.kernels.turns.loop_name)."""
    return f"episodes_{KIND_NAMES[kind]}"


def _compile_loop(kind: int):
    """The episodic loop for one store kind (a constant of the compiled code), named
    ``loop_name(kind)`` before numba sees it."""
    wrong_call = f"{loop_name(kind)}: called for another store kind"
    wrong_shape = f"{loop_name(kind)}: the store's dimensions or actions are not the world's"
    growing = kind == KIND_QBLOCK or kind == KIND_RADIUS

    def episodes(end, p, max_steps, seeds, lp,
                 low, high, kind_, count, q, visits, lo, inv_w, nlat, keys, table, sites,
                 origin, stage, glo, gh, ginv, gdims, gstride, cstart, cand, fill, params,
                 rng, wstate, obs, u, ctl, acc, key, rows, nxt,
                 out_return, out_steps, out_terminated, out_clipped, out_rewards, out_states,
                 tr_u, tr_a, tr_row):
        if kind_ != kind:
            raise ValueError(wrong_call)
        record = tr_a.shape[0] > 0  # the adaptive stores' trace of the episode
        # the world's dimensions and (where fixed) actions are constants: loops unroll
        dim, fixed_actions = world_shape(p)
        n_actions = fixed_actions if fixed_actions > 0 else q.shape[1]
        if low.shape[0] != dim or lo.shape[0] != dim or q.shape[1] != n_actions:
            raise ValueError(wrong_shape)
        alpha, gamma, epsilon = lp[0], lp[1], lp[2]
        r_sq, q_init = params[0], params[1]
        touch = int(params[2]) if kind == KIND_RADIUS else 0
        tilings = int(params[2]) if kind == KIND_TILES else 1
        n_buckets = fill.shape[0] - 1
        n_div = nlat[0]
        coord = np.empty(dim, dtype=np.int64)
        span = np.empty(dim)
        for d in range(dim):
            span[d] = high[d] - low[d]
        draws = np.empty(4)  # the reset's doubles (at most 4)
        scratch = np.zeros(16, dtype=np.uint64)
        s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
        e = ctl[C_EPISODE]
        phase = ctl[C_PHASE]
        steps = ctl[C_STEPS]
        row = ctl[C_ROW]
        a = ctl[C_ACTION]
        clipped = ctl[C_CLIPPED]
        positive = ctl[C_REWARDS]
        total = acc[A_RETURN]
        reward = acc[A_REWARD]
        done = 0
        terminated = False
        while True:
            # ---- reset (module docstring, 1.) or step (3.), then observe (2.)
            if phase == PHASE_START or phase == PHASE_STEP:
                if phase == PHASE_START:
                    if e >= end:
                        break
                    n_draws = world_reset_draws(p)
                    reset_draws(seeds[0], seeds[1], np.uint64(e), draws[:n_draws], scratch)
                    world_reset(p, wstate, draws[:n_draws])
                    steps = 0
                    clipped = 0
                    positive = 0
                    total = 0.0
                    terminated = False
                    phase = PHASE_RESET_LOOKUP
                else:
                    reward, terminated = world_step(p, wstate, a)
                    steps += 1
                    done += 1
                    total += reward
                    if reward > 0.0:
                        positive += 1
                    phase = PHASE_STEP_LOOKUP
                world_observe(p, wstate, obs)
                out = False
                for d in range(dim):
                    x = obs[d]
                    if x != x:
                        raise ValueError("observation: a coordinate is NaN")
                    if x < low[d]:
                        x = low[d]
                        out = True
                    elif x > high[d]:
                        x = high[d]
                        out = True
                    u[d] = (x - low[d]) / span[d]
                if out:
                    clipped += 1
                if record:  # the observation after `steps` steps of the episode
                    for d in range(dim):
                        tr_u[steps, d] = u[d]
            truncated = phase == PHASE_STEP_LOOKUP and steps >= max_steps
            nrow = -1
            if not (phase == PHASE_STEP_LOOKUP and terminated):
                # ---- the row of u (docs/model.md §5); a growing store first makes sure of
                # room for the row it may create
                if growing:
                    c_next = count[0] + 1
                    if (c_next > q.shape[0] or (kind == KIND_QBLOCK
                                                and 2 * c_next > table.shape[0])
                            or (kind == KIND_RADIUS and cstart[n_buckets] + list_room(
                                fill[n_buckets], touch) > cand.shape[0])):
                        break
                if kind == KIND_LATTICE:
                    nrow = 0
                    mult = 1
                    for d in range(dim):
                        nrow += min(max(int((u[d] - lo[d]) * inv_w[d]), 0), n_div - 1) * mult
                        mult *= n_div
                elif kind == KIND_QBLOCK:  # the agent's lookups (vqe.kernels.lookup)
                    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
                    nrow = qblock_row(u, lo, inv_w, n_div, keys, table, count, q, visits,
                                      q_init, rng, coord)
                    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
                elif kind == KIND_SITES:
                    if n_div > 0:
                        # a VQE set that forms a lattice (vqe.stores.arrangements.lattice_of)
                        # and u at least CELL_MARGIN cell widths inside its cell's faces: the
                        # nearest site is that cell's (a lattice's Voronoi cells are its
                        # cells), by far more than any rounding; numbered as a Q-Table's
                        nrow = 0
                        mult = 1
                        for d in range(dim):
                            t = (u[d] - lo[d]) * inv_w[d]
                            c = int(t)
                            frac = t - c
                            if c >= n_div or not (CELL_MARGIN < frac < 1.0 - CELL_MARGIN):
                                nrow = -1
                                break
                            nrow += c * mult
                            mult *= n_div
                    cell = 0
                    if nrow < 0:
                        for d in range(dim):
                            cell += bucket_coord(u[d], glo[d], ginv[d], gdims[d]) * gstride[d]
                    best = np.inf
                    ucell = np.uint64(cell)
                    first = np.uint64(cstart[ucell])
                    last = np.uint64(cstart[ucell + np.uint64(1)]) if nrow < 0 else first
                    for m in range(first, last):
                        j = np.uint64(cand[m])
                        dist = 0.0
                        for d in range(dim):
                            diff = u[d] - sites[j, d]
                            dist += diff * diff
                        if dist < best:
                            best = dist
                            nrow = np.int64(j)
                elif kind == KIND_RADIUS:
                    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
                    nrow = radius_row(u, sites, origin, stage, glo, gh, ginv, gdims, gstride,
                                      cstart, cand, fill, count, q, visits, r_sq, q_init, rng)
                    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
                elif kind == KIND_TILES:
                    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
                    tiles_rows(u, n_div, tilings, keys, table, count, q, visits, q_init, rng,
                               key, nxt)
                    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
            if phase == PHASE_STEP_LOOKUP:
                # ---- the update (thesis 2.4): no bootstrap from a terminal state
                target = reward
                if kind == KIND_TILES:
                    # Q(s, .) is the sum of the tilings' weights (vqe.stores.tiles)
                    if not terminated:
                        top = 0.0
                        for b in range(n_actions):
                            total_b = 0.0
                            for t in range(tilings):
                                total_b += q[nxt[t], b]
                            top = total_b if b == 0 else max(top, total_b)
                        target = reward + gamma * top
                    q_sa = 0.0
                    for t in range(tilings):
                        q_sa += q[rows[t], a]
                    delta = (alpha / tilings) * (target - q_sa)
                    for t in range(tilings):
                        q[rows[t], a] += delta
                        visits[rows[t]] += 1
                else:
                    if not terminated:
                        unrow = np.uint64(nrow)
                        top = q[unrow, 0]
                        for b in range(1, n_actions):
                            top = max(top, q[unrow, b])
                        target = reward + gamma * top
                    urow = np.uint64(row)
                    q[urow, a] += alpha * (target - q[urow, a])
                    visits[urow] += 1
                if terminated or truncated:
                    out_return[e] = total
                    out_steps[e] = steps
                    out_terminated[e] = 1 if terminated else 0
                    out_clipped[e] = clipped
                    out_rewards[e] = positive
                    out_states[e] = count[0]
                    e += 1
                    phase = PHASE_START
                    continue
            # ---- select the action of nrow (thesis 2.5): epsilon-greedy, ties -> lowest
            row = nrow
            urow = np.uint64(row)
            if kind == KIND_TILES:
                for t in range(tilings):
                    rows[t] = nxt[t]
            v, s0, s1, s2, s3 = xstep(s0, s1, s2, s3)
            a = 0
            if v < epsilon:
                w, s0, s1, s2, s3 = xstep(s0, s1, s2, s3)
                a = min(int(w * n_actions), n_actions - 1)
            elif kind == KIND_TILES:
                best_q = 0.0
                for b in range(n_actions):
                    total_b = 0.0
                    for t in range(tilings):
                        total_b += q[rows[t], b]
                    if b == 0 or total_b > best_q:
                        best_q = total_b
                        a = b
            else:
                best_q = q[urow, 0]
                for b in range(1, n_actions):
                    if q[urow, b] > best_q:
                        best_q = q[urow, b]
                        a = b
            if record:  # the row and action of the episode's step `steps`
                tr_row[steps] = row
                tr_a[steps] = a
            phase = PHASE_STEP
        rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
        ctl[C_EPISODE] = e
        ctl[C_PHASE] = phase
        ctl[C_STEPS] = steps
        ctl[C_ROW] = row
        ctl[C_ACTION] = a
        ctl[C_CLIPPED] = clipped
        ctl[C_REWARDS] = positive
        ctl[C_TOTAL] += done
        acc[A_RETURN] = total
        acc[A_REWARD] = reward
        return done

    episodes.__name__ = episodes.__qualname__ = loop_name(kind)
    episodes.__doc__ = (f"The episodic loop for store kind {KIND_NAMES[kind]} (see the "
                        "module).")
    return njit(cache=True)(episodes)


LOOPS = {kind: _compile_loop(kind) for kind in KIND_NAMES}


def kernel(kind: int):
    """The episodic loop of a store kind (arguments: the module docstring); only the loops a
    process runs get compiled (once per machine and world, numba's cache)."""
    return LOOPS[kind]
