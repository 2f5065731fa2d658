"""Model I's polar sites table (vqe.kernels.polar_sites): where it names a site, that site is
the brute-force nearest (ties -> lowest index) of the observation the exact path computes,
on random points, on and beside every bucket edge, beside Voronoi edges and on exact ties,
for jittered, random, adaptive and tied site sets; and trials with the table are the trials
without it, byte for byte."""

import math

import numpy as np
import pytest
from numba import njit

from vqe.config import BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.kernels import polar_sites as P
from vqe.kernels.lookup import sites_row
from vqe.nn.brute import nearest_kernel
from vqe.stores import sites_store, store_nbytes
from vqe.stores.arrangements import jitter_sites, lattice_sites
from vqe.trial import TrialRunner
from vqe.worlds import baitview

PARAMS = baitview.Params()
NORM = PARAMS.norm
LO, HI = np.zeros(2), np.ones(2)
_DEG = math.pi / 180.0


@njit(cache=True)
def _answers(p, ptab, sites, glo, ginv, gdims, gstride, cstart, cand, d, heading, table, grid,
             obs):
    """For each (bait - agent) d[q] and heading[q] (degrees): the table's site (-1: none), the
    exact path's (the observation as Model I computes it, then the candidate grid) and that
    observation."""
    centres = np.zeros((1, 2))
    scale = P.ROWS_PER_UNIT / p.norm
    x = np.empty(2)
    for q in range(d.shape[0]):
        h = heading[q]
        table[q] = P.polar_sites_lookup(ptab, scale, d[q, 0], d[q, 1], math.cos(h * _DEG),
                                        math.sin(h * _DEG))
        baitview.observe(p, centres, 1, -d[q, 0], -d[q, 1], h, x)
        obs[q, 0], obs[q, 1] = x[0], x[1]
        grid[q] = sites_row(x, sites, glo, ginv, gdims, gstride, cstart, cand)


def _check(st, d, heading):
    """Table, grid and brute force on the queries; returns the share the table answered."""
    q = d.shape[0]
    table, grid, obs = np.empty(q, np.int64), np.empty(q, np.int64), np.empty((q, 2))
    sites = st.sites[: int(st.count[0])]
    _answers(PARAMS, st.ptab, sites, st.glo, st.ginv, st.gdims, st.gstride, st.cstart, st.cand,
             d, heading, table, grid, obs)
    brute = np.empty(q, np.int64)
    nearest_kernel(sites, obs, brute)
    np.testing.assert_array_equal(grid, brute)  # the exact path is brute force
    hit = table >= 0
    wrong = np.flatnonzero(hit & (table != brute))
    assert wrong.size == 0, (f"{wrong.size} wrong of {hit.sum()}: obs {obs[wrong[:3]]}, "
                             f"table {table[wrong[:3]]}, brute {brute[wrong[:3]]}")
    return float(hit.mean())


def _from_obs(x0, x1, heading):
    """(bait - agent) vectors whose Model I observation is about (x0, x1) at that heading."""
    rel = 2.0 * np.pi * x1 - np.pi
    phi = rel + heading * _DEG
    r = x0 * NORM
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def _adaptive_sites():
    """The site set of a small integration trial after its merges (irregular, dense near the
    bait)."""
    from trial_hashes import tiny

    cfg = tiny("model1", "integration", "egreedy")
    cfg.budget = BudgetConfig(episodes=1, turns=8000)
    from vqe.adapt.runner import make_controller

    runner = TrialRunner(cfg, 0)
    ctrl = make_controller(runner)
    ctrl.run_episode(runner, 8000)
    st = runner.store
    return st.sites[: int(st.count[0])].copy()


def _site_sets():
    rng = np.random.default_rng(7)
    jittered = jitter_sites(lattice_sites(13, LO, HI), 0.03, rng)
    random = rng.random((169, 2))
    dense = np.c_[rng.random(150) * 0.3, rng.random(150)]  # Model I's sets sit near the bait
    # mirrored pairs about x1 = 0.5: every observation straight ahead (x1 = 0.5) ties
    half = np.c_[rng.random(20) * 0.45, 0.5 + rng.random(20) * 0.4]
    tied = np.concatenate([half, np.c_[half[:, 0], 1.0 - half[:, 1]]])
    return {"jittered": jittered, "random": random, "dense": dense, "tied": tied,
            "adaptive": _adaptive_sites()}


SETS = _site_sets()


def _store(sites):
    st = sites_store(sites, 3, LO, HI)
    return st._replace(ptab=P.build(st, baitview.distance_bound(PARAMS, np.zeros((1, 2)))))


@pytest.mark.parametrize("name", sorted(SETS))
def test_table_equals_brute_force(name):
    st = _store(SETS[name])
    assert st.ptab.shape == (P.rows_for(0.5), P.COLUMNS)
    assert np.all(st.ptab[:, 0] == -1) and np.all(st.ptab[:, -1] == -1)  # the wrap behind
    rng = np.random.default_rng(11)
    n = 40_000
    heading = rng.uniform(0.0, 360.0, n)
    # uniform in the observed half of the box (x0 <= 0.5)
    share = _check(st, _from_obs(rng.random(n) * 0.5, rng.random(n), heading), heading)
    assert share > 0.8  # the table answers most observations (the test is not vacuous)
    # on and beside bucket edges: distance rows, pseudo-angle columns, both
    offsets = np.array([0.0, 1e-16, -1e-16, 1e-15, -1e-15, 1e-12, -1e-12, 1e-10, -1e-10,
                        1e-9, -1e-9, 3e-9, -3e-9])
    rows = rng.integers(1, st.ptab.shape[0], 3000)
    cols = rng.integers(0, P.COLUMNS + 1, 3000)
    edges = P.x1_edges(P.COLUMNS)
    k = rng.integers(0, offsets.size, (3, 3000))
    x0 = rows / P.ROWS_PER_UNIT * (1.0 + offsets[k[0]])
    x1 = np.clip(edges[cols] + offsets[k[1]], 0.0, 1.0)
    h = rng.uniform(0.0, 360.0, 3000)
    for a, b in ((x0, rng.random(3000)), (rng.random(3000) * 0.5, x1), (x0, x1)):
        _check(st, _from_obs(a, b, h), h)
    # beside Voronoi edges: on the bisector of two sites and 1e-16 to 1e-6 across it
    sites = SETS[name]
    i, j = rng.integers(0, len(sites), (2, 6000))
    keep = i != j
    i, j = i[keep], j[keep]
    mid = 0.5 * (sites[i] + sites[j])
    normal = sites[j] - sites[i]
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    along = np.c_[-normal[:, 1], normal[:, 0]] * rng.uniform(-0.05, 0.05, (len(i), 1))
    eps = np.array([0.0, 1e-16, -1e-16, 1e-13, -1e-13, 1e-11, -1e-11, 1e-9, -1e-9, 1e-6,
                    -1e-6])[rng.integers(0, 11, len(i))]
    pts = mid + along + normal * eps[:, None]
    pts = pts[(pts[:, 0] > 0) & (pts[:, 0] < 0.5) & (pts[:, 1] > 0) & (pts[:, 1] < 1)]
    h = rng.uniform(0.0, 360.0, len(pts))
    _check(st, _from_obs(pts[:, 0], pts[:, 1], h), h)


def test_exact_ties_straight_ahead():
    """Straight ahead (d along the heading: x1 = 0.5 exactly, pseudo-angle 0) every distance
    ties two mirrored sites; the table names the lower index or nothing."""
    st = _store(SETS["tied"])
    heading = np.repeat([0.0, 90.0, 180.0, 270.0], 2000)  # cos / sin exact: ry = 0
    r = np.tile(np.linspace(0.0, 0.5, 2000), 4)
    d = _from_obs(r, np.full(r.shape, 0.5), heading)
    _check(st, d, heading)


def test_no_table_beyond_its_reach_or_for_too_many_sites():
    st = _store(SETS["jittered"])
    assert P.polar_sites_lookup(st.ptab, P.ROWS_PER_UNIT / NORM, 0.0, 0.0, 1.0, 0.0) == -1
    far = st.ptab.shape[0] / P.ROWS_PER_UNIT * NORM  # the first distance past the rows
    assert P.polar_sites_lookup(st.ptab, P.ROWS_PER_UNIT / NORM, far, 0.0, 1.0, 0.0) == -1
    big = sites_store(np.random.default_rng(0).random((P.MAX_SITES + 1, 2)), 3, LO, HI,
                      with_q=False)
    assert P.build(big, 0.5).shape == (0, 0)


def _trial_pair(store: StoreConfig, turns: int, **env):
    """The same Model I trial with the table (built for every untraced call) and without."""
    cfg = RunConfig(env=EnvConfig(name="model1", n_actions=3, **env), store=store,
                    budget=BudgetConfig(episodes=1, turns=turns))
    out = []
    for min_turns in (0, 10**12):
        runner = TrialRunner(cfg, 1)
        runner.table_min_turns = min_turns
        counts = runner.run(turns)
        out.append((runner, counts))
    return out


@pytest.mark.parametrize("store, env", [
    (StoreConfig(name="vqe", n=13, noise=0.03), {}),
    (StoreConfig(name="vqe", n=10, arrangement="random"), {"random_step": True}),
    (StoreConfig(name="vqe", n=20, noise=0.01), {"moving": True, "moving_period": 2000})])
def test_trials_with_the_table_equal_those_without(store, env):
    (fast, c_fast), (slow, c_slow) = _trial_pair(store, 40_000, **env)
    assert fast.store.ptab.shape[0] > 0 and slow.store.ptab.shape[0] == 0
    assert c_fast == c_slow
    assert store_nbytes(fast.store) == store_nbytes(slow.store)
    for name, f in fast.store._asdict().items():
        if isinstance(f, np.ndarray) and name != "ptab":
            np.testing.assert_array_equal(f, getattr(slow.store, name))
    np.testing.assert_array_equal(fast.pos, slow.pos)
    np.testing.assert_array_equal(fast.rng, slow.rng)
    np.testing.assert_array_equal(fast.clock, slow.clock)
