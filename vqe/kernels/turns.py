"""The compiled turn loop: every world, every value store.

A turn (docs/model.md §2): the agent is in state ``row`` (observed at the end of the previous
turn); it chooses an action (epsilon-greedy, softmax or roulette), moves, is rewarded, observes
s' where the move ended, updates Q(row, a) from s', and, if it entered a reward area, is
relocated and observes again. Draws from the trial's xoshiro256** stream, per turn, in order:
action selection (1 draw; epsilon-greedy's random branch a 2nd), step length (Model I with
random steps), Q values of a row created for s' (one per action), relocation (2 per try, then
the heading in Model I), Q values of a row created after relocation. ``vqe.twin`` is this loop
in plain Python, draw for draw. On lattice stores in Model I and the bait world, an untraced
turn finds the cells of s' without computing the observation (``vqe.kernels.polar``), with
the same result.

How it is compiled: the loop is compiled once per (world, store kind) pair (``kernel``), with
both as constants, so the branches of the other worlds and stores are compiled away and Model
II's 2-D observation is unrolled; the agent's position, the random state and the counters live
in local scalars during the call. Each such specialisation is its own function to numba, with
its own name (``loop_name``): numba names a compiled function's machine-code symbol after its
qualified name and a per-process compile counter, so closures of one factory that shared a
name could share a symbol across processes, and a cached caller (``run_site_turns``, inlined
into ``vqe.adapt.compiled.chunk_loop.drive``) linked to one of them could run another
(docs/design.md, "Compiled code and its cache"). Every loop checks on entry that it is called
for the world, store kind, dimensions and actions it was compiled for.

Every step of a turn is written out in the loop: numba wraps a function call, even an
``inline="always"`` one, in reference-count updates of each array it is handed (atomic, ~5 ns
each here; they took 40 % of a Model II turn when the steps were inline functions), so only
the rare steps (relocation, a new row, softmax / roulette) are functions.

Arguments of every entry (the ``kernel(world, kind)`` loops, ``run_site_turns``): ``n``
turns to run; ``world`` WORLD_BUGPOS | WORLD_BAITVIEW; ``wp`` world parameters (layouts
below); ``geo`` (k, 2): Model II action directions (cos, sin) or the bait centres; ``lp``
(alpha, gamma, epsilon, temperature); ``policy`` POLICY_*; the StoreArrays fields in order
(``kind`` first); ``rng`` uint64[4]; ``pos`` float64[3] (x, y, heading in degrees); ``clock``
int64[2] (turn counter t, current row); ``counts`` int64[2] (+= rewards, wall hits); a trace of
the turns, recorded when ``tr_act`` is not empty: obs at the start (T, D), obs where the move
ended (T, D), action, event (+1 reward, -1 wall, 0), row at the start.
Returns the number of turns run: fewer than n when a growing store needs room first.
With ``clock[1] = -1`` the current state's row is looked up (and created) first.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vqe.kernels.index import LIST_SLACK, bucket_coord, list_room, radius_insert
from vqe.kernels.polar import P_MARGIN, POLAR_BINS, U_MARGIN, polar_table, pseudo_angle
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

WORLD_BUGPOS = 0
WORLD_BAITVIEW = 1

POLICY_EGREEDY = 0
POLICY_SOFTMAX = 1
POLICY_ROULETTE = 2
POLICY_CODES = {"egreedy": POLICY_EGREEDY, "softmax": POLICY_SOFTMAX, "roulette": POLICY_ROULETTE}

EVENT_NONE = 0
EVENT_REWARD = 1
EVENT_WALL = -1

# wp layout (one vector for both worlds; vqe.worlds.spec.world_parameters fills it):
# shared; Model II's reward disc radius; Model I / bait world.
(W_ARENA, W_STEP, W_GOAL, W_WALL, W_TERMINAL, W_RADIUS, W_STEP_MIN, W_STEP_MAX, W_RANDOM_STEP,
 W_TURN, W_HALF, W_MOVING, W_MOVING_RADIUS, W_MOVING_PERIOD, W_NORM) = range(15)
N_WORLD_PARAMS = 15

ORIGIN_RADIUS = 2  # vqe.result.ORIGIN_RADIUS
_DEG = math.pi / 180.0


@njit(cache=True, inline="always")
def mod360(v):
    """``v % 360.0`` with Python's float semantics, without the library fmod (~15 ns here)
    for the values the loop produces, |v| < 720: there fmod(v, 360) is v or v - 360, both
    exact (Sterbenz), and Python adds 360 to a negative remainder."""
    if 0.0 < v < 360.0:
        return v
    if -360.0 < v < 0.0:
        return v + 360.0
    if 360.0 < v < 720.0:
        return v - 360.0
    return v % 360.0


@njit(cache=True)
def set_centres(wp, geo, t, centres):
    """Bait centres at turn t: fixed, or (Model I, moving) bait 0 on its circle."""
    for k in range(geo.shape[0]):
        centres[k, 0] = geo[k, 0]
        centres[k, 1] = geo[k, 1]
    if wp[W_MOVING] != 0.0:
        period = int(wp[W_MOVING_PERIOD])
        angle = 2.0 * math.pi * (t % period) / period
        centres[0, 0] = wp[W_MOVING_RADIUS] * math.cos(angle)
        centres[0, 1] = wp[W_MOVING_RADIUS] * math.sin(angle)


@njit(cache=True, inline="always")
def _observe(world, px, py, ph, centres, norm, x):
    """x = the observation at (px, py, heading ph). Model II: (x, y). Model I / bait world: per
    bait, distance / (2 arena sqrt 2) and (angle to the bait - heading + 180) / 360, the angle
    wrapped to [-180, 180) (docs/model.md §3.2)."""
    if world == WORLD_BUGPOS:
        x[0] = px
        x[1] = py
        return
    for k in range(centres.shape[0]):
        dx = centres[k, 0] - px
        dy = centres[k, 1] - py
        x[2 * k] = math.sqrt(dx * dx + dy * dy) / norm
        theta = math.atan2(dy, dx) / _DEG - ph
        x[2 * k + 1] = mod360(theta + 180.0) / 360.0


@njit(cache=True, inline="always")
def _inside(world, x, y, disc_sq, half, centres):
    """Model II: inside the disc at the origin; else inside any square bait (closed sets)."""
    if world == WORLD_BUGPOS:
        return x * x + y * y <= disc_sq
    for k in range(centres.shape[0]):
        if abs(x - centres[k, 0]) <= half and abs(y - centres[k, 1]) <= half:
            return True
    return False


@njit(cache=True, inline="always")
def _relocate(world, arena, disc_sq, half, centres, ph, s0, s1, s2, s3):
    """Uniform in the arena, redrawn while inside a reward area; Model I: uniform heading.
    Returns (x, y, heading, s0, s1, s2, s3)."""
    while True:
        u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        v, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        x = -arena + 2.0 * arena * u
        y = -arena + 2.0 * arena * v
        if not _inside(world, x, y, disc_sq, half, centres):
            break
    if world == WORLD_BAITVIEW:
        u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        ph = 360.0 * u
    return x, y, ph, s0, s1, s2, s3


@njit(cache=True)
def relocate(world, wp, rng, pos, centres):
    """``_relocate`` on arrays, for set-up code: pos (x, y, heading) and rng updated."""
    disc_sq = wp[W_RADIUS] * wp[W_RADIUS]
    pos[0], pos[1], pos[2], rng[0], rng[1], rng[2], rng[3] = _relocate(
        world, wp[W_ARENA], disc_sq, wp[W_HALF], centres, pos[2], rng[0], rng[1], rng[2], rng[3])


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
WORLD_NAMES = {WORLD_BUGPOS: "bugpos", WORLD_BAITVIEW: "baitview"}
KIND_NAMES = {KIND_LATTICE: "lattice", KIND_QBLOCK: "qblock", KIND_SITES: "sites",
              KIND_RADIUS: "radius"}


def loop_name(world, kind, fixed_dim=0, fixed_actions=0):
    """The name of one specialisation, e.g. ``turns_bugpos_sites_d2_a4`` (``d0`` / ``a0``: any
    number of dimensions / actions). Distinct for every specialisation: numba keys a function's
    cache files and its machine-code symbol on this name."""
    return f"turns_{WORLD_NAMES[world]}_{KIND_NAMES[kind]}_d{fixed_dim}_a{fixed_actions}"


def _compile_loop(world, kind, fixed_dim=0, fixed_actions=0):
    """The turn loop for one (world, store kind), both constants of the compiled code, and
    with ``fixed_dim`` > 0 for observations of that many dimensions only, ``fixed_actions`` > 0
    for that many actions only (their loops unrolled). The function gets the name
    ``loop_name(...)`` before numba sees it (see the module docstring).
    """
    name = loop_name(world, kind, fixed_dim, fixed_actions)
    wrong_call = f"{name}: called for another world or store kind"
    wrong_dim = f"{name}: called for another number of observation dimensions"
    wrong_actions = f"{name}: called for another number of actions"

    def turns(n, world_, wp, geo, lp, policy,
              kind_, count, q, visits, lo, inv_w, nlat, keys, table, sites, origin, stage,
              glo, gh, ginv, gdims, gstride, cstart, cand, fill, params,
              rng, pos, clock, counts, tr_obs, tr_next, tr_act, tr_event, tr_row):
        # every compile-time constant checked against the arguments: a mix-up is an error
        if world_ != world or kind_ != kind:
            raise ValueError(wrong_call)
        if ((world == WORLD_BUGPOS and lo.shape[0] != 2)
                or (fixed_dim > 0 and lo.shape[0] != fixed_dim)
                or (world == WORLD_BAITVIEW and lo.shape[0] != 2 * geo.shape[0])):
            raise ValueError(wrong_dim)
        if fixed_actions > 0 and q.shape[1] != fixed_actions:
            raise ValueError(wrong_actions)
        # a constant for Model II and a fixed_dim loop: the loops over dimensions are unrolled
        dim = 2 if world == WORLD_BUGPOS else (fixed_dim if fixed_dim > 0 else lo.shape[0])
        n_actions = fixed_actions if fixed_actions > 0 else q.shape[1]
        arena = wp[W_ARENA]
        step_length = wp[W_STEP]
        alpha, gamma, epsilon, temperature = lp[0], lp[1], lp[2], lp[3]
        terminal = wp[W_TERMINAL] != 0.0
        goal, wall = wp[W_GOAL], wp[W_WALL]
        record = tr_act.shape[0] > 0
        growing = kind == KIND_QBLOCK or kind == KIND_RADIUS
        r_sq, q_init = params[0], params[1]
        # VQE with radius: lists hold the sites within r_list of a bucket; one new site joins
        # at most `touch` of them
        r_list = math.sqrt(r_sq) * LIST_SLACK
        touch = int(params[2]) if kind == KIND_RADIUS else 0
        n_buckets = fill.shape[0] - 1
        n_div = nlat[0]
        x = np.empty(dim)
        coord = np.empty(dim, dtype=np.int64)
        weights = np.empty(n_actions)
        centres = np.empty_like(geo)
        moving = world == WORLD_BAITVIEW and wp[W_MOVING] != 0.0
        random_step = wp[W_RANDOM_STEP] != 0.0
        step_min, step_span = wp[W_STEP_MIN], wp[W_STEP_MAX] - wp[W_STEP_MIN]
        turn_angle = wp[W_TURN]
        half = wp[W_HALF]
        norm = wp[W_NORM]
        period = int(wp[W_MOVING_PERIOD]) if moving else 1
        disc_sq = wp[W_RADIUS] * wp[W_RADIUS]
        # the bait world has two observation dimensions per bait
        n_baits = fixed_dim // 2 if fixed_dim > 0 and world == WORLD_BAITVIEW else geo.shape[0]
        mask = np.uint64(table.shape[0] - 1)
        cached_heading = np.nan
        memo = np.full((16, 3), np.nan)  # (heading, cos, sin) by 30-degree sector
        cos_h = 1.0
        sin_h = 0.0
        # lattice cells without atan2 (vqe.kernels.polar) after a move in Model I and the
        # bait world, when the store is a lattice (n_div > 0: the Q-Table, Q-Block, or a VQE
        # set that forms one) whose angle dimensions share one geometry, and the observation
        # is not traced
        polar = (world == WORLD_BAITVIEW and not record and n_div > 0
                 and (kind == KIND_LATTICE or kind == KIND_QBLOCK or kind == KIND_SITES))
        for k in range(1, n_baits):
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
        inv_norm = 1.0 / norm
        row = clock[1]
        t = clock[0]
        set_centres(wp, geo, t, centres)
        px, py, ph = pos[0], pos[1], pos[2]
        _observe(world, px, py, ph, centres, norm, x)  # the current state's observation
        s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
        rewards = 0
        walls = 0
        done = 0
        a = 0
        event = EVENT_NONE
        reward = 0.0
        moved = False  # a turn waits for the row of s' (its Q update)
        relocated = False  # the agent was just relocated: look up its new state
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

                    # ---- move (docs/model.md §3.1-3.2)
                    if world == WORLD_BUGPOS:
                        nx = px + step_length * geo[a, 0]
                        ny = py + step_length * geo[a, 1]
                    else:
                        if a == 1:
                            ph = mod360(ph - turn_angle)
                        elif a == 2:
                            ph = mod360(ph + turn_angle)
                        length = step_length
                        if random_step:
                            u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
                            length = step_min + step_span * u
                        if ph != cached_heading:
                            # cos and sin of the heading, remembered per 30-degree sector:
                            # turns of +-turn_angle (30 by default) revisit the same headings
                            # (a hit needs the identical value: the numbers are those of
                            # recomputing every turn)
                            cached_heading = ph
                            slot = int(ph * (1.0 / 30.0)) & 15
                            if memo[slot, 0] == ph:
                                cos_h, sin_h = memo[slot, 1], memo[slot, 2]
                            else:
                                cos_h = math.cos(ph * _DEG)
                                sin_h = math.sin(ph * _DEG)
                                memo[slot, 0], memo[slot, 1], memo[slot, 2] = ph, cos_h, sin_h
                        nx = px + length * cos_h
                        ny = py + length * sin_h
                    event = EVENT_NONE
                    reward = 0.0
                    if nx < -arena or nx > arena or ny < -arena or ny > arena:
                        event = EVENT_WALL
                        reward = wall
                        walls += 1
                    else:
                        px = nx
                        py = ny
                        inside = False
                        if world == WORLD_BUGPOS:
                            inside = nx * nx + ny * ny <= disc_sq
                        else:
                            for k in range(n_baits):
                                if (abs(nx - centres[k, 0]) <= half
                                        and abs(ny - centres[k, 1]) <= half):
                                    inside = True
                                    break
                        if inside:
                            event = EVENT_REWARD
                            reward = goal
                            rewards += 1
                    if moving:
                        angle = 2.0 * math.pi * ((t + 1) % period) / period
                        centres[0, 0] = wp[W_MOVING_RADIUS] * math.cos(angle)
                        centres[0, 1] = wp[W_MOVING_RADIUS] * math.sin(angle)
                    moved = True

            # ---- the polar shortcut (vqe.kernels.polar): each bait's cells from u0 and from the
            # pseudo-angle of d turned by minus the heading, when clear of every boundary
            clear = polar and moved
            if clear:
                for k in range(n_baits):
                    dx = centres[k, 0] - px
                    dy = centres[k, 1] - py
                    u0 = (math.sqrt(dx * dx + dy * dy) * inv_norm - lo[2 * k]) * inv_w[2 * k]
                    p = pseudo_angle(dx * cos_h + dy * sin_h, dy * cos_h - dx * sin_h)
                    edge = math.floor(u0 + 0.5)
                    if not (p >= -2.0  # not NaN (the agent on the bait's centre)
                            and (abs(u0 - edge) > U_MARGIN or edge < 1.0
                                 or edge > n_div - 1)):
                        clear = False
                        break
                    b = min(np.uint64((p + 2.0) * p_scale), np.uint64(POLAR_BINS - 1))
                    gap = p - p_bound[b]
                    if not abs(gap) >= P_MARGIN:
                        clear = False
                        break
                    coord[2 * k] = min(max(int(math.floor(u0)), 0), n_div - 1)
                    coord[2 * k + 1] = p_above[b] if gap >= 0.0 else p_below[b]
            # ---- observe (docs/model.md §3.2, as _observe); value store: observation x -> row
            # (docs/model.md §5)
            if clear:
                pass  # the polar shortcut found the cells
            elif world == WORLD_BUGPOS:
                x[0] = px
                x[1] = py
            else:
                for k in range(n_baits):
                    dx = centres[k, 0] - px
                    dy = centres[k, 1] - py
                    x[2 * k] = math.sqrt(dx * dx + dy * dy) / norm
                    theta = math.atan2(dy, dx) / _DEG - ph
                    x[2 * k + 1] = mod360(theta + 180.0) / 360.0
            created = False
            nrow = -1
            if rot_m > 0:
                nrow = lattice_cell(x[0], x[1], ra, rb, rt0, rt1, rot_m, r_margin)
            if nrow >= 0:
                pass  # the turned lattice's cell, certified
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
                    radius_insert(x, nrow, r_list, glo, gh, ginv, gdims, gstride, fill, cstart,
                                  cand)
                    created = True
            if created:
                s0, s1, s2, s3 = _new_row_values(nrow, q, visits, count, q_init,
                                                 s0, s1, s2, s3)
            relocated = False
            if moved:
                # -- Q-learning update (thesis 2.4): no bootstrap on a terminal entry
                moved = False
                target = reward
                if not (terminal and event == EVENT_REWARD):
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
                    px, py, ph, s0, s1, s2, s3 = _relocate(world, arena, disc_sq, half,
                                                           centres, ph, s0, s1, s2, s3)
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
_BUGPOS_SITES = LOOPS[(WORLD_BUGPOS, KIND_SITES, 0, 0)]
_BAITVIEW_SITES = LOOPS[(WORLD_BAITVIEW, KIND_SITES, 0, 0)]
_BUGPOS_SITES_4 = LOOPS[(WORLD_BUGPOS, KIND_SITES, 2, 4)]
_BAITVIEW_SITES_2D_3 = LOOPS[(WORLD_BAITVIEW, KIND_SITES, 2, 3)]


def kernel(world: int, kind: int, dim: int = 0, n_actions: int = 0):
    """The turn loop compiled for (world, store kind) and, where one exists, for observations
    of ``dim`` dimensions and ``n_actions`` actions (arguments: the module docstring). Python
    callers use this: only the loops a process runs get compiled (once per machine, numba's
    cache)."""
    return LOOPS.get((world, kind, dim, n_actions)) or LOOPS[(world, kind, 0, 0)]


@njit(cache=True)
def run_site_turns(n, world, wp, geo, lp, policy, kind, *arrays):
    """The turn loop of a fixed VQE set (KIND_SITES) in either world, for compiled callers
    (``vqe.adapt.compiled.chunk_loop``, whose stores are VQE sets between changes); same
    arguments as the ``kernel`` loops. Compiles the four loops it dispatches to."""
    n_actions = arrays[1].shape[1]  # q
    if world == WORLD_BUGPOS:
        if n_actions == 4:
            return _BUGPOS_SITES_4(n, world, wp, geo, lp, policy, kind, *arrays)
        return _BUGPOS_SITES(n, world, wp, geo, lp, policy, kind, *arrays)
    if arrays[3].shape[0] == 2 and n_actions == 3:  # lo: Model I's 2-D observation
        return _BAITVIEW_SITES_2D_3(n, world, wp, geo, lp, policy, kind, *arrays)
    return _BAITVIEW_SITES(n, world, wp, geo, lp, policy, kind, *arrays)
