"""State transition vectors (STVs) from a per-turn trace (thesis 6.2-6.3, docs/model.md §6.2).

An STV is a maximal run of consecutive turns taken with the same action: it goes from the
observation at the run's first turn (``start``) to the observation its last turn ended in
(``end``). A run ends when the action changes or when the turn enters a reward area (the agent
is then relocated, which ends the *path*). Which runs are kept is the ``scope``:

- ``"final"``: only the run that entered the reward area (the straight approach the thesis
  draws in Fig. 6.2, "a distance that entered from the position of the agent to the
  reward-area");
- ``"path"``: every run of a path that ended in the reward area.

Wall hits do not end a run (the move is cancelled but the action is unchanged). On an episodic
task (:func:`episode_stvs`, vqe.adapt.episodic) the path is the episode: a run ends when the
action changes or the episode ends, never spanning two episodes. Runs may span
chunks: :class:`StvExtractor` keeps the open run (and, for ``"path"``, the runs of the open path)
between calls, so that feeding a trace in chunks gives exactly the STVs of feeding it whole.
Work is O(T) numpy per chunk, done by the runner between kernel chunks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from vqe.config import STV_SCOPES

EVENT_REWARD = 1  # trace ``event``: +1 entered a reward area, -1 hit the wall, 0 otherwise
EVENT_WALL = -1


@dataclass
class Stvs:
    """A batch of K STVs, in the order their runs ended.

    start, end: (K, D) float64 observations (observation units) at the run's first turn and
    after its last turn (inside the reward area for a final run, before relocation);
    action: (K,) int64; start_row: (K,) int64 state (row of the site set in force) at the first
    turn, -1 if that row was removed since; end_row: (K,) int64 state at the turn after the run,
    -1 when the run entered the reward area (its end state is the reward area, not a row);
    length: (K,) int64 turns in the run (>= 1); turn: (K,) int64 global index of the run's last
    turn (0-based, counted from the first turn fed); final: (K,) bool, the run entered the
    reward area.
    """

    start: np.ndarray
    end: np.ndarray
    action: np.ndarray
    start_row: np.ndarray
    end_row: np.ndarray
    length: np.ndarray
    turn: np.ndarray
    final: np.ndarray

    FIELDS = ("start", "end", "action", "start_row", "end_row", "length", "turn", "final")

    def __len__(self) -> int:
        return int(self.action.shape[0])

    @classmethod
    def empty(cls, dim: int) -> Stvs:
        z = np.zeros(0, np.int64)
        return cls(np.zeros((0, dim)), np.zeros((0, dim)), z, z.copy(), z.copy(), z.copy(),
                   z.copy(), np.zeros(0, bool))

    def take(self, idx) -> Stvs:
        """The STVs selected by an index array or boolean mask (copies)."""
        return Stvs(*(getattr(self, f)[idx] for f in self.FIELDS))

    @staticmethod
    def concat(parts: list[Stvs]) -> Stvs:
        return Stvs(*(np.concatenate([getattr(p, f) for p in parts]) for f in Stvs.FIELDS))

    def equals(self, other: Stvs) -> bool:
        return all(np.array_equal(getattr(self, f), getattr(other, f)) for f in self.FIELDS)


@njit(cache=True)
def _run_bounds(action, event):
    """(first turn, last turn) of each maximal run: a run ends where the action changes or
    after a turn that entered a reward area. One pass, O(T)."""
    t = action.shape[0]
    s = np.empty(t, np.int64)
    e = np.empty(t, np.int64)
    k = 0
    s[0] = 0
    for i in range(1, t):
        if action[i] != action[i - 1] or event[i - 1] == EVENT_REWARD:
            e[k] = i - 1
            k += 1
            s[k] = i
    e[k] = t - 1
    return s[: k + 1], e[: k + 1]


class StvExtractor:
    """Chunk-by-chunk STV extraction with a carry-over of the open run (and open path).

    ``feed`` takes one chunk of the per-turn trace and returns the STVs completed in it.
    ``remap_rows`` must be called when the runner replaces the site set, so that carried
    ``start_row`` / ``end_row`` values keep naming the same states (or -1 once removed).
    """

    def __init__(self, dim: int, scope: str = "final"):
        if scope not in STV_SCOPES:
            raise ValueError(f"stv scope {scope!r}: allowed {' | '.join(STV_SCOPES)}")
        self.dim, self.scope = int(dim), scope
        self.turns = 0  # global index of the next turn to be fed
        self._open: Stvs | None = None  # the run still open at the end of the last chunk
        self._path = Stvs.empty(self.dim)  # "path" scope: closed runs of the open path

    def feed(self, obs, next_obs, action, event, row) -> Stvs:
        """STVs whose runs were completed by this chunk (see :class:`Stvs` for the fields).

        obs, next_obs: (T, D) float64; action: (T,) int; event: (T,) int8 (+1 reward, -1 wall,
        0); row: (T,) int state at the start of each turn.
        """
        obs = np.asarray(obs, np.float64).reshape(-1, self.dim)
        next_obs = np.asarray(next_obs, np.float64).reshape(-1, self.dim)
        action = np.asarray(action, np.int64)
        event = np.asarray(event)
        row = np.asarray(row, np.int64)
        t = action.shape[0]
        if t == 0:
            return Stvs.empty(self.dim)
        s, e = _run_bounds(action, event.astype(np.int8, copy=False))
        nxt = np.minimum(e + 1, t - 1)
        reward = event[e] == EVENT_REWARD
        end_row = np.where((e + 1 < t) & ~reward, row[nxt], -1)
        runs = Stvs(obs[s], next_obs[e], action[s], row[s], end_row, e - s + 1,
                    self.turns + e, reward)
        parts = []
        if self._open is not None:
            o = self._open
            if action[0] == o.action[0]:  # the open run goes on into this chunk
                runs.start[0], runs.start_row[0] = o.start[0], o.start_row[0]
                runs.length[0] += o.length[0]
            else:  # the open run ended at the chunk boundary
                o.end_row[0] = row[0]
                parts.append(o)
        parts.append(runs)
        runs = Stvs.concat(parts)
        self._open = None
        if not runs.final[-1]:  # the last run may continue into the next chunk
            self._open = runs.take(slice(len(runs) - 1, None))
            runs = runs.take(slice(0, len(runs) - 1))
        self.turns += t
        if self.scope == "final":
            return runs.take(runs.final)
        done = np.flatnonzero(runs.final)
        if done.size == 0:
            self._path = Stvs.concat([self._path, runs])
            return Stvs.empty(self.dim)
        cut = int(done[-1]) + 1
        out = Stvs.concat([self._path, runs.take(slice(0, cut))])
        self._path = runs.take(slice(cut, None))
        return out

    def remap_rows(self, old_to_new: np.ndarray) -> None:
        """Rename carried rows after a site-set change; ``old_to_new[i]`` is -1 for removed."""
        old_to_new = np.asarray(old_to_new, np.int64)

        def rename(v: np.ndarray) -> np.ndarray:
            return np.where(v >= 0, old_to_new[np.maximum(v, 0)], -1)

        for part in (self._open, self._path):
            if part is not None and len(part):
                part.start_row = rename(part.start_row)
                part.end_row = rename(part.end_row)


def episode_stvs(obs, next_obs, action, row, turn0: int = 0) -> Stvs:
    """The STVs of one whole episode of an episodic task (docs/model.md §6.11): every maximal
    run of consecutive steps with one action, in order; the episode's end ends the last run
    (``final``, the run that ended the episode, as the run that entered the reward area is in
    the thesis's worlds).

    obs, next_obs: (T, D) float64 unit-box observations at each step's start and after it (the
    last ``next_obs``: the terminal or truncated observation); action: (T,) int; row: (T,) int
    state at each step's start (in the site set in force during the episode); turn0: steps of
    the trial before this episode. Fields as :class:`Stvs`; ``end_row`` is the row at the step
    after the run, -1 for the last run (the episode has no step after it).
    """
    obs = np.asarray(obs, np.float64)
    next_obs = np.asarray(next_obs, np.float64)
    action = np.asarray(action, np.int64)
    row = np.asarray(row, np.int64)
    t = action.shape[0]
    if t == 0:
        return Stvs.empty(obs.shape[1] if obs.ndim == 2 else 0)
    s, e = _run_bounds(action, np.zeros(t, np.int8))
    last = e == t - 1
    end_row = np.where(last, -1, row[np.minimum(e + 1, t - 1)])
    return Stvs(obs[s], next_obs[e], action[s], row[s], end_row, e - s + 1, int(turn0) + e,
                last)


def extract_reference(obs, next_obs, action, event, row, scope: str = "final") -> Stvs:
    """Plain-loop twin of :meth:`StvExtractor.feed` on a whole trace (for tests and readers)."""
    obs, next_obs = np.asarray(obs, float), np.asarray(next_obs, float)
    t_all, dim = obs.shape
    out, path = [], []
    t = 0
    while t < t_all:
        s = t
        while t + 1 < t_all and action[t + 1] == action[s] and event[t] != EVENT_REWARD:
            t += 1
        reward = event[t] == EVENT_REWARD
        if t + 1 == t_all and not reward:
            break  # the run is still open at the end of the trace
        rec = (obs[s], next_obs[t], action[s], row[s], -1 if reward else row[t + 1],
               t - s + 1, t, reward)
        if scope == "final":
            if reward:
                out.append(rec)
        else:
            path.append(rec)
            if reward:
                out.extend(path)
                path = []
        t += 1
    if not out:
        return Stvs.empty(dim)
    cols = list(zip(*out, strict=True))
    return Stvs(np.array(cols[0]), np.array(cols[1]), np.array(cols[2], np.int64),
                np.array(cols[3], np.int64), np.array(cols[4], np.int64),
                np.array(cols[5], np.int64), np.array(cols[6], np.int64),
                np.array(cols[7], bool))
