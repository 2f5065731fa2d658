"""STV extraction: hand-checked runs, the plain-loop twin, and chunking invariance."""

import numpy as np
import pytest

from vqe.adapt.stv import StvExtractor, Stvs, extract_reference


def _trace(rng, t, dim=2, n_actions=3, p_reward=0.05, p_wall=0.05, p_keep=0.7):
    obs = rng.random((t, dim))
    next_obs = rng.random((t, dim))
    action = np.empty(t, np.int64)
    action[0] = 0
    for i in range(1, t):
        action[i] = action[i - 1] if rng.random() < p_keep else rng.integers(n_actions)
    u = rng.random(t)
    event = np.where(u < p_reward, 1, np.where(u < p_reward + p_wall, -1, 0)).astype(np.int8)
    row = rng.integers(0, 50, t)
    return obs, next_obs, action, event, row


def test_hand_example_final_and_path():
    # turns:   0  1  2  3  4  5  6  7
    action = np.array([0, 0, 1, 1, 1, 2, 2, 0])
    event = np.array([0, -1, 0, 0, 1, 0, 1, 0], np.int8)  # rewards end turns 4 and 6
    row = np.arange(8) + 10
    obs = np.arange(8, dtype=float)[:, None] * [1.0, 0.0]
    nxt = obs + [0.0, 1.0]
    fin = StvExtractor(2, "final").feed(obs, nxt, action, event, row)
    # final runs: turns 2..4 (action 1) and 5..6 (action 2); turn 7 is open
    assert fin.action.tolist() == [1, 2]
    assert fin.length.tolist() == [3, 2]
    assert fin.turn.tolist() == [4, 6]
    assert fin.start_row.tolist() == [12, 15]
    assert fin.end_row.tolist() == [-1, -1]
    np.testing.assert_array_equal(fin.start, [[2, 0], [5, 0]])
    np.testing.assert_array_equal(fin.end, [[4, 1], [6, 1]])
    path = StvExtractor(2, "path").feed(obs, nxt, action, event, row)
    # path 1: run 0..1 (wall hit does not cut it), run 2..4; path 2: run 5..6
    assert path.action.tolist() == [0, 1, 2]
    assert path.length.tolist() == [2, 3, 2]
    assert path.end_row.tolist() == [12, -1, -1]
    assert path.final.tolist() == [False, True, True]


@pytest.mark.parametrize("scope", ["final", "path"])
def test_matches_plain_loop(scope):
    rng = np.random.default_rng(1)
    tr = _trace(rng, 3000)
    fast = StvExtractor(2, scope).feed(*tr)
    ref = extract_reference(*tr, scope=scope)
    assert len(ref) > 50
    assert fast.equals(ref)


@pytest.mark.parametrize("scope", ["final", "path"])
def test_chunked_equals_unchunked(scope):
    rng = np.random.default_rng(2)
    tr = _trace(rng, 5000, p_keep=0.95, p_reward=0.01)  # long runs straddle chunk boundaries
    whole = StvExtractor(2, scope).feed(*tr)
    cuts = np.sort(rng.choice(np.arange(1, 5000), 60, replace=False))
    cuts = np.concatenate([[0], cuts, [0 + 5000]])
    ex = StvExtractor(2, scope)
    parts = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        parts.append(ex.feed(*(x[a:b] for x in tr)))
        parts.append(ex.feed(*(x[b:b] for x in tr)))  # empty chunks are harmless
    assert Stvs.concat(parts).equals(whole)
    one = StvExtractor(2, scope)  # one turn per chunk, the worst case
    single = Stvs.concat([one.feed(*(x[i:i + 1] for x in tr)) for i in range(1500)])
    assert single.equals(StvExtractor(2, scope).feed(*(x[:1500] for x in tr)))


def test_remap_rows_renames_carried_rows():
    ex = StvExtractor(1, "path")
    obs = np.zeros((3, 1))
    ex.feed(obs, obs, np.array([0, 1, 1]), np.zeros(3, np.int8), np.array([4, 7, 7]))
    ex.remap_rows(np.array([-1, -1, -1, -1, -1, -1, -1, 2]))  # row 7 -> 2, row 4 removed
    out = ex.feed(obs[:1], obs[:1], np.array([1]), np.array([1], np.int8), np.array([3]))
    assert out.start_row.tolist() == [-1, 2]
    assert out.end_row.tolist() == [2, -1]
    assert out.length.tolist() == [1, 3]


def test_bad_scope():
    with pytest.raises(ValueError, match="scope"):
        StvExtractor(2, "all")
