"""The compiled passes (vqe.adapt.compiled) against their numpy / Python twins: same bytes."""

import dataclasses

import numpy as np
import pytest

import vqe.adapt.lbg as lbg_module
import vqe.adapt.runner as adapt_runner
from vqe.adapt.blocks import BlockVotes, min_pairwise_distance, stv_points
from vqe.adapt.compiled import MAX_DIM
from vqe.adapt.compiled.lbg_passes import assign as fast_assign
from vqe.adapt.compiled.lbg_passes import rms_radius
from vqe.adapt.compiled.stv_pipe import StvPipe
from vqe.adapt.controller import AdditionController
from vqe.adapt.integrate import greedy_at, greedy_at_reference
from vqe.adapt.lbg import group_error, lbg, nearest
from vqe.adapt.stv import StvExtractor
from vqe.config import AdaptConfig, BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.trial import run_trial

LOW, HIGH = np.array([-100.0, -100.0]), np.array([100.0, 100.0])


def _trace(rng, t, n_actions=4, p_keep=0.6, p_reward=0.02, rows=40):
    obs = rng.uniform(-100, 100, (t, 2))
    nxt = np.clip(obs + rng.normal(0, 5, (t, 2)), -100, 100)
    act = np.empty(t, np.int64)
    act[0] = 0
    for i in range(1, t):
        act[i] = act[i - 1] if rng.random() < p_keep else rng.integers(n_actions)
    u = rng.random(t)
    event = np.where(u < p_reward, 1, np.where(u < 2 * p_reward, -1, 0)).astype(np.int8)
    return obs, nxt, act, event, rng.integers(0, rows, t)


def test_numpy_sums_up_to_max_dim_terms_in_order():
    """The compiled passes add coordinates one after another; they stand in for the twins'
    numpy sums only where numpy does the same (numpy 2.x: fewer than 8 terms; 8 and more are
    summed pairwise, which the last check shows, so MAX_DIM cannot be raised silently)."""
    rng = np.random.default_rng(5)
    for dim in range(1, MAX_DIM + 2):
        x = rng.standard_normal((4000, dim)) * 10.0 ** rng.uniform(-4, 4, (4000, dim))
        seq = np.zeros(4000)
        for d in range(dim):
            seq += x[:, d]
        same = np.array_equal(x.sum(axis=1), seq)
        assert same if dim <= MAX_DIM else not same, dim


def _chunks(tr, rng, longest=700):
    t, at = tr[2].shape[0], 0
    while at < t:
        k = int(rng.integers(0, longest))  # empty chunks too
        yield tuple(np.ascontiguousarray(x[at:at + k]) for x in tr)
        at += k


@pytest.mark.parametrize("scope_final,use_filter,point,dim", [
    (True, False, "mid", 2), (False, True, "mid", 2), (False, True, "start", 2),
    (False, False, "end", 2), (False, True, "mid", 3), (False, True, "end", 1)])
def test_pipe_equals_extractor_and_accept(scope_final, use_filter, point, dim):
    rng = np.random.default_rng(7)
    tr = _trace(rng, 20000, p_keep=0.9, p_reward=0.004)  # paths over many chunks
    if dim != 2:  # the generic (not written-out) path
        tr = (*(np.ascontiguousarray(np.c_[x, x[:, ::-1]][:, :dim]) for x in tr[:2]), *tr[2:])
    low, high = np.full(dim, -100.0), np.full(dim, 100.0)
    sites = rng.uniform(-100, 100, (40, dim))
    cfg = dataclasses.replace(AdaptConfig(), first_scope="final" if scope_final else "path",
                              next_filter="reference" if use_filter else "none",
                              stv_point=point)
    ref = AdditionController(cfg, 4, low, high, "lbg", None, None, fast=False)
    ref.stage = 0 if scope_final else 1
    pipe = StvPipe(dim, low, high, cfg.temp_n, point)
    ext = StvExtractor(dim, "path")
    want_pts, want_act = [], []
    for n, chunk in enumerate(_chunks(tr, rng)):
        stvs = ext.feed(*chunk)
        keep = ref.accept(stvs, sites)
        want_pts.append(stv_points(stvs.take(keep), point))
        want_act.append(stvs.action[keep])
        pipe.feed(chunk, sites, scope_final, use_filter)
        if n % 7 == 3:  # a site-set change: rows renamed, some removed
            old_to_new = rng.permutation(40)
            old_to_new[rng.random(40) < 0.2] = -1
            ext.remap_rows(old_to_new)
            pipe.remap_rows(old_to_new)
    pts, act = pipe.pop(len(pipe))
    assert len(act) > (40 if scope_final else 500)
    np.testing.assert_array_equal(act, np.concatenate(want_act))
    np.testing.assert_array_equal(pts, np.concatenate(want_pts))


@pytest.mark.parametrize("p_reward", [0.05, 0.0005])
def test_pipe_votes_equal_block_votes_batch_by_batch(p_reward):
    # p_reward 0.0005: long paths end in thousands of STVs at once, so one feed votes
    # several batches of a long queue (shifted once, at the end)
    rng = np.random.default_rng(3)
    tr = _trace(rng, 30000, p_keep=0.3, p_reward=p_reward)
    tr[0][:] = np.round(tr[0] / 40) * 40  # STVs crowd a few blocks: groups cross
    batch = 300
    votes = BlockVotes(LOW, HIGH, 30, 4, batch / 4)
    ref = BlockVotes(LOW, HIGH, 30, 4, batch / 4, fast=False)
    pipe = StvPipe(2, LOW, HIGH, 10, "start", votes, batch)
    plain = StvPipe(2, LOW, HIGH, 10, "start")
    sites = np.zeros((0, 2))
    queue_pts, queue_act, stops = np.zeros((0, 2)), np.zeros(0, np.int64), 0
    for chunk in _chunks(tr, rng, 500):
        plain.feed(chunk, sites)
        p, a = plain.pop(len(plain))
        queue_pts, queue_act = np.vstack([queue_pts, p]), np.r_[queue_act, a]
        stop = pipe.feed(chunk, sites, vote=True)
        while True:
            if len(queue_act) < batch:
                assert not stop
                break
            ref.add_reference(queue_pts[:batch], queue_act[:batch])
            queue_pts, queue_act = queue_pts[batch:], queue_act[batch:]
            cand = ref.candidates()[1]
            if cand.size:  # the pipe stops exactly at the batches with candidates
                assert stop
                stops += 1
                assert np.array_equal(votes.candidates()[1], cand)
                votes.clear(cand)
                ref.clear(cand)
                stop = pipe.feed(None, sites, vote=True)
        # the pipe has voted the partial batch too (sums join at the batch's end)
        assert len(pipe) == len(queue_act)
        partial = np.bincount(ref.group_of(queue_pts, queue_act), minlength=ref.count.size)
        assert np.array_equal(votes.count, ref.count + partial)
        assert np.array_equal(votes.sums, ref.sums)
        done = ref.crossed >= 0
        assert np.array_equal(votes.crossed[done], ref.crossed[done])
        assert votes.serial == ref.serial + len(queue_act)
    assert stops > 3


def test_block_votes_add_twins():
    rng = np.random.default_rng(5)
    a, b = (BlockVotes(LOW, HIGH, 30, 3, 4.0, fast=f) for f in (True, False))
    for _ in range(20):
        pts = np.round(rng.uniform(-110, 110, (int(rng.integers(0, 200)), 2)))
        act = rng.integers(0, 3, len(pts))
        a.add(pts, act)
        b.add(pts, act)
        for f in ("count", "sums", "crossed"):
            assert np.array_equal(getattr(a, f), getattr(b, f))
        for x, y in zip(a.candidates(), b.candidates(), strict=True):  # compiled vs numpy
            assert x.dtype == y.dtype and np.array_equal(x, y)
        grp = a.candidates()[1][::2]
        a.clear(grp)
        b.clear(grp)


@pytest.mark.parametrize("seed", range(12))
def test_lbg_twins(seed):
    rng = np.random.default_rng(seed)
    n, dim = int(rng.integers(5, 900)), int(rng.integers(1, 4))
    pts = rng.random((n, dim))
    if seed % 3 == 1:
        pts = np.round(pts * 5) / 5  # duplicates and ties
    kw = dict(threshold=[0.1, 1e-3][seed % 2], step=[1.0, 0.5][seed % 2 == 0],
              spread=[0.0, 0.04, 0.1][seed % 3], k_init=1 + seed % 3)
    k_max = int(rng.integers(1, 80))
    a = lbg(pts, k_max, np.random.default_rng(seed), fast=True, **kw)
    b = lbg(pts, k_max, np.random.default_rng(seed), fast=False, **kw)
    for f in ("codebook", "labels", "error"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert (a.movement, a.iterations, a.converged) == (b.movement, b.iterations, b.converged)


def test_nearest_and_min_distance_twins():
    rng = np.random.default_rng(1)
    for dim in (1, 2, 3):
        sites = np.round(rng.random((150, dim)) * 8) / 8  # duplicated sites: ties
        q = rng.random((150, 3))
        pts = np.round(rng.random((2000, dim)) * 16) / 16
        assert np.array_equal(greedy_at(pts, sites, q), greedy_at_reference(pts, sites, q))
        assert min_pairwise_distance(sites, True) == min_pairwise_distance(sites, False)
        assert min_pairwise_distance(sites[:1], True) == np.inf
        spread = rng.random((int(rng.integers(2, 90)), dim))  # no duplicates: a minimum > 0
        assert min_pairwise_distance(spread, True) == min_pairwise_distance(spread, False) > 0


def _cfg(env, store, episodes, turns, **adapt):
    cfg = RunConfig(env=EnvConfig(name=env, n_actions=4 if env == "model2" else 3),
                    store=StoreConfig(name=store),
                    budget=BudgetConfig(episodes=episodes, turns=turns))
    for k, v in adapt.items():
        setattr(cfg.store.adapt, k, v)
    return cfg


@pytest.mark.parametrize("cfg", [
    _cfg("model2", "addition", 3, 30000, target=40, stv_batch=400, chunk=700),
    _cfg("model1", "addition", 2, 20000, target=60, stv_batch=300),
    _cfg("model1", "integration", 3, 20000, merge_min_added=60, merge_target=40,
         merge_every=5000, merge_stable_turns=5000),
], ids=["m2_addition", "m1_addition", "m1_integration"])
def test_compiled_chunk_loop_equals_python_loop(cfg, monkeypatch):
    fast = run_trial(cfg, 0)
    make = adapt_runner.make_controller
    monkeypatch.setattr(adapt_runner, "make_controller", lambda runner: make(runner, False))
    ref = run_trial(cfg, 0)
    assert fast.equals(ref)
    for k, v in ref.extra.items():
        assert np.array_equal(fast.extra[k], v, equal_nan=True), k
    assert fast.extra["added"].sum() > 0


@pytest.mark.parametrize("block", [1, 8, 32])
def test_lbg_growth_leaves_the_generator_as_the_python_loop(block, monkeypatch):
    """The compiled growth loop draws its directions ahead and sets the stream back."""
    monkeypatch.setattr(lbg_module, "GROW_BLOCK", block)
    for seed in range(6):
        rng = np.random.default_rng(seed)
        centres = rng.random((int(rng.integers(2, 15)), 2))
        pts = centres[rng.integers(0, len(centres), 800)] + rng.normal(0, 0.02, (800, 2))
        k_max = 40 if seed < 4 else 6  # 6: fewer directions than a block needed
        r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
        a = lbg(pts, k_max, r1, spread=0.01, fast=True)
        b = lbg(pts, k_max, r2, spread=0.01, fast=False)
        assert a.codebook.shape[0] > min(8, k_max - 1)  # many splits: several blocks
        assert np.array_equal(a.codebook, b.codebook) and a.iterations == b.iterations
        assert np.array_equal(a.labels, b.labels) and np.array_equal(a.error, b.error)
        assert r1.bit_generator.state == r2.bit_generator.state


def test_lbg_rms_radius_is_numpys():
    """The compiled scale of lbg (the inputs' RMS radius about their mean) is numpy's to the
    bit: the mean over inputs in order (pairwise when D == 1), the rows' squares in order,
    their mean pairwise (runs of 8 to 128 and beyond)."""
    rng = np.random.default_rng(11)
    for dim in range(1, MAX_DIM + 1):
        for n in (1, 5, 8, 9, 127, 128, 129, 1000, 4099, 70001):
            pts = rng.standard_normal((n, dim)) * 10.0 ** rng.uniform(-3, 3) + rng.normal(0, 5)
            if n % 2:
                pts = np.round(pts, 1)
            want = float(np.sqrt(((pts - pts.mean(0)) ** 2).sum(1).mean()))
            assert rms_radius(pts) == want, (dim, n)


@pytest.mark.parametrize("seed", [4, 8, 10])
def test_lbg_more_qvs_than_inputs(seed):
    """Groups left empty (a slow step, few iterations) let the QVs outnumber the inputs: the
    compiled fit's buffers grow, and the result is the twin's."""
    rng = np.random.default_rng(seed)
    n, dim = int(rng.integers(2, 7)), int(rng.integers(1, 3))
    pts = np.round(rng.random((n, dim)) * 3) / 3
    kw = dict(threshold=float(rng.choice([0.1, 0.5, 2.0])),
              step=float(rng.choice([1.0, 0.3, 0.05])), max_iter=int(rng.integers(1, 4)))
    a = lbg(pts, 30, np.random.default_rng(seed), fast=True, **kw)
    b = lbg(pts, 30, np.random.default_rng(seed), fast=False, **kw)
    assert a.codebook.shape[0] > n
    for f in ("codebook", "labels", "error"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert (a.movement, a.iterations, a.converged) == (b.movement, b.iterations, b.converged)


@pytest.mark.parametrize("dim", [1, 2, 3, 7])
def test_assign_scan_equals_nearest_with_ties(dim):
    """The blocked, branch-free scan of the compiled assignment (fresh bounds: every input
    scanned, a count that is not a multiple of the block) is the twin's argmin, ties (duplicated
    QVs, inputs on a grid) to the lowest index; then again after the QVs moved a little."""
    rng = np.random.default_rng(dim)
    pts = np.round(rng.random((333, dim)) * 4) / 4
    cb = np.round(rng.random((23, dim)) * 4) / 4
    cb[7] = cb[3]  # a duplicated QV: its inputs go to row 3
    labels, u, l = np.zeros(333, np.int64), np.full(333, np.inf), np.zeros(333)
    for _ in range(2):
        err, counts = fast_assign(pts, cb, labels, u, l)
        want = nearest(pts, cb)
        assert np.array_equal(labels, want)
        assert np.array_equal(err, group_error(pts, cb, want))
        assert np.array_equal(counts, np.bincount(want, minlength=cb.shape[0]))
        d = np.sqrt(((pts[:, None, :] - cb[None]) ** 2).sum(-1))
        assert np.all(u >= d[np.arange(333), want] * (1 - 1e-12))
        d[np.arange(333), want] = np.inf
        assert np.all(l <= d.min(1) * (1 + 1e-12))
        moved = np.sqrt(((cb - (cb + 1e-3)) ** 2).sum(1)).max() * (1 + 1e-9)
        cb = cb + 1e-3
        u += moved
        l -= moved


def test_min_distance_select_twins():
    from vqe.adapt.blocks import min_distance_select, min_distance_select_reference

    rng = np.random.default_rng(3)
    for trial in range(60):
        dim = 1 + trial % 3
        cand = np.round(rng.random((int(rng.integers(0, 40)), dim)) * 10) / 10  # ties
        existing = np.round(rng.random((int(rng.integers(0, 30)), dim)) * 10) / 10
        ratio, limit = float(rng.choice([0.0, 0.5, 1.0, 3.0])), int(rng.integers(0, 50))
        got = min_distance_select(cand, existing, ratio, limit, fast=True)
        dmin = min_pairwise_distance(existing)
        radius = 0.0 if not np.isfinite(dmin) else ratio * dmin
        want = (min_distance_select_reference(cand, existing, radius, limit)
                if len(cand) and limit > 0 else np.zeros(0, np.int64))
        assert got.dtype == want.dtype and np.array_equal(got, want)
        assert np.array_equal(min_distance_select(cand, existing, ratio, limit, fast=False),
                              want)


def test_nearest_after_merge_equals_nearest_sites():
    from vqe.adapt.compiled.merge_scans import nearest_after_merge, nearest_sites
    from vqe.adapt.integrate import apply_merges
    from vqe.adapt.siteset import SiteSet

    rng = np.random.default_rng(5)
    for _ in range(30):
        s = int(rng.integers(4, 120))
        sites = np.round(rng.random((s, 2)) * 12) / 12  # duplicates and ties
        cur = SiteSet(sites, rng.random((s, 3)), np.ones(s, np.int8), np.zeros(s, np.int16),
                      np.arange(s))
        perm = rng.permutation(s)[: 2 * int(rng.integers(0, s // 2 + 1))]
        pairs = perm.reshape(-1, 2)
        new = apply_merges(cur, pairs, 1)
        probe = np.round(rng.random((3000, 2)) * 24) / 24
        near0 = nearest_sites(probe, cur.sites)
        n_rest = int(np.sum(new.keep >= 0))
        got = nearest_after_merge(probe, near0, new.old_to_new(s), new.sites, n_rest)
        assert np.array_equal(got, nearest_sites(probe, new.sites))


def test_integration_rounds_use_the_reference_over_integration():
    """The controller's cached probe rows and Delaunay edges give what the plain functions
    give, round after round."""
    import vqe.adapt.controller as ctl

    calls = []
    plain_over, plain_pairs = ctl.over_integration, ctl.merge_pairs

    def pairs(*args, edges=None, **kw):
        got = plain_pairs(*args, edges=edges, **kw)
        assert np.array_equal(got, plain_pairs(*args, **kw))
        return got

    orig = ctl.IntegrationController._over_integration

    def over(self, cur, new):
        got = orig(self, cur, new)
        calls.append(got)
        assert got == plain_over(cur, new, self.probe)
        return got

    cfg = _cfg("model1", "integration", 4, 20000, merge_min_added=60, merge_target=30,
               merge_every=2000, merge_stable_turns=2000)
    mp = pytest.MonkeyPatch()
    mp.setattr(ctl, "merge_pairs", pairs)
    mp.setattr(ctl.IntegrationController, "_over_integration", over)
    try:
        run_trial(cfg, 0)
    finally:
        mp.undo()
    assert len(calls) >= 3


def test_delaunay_edges_are_the_unique_sorted_rows():
    from scipy.spatial import Delaunay

    from vqe.adapt.integrate import delaunay_edges

    rng = np.random.default_rng(2)
    for n, d in [(3, 2), (4, 2), (50, 2), (300, 2), (40, 3)]:
        sites = rng.random((n, d))
        simp = Delaunay(sites).simplices
        k = simp.shape[1]
        pairs = np.concatenate([simp[:, [a, b]] for a in range(k) for b in range(a + 1, k)])
        want = np.unique(np.sort(pairs, axis=1), axis=0).astype(np.int64)
        got = delaunay_edges(sites)
        assert got.dtype == want.dtype and np.array_equal(got, want)
        assert np.array_equal(delaunay_edges(sites, fast=False), want)


def test_simplex_edges_twin_and_brute_force():
    """The compiled edges of any vertex rows (qhull's int32, repeated pairs, unused
    vertices, K = 2..4) are the twin's and the brute-force set of pairs, sorted."""
    from vqe.adapt.compiled.merge_edges import simplex_edges
    from vqe.adapt.integrate import simplex_edges_reference

    rng = np.random.default_rng(11)
    for trial in range(60):
        k = 2 + trial % 3
        n = int(rng.integers(k, 40))
        simp = np.array([rng.choice(n, k, replace=False)
                         for _ in range(int(rng.integers(0, 50)))]).reshape(-1, k)
        simp = simp.astype(np.int32 if trial % 2 else np.int64)
        got = simplex_edges(simp, n)
        want = (simplex_edges_reference(simp, n) if len(simp)
                else np.zeros((0, 2), np.int64))
        brute = sorted({(min(a, b), max(a, b)) for row in simp.tolist()
                        for x, a in enumerate(row) for b in row[x + 1:]})
        assert got.dtype == np.int64 and got.shape == (len(brute), 2)
        assert got.tolist() == [list(p) for p in brute]
        if len(simp):
            assert np.array_equal(got, want)


def test_choose_merges_twin():
    """The compiled choice of a round's pairs is the twin's: tied lengths (sites on a grid),
    edges sorted or not, repeated, rows used already, any budget."""
    from vqe.adapt.compiled.merge_edges import choose_merges
    from vqe.adapt.integrate import choose_merges_reference, delaunay_edges

    rng = np.random.default_rng(12)
    for trial in range(120):
        s, dim = int(rng.integers(2, 60)), 1 + trial % 3
        sites = np.round(rng.random((s, dim)) * 6) / 6
        if trial % 3 == 0 and dim == 2 and s > 3:
            edges = delaunay_edges(sites + rng.random((s, 2)) * 1e-6)
        else:
            edges = rng.integers(0, s, (int(rng.integers(0, 3 * s)), 2))
            if trial % 2:
                edges = np.unique(np.sort(edges, axis=1), axis=0)
        greedy = rng.integers(0, 2, s)
        ok = rng.random(s) < 0.8
        used = rng.random(s) < 0.1
        budget = int(rng.integers(0, s))
        before = used.copy()
        got = choose_merges(sites, np.ascontiguousarray(edges, np.int64), greedy, ok, used,
                            budget)
        want = choose_merges_reference(sites, edges, greedy, ok, used, budget)
        assert np.array_equal(used, before)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert np.array_equal(got, want)


def test_merge_rows_and_tracker_rows_twins():
    """apply_merges and GreedyTracker.rebuild, compiled (vqe.adapt.compiled.site_rows), give
    their numpy twins' arrays: pairs sharing rows or none, Q rows with ties and NaNs, rows
    kept, moved, new."""
    from vqe.adapt.integrate import GreedyTracker, apply_merges, apply_merges_reference
    from vqe.adapt.siteset import SiteSet

    rng = np.random.default_rng(14)
    for trial in range(80):
        s, dim, n_act = int(rng.integers(1, 40)), 1 + trial % 3, 1 + trial % 4
        q = np.round(rng.random((s, n_act)) * 3) / 3  # ties
        q[rng.random((s, n_act)) < 0.05] = np.nan
        cur = SiteSet(rng.random((s, dim)), q, rng.integers(0, 4, s), rng.integers(0, 9, s),
                      rng.integers(-1, s, s))
        k = int(rng.integers(0, s // 2 + 1))
        pairs = (rng.permutation(s)[: 2 * k].reshape(-1, 2) if trial % 4
                 else rng.integers(0, s, (k, 2)))  # rows in two pairs, a row with itself
        a = apply_merges(cur, pairs, 7)
        b = apply_merges_reference(cur, pairs, 7)
        for f in ("sites", "q", "origin", "stage", "keep"):
            x, y = getattr(a, f), getattr(b, f)
            assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), f
        old = GreedyTracker(q, 3)
        old.since = rng.integers(0, 100, s)
        if trial % 2:
            old.greedy = rng.integers(0, n_act, s)
        fast, ref = GreedyTracker(q, 0), GreedyTracker(q, 0, fast=False)
        for t in (fast, ref):
            t.greedy, t.since = old.greedy.copy(), old.since.copy()
            t.rebuild(a if trial % 3 else cur, 500)
        assert np.array_equal(fast.greedy, ref.greedy)
        assert np.array_equal(fast.greedy, np.argmax((a if trial % 3 else cur).q, axis=1))
        assert fast.since.dtype == ref.since.dtype and np.array_equal(fast.since, ref.since)
    with pytest.raises(IndexError):
        apply_merges(cur, np.array([[0, s]]), 1)


def test_appended_and_greedy_changes_twins():
    """The compiled appended rows (vqe.adapt.compiled.site_rows.added_rows) are the twin's
    concatenations, from empty sets and with none appended; the compiled count of changed
    greedy actions (merge_scans.greedy_changes) is the twin's and a per-point brute force, on
    ties and NaNs."""
    from vqe.adapt.compiled.merge_scans import greedy_changes
    from vqe.adapt.integrate import changed_share, greedy_changes_reference
    from vqe.adapt.siteset import appended, appended_reference

    rng = np.random.default_rng(15)
    for trial in range(60):
        s, k, dim, n_act = (int(rng.integers(0, 30)), int(rng.integers(0, 6)), 1 + trial % 3,
                            1 + trial % 4)
        args = (rng.random((s, dim)), rng.random((s, n_act)), rng.integers(0, 4, s),
                rng.integers(0, 9, s), rng.integers(-1, 30, s), rng.random((k, dim)),
                rng.random((k, n_act)), int(rng.integers(0, 9)))
        a, b = appended(*args), appended_reference(*args)
        for f in ("sites", "q", "origin", "stage", "keep"):
            x, y = getattr(a, f), getattr(b, f)
            assert x.dtype == y.dtype and np.array_equal(x, y), f
        m0, m1, p = int(rng.integers(1, 30)), int(rng.integers(1, 30)), int(rng.integers(1, 500))
        q0 = np.round(rng.random((m0, n_act)) * 2) / 2  # ties
        q1 = np.round(rng.random((m1, n_act)) * 2) / 2
        q0[rng.random((m0, n_act)) < 0.05] = np.nan
        near0, near1 = rng.integers(0, m0, p), rng.integers(0, m1, p)
        want = sum(int(np.argmax(q0[near0[i]]) != np.argmax(q1[near1[i]])) for i in range(p))
        assert greedy_changes(q0, near0, q1, near1) == want
        assert greedy_changes_reference(q0, near0, q1, near1) == want
        share = changed_share(q0, near0, q1, near1)
        assert share == changed_share(q0, near0, q1, near1, fast=False)
        g0, g1 = np.argmax(q0, axis=1)[near0], np.argmax(q1, axis=1)[near1]
        assert share == float(np.mean(g0 != g1))


def test_block_grouping_equals_candidates_select_and_clears():
    """The compiled grouping step (candidates, min-distance selection, both clears) leaves the
    votes and returns the centroids of the sequence of BlockVotes / min_distance_select calls
    it replaces in AdditionController._group."""
    from vqe.adapt.blocks import min_distance_select
    from vqe.adapt.compiled.block_votes import block_grouping

    rng = np.random.default_rng(8)
    chosen_some = chosen_none = 0
    for _ in range(80):
        a, b = (BlockVotes(LOW, HIGH, 30, 3, 6.0, fast=False) for _ in range(2))
        for _ in range(int(rng.integers(1, 4))):
            pts = np.round(rng.uniform(-110, 110, (int(rng.integers(0, 400)), 2)) / 20) * 20
            act = rng.integers(0, 3, len(pts))
            a.add(pts, act)
            b.add(pts, act)
        existing = np.round(rng.uniform(-100, 100, (int(rng.integers(0, 12)), 2)))
        ratio, limit = float(rng.choice([0.0, 0.3, 2.0])), int(rng.integers(-1, 6))
        dmin = min_pairwise_distance(existing)
        cand, groups, _ = a.candidates()
        chosen = min_distance_select(cand, existing, ratio, limit, dmin)
        a.clear(groups)
        if chosen.size:
            a.clear()
        radius = 0.0 if not np.isfinite(dmin) else ratio * dmin
        got = block_grouping(b.count, b.sums, b.crossed, float(b.threshold), b.n_actions,
                             np.ascontiguousarray(existing), float(radius), limit)
        want = cand[chosen]
        assert got.dtype == want.dtype and got.shape == want.shape
        assert np.array_equal(got, want)
        for f in ("count", "sums", "crossed"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), f
        chosen_some += chosen.size > 0
        chosen_none += chosen.size == 0 and len(groups) > 0
    assert chosen_some >= 5 and chosen_none >= 2  # both branches of the clears


def test_vote_lists_groups_whose_batch_sums_cancel_to_zero():
    """A group whose batch sums come back to (0, 0) within a batch is listed again: its sums
    still join the group's at the batch's end, as BlockVotes.add's."""
    from vqe.adapt.compiled import stv_pipe

    batch = 6
    pts = np.array([[1.0, 2.0], [-1.0, -2.0], [3.0, 1.0], [0.5, 0.5], [-0.5, -0.5],
                    [0.0, 0.0], [2.0, 2.0], [-2.0, -2.0], [4.0, 4.0], [0.0, 0.0],
                    [1.0, 1.0], [-1.0, -1.0]])
    act = np.zeros(len(pts), np.int64)
    votes = BlockVotes(LOW, HIGH, 1, 1, 100.0)  # one group: every vote lands in it
    ref = BlockVotes(LOW, HIGH, 1, 1, 100.0, fast=False)
    pipe = StvPipe(2, LOW, HIGH, 10, "mid", votes, batch)
    pipe.set_mode(False, False, True)
    for lo in range(0, len(pts), 4):  # calls end mid-batch: the list carries over
        k = min(4, len(pts) - lo)
        q = int(pipe.state[stv_pipe.S_QUEUED])
        pipe.pts[q:q + k], pipe.act[q:q + k] = pts[lo:lo + k], act[lo:lo + k]
        pipe.state[stv_pipe.S_QUEUED] = q + k
        blow, bhigh, count, sums, crossed = pipe._varrays
        stv_pipe._vote(pipe.pts, pipe.act, pipe.grp, pipe.state, pipe.mode, blow, bhigh, count,
                       sums, crossed, pipe._tmp, pipe._recip)
    for b0 in range(0, len(pts), batch):
        ref.add_reference(pts[b0:b0 + batch], act[b0:b0 + batch])
    assert np.array_equal(votes.sums, ref.sums) and np.array_equal(votes.count, ref.count)
    assert not np.any(pipe._tmp) and int(pipe.state[stv_pipe.S_TOUCHED]) == 0


def test_small_pipe_buffers_give_the_same_trial(monkeypatch):
    """StvPipe starting with tiny buffers (drive returns R_ROOM for each doubling) runs the
    same trial as with the default room."""
    from vqe.adapt.compiled import stv_pipe

    cfg = _cfg("model2", "addition", 3, 30000, target=40, stv_batch=400, chunk=700)
    want = run_trial(cfg, 0)
    monkeypatch.setattr(stv_pipe, "PIPE_ROOM", 8)
    got = run_trial(cfg, 0)
    assert got.equals(want)
    for k, v in want.extra.items():
        assert np.array_equal(got.extra[k], v, equal_nan=True), k
