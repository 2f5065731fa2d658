"""The compiled turn loop: every world, every value store.

A turn (docs/model.md §2): the agent is in state ``row`` (observed at the end of the previous
turn); it chooses an action (epsilon-greedy, softmax or roulette), moves, is rewarded, observes
s' where the move ended, updates Q(row, a) from s', and, if it entered a reward area, is
relocated and observes again. Draws from the trial's xoshiro256** stream, per turn, in order:
action selection (1 draw; epsilon-greedy's random branch a 2nd), step length (Model I with
random steps), Q values of a row created for s' (one per action), relocation (2 per try, then
the heading in Model I), Q values of a row created after relocation. ``vqe.twin`` is this loop
in plain Python, draw for draw. On lattice stores in Model I and the bait world, an untraced
turn finds the cells of s' without computing the observation (worlds with ``FAST_CELLS``,
``vqe.kernels.polar``), with the same result.

A world is a plug-in: a module (``vqe.worlds.model2``, ``vqe.worlds.baitview``; docs/design.md,
"Worlds") with its ``Params`` record and compiled, inlined functions the loop calls for every
world-specific step (``reset``, ``move``, ``outcome``, ``reward``, ``terminated``,
``observe``, ...). The store's lookup, observation -> row, is one section of the loop, a
branch per store kind ("value store" below).

How it is compiled: the loop is compiled once per (world module, store kind) pair
(``kernel``), with both as constants, so the branches of the other stores are compiled away
and Model II's 2-D observation is unrolled; the agent's position, the random state and the
counters live in local scalars during the call. Each such specialisation is its own function
to numba, with its own name (``loop_name``): numba names a compiled function's machine-code
symbol after its qualified name and a per-process compile counter, so closures of one factory
that shared a name could share a symbol across processes, and a cached caller (the chunk loops
of ``vqe.adapt.compiled.chunk_loop``) linked to one of them could run another (docs/design.md,
"Compiled code and its cache"). Every loop checks on entry that it is called for the store
kind, dimensions and actions it was compiled for; another world's ``Params`` does not compile.

Only the rare steps (relocation, a new row, softmax / roulette) are out-of-line calls; the
world's functions and the store lookup are inlined (``inline="always"``).

Arguments of every loop (the ``kernel(world, kind)`` loops): ``n`` turns to run; ``world``:
the world module's ``Params``; ``geo`` (k, 2): Model II's action directions (cos, sin) or the
bait centres; ``learner``: :class:`LearnerParams`; ``store``: the ``StoreArrays`` (its
``params`` a ``RowParams`` or ``RadiusParams``, vqe.kernels.stores); ``state``:
:class:`TurnState`; ``trace``: :class:`Trace`, recorded when its arrays are not empty.
Returns the number of turns run: fewer than n when a growing store needs room first.
With ``state.clock[1] = -1`` the current state's row is looked up (and created) first.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vqe.kernels.index import LIST_SLACK, bucket_coord, list_room, radius_insert
from vqe.kernels.polar import P_MARGIN, POLAR_BINS, U_MARGIN, polar_table, pseudo_angle
from vqe.kernels.polar_sites import ROWS_PER_UNIT
from vqe.kernels.rng import step
from vqe.kernels.rotated import lattice_cell, lattice_frame
from vqe.kernels.stores import (
    KIND_LATTICE,
    KIND_QBLOCK,
    KIND_RADIUS,
    KIND_SITES,
    hash_final,
    hash_step,
)
from vqe.worlds.events import EVENT_NONE, EVENT_REWARD, EVENT_WALL
from vqe.worlds.spec import BAITVIEW, BUGPOS, PARAMS_MODULES, WORLD_MODULES

WORLD_BUGPOS = BUGPOS  # vqe.worlds.model2
WORLD_BAITVIEW = BAITVIEW  # vqe.worlds.baitview

POLICY_EGREEDY = 0
POLICY_SOFTMAX = 1
POLICY_ROULETTE = 2
POLICY_CODES = {"egreedy": POLICY_EGREEDY, "softmax": POLICY_SOFTMAX, "roulette": POLICY_ROULETTE}

__all__ = ["EVENT_NONE", "EVENT_REWARD", "EVENT_WALL"]  # the event codes, vqe.worlds.events

ORIGIN_RADIUS = 2  # vqe.result.ORIGIN_RADIUS


class LearnerParams(NamedTuple):
    """The learner (docs/model.md §4): Q-learning's rate and discount, the policy and its
    parameter. The loop reads epsilon under epsilon-greedy only and the temperature under
    softmax only (vqe.reads declares them so)."""

    alpha: float  # learning rate, (0, 1]
    gamma: float  # discount rate, [0, 1)
    epsilon: float  # epsilon-greedy: probability of a random action
    temperature: float  # softmax temperature, > 0
    policy: int  # POLICY_EGREEDY | POLICY_SOFTMAX | POLICY_ROULETTE


class TurnState(NamedTuple):
    """What a trial carries from one loop call to the next (updated in place)."""

    rng: np.ndarray  # uint64[4]: the xoshiro256** state
    pos: np.ndarray  # float64[3]: x, y (arena units), heading (degrees; Model II ignores it)
    clock: np.ndarray  # int64[2]: turns taken t, the current state's row (-1: look it up)
    counts: np.ndarray  # int64[2]: += rewards, wall hits


class Trace(NamedTuple):
    """Per-turn records, written when ``action`` is not empty (T = its length)."""

    obs: np.ndarray  # (T, D) the observation at the turn's start
    next_obs: np.ndarray  # (T, D) where the move ended
    action: np.ndarray  # (T,) int64
    event: np.ndarray  # (T,) int8: EVENT_REWARD, EVENT_WALL, EVENT_NONE
    row: np.ndarray  # (T,) int64: the row at the turn's start


def no_trace(dim: int) -> Trace:
    """A Trace that records nothing."""
    return Trace(np.zeros((0, dim)), np.zeros((0, dim)), np.zeros(0, np.int64),
                 np.zeros(0, np.int8), np.zeros(0, np.int64))


@njit(cache=True, inline="always")
def _select_weighted(policy, q, row, u, temperature, weights):
    """Softmax or roulette selection (thesis 2.5) over Q(row, .) with the draw u in [0, 1):
    the first action whose cumulative weight exceeds u * total (uniform when all weights are
    zero). Epsilon-greedy is written out in the loop."""
    n_actions = q.shape[1]
    if policy == POLICY_SOFTMAX:
        top = q[row, 0]
        for b in range(1, n_actions):
            top = max(top, q[row, b])
        for b in range(n_actions):
            weights[b] = math.exp((q[row, b] - top) / temperature)
    else:
        low = q[row, 0]
        for b in range(1, n_actions):
            low = min(low, q[row, b])
        for b in range(n_actions):
            weights[b] = q[row, b] - low
    total = 0.0
    for b in range(n_actions):
        total += weights[b]
    if total <= 0.0:
        return min(int(u * n_actions), n_actions - 1)
    target = u * total
    cum = 0.0
    for b in range(n_actions):
        cum += weights[b]
        if target < cum:
            return b
    return n_actions - 1


# ---------------------------------------------------------------- value stores (docs/model.md §5)
@njit(cache=True, inline="always")
def _new_row_values(row, q, visits, count, q_init, s0, s1, s2, s3):
    """A row just created: Q values q_init * U[0, 1) (one draw per action), no visits."""
    for b in range(q.shape[1]):
        u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        q[row, b] = u * q_init
    visits[row] = 0
    count[0] = row + 1
    return s0, s1, s2, s3


# ---------------------------------------------------------------- the loop
KIND_NAMES = {KIND_LATTICE: "lattice", KIND_QBLOCK: "qblock", KIND_SITES: "sites",
              KIND_RADIUS: "radius"}
WORLD_NAMES = {code: module.NAME for code, module in WORLD_MODULES.items()}


def loop_name(world, kind, fixed_dim=0, fixed_actions=0):
    """The name of one specialisation, e.g. ``turns_bugpos_sites_d2_a4`` (``d0`` / ``a0``: any
    number of dimensions / actions). Distinct for every specialisation: numba keys a function's
    cache files and its machine-code symbol on this name."""
    return f"turns_{WORLD_NAMES[world]}_{KIND_NAMES[kind]}_d{fixed_dim}_a{fixed_actions}"


def _compile_loop(world, kind, fixed_dim=0, fixed_actions=0):
    """The turn loop for one (world, store kind), both constants of the compiled code (the
    world's module ``W`` is a closure constant: numba inlines its functions), and with
    ``fixed_dim`` > 0 for observations of that many dimensions only, ``fixed_actions`` > 0
    for that many actions only (their loops unrolled). The function gets the name
    ``loop_name(...)`` before numba sees it (see the module docstring).
    """
    W = WORLD_MODULES[world]
    name = loop_name(world, kind, fixed_dim, fixed_actions)
    wrong_call = f"{name}: called for another store kind"
    wrong_dim = f"{name}: called for another number of observation dimensions"
    wrong_actions = f"{name}: called for another number of actions"
    # a constant for Model II and a fixed_dim loop: the loops over dimensions are unrolled
    const_dim = W.OBS_DIM or fixed_dim
    fast = W.FAST_CELLS

    def turns(n, world, geo, learner, store, state, trace):
        # every compile-time constant checked against the arguments: a mix-up is an error
        if store.kind != kind:
            raise ValueError(wrong_call)
        lo = store.lo
        if (fixed_dim > 0 and lo.shape[0] != fixed_dim) or lo.shape[0] != W.obs_dim(geo):
            raise ValueError(wrong_dim)
        q = store.q
        if fixed_actions > 0 and q.shape[1] != fixed_actions:
            raise ValueError(wrong_actions)
        dim = const_dim if const_dim > 0 else lo.shape[0]
        n_actions = fixed_actions if fixed_actions > 0 else q.shape[1]
        visits, count = store.visits, store.count
        rng, pos, clock, counts = state.rng, state.pos, state.clock, state.counts
        tr_obs, tr_next, tr_act, tr_event, tr_row = trace
        alpha, gamma, epsilon = learner.alpha, learner.gamma, learner.epsilon
        temperature, policy = learner.temperature, learner.policy
        record = tr_act.shape[0] > 0
        growing = kind == KIND_QBLOCK or kind == KIND_RADIUS
        q_init = store.params.q_init
        # VQE with radius: lists hold the sites within r_list of a bucket; one new site joins
        # at most `touch` of them
        r_sq = store.params.radius_sq if kind == KIND_RADIUS else 0.0
        r_list = math.sqrt(r_sq) * LIST_SLACK
        touch = store.params.touch if kind == KIND_RADIUS else 0
        table, cstart, cand, fill = store.table, store.cstart, store.cand, store.fill
        keys, sites, origin, stage = store.keys, store.sites, store.origin, store.stage
        glo, gh, ginv, gdims, gstride = store.glo, store.gh, store.ginv, store.gdims, store.gstride
        n_buckets = fill.shape[0] - 1
        n_div = store.n[0]
        x = np.empty(dim)
        coord = np.empty(dim, dtype=np.int64)
        weights = np.empty(n_actions)
        centres = np.empty_like(geo)
        memo = np.full((16 + 1, 3), np.nan)  # the world's scratch (Model I: heading memo)
        # reward areas (the bait world: the baits): a constant in a fixed_dim loop
        n_areas = W.n_areas(geo, fixed_dim)
        mask = np.uint64(table.shape[0] - 1)
        # lattice cells without atan2 (vqe.kernels.polar) after a move in a world whose
        # observation is polar (FAST_CELLS: Model I, the bait world), when the store is a
        # lattice (n_div > 0: the Q-Table, Q-Block, or a VQE set that forms one) whose angle
        # dimensions share one geometry, and the observation is not traced
        inv_w = store.inv_w
        polar = (fast and not record and n_div > 0
                 and (kind == KIND_LATTICE or kind == KIND_QBLOCK or kind == KIND_SITES))
        for k in range(1, n_areas):
            if lo[2 * k + 1] != lo[1] or inv_w[2 * k + 1] != inv_w[1]:
                polar = False
        bins = POLAR_BINS if polar else 1  # (the adaptive methods call in chunks of ~1000 turns)
        p_bound = np.full(bins, np.nan)
        p_below = np.zeros(bins, dtype=np.int64)
        p_above = np.zeros(bins, dtype=np.int64)
        if polar:
            polar_table(lo[1], inv_w[1], n_div, p_bound, p_below, p_above)
        p_scale = POLAR_BINS / 4.0
        # a VQE set that is a turned m x m lattice (n = -m): its cell by arithmetic, certified
        # (vqe.kernels.rotated), else the candidate grid
        rot_m = -n_div if kind == KIND_SITES and n_div < 0 else 0
        ra, rb, rt0, rt1, r_margin = lattice_frame(sites, rot_m) if rot_m > 0 else (
            0.0, 0.0, 0.0, 0.0, 0.0)
        inv_norm = 1.0 / world.norm if fast else 1.0
        # an irregular 2-D VQE set's site by (distance, pseudo-angle) after an untraced move in
        # Model I, where the table certifies one (vqe.kernels.polar_sites), else the exact path
        ptab = store.ptab
        p_sites = (fast and kind == KIND_SITES and not record and n_areas == 1
                   and ptab.shape[0] > 0)
        p_rows = ptab.shape[0]
        p_cols = ptab.shape[1]
        p_cq = p_cols * 0.25
        p_dist = inv_norm * ROWS_PER_UNIT  # rows per arena unit (exact: a power of two)
        row = clock[1]
        t = clock[0]
        W.areas(world, geo, t, centres)
        px, py, ph = pos[0], pos[1], pos[2]
        W.observe(world, centres, n_areas, px, py, ph, x)  # the current state's observation
        s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
        rewards = 0
        walls = 0
        done = 0
        a = 0
        event = EVENT_NONE
        reward = 0.0
        moved = False  # a turn waits for the row of s' (its Q update)
        relocated = False  # the agent was just relocated: look up its new state
        urow = np.uint64(0)
        while True:
            if not relocated:
                if growing:  # room for the (at most two) rows a turn creates
                    c_next = count[0] + 2
                    if c_next > q.shape[0] or (kind == KIND_QBLOCK
                                               and 2 * c_next > table.shape[0]):
                        break
                    if kind == KIND_RADIUS and (cstart[n_buckets] + list_room(
                            fill[n_buckets], touch) > cand.shape[0]):
                        break
                if row >= 0:  # else: the current state's row is not known yet
                    if done >= n:
                        break
                    if record:
                        for d in range(dim):
                            tr_obs[done, d] = x[d]
                    # ---- action selection (thesis 2.5): epsilon-greedy, ties -> lowest action
                    # (rows, cells and list slots index as unsigned: no negative-index
                    # wraparound code, 3-8 % of a turn)
                    urow = np.uint64(row)
                    u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
                    a = 0
                    if policy == POLICY_EGREEDY:
                        if u < epsilon:
                            u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
                            a = min(int(u * n_actions), n_actions - 1)
                        else:
                            best_q = q[urow, 0]
                            for b in range(1, n_actions):
                                v = q[urow, b]
                                if v > best_q:
                                    best_q = v
                                    a = b
                    else:
                        a = _select_weighted(policy, q, row, u, temperature, weights)

                    # ---- move (the world: docs/model.md §3), reward, the areas' next place
                    nx, ny, ph, s0, s1, s2, s3 = W.move(world, geo, memo, px, py, ph, a,
                                                        s0, s1, s2, s3)
                    px, py, event = W.outcome(world, centres, n_areas, px, py, nx, ny)
                    reward = W.reward(world, event)
                    if event == EVENT_WALL:
                        walls += 1
                    elif event == EVENT_REWARD:
                        rewards += 1
                    W.advance(world, t + 1, centres)
                    moved = True

            # ---- the polar shortcut (vqe.kernels.polar): each bait's cells from u0 and from the
            # pseudo-angle of d turned by minus the heading (memo row 16: the world's move
            # keeps the heading's cos and sin there), when clear of every boundary. (Written
            # out here: as an inlined function it slowed every turn of these loops 3-4 x, run
            # or not.)
            clear = polar and moved
            if clear:
                cos_h, sin_h = memo[16, 1], memo[16, 2]
                for k in range(n_areas):
                    dx = centres[k, 0] - px
                    dy = centres[k, 1] - py
                    u0 = (math.sqrt(dx * dx + dy * dy) * inv_norm - lo[2 * k]) * inv_w[2 * k]
                    pa = pseudo_angle(dx * cos_h + dy * sin_h, dy * cos_h - dx * sin_h)
                    edge = math.floor(u0 + 0.5)
                    if not (pa >= -2.0  # not NaN (the agent on the bait's centre)
                            and (abs(u0 - edge) > U_MARGIN or edge < 1.0
                                 or edge > n_div - 1)):
                        clear = False
                        break
                    b = min(np.uint64((pa + 2.0) * p_scale), np.uint64(POLAR_BINS - 1))
                    gap = pa - p_bound[b]
                    if not abs(gap) >= P_MARGIN:
                        clear = False
                        break
                    coord[2 * k] = min(max(int(math.floor(u0)), 0), n_div - 1)
                    coord[2 * k + 1] = p_above[b] if gap >= 0.0 else p_below[b]
            # ---- the polar sites table (vqe.kernels.polar_sites; its lookup written out)
            prow = -1
            if p_sites and moved:
                cos_h, sin_h = memo[16, 1], memo[16, 2]
                dx = centres[0, 0] - px
                dy = centres[0, 1] - py
                u0 = math.sqrt(dx * dx + dy * dy) * p_dist
                pa = pseudo_angle(dx * cos_h + dy * sin_h, dy * cos_h - dx * sin_h)
                if u0 < p_rows and pa >= -2.0:  # (not NaN: the agent on the bait's centre)
                    col = min(np.uint64((pa + 2.0) * p_cq), np.uint64(p_cols - 1))
                    prow = np.int64(ptab[np.uint64(u0), col])
            # ---- observe (the world: docs/model.md §3), unless a shortcut found the row
            if not clear and prow < 0:
                W.observe(world, centres, n_areas, px, py, ph, x)
            # ---- value store: observation x -> row (docs/model.md §5)
            # (written out, not a function: numba wraps an inlined call in reference-count
            # updates of the arrays it is handed, which cost 3 x a Model I turn here; the
            # lookup of each store kind is one branch: add a kind as a branch)
            created = False
            nrow = prow
            if rot_m > 0:
                nrow = lattice_cell(x[0], x[1], ra, rb, rt0, rt1, rot_m, r_margin)
            if nrow >= 0:
                pass  # the table's site, or the turned lattice's cell, certified
            elif kind == KIND_LATTICE or kind == KIND_QBLOCK or (kind == KIND_SITES and clear):
                # lattice cell, dim 0 fastest; truncation equals floor here (negative values
                # clamp to 0 either way); a VQE set that forms a lattice numbers its sites so
                nrow = 0
                mult = 1
                for d in range(dim):
                    if not clear:
                        coord[d] = min(max(int((x[d] - lo[d]) * inv_w[d]), 0), n_div - 1)
                    nrow += coord[d] * mult
                    mult *= n_div
                if kind == KIND_QBLOCK:
                    # Q-Block: open addressing, linear probing; a new cell appends a row
                    h = np.uint64(0)
                    for d in range(dim):
                        h = hash_step(h, coord[d])
                    slot = hash_final(h) & mask
                    while True:
                        entry = table[slot]
                        if entry == 0:
                            nrow = count[0]
                            for d in range(dim):
                                keys[nrow, d] = coord[d]
                            table[slot] = nrow + 1
                            created = True
                            break
                        same = True
                        for d in range(dim):
                            if keys[entry - 1, d] != coord[d]:
                                same = False
                                break
                        if same:
                            nrow = entry - 1
                            break
                        slot = (slot + np.uint64(1)) & mask
            elif kind == KIND_SITES:
                # VQE set: nearest among the candidates of x's bucket (ties -> lowest index)
                cell = 0
                for d in range(dim):
                    cell += bucket_coord(x[d], glo[d], ginv[d], gdims[d]) * gstride[d]
                best = np.inf
                ucell = np.uint64(cell)
                first, end = np.uint64(cstart[ucell]), np.uint64(cstart[ucell + np.uint64(1)])
                for m in range(first, end):
                    j = np.uint64(cand[m])
                    dist = 0.0
                    for d in range(dim):
                        diff = x[d] - sites[j, d]
                        dist += diff * diff
                    if dist < best:
                        best = dist
                        nrow = np.int64(j)
            else:
                # VQE with radius (thesis 4.3): the nearest site within the radius, else a new
                # site at x (ties -> lowest index). x's bucket lists every site within the
                # radius of it, in increasing index order (vqe.kernels.index).
                cell = 0
                for d in range(dim):
                    cell += bucket_coord(x[d], glo[d], ginv[d], gdims[d]) * gstride[d]
                best = r_sq
                ucell = np.uint64(cell)
                start = np.uint64(cstart[ucell])
                for m in range(start, start + np.uint64(fill[ucell])):
                    j = np.uint64(cand[m])
                    dist = 0.0
                    for d in range(dim):
                        diff = x[d] - sites[j, d]
                        dist += diff * diff
                    if dist < best or (dist == best and nrow < 0):
                        best = dist
                        nrow = np.int64(j)
                if nrow < 0:
                    nrow = count[0]
                    for d in range(dim):
                        sites[nrow, d] = x[d]
                    origin[nrow] = ORIGIN_RADIUS
                    stage[nrow] = 0
                    radius_insert(x, nrow, r_list, glo, gh, ginv, gdims, gstride,
                                  fill, cstart, cand)
                    created = True
            # ---- (end of the value store)
            if created:
                s0, s1, s2, s3 = _new_row_values(nrow, q, visits, count, q_init,
                                                 s0, s1, s2, s3)
            relocated = False
            if moved:
                # -- Q-learning update (thesis 2.4): no bootstrap on a terminal entry
                moved = False
                target = reward
                if not W.terminated(world, event):
                    unrow = np.uint64(nrow)
                    top = q[unrow, 0]
                    for b in range(1, n_actions):
                        top = max(top, q[unrow, b])
                    target += gamma * top
                q[urow, a] += alpha * (target - q[urow, a])
                visits[urow] += 1
                if record:
                    for d in range(dim):
                        tr_next[done, d] = x[d]
                    tr_act[done] = a
                    tr_event[done] = event
                    tr_row[done] = row
                t += 1
                done += 1
                if event == EVENT_REWARD:
                    px, py, ph, s0, s1, s2, s3 = W.reset(world, centres, n_areas, ph,
                                                         s0, s1, s2, s3)
                    relocated = True
            row = nrow
        rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
        pos[0], pos[1], pos[2] = px, py, ph
        counts[0] += rewards
        counts[1] += walls
        clock[0] = t
        clock[1] = row
        return done

    turns.__name__ = turns.__qualname__ = name
    turns.__doc__ = (f"The turn loop for world {WORLD_NAMES[world]}, store kind "
                     f"{KIND_NAMES[kind]}, dimensions {fixed_dim or 'any'}, actions "
                     f"{fixed_actions or 'any'} (see the module).")
    return njit(cache=True)(turns)


# Every specialisation, by (world, kind, observation dimensions, actions), 0 meaning any: the
# general loop of each (world, store kind), and loops for the thesis's usual shapes with their
# loops over dimensions, baits and actions unrolled: Model II with 4 actions (Q-Table and VQE
# sets: ~9 % faster), Model I's VQE sets (2-D, 3 actions: ~12 % for the dimensions), the bait
# world with two baits and VQE with radius (4-D, thesis chapter 4: ~25 % for the dimensions).
LOOPS = {key: _compile_loop(*key) for key in (
    *((w, k, 0, 0) for w in (WORLD_BUGPOS, WORLD_BAITVIEW)
      for k in (KIND_LATTICE, KIND_QBLOCK, KIND_SITES, KIND_RADIUS)),
    (WORLD_BUGPOS, KIND_LATTICE, 2, 4), (WORLD_BUGPOS, KIND_SITES, 2, 4),
    (WORLD_BAITVIEW, KIND_SITES, 2, 3), (WORLD_BAITVIEW, KIND_RADIUS, 4, 3))}


def kernel(world: int, kind: int, dim: int = 0, n_actions: int = 0):
    """The turn loop compiled for (world, store kind) and, where one exists, for observations
    of ``dim`` dimensions and ``n_actions`` actions (arguments: the module docstring). Python
    callers use this: only the loops a process runs get compiled (once per machine, numba's
    cache)."""
    return LOOPS.get((world, kind, dim, n_actions)) or LOOPS[(world, kind, 0, 0)]


def start(world, geo, rng, pos) -> None:
    """A trial's start (docs/model.md §2.2): the agent placed as by a relocation, with the
    reward areas where they are at turn 0; ``world`` a world's ``Params``, ``rng`` and ``pos``
    (TurnState's) updated."""
    W = PARAMS_MODULES[type(world)]
    centres = np.empty_like(geo)
    W.areas(world, geo, 0, centres)
    out = W.reset(world, centres, W.n_areas(geo, 0), pos[2], rng[0], rng[1], rng[2], rng[3])
    pos[0], pos[1], pos[2] = out[0], out[1], out[2]
    rng[:] = out[3:]
