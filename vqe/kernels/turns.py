"""The compiled turn loop: every world, every value store, one function.

A turn (SPEC sections 1-3): the agent is in state ``row`` (observed at the end of the previous
turn); it chooses an action (epsilon-greedy, softmax or roulette), moves, is rewarded, observes
s' where the move ended, updates Q(row, a) from s', and, if it entered a reward area, is
relocated and observes again. Draws from the trial's xoshiro256** stream, per turn, in order:
action selection (1 draw; epsilon-greedy's random branch a 2nd), step length (Model I with
random steps), Q values of a row created for s' (one per action), relocation (2 per try, then
the heading in Model I), Q values of a row created after relocation. ``vqe.twin`` is this loop
in plain Python, draw for draw.

Why one long function: numba pays a reference-count round trip (~25 ns here) for every array
handed to a called function, which would dominate a turn of a few tens of nanoseconds, so the
hot path calls only scalar helpers (``vqe.kernels.rng.step``) and is written out inline. The
twin (``vqe.twin``) is the readable version, and the tests hold the two to the same bytes.

Arguments: ``n`` turns to run; ``world`` WORLD_BUGPOS | WORLD_BAITVIEW; ``wp`` world parameters
(layouts below); ``geo`` (k, 2): Model II action directions (cos, sin) or the bait centres;
``lp`` (alpha, gamma, epsilon, temperature); ``policy`` POLICY_*; the StoreArrays fields in
order; ``rng`` uint64[4]; ``pos`` float64[3] (x, y, heading in degrees); ``clock`` int64[2]
(turn counter t, current row); ``counts`` int64[2] (+= rewards, wall hits); a trace of the
turns, recorded when ``tr_act`` is not empty: obs at the start (T, D), obs where the move ended
(T, D), action, event (+1 reward, -1 wall, 0), row at the start.
Returns the number of turns run: fewer than n when a growing store needs room first.
With ``clock[1] = -1`` the current state's row is looked up (and created) first.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vqe.kernels.index import bucket_coord
from vqe.kernels.rng import step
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


@njit(cache=True)
def observe(world, wp, pos, centres, out):
    """Model II: (x, y). Model I / bait world: per bait, distance / (2 arena sqrt 2) and
    (angle to the bait - heading + 180) / 360, the angle wrapped to [-180, 180) (SPEC 3.2)."""
    if world == WORLD_BUGPOS:
        out[0] = pos[0]
        out[1] = pos[1]
        return
    for k in range(centres.shape[0]):
        dx = centres[k, 0] - pos[0]
        dy = centres[k, 1] - pos[1]
        out[2 * k] = math.sqrt(dx * dx + dy * dy) / wp[W_NORM]
        theta = math.atan2(dy, dx) / _DEG - pos[2]
        out[2 * k + 1] = ((theta + 180.0) % 360.0) / 360.0


@njit(cache=True)
def inside_reward(world, wp, x, y, centres):
    """Model II: inside the disc at the origin; else inside any square bait (closed sets)."""
    if world == WORLD_BUGPOS:
        return x * x + y * y <= wp[W_RADIUS] * wp[W_RADIUS]
    half = wp[W_HALF]
    for k in range(centres.shape[0]):
        if abs(x - centres[k, 0]) <= half and abs(y - centres[k, 1]) <= half:
            return True
    return False


@njit(cache=True)
def relocate(world, wp, rng, pos, centres):
    """Uniform in the arena, redrawn while inside a reward area; Model I: uniform heading."""
    arena = wp[W_ARENA]
    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
    while True:
        u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        v, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        x = -arena + 2.0 * arena * u
        y = -arena + 2.0 * arena * v
        if not inside_reward(world, wp, x, y, centres):
            break
    pos[0] = x
    pos[1] = y
    if world == WORLD_BAITVIEW:
        u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        pos[2] = 360.0 * u
    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3


@njit(cache=True)
def run_turns(n, world, wp, geo, lp, policy,
              kind, count, q, visits, lo, inv_w, nlat, keys, table, sites, origin, stage,
              glo, gh, ginv, gdims, gstride, head, nxt, cstart, cand, params,
              rng, pos, clock, counts, tr_obs, tr_next, tr_act, tr_event, tr_row):
    dim = lo.shape[0]
    n_actions = q.shape[1]
    arena = wp[W_ARENA]
    alpha, gamma, epsilon, temperature = lp[0], lp[1], lp[2], lp[3]
    terminal = wp[W_TERMINAL] != 0.0
    record = tr_act.shape[0] > 0
    growing = kind == KIND_QBLOCK or kind == KIND_RADIUS
    r_sq, q_init = params[0], params[1]
    n_div = nlat[0]
    hmin = np.inf
    for d in range(dim):
        hmin = min(hmin, gh[d])
    x = np.empty(dim)
    coord = np.empty(dim, dtype=np.int64)
    off = np.empty(dim, dtype=np.int64)
    acc = np.empty(dim, dtype=np.int64)
    partial = np.empty(dim + 1)
    weights = np.empty(n_actions)
    centres = np.empty_like(geo)
    moving = wp[W_MOVING] != 0.0
    n_baits = geo.shape[0]
    half = wp[W_HALF]
    norm = wp[W_NORM]
    period = int(wp[W_MOVING_PERIOD]) if moving else 1
    disc_sq = wp[W_RADIUS] * wp[W_RADIUS] if world == WORLD_BUGPOS else 0.0
    cached_heading = np.nan
    cos_h = 1.0
    sin_h = 0.0
    row = clock[1]
    t = clock[0]
    set_centres(wp, geo, t, centres)
    observe(world, wp, pos, centres, x)  # the current state's observation
    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
    done = 0
    init = row < 0  # the current state's row is not known yet: look it up, run no turn
    while init or done < n:
        if growing:
            c_next = count[0] + 2
            if c_next > q.shape[0] or (kind == KIND_QBLOCK and 2 * c_next > table.shape[0]):
                break
        event = EVENT_NONE
        reward = 0.0
        a = 0
        if not init:
            if record:
                for d in range(dim):
                    tr_obs[done, d] = x[d]

            # ---- action selection (thesis 2.5)
            u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
            if policy == POLICY_EGREEDY:
                if u < epsilon:
                    u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
                    a = min(int(u * n_actions), n_actions - 1)
                else:
                    for b in range(1, n_actions):
                        if q[row, b] > q[row, a]:
                            a = b
            else:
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
                    a = min(int(u * n_actions), n_actions - 1)
                else:
                    target = u * total
                    cum = 0.0
                    a = n_actions - 1
                    for b in range(n_actions):
                        cum += weights[b]
                        if target < cum:
                            a = b
                            break

            # ---- move (SPEC 3.1, 3.2)
            if world == WORLD_BUGPOS:
                nx = pos[0] + wp[W_STEP] * geo[a, 0]
                ny = pos[1] + wp[W_STEP] * geo[a, 1]
            else:
                if a == 1:
                    pos[2] = (pos[2] - wp[W_TURN]) % 360.0
                elif a == 2:
                    pos[2] = (pos[2] + wp[W_TURN]) % 360.0
                length = wp[W_STEP]
                if wp[W_RANDOM_STEP] != 0.0:
                    u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
                    length = wp[W_STEP_MIN] + (wp[W_STEP_MAX] - wp[W_STEP_MIN]) * u
                if pos[2] != cached_heading:  # same values as recomputing every turn
                    cached_heading = pos[2]
                    cos_h = math.cos(cached_heading * _DEG)
                    sin_h = math.sin(cached_heading * _DEG)
                nx = pos[0] + length * cos_h
                ny = pos[1] + length * sin_h
            if nx < -arena or nx > arena or ny < -arena or ny > arena:
                event = EVENT_WALL
                reward = wp[W_WALL]
                counts[1] += 1
            else:
                pos[0] = nx
                pos[1] = ny
                inside = False
                if world == WORLD_BUGPOS:
                    inside = nx * nx + ny * ny <= disc_sq
                else:
                    for k in range(n_baits):
                        if abs(nx - centres[k, 0]) <= half and abs(ny - centres[k, 1]) <= half:
                            inside = True
                            break
                if inside:
                    event = EVENT_REWARD
                    reward = wp[W_GOAL]
                    counts[0] += 1
            if moving:
                angle = 2.0 * math.pi * ((t + 1) % period) / period
                centres[0, 0] = wp[W_MOVING_RADIUS] * math.cos(angle)
                centres[0, 1] = wp[W_MOVING_RADIUS] * math.sin(angle)

        # ---- observe s' (phase 0), and after a relocation the next state (phase 1)
        nrow = -1
        for phase in range(2):
            if phase == 1:
                if init or event != EVENT_REWARD:
                    break
                rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
                relocate(world, wp, rng, pos, centres)
                s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
            if world == WORLD_BUGPOS:
                x[0] = pos[0]
                x[1] = pos[1]
            else:
                for k in range(n_baits):
                    dx = centres[k, 0] - pos[0]
                    dy = centres[k, 1] - pos[1]
                    x[2 * k] = math.sqrt(dx * dx + dy * dy) / norm
                    theta = math.atan2(dy, dx) / _DEG - pos[2]
                    x[2 * k + 1] = ((theta + 180.0) % 360.0) / 360.0

            # -- value store: observation x -> row (SPEC section 4)
            created = False
            if kind == KIND_LATTICE or kind == KIND_QBLOCK:
                nrow = 0
                mult = 1
                for d in range(dim):
                    # truncation equals floor here: negative values clamp to 0 either way
                    c = min(max(int((x[d] - lo[d]) * inv_w[d]), 0), n_div - 1)
                    coord[d] = c
                    nrow += c * mult
                    mult *= n_div
                if kind == KIND_QBLOCK:
                    h = np.uint64(0)
                    for d in range(dim):
                        h = hash_step(h, coord[d])
                    mask = np.uint64(table.shape[0] - 1)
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
                cell = 0
                for d in range(dim):
                    cell += bucket_coord(x[d], glo[d], ginv[d], gdims[d]) * gstride[d]
                best = np.inf
                for m in range(cstart[cell], cstart[cell + 1]):
                    j = cand[m]
                    dist = 0.0
                    for d in range(dim):
                        diff = x[d] - sites[j, d]
                        dist += diff * diff
                    if dist < best:
                        best = dist
                        nrow = j
            else:
                # linked-bucket search outward from x's bucket, own bucket first (offsets
                # 0, -1, +1, -2, ...), pruning buckets farther than the best so far; buckets
                # are >= radius wide, so one ring decides whether a site lies within radius.
                for d in range(dim):
                    coord[d] = bucket_coord(x[d], glo[d], ginv[d], gdims[d])
                best = np.inf
                nrow = -1
                ring = 1
                while True:
                    level = 0
                    off[0] = -1
                    partial[0] = 0.0
                    while level >= 0:
                        off[level] += 1
                        if off[level] > 2 * ring:
                            level -= 1
                            continue
                        o = (off[level] + 1) // 2
                        if off[level] % 2 == 1:
                            o = -o
                        c = coord[level] + o
                        if c < 0 or c >= gdims[level]:
                            continue
                        gap = 0.0
                        if o < 0:
                            gap = max(0.0, x[level] - (glo[level] + (c + 1) * gh[level]))
                        elif o > 0:
                            gap = max(0.0, (glo[level] + c * gh[level]) - x[level])
                        p = partial[level] + gap * gap
                        if p > best:
                            continue
                        cell = c * gstride[level] + (acc[level - 1] if level > 0 else 0)
                        if level < dim - 1:
                            acc[level] = cell
                            partial[level + 1] = p
                            level += 1
                            off[level] = -1
                            continue
                        j = head[cell]
                        while j >= 0:
                            dist = 0.0
                            for d in range(dim):
                                diff = x[d] - sites[j, d]
                                dist += diff * diff
                            if dist < best or (dist == best and j < nrow):
                                best = dist
                                nrow = j
                            j = nxt[j]
                    covered = ring * hmin * (1.0 - 1e-9)
                    if nrow >= 0 and best <= covered * covered:
                        break
                    if covered * covered >= r_sq:
                        break
                    ring += 1
                if nrow < 0 or best > r_sq:
                    nrow = count[0]
                    for d in range(dim):
                        sites[nrow, d] = x[d]
                    origin[nrow] = ORIGIN_RADIUS
                    stage[nrow] = 0
                    cell = 0
                    for d in range(dim):
                        cell += bucket_coord(x[d], glo[d], ginv[d], gdims[d]) * gstride[d]
                    # append to the bucket's list (indices grow, so the list stays sorted)
                    nxt[nrow] = -1
                    j = head[cell]
                    if j < 0:
                        head[cell] = nrow
                    else:
                        while nxt[j] >= 0:
                            j = nxt[j]
                        nxt[j] = nrow
                    created = True
            if created:
                for b in range(n_actions):
                    u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
                    q[nrow, b] = u * q_init
                visits[nrow] = 0
                count[0] = nrow + 1

            if phase == 0 and not init:
                # -- Q-learning update (thesis 2.4): no bootstrap on a terminal entry
                target = reward
                if not (terminal and event == EVENT_REWARD):
                    top = q[nrow, 0]
                    for b in range(1, n_actions):
                        top = max(top, q[nrow, b])
                    target += gamma * top
                q[row, a] += alpha * (target - q[row, a])
                visits[row] += 1
                if record:
                    for d in range(dim):
                        tr_next[done, d] = x[d]
                    tr_act[done] = a
                    tr_event[done] = event
                    tr_row[done] = row
        row = nrow
        if init:
            init = False
            continue
        t += 1
        done += 1
    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
    clock[0] = t
    clock[1] = row
    return done
