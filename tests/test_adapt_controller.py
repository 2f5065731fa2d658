"""Addition and integration controllers on synthetic traces (no kernel needed)."""

import dataclasses

import numpy as np

from vqe.adapt.controller import AdditionController, IntegrationController, ReferenceLabels
from vqe.adapt.siteset import SiteSet
from vqe.config import AdaptConfig
from vqe.result import ORIGIN_ADDED, ORIGIN_MERGED, ORIGIN_TEMPORARY

LOW, HIGH = np.array([-100.0, -100.0]), np.array([100.0, 100.0])
N = 4


def _approach_trace(rng, n_runs, n_actions=N, longest=12):
    """Model II final approaches: runs of 5-unit moves along action k ending in the disc."""
    obs, nxt, act, ev = [], [], [], []
    for _ in range(n_runs):
        k = int(rng.integers(n_actions))
        th = 2 * np.pi * k / n_actions
        u = 5.0 * np.array([np.cos(th), np.sin(th)])
        r, phi = 4.9 * np.sqrt(rng.random()), 2 * np.pi * rng.random()
        end = np.array([r * np.cos(phi), r * np.sin(phi)])
        turns = int(rng.integers(1, longest))
        pos = end - turns * u
        for i in range(turns):
            obs.append(pos + i * u)
            nxt.append(pos + (i + 1) * u)
            act.append(k)
            ev.append(1 if i == turns - 1 else 0)
    t = len(act)
    return (np.array(obs), np.array(nxt), np.array(act, np.int64), np.array(ev, np.int8),
            np.zeros(t, np.int64))


def lattice_sites(n, lo, hi):
    c = lo[0] + (np.arange(n) + 0.5) * (hi[0] - lo[0]) / n
    x, y = np.meshgrid(c, c, indexing="xy")
    return np.c_[x.ravel(), y.ravel()]


def _fresh(k):
    return np.full((k, N), 0.005)


def _temp_set(n=10):
    sites = lattice_sites(n, LOW, HIGH)
    s = len(sites)
    return sites, np.zeros((s, N)), np.full(s, ORIGIN_TEMPORARY, np.int8), np.zeros(s, np.int16)


def _controller(**kw):
    cfg = dataclasses.replace(AdaptConfig(), **kw)
    return AdditionController(cfg, N, LOW, HIGH, "blocks", _fresh, np.random.default_rng(0))


def test_first_stage_replaces_the_temporary_lattice():
    ctrl = _controller(stv_batch=200)
    tr = _approach_trace(np.random.default_rng(1), 199)
    assert ctrl.observe(tr, *_temp_set(), turn=len(tr[2])) is None  # 199 STVs: not yet
    new = ctrl.observe(_approach_trace(np.random.default_rng(2), 1), *_temp_set(), turn=0)
    assert new is not None and len(new) == N
    assert new.origin.tolist() == [ORIGIN_ADDED] * N and new.stage.tolist() == [1] * N
    assert new.keep.tolist() == [-1] * N  # every temporary row is gone
    ang = np.rad2deg(np.arctan2(new.sites[:, 1], new.sites[:, 0]))
    err = (ang - [180, 270, 0, 90] + 180) % 360 - 180
    assert np.abs(err).max() < 10  # each VQE opposite its action
    np.testing.assert_array_equal(new.q, _fresh(N))
    assert ctrl.stage == 1 and ctrl.n_added == N


def test_addition_is_deterministic_and_respects_target():
    def run(target):
        ctrl = _controller(stv_batch=100, target=target, next_filter="none", ratio=0.3)
        cur = _temp_set()
        sets = []
        rng = np.random.default_rng(3)
        for _ in range(60):
            new = ctrl.observe(_approach_trace(rng, 50, longest=19), *cur, turn=0)
            if new is not None:
                sets.append(new)
                cur = (new.sites, new.q, new.origin, new.stage)
        return sets, ctrl

    a, ctrl = run(6)
    b, _ = run(6)
    assert len(a) == len(b) >= 2
    assert all(np.array_equal(x.sites, y.sites) for x, y in zip(a, b, strict=True))
    assert len(a[-1]) == 6 and ctrl.done  # stops exactly at the target (groupings go on)
    for prev, new in zip(a[:-1], a[1:], strict=True):  # next stages keep the old VQEs
        np.testing.assert_array_equal(new.sites[new.keep >= 0], prev.sites)
    assert np.all(np.diff(a[-1].stage) >= 0)


def test_reference_filter():
    ref = ReferenceLabels(2, [0.0, 0.0], [20.0, 20.0])  # temporary points (5|15, 5|15)
    vqe = np.array([[9.0, 5.0], [19.0, 19.0]])
    starts = np.array([[6.0, 5.0], [8.0, 5.0], [15.5, 5.0], [17.5, 17.5], [8.0, 5.0]])
    rows = np.array([0, 0, 0, 1, -1])  # the kernel's nearest VQE; -1: row removed since
    np.testing.assert_allclose(ref.temp_distance(starts[:3]), [1.0, 3.0, 0.5])
    assert ref.from_temporary(starts, rows, vqe).tolist() == [True, False, True, False, False]
    assert ref.from_temporary(starts, rows, vqe[:0]).tolist() == [True] * 5


def test_integration_merges_down_to_target_and_logs():
    cfg = dataclasses.replace(AdaptConfig(), merge_min_added=30, merge_target=20,
                              merge_every=1000, merge_stable_turns=2000)
    add = AdditionController(cfg, N, LOW, HIGH, "blocks", _fresh, np.random.default_rng(0))
    add.done, add.n_added, add.stage = True, 30, 5
    rng = np.random.default_rng(4)
    sites = rng.uniform(-90, 90, (30, 2))
    q = np.zeros((30, N))
    q[:, 2] = 1.0  # one greedy action everywhere: only the floor stops the merges
    origin, stage = np.full(30, ORIGIN_ADDED, np.int8), np.ones(30, np.int16)
    ctrl = IntegrationController(add, q, 0, probe_n=512)
    empty = tuple(x[:0] for x in _approach_trace(rng, 1))
    assert ctrl.observe(empty, sites, q, origin, stage, turn=1000) is None  # not yet stable
    new = ctrl.observe(empty, sites, q, origin, stage, turn=2000)
    assert new is not None and len(new) == 20  # one round: 10 pairs merged, down to the target
    assert np.count_nonzero(new.origin == ORIGIN_MERGED) == 30 - len(new)
    assert ctrl.rounds[0][1] == 30 - len(new) and ctrl.rounds[0][2] == 0.0  # same greedy
    cur = new
    for turn in range(3000, 20000, 1000):
        nxt = ctrl.observe(empty, cur.sites, cur.q, cur.origin, cur.stage, turn=turn)
        cur = nxt if nxt is not None else cur
    assert len(cur) == 20 and len(ctrl.rounds) == 1  # the floor holds: no round after it
    assert ctrl.observe(empty, cur.sites, cur.q, cur.origin, cur.stage, turn=10**6) is None


def test_siteset_carry():
    s = SiteSet(np.zeros((3, 2)), np.zeros((3, 1)), [4, 4, 4], [1, 1, 2], [2, -1, 0])
    assert s.carry(np.array([10, 20, 30])).tolist() == [30, 0, 10]
    assert s.old_to_new(3).tolist() == [2, -1, 0]
