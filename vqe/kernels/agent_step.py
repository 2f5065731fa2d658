"""The episodic agent's step, compiled: observe, look up, update, select, in one call.

:func:`agent_step` does, on the packed agent (vqe.kernels.packing), exactly what
``vqe.episodes.ReferenceAgent`` does in plain Python (the semantics: vqe.episodes), so that a
Python loop around ``env.step`` pays one compiled call per step:

- ``MODE_BEGIN``: observe (clip, count, scale to the unit box), look up the current rows,
  select the action (epsilon-greedy: one draw, a second on the random branch; ties to the
  lowest action).
- ``MODE_STEP``: observe the step's observation; unless terminated, look up its rows and
  bootstrap ``r + gamma max_b Q(s', b)``, else the target is r; update Q(s, a) (tiles: every
  tiling's row, vqe.stores.tiles); then, unless terminated or truncated, the new rows are
  current and the next action is selected.
- ``MODE_UPDATE``: as MODE_STEP without the selection (``vqe.agent.Agent.update``): the new
  rows are current.
- ``MODE_SET``: observe and look up the current rows, the action is ``action`` (no draw).

Returns the action, ``DONE`` (-1) when the episode ended, or ``NEED_ROOM`` (-2), before
anything changed, when a growing store (Q-Block, radius) must grow first (the caller grows and
calls again).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.kernels.index import list_room
from vqe.kernels.lookup import lattice_row, qblock_row, radius_row, sites_row, tiles_rows
from vqe.kernels.packing import (
    AGENT_ACTION,
    AGENT_CLIPPED,
    AGENT_NROWS,
    AGENT_STEPS,
    F_GH,
    F_GINV,
    F_GLO,
    F_HIGH,
    F_INVW,
    F_LEARNER,
    F_LO,
    F_LOW,
    F_PARAMS,
    F_Q,
    F_QV,
    F_SITES,
    F_U,
    H_ACT,
    H_DIM,
    H_KEYW,
    H_KIND,
    H_NCAND,
    H_NCSTART,
    H_NFILL,
    H_NPARAMS,
    H_ROWS,
    H_SLOTS,
    H_TILINGS,
    I_AGENT,
    I_CAND,
    I_COUNT,
    I_CSTART,
    I_FILL,
    I_GDIMS,
    I_GSTRIDE,
    I_KEY,
    I_KEYS,
    I_N,
    I_NEXT,
    I_ORIGIN,
    I_RNG,
    I_ROWS,
    I_STAGE,
    I_TABLE,
    I_VISITS,
    N_AGENT,
    fpart,
    ipart,
)
from vqe.kernels.rng import step as draw
from vqe.kernels.stores import KIND_LATTICE, KIND_QBLOCK, KIND_RADIUS, KIND_SITES

KIND_TILES = 4  # vqe.stores.tiles.KIND_TILES
MODE_BEGIN = 0
MODE_STEP = 1
MODE_UPDATE = 2
MODE_SET = 3
DONE = -1
NEED_ROOM = -2


@njit(cache=True)
def _look_up(kind, f, i, u, rows):
    """The rows of the unit-box point u into ``rows`` (creating where the store does);
    returns how many (1, or the tilings)."""
    dim = i[H_DIM]
    n_act = i[H_ACT]
    cap = i[H_ROWS]
    q = fpart(f, i, F_Q, cap * n_act).reshape((cap, n_act))
    count = ipart(i, I_COUNT, 1)
    params = fpart(f, i, F_PARAMS, i[H_NPARAMS])
    rng = ipart(i, I_RNG, 4).view(np.uint64)
    if kind == KIND_LATTICE:
        rows[0] = lattice_row(u, fpart(f, i, F_LO, dim), fpart(f, i, F_INVW, dim),
                              ipart(i, I_N, 1)[0])
        return 1
    visits = ipart(i, I_VISITS, cap)
    keyw = i[H_KEYW]
    if kind == KIND_QBLOCK:
        rows[0] = qblock_row(u, fpart(f, i, F_LO, dim), fpart(f, i, F_INVW, dim),
                             ipart(i, I_N, 1)[0], ipart(i, I_KEYS, cap * keyw).reshape(
                                 (cap, keyw)), ipart(i, I_TABLE, i[H_SLOTS]), count, q,
                             visits, params[1], rng, ipart(i, I_KEY, keyw))
        return 1
    if kind == KIND_SITES:
        sites = fpart(f, i, F_SITES, cap * dim).reshape((cap, dim))
        rows[0] = sites_row(u, sites, fpart(f, i, F_GLO, dim), fpart(f, i, F_GINV, dim),
                            ipart(i, I_GDIMS, dim), ipart(i, I_GSTRIDE, dim),
                            ipart(i, I_CSTART, i[H_NCSTART]), ipart(i, I_CAND, i[H_NCAND]))
        return 1
    if kind == KIND_RADIUS:
        sites = fpart(f, i, F_SITES, cap * dim).reshape((cap, dim))
        rows[0] = radius_row(u, sites, ipart(i, I_ORIGIN, cap), ipart(i, I_STAGE, cap),
                             fpart(f, i, F_GLO, dim), fpart(f, i, F_GH, dim),
                             fpart(f, i, F_GINV, dim), ipart(i, I_GDIMS, dim),
                             ipart(i, I_GSTRIDE, dim), ipart(i, I_CSTART, i[H_NCSTART]),
                             ipart(i, I_CAND, i[H_NCAND]), ipart(i, I_FILL, i[H_NFILL]),
                             count, q, visits, params[0], params[1], rng)
        return 1
    tilings = i[H_TILINGS]
    tiles_rows(u, ipart(i, I_N, 1)[0], tilings, ipart(i, I_KEYS, cap * keyw).reshape(
        (cap, keyw)), ipart(i, I_TABLE, i[H_SLOTS]), count, q, visits, params[1], rng,
        ipart(i, I_KEY, keyw), rows)
    return tilings


@njit(cache=True)
def _room(kind, f, i):
    """Whether a growing store has room for the row one lookup may create."""
    if kind != KIND_QBLOCK and kind != KIND_RADIUS:
        return True
    c = ipart(i, I_COUNT, 1)[0] + 1
    if c > i[H_ROWS]:
        return False
    if kind == KIND_QBLOCK:
        return 2 * c <= i[H_SLOTS]
    nfill = i[H_NFILL]
    fill = ipart(i, I_FILL, nfill)
    cstart = ipart(i, I_CSTART, i[H_NCSTART])
    touch = np.int64(fpart(f, i, F_PARAMS, i[H_NPARAMS])[2])
    return cstart[nfill - 1] + list_room(fill[nfill - 1], touch) <= i[H_NCAND]


@njit(cache=True)
def _values(q, rows, nrows, out):
    """Q(s, b) for every action b: the row's values, or the sum over the tilings' rows."""
    for b in range(out.shape[0]):
        total = 0.0 if nrows > 1 else q[rows[0], b]
        if nrows > 1:
            for t in range(nrows):
                total += q[rows[t], b]
        out[b] = total


@njit(cache=True)
def agent_step(f, i, obs, reward, terminated, truncated, mode, action):
    """One call of the episodic agent (module docstring); ``obs`` a 1-D array of the
    observation (any float dtype)."""
    kind = i[H_KIND]
    dim = i[H_DIM]
    n_act = i[H_ACT]
    cap = i[H_ROWS]
    look = not (mode == MODE_STEP or mode == MODE_UPDATE) or not terminated
    if look and not _room(kind, f, i):
        return NEED_ROOM
    agent = ipart(i, I_AGENT, N_AGENT)
    tilings = max(1, i[H_TILINGS])
    rows = ipart(i, I_ROWS, tilings)
    q = fpart(f, i, F_Q, cap * n_act).reshape((cap, n_act))
    qv = fpart(f, i, F_QV, n_act)
    learner = fpart(f, i, F_LEARNER, 3)
    # ---- observe: clip to the box (counted), scale to the unit box
    low = fpart(f, i, F_LOW, dim)
    high = fpart(f, i, F_HIGH, dim)
    u = fpart(f, i, F_U, dim)
    clipped = False
    for d in range(dim):
        x = np.float64(obs[d])
        if x != x:
            raise ValueError("observation coordinate is NaN")
        if x < low[d]:
            x = low[d]
            clipped = True
        elif x > high[d]:
            x = high[d]
            clipped = True
        u[d] = (x - low[d]) / (high[d] - low[d])
    if clipped:
        agent[AGENT_CLIPPED] += 1
    if mode == MODE_BEGIN or mode == MODE_SET:
        agent[AGENT_NROWS] = _look_up(kind, f, i, u, rows)
        if mode == MODE_SET:
            agent[AGENT_ACTION] = action
            return action
    else:
        # ---- the target: no bootstrap from a terminal state; truncation bootstraps
        a = agent[AGENT_ACTION]
        nrows = agent[AGENT_NROWS]
        _values(q, rows, nrows, qv)
        q_sa = qv[a]
        target = reward
        m = 0
        key_rows = ipart(i, I_NEXT, tilings)  # the new rows: the update needs the current
        if not terminated:
            m = _look_up(kind, f, i, u, key_rows)
            _values(q, key_rows, m, qv)
            top = qv[0]
            for b in range(1, n_act):
                top = max(top, qv[b])
            target = reward + learner[1] * top
        alpha = learner[0]
        if nrows == 1:
            r = rows[0]
            q[r, a] += alpha * (target - q[r, a])
            ipart(i, I_VISITS, cap)[r] += 1
        else:
            delta = (alpha / nrows) * (target - q_sa)
            visits = ipart(i, I_VISITS, cap)
            for t in range(nrows):
                q[rows[t], a] += delta
                visits[rows[t]] += 1
        agent[AGENT_STEPS] += 1
        if mode == MODE_STEP and (terminated or truncated):
            return DONE
        if terminated:  # MODE_UPDATE at a terminal state: nothing is current
            return DONE
        for t in range(m):
            rows[t] = key_rows[t]
        agent[AGENT_NROWS] = m
        if mode == MODE_UPDATE:
            return DONE if truncated else 0
    # ---- select: epsilon-greedy, ties to the lowest action
    _values(q, rows, agent[AGENT_NROWS], qv)
    rng = ipart(i, I_RNG, 4).view(np.uint64)
    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
    v, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
    a = 0
    if v < learner[2]:
        w, s0, s1, s2, s3 = draw(s0, s1, s2, s3)
        a = min(int(w * n_act), n_act - 1)
    else:
        best = qv[0]
        for b in range(1, n_act):
            if qv[b] > best:
                best = qv[b]
                a = b
    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
    agent[AGENT_ACTION] = a
    return a
