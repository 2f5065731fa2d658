"""The polar shortcut (vqe.kernels.polar): lattice rows without atan2 in Model I and the bait
world, equal to the exact path's bit for bit, near every cell boundary too."""

import math

import numpy as np
import pytest

from vqe.config import EnvConfig, LearnerConfig, RunConfig, StoreConfig
from vqe.kernels.polar import POLAR_BINS, polar_table, pseudo_angle
from vqe.kernels.turns import Trace, TurnState, kernel
from vqe.stores.arrangements import jitter_sites, lattice_of, lattice_sites, rotate_sites
from vqe.trial import TrialRunner


@pytest.mark.parametrize("dim, n", [(1, 2), (2, 5), (2, 13), (2, 20), (3, 4)])
def test_lattice_of_inverts_lattice_sites(dim, n):
    lo, hi = np.linspace(-1.0, 0.3, dim), np.linspace(0.5, 2.0, dim)
    found = lattice_of(lattice_sites(n, lo, hi))
    assert found is not None
    np.testing.assert_allclose(found[0], lo, rtol=0, atol=1e-12)
    np.testing.assert_allclose(found[1], n / (hi - lo), rtol=1e-12)
    assert found[2] == n


def test_lattice_of_refuses_every_other_set():
    sites = lattice_sites(6, np.zeros(2), np.ones(2))
    rng = np.random.default_rng(0)
    assert lattice_of(rotate_sites(sites, 10.0, np.full(2, 0.5))) is None
    assert lattice_of(jitter_sites(sites, 1e-9, rng)) is None  # 6e-9 cell widths off
    assert lattice_of(sites[rng.permutation(36)]) is None  # not in row order
    assert lattice_of(sites[:35]) is None  # not n^2 sites
    assert lattice_of(sites[:1]) is None  # one site: no lattice to speak of
    assert lattice_of(np.zeros((4, 2))) is None  # coincident sites


def test_pseudo_angle_increases_with_the_angle_from_minus_2_to_2():
    angles = np.linspace(-math.pi, math.pi, 10_001)[1:]  # (-pi, pi]
    p = np.array([pseudo_angle(math.cos(a), math.sin(a)) for a in angles])
    assert np.all(np.diff(p) > 0)
    assert -2.0 < p[0] and p[-1] <= 2.0 and pseudo_angle(-1.0, 0.0) == 2.0
    assert pseudo_angle(0.0, 1.0) == 1.0 and pseudo_angle(1.0, 0.0) == 0.0
    assert math.isnan(pseudo_angle(0.0, 0.0))


def test_polar_table_of_four_cells_by_hand():
    """x1 in [0, 1] in 4 cells: boundaries at relative angles -90, 0 and 90 degrees
    (pseudo-angles -1, 0, 1) and the wrap behind the agent (-2, 2)."""
    bound, below, above = np.empty(POLAR_BINS), np.empty(POLAR_BINS, np.int64), np.empty(
        POLAR_BINS, np.int64)
    polar_table(0.0, 4.0, 4, bound, below, above)
    per_unit = POLAR_BINS // 4  # bins per pseudo-angle unit
    for p, cell_below, cell_above in [(-1.0, 0, 1), (0.0, 1, 2), (1.0, 2, 3)]:
        b = int((p + 2.0) * per_unit)  # the bin starting at p, and the one ending there
        for k in (b - 1, b):
            assert abs(bound[k] - p) < 1e-15
            assert (below[k], above[k]) == (cell_below, cell_above)
    assert bound[0] == -2.0 and above[0] == 0  # just past the wrap: x1 near 0
    assert bound[-1] == 2.0 and below[-1] == 3  # just before it: x1 near 1
    for k, cell in [(10, 0), (100, 1), (150, 2), (240, 3)]:  # bins away from boundaries
        assert bound[k] == np.inf and below[k] == cell


def _runner(store: StoreConfig, world="model1", **env):
    cfg = RunConfig(env=EnvConfig(name=world, n_actions=3, **env), store=store,
                    learner=LearnerConfig(epsilon=0.0))
    runner = TrialRunner(cfg, 0)
    runner.store.q[:, :] = 0.0
    runner.store.q[:, 0] = 1.0  # action 0 (straight on) is greedy everywhere
    return runner


def _one_turn(runner, store, start, traced):
    """Row after one straight turn from start = (x, y, heading); the trace's s' if traced."""
    w = runner.world
    st = store._replace(**{f: v.copy() for f, v in store._asdict().items()
                           if isinstance(v, np.ndarray)})  # Q-Block adds cells
    trace = Trace(np.zeros((1, w.dim)), np.zeros((1, w.dim)), np.zeros(1, np.int64),
                  np.zeros(1, np.int8), np.zeros(1, np.int64)) if traced else runner._no_trace
    clock = np.array([0, 0], dtype=np.int64)
    turns = kernel(w.kind, st.kind, w.dim, w.n_actions)
    state = TurnState(runner.rng.copy(), np.array(start, dtype=np.float64), clock,
                      np.zeros(2, np.int64))
    turns(1, w.params, w.geo, runner.learner, st, state, trace)
    return int(clock[1]), trace[1][0] if traced else None


def _starts_near_boundaries(runner, store, rng, bait_index=0):
    """Starts whose straight move ends near a cell boundary of one bait's distance, of its
    relative angle, or of both, at relative offsets from 0 to 1e-8 (the rounding of the move:
    ~1e-15), the ends inside the arena."""
    w = runner.world
    norm, step, arena = w.params.norm, w.params.step, w.params.arena
    centres = np.empty_like(w.geo)
    w.module.areas(w.params, w.geo, 1, centres)  # where the baits are after the turn
    bait = centres[bait_index]
    n, d = int(store.n[0]), 2 * bait_index
    lo, inv_w = store.lo[d: d + 2], store.inv_w[d: d + 2]
    offsets = [0.0, 1e-15, -1e-15, 1e-12, -1e-12, 3e-10, -3e-10, 9e-10, -9e-10, 2e-9, -2e-9,
               1e-8, -1e-8]
    radii = [norm * (lo[0] + k / inv_w[0]) for k in range(1, n)]
    angles = [2.0 * math.pi * (lo[1] + k / inv_w[1]) - math.pi for k in range(0, n + 1)]

    def end_at(r, rel, heading):  # the end at distance r from the bait, relative angle rel
        return bait - r * np.array([math.cos(heading + rel), math.sin(heading + rel)])

    def inside(end):
        return bool(np.all(np.abs(end) < 0.95 * arena))

    starts = []
    for _ in range(3):
        h = math.radians(rng.uniform(0.0, 360.0))
        # (radius, relative angle, offset applies to: 0 radius, 1 angle, 2 both)
        # (one placement inside the arena per boundary, where there is one)
        targets = [next(((r, rel, 0) for rel in rng.uniform(-math.pi, math.pi, 40)
                         if inside(end_at(r, rel, h))), None) for r in radii]
        targets += [next(((r, a, 1) for r in rng.uniform(10.0, 90.0, 40)
                          if inside(end_at(r, a, h))), None) for a in angles]
        targets += [(r, a, 2) for r in radii[:2] for a in angles[1:-1]
                    if inside(end_at(r, a, h))]
        targets = [tg for tg in targets if tg is not None]
        for eps in offsets:
            for r, rel, which in targets:
                end = end_at(r * (1 + eps) if which != 1 else r, rel + eps if which else rel, h)
                starts.append((end[0] - step * math.cos(h), end[1] - step * math.sin(h),
                               math.degrees(h)))
    return starts


@pytest.mark.parametrize("store, env", [
    (StoreConfig(name="vqe", n=20), {}),
    (StoreConfig(name="vqe", n=13), {"step": 2.5}),
    (StoreConfig(name="vqe", n=8), {"moving": True}),
    (StoreConfig(name="lattice", n=7), {}),
    (StoreConfig(name="lattice", n=20), {"turn_angle": 45.0}),
    (StoreConfig(name="qblock", n=11), {}),
    (StoreConfig(name="lattice", n=6), {"world": "baitworld", "n_baits": 2}),
    (StoreConfig(name="vqe", n=4), {"world": "baitworld", "n_baits": 2}),
    (StoreConfig(name="qblock", n=10), {"world": "baitworld", "n_baits": 3}),
])
def test_shortcut_rows_equal_the_exact_path_near_every_boundary(store, env):
    """An untraced turn takes the shortcut; a traced one computes the observation (atan2) and
    looks it up: both give the same row from starts whose moves end on, and 1e-15 to 1e-8
    from, the lattice's cell boundaries of each bait in turn."""
    runner = _runner(store, **env)
    st = runner.store
    assert int(st.n[0]) == store.n  # the VQE lattice is known as one
    starts = [s for b in range(runner.world.geo.shape[0])
              for s in _starts_near_boundaries(runner, st, np.random.default_rng(store.n), b)]
    near = 0
    for start in starts:
        fast, _ = _one_turn(runner, st, start, traced=False)
        exact, obs = _one_turn(runner, st, start, traced=True)
        assert fast == exact, (start, obs)
        u = (obs - st.lo) * st.inv_w
        near += np.min(np.abs(u - np.round(u))) < 1e-8
    assert near > len(starts) // 3  # most ends landed that near a boundary


def test_the_shortcut_is_what_an_untraced_turn_uses():
    """A wrong lattice description (cells 1 % narrower) changes untraced rows, not traced ones:
    the shortcut is live."""
    runner = _runner(StoreConfig(name="vqe", n=20))
    st = runner.store
    wrong = st._replace(inv_w=st.inv_w * 1.01)
    starts = _starts_near_boundaries(runner, st, np.random.default_rng(1))[:300]
    differ = sum(_one_turn(runner, wrong, s, False)[0] != _one_turn(runner, st, s, False)[0]
                 for s in starts)
    assert differ > 0
    assert all(_one_turn(runner, wrong, s, True)[0] == _one_turn(runner, st, s, True)[0]
               for s in starts)



def test_angle_dimensions_with_their_own_geometry_take_the_exact_path():
    """One table serves every bait's angle: a store whose second angle dimension is cut
    otherwise gets the exact path (same rows traced and untraced)."""
    runner = _runner(StoreConfig(name="lattice", n=6), world="baitworld", n_baits=2)
    st = runner.store
    inv_w = st.inv_w.copy()
    inv_w[3] *= 1.01
    odd = st._replace(inv_w=inv_w)
    starts = _starts_near_boundaries(runner, st, np.random.default_rng(2), 1)[:300]
    assert all(_one_turn(runner, odd, s, False)[0] == _one_turn(runner, odd, s, True)[0]
               for s in starts)
