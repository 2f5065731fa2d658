"""The episodic agent's state packed into two arrays, so a compiled step takes few arguments.

numba checks and unboxes every array argument of a call from Python (a large share of a
microsecond each), so the agent's step (vqe.kernels.agent_step) takes one float64 buffer
``f`` and one int64 buffer ``i`` (plus the observation) instead of a StoreArrays' twenty
arrays. ``i[:HEADER]`` holds the sizes and the offsets of every part; each part is a view of
its buffer, rebuilt in the compiled step by :func:`fpart` / :func:`ipart`:

- f: q (rows, A), sites (rows, D), lo, inv_w, glo, gh, ginv (D each), params (the store's),
  learner (alpha, gamma, epsilon), box low, box high (D each), and scratch: the unit-box point
  (D) and Q values (A);
- i: count (1), visits (rows), n (1), keys (rows, key width: D for Q-Block, 1 + D for tiles),
  table, gdims, gstride (D each), cstart, cand, fill, origin, stage (rows), the xoshiro256**
  state (4, its bits), the current rows and the next ones (``max(1, tilings)`` each), scratch
  keys (1 + D), and the
  agent's scalars (``AGENT_*``).

:func:`pack` builds the buffers from a StoreArrays, :func:`unpack` gives a StoreArrays (copies)
back, for snapshots and for growing a store (vqe.agent: unpack, ``vqe.stores.grow``, pack).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vqe.kernels.stores import DERIVED_FIELDS, StoreArrays, param_vector

# i[0:HEADER]: sizes, then the offset of every part (f parts index f, i parts index i)
(H_KIND, H_DIM, H_ACT, H_ROWS, H_KEYW, H_SLOTS, H_NCAND, H_NCSTART, H_NFILL, H_NPARAMS,
 H_TILINGS) = range(11)
F_PARTS = ("q", "sites", "lo", "inv_w", "glo", "gh", "ginv", "params", "learner", "low",
           "high", "u", "qv")
I_PARTS = ("count", "visits", "n", "keys", "table", "gdims", "gstride", "cstart", "cand",
           "fill", "origin", "stage", "rng", "rows", "next", "key", "agent")
OFF_F = 11
OFF_I = OFF_F + len(F_PARTS)
HEADER = OFF_I + len(I_PARTS)
FO = {name: OFF_F + k for k, name in enumerate(F_PARTS)}  # i[FO[name]]: offset into f
IO = {name: OFF_I + k for k, name in enumerate(I_PARTS)}  # i[IO[name]]: offset into i
# the agent's scalars at i[i[IO["agent"]] + AGENT_*]
AGENT_ACTION = 0  # the action chosen for the current state
AGENT_CLIPPED = 1  # observations clipped since the last begin
AGENT_NROWS = 2  # current rows held (1, or the tilings)
AGENT_STEPS = 3  # steps updated since the trial began
N_AGENT = 4

(F_Q, F_SITES, F_LO, F_INVW, F_GLO, F_GH, F_GINV, F_PARAMS, F_LEARNER, F_LOW, F_HIGH, F_U,
 F_QV) = (FO[n] for n in F_PARTS)
(I_COUNT, I_VISITS, I_N, I_KEYS, I_TABLE, I_GDIMS, I_GSTRIDE, I_CSTART, I_CAND, I_FILL,
 I_ORIGIN, I_STAGE, I_RNG, I_ROWS, I_NEXT, I_KEY, I_AGENT) = (IO[n] for n in I_PARTS)


def pack(st: StoreArrays, learner, low, high, rng: np.ndarray, tilings: int = 0,
         agent: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(f, i) holding the store ``st``, the learner (alpha, gamma, epsilon), the observation
    box, the random state and the agent's scalars (zeros unless ``agent`` is given)."""
    dim = st.lo.shape[0]
    n_actions = st.q.shape[1]
    keyw = st.keys.shape[1]
    params = param_vector(st.params)
    parts_f = {"q": st.q, "sites": st.sites, "lo": st.lo, "inv_w": st.inv_w, "glo": st.glo,
               "gh": st.gh, "ginv": st.ginv, "params": params,
               "learner": np.asarray(learner, np.float64), "low": np.asarray(low, np.float64),
               "high": np.asarray(high, np.float64), "u": np.zeros(dim),
               "qv": np.zeros(n_actions)}
    parts_i = {"count": st.count, "visits": st.visits, "n": st.n, "keys": st.keys,
               "table": st.table, "gdims": st.gdims, "gstride": st.gstride,
               "cstart": st.cstart, "cand": st.cand, "fill": st.fill, "origin": st.origin,
               "stage": st.stage, "rng": np.asarray(rng, np.uint64).view(np.int64),
               "rows": np.zeros(max(1, tilings)), "next": np.zeros(max(1, tilings)),
               "key": np.zeros(keyw),
               "agent": np.zeros(N_AGENT) if agent is None else agent}
    i = np.zeros(HEADER, dtype=np.int64)
    i[[H_KIND, H_DIM, H_ACT, H_ROWS, H_KEYW, H_SLOTS, H_NCAND, H_NCSTART, H_NFILL, H_NPARAMS,
       H_TILINGS]] = (st.kind, dim, n_actions, st.q.shape[0], keyw, st.table.shape[0],
                      st.cand.shape[0], st.cstart.shape[0], st.fill.shape[0],
                      params.shape[0], tilings)
    at = 0
    for name in F_PARTS:
        i[FO[name]] = at
        at += parts_f[name].size
    f = np.empty(at)
    for name in F_PARTS:
        f[i[FO[name]]: i[FO[name]] + parts_f[name].size] = parts_f[name].reshape(-1)
    at = HEADER
    for name in I_PARTS:
        i[IO[name]] = at
        at += parts_i[name].size
    out = np.empty(at, dtype=np.int64)
    out[:HEADER] = i
    for name in I_PARTS:
        out[i[IO[name]]: i[IO[name]] + parts_i[name].size] = parts_i[name].reshape(-1)
    return f, out


def fview(f: np.ndarray, i: np.ndarray, name: str) -> np.ndarray:
    """The part ``name`` of f as a view (Python side)."""
    at = int(i[FO[name]])
    nxt = F_PARTS.index(name) + 1
    end = int(i[FO[F_PARTS[nxt]]]) if nxt < len(F_PARTS) else f.shape[0]
    return f[at:end]


def iview(i: np.ndarray, name: str) -> np.ndarray:
    """The part ``name`` of i as a view (Python side)."""
    at = int(i[IO[name]])
    nxt = I_PARTS.index(name) + 1
    end = int(i[IO[I_PARTS[nxt]]]) if nxt < len(I_PARTS) else i.shape[0]
    return i[at:end]


def unpack(f: np.ndarray, i: np.ndarray, kind_dtypes: StoreArrays) -> StoreArrays:
    """A StoreArrays (copies) of the packed store; ``kind_dtypes``: a store of the same kind
    whose arrays give each field's dtype and trailing shape."""
    fields = {}
    for name, like in kind_dtypes._asdict().items():
        if name == "kind":
            fields[name] = int(i[H_KIND])
            continue
        if name == "params" and not isinstance(like, np.ndarray):
            fields[name] = like  # a named record (vqe.kernels.stores): constants, packed as read
            continue
        if name in DERIVED_FIELDS:  # lookup aids (Model I's polar table): not packed
            fields[name] = np.zeros((0,) * like.ndim, like.dtype)
            continue
        flat = fview(f, i, name) if name in F_PARTS else iview(i, name)
        shape = (-1, *like.shape[1:]) if like.ndim > 1 else (-1,)
        fields[name] = flat.reshape(shape).astype(like.dtype)
    return StoreArrays(**fields)


def rng_state(i: np.ndarray) -> np.ndarray:
    """The packed xoshiro256** state (a uint64[4] copy)."""
    return iview(i, "rng").view(np.uint64).copy()


@njit(cache=True, inline="always")
def fpart(f, i, slot, size):
    """A view of ``size`` float64 values at the offset ``i[slot]``."""
    at = i[slot]
    return f[at: at + size]


@njit(cache=True, inline="always")
def ipart(i, slot, size):
    """A view of ``size`` int64 values at the offset ``i[slot]``."""
    at = i[slot]
    return i[at: at + size]
