"""Turned lattices by arithmetic (vqe.kernels.rotated): the certified cell is brute force's
nearest site on every query (random, on and beside cell edges to the last ulp, ties, the arena
border), and trials with it are the trials of the candidate grid, bit for bit."""

import numpy as np
import pytest

from vqe.config import BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.kernels.rotated import (
    FRAME_TOL,
    lattice_coords,
    lattice_frame,
    lattice_nearest_batch,
    lattice_size,
)
from vqe.kernels.stores import DERIVED_FIELDS
from vqe.nn.brute import nearest_kernel
from vqe.stores import sites_store
from vqe.stores.arrangements import jitter_sites, lattice_sites, rotate_sites
from vqe.trial import TrialRunner, run_trial
from vqe.twin import run_trial_twin

BOXES = {"model2": (np.full(2, -100.0), np.full(2, 100.0)), "model1": (np.zeros(2), np.ones(2))}


def turned(m, angle, world="model2"):
    lo, hi = BOXES[world]
    return rotate_sites(lattice_sites(m, lo, hi), angle, (lo + hi) / 2.0)


def brute_nearest(sites, points):
    """The nearest site by a scan of every site (summed over dimensions in order, ties to
    the lowest index: the turn loop's rule)."""
    out = np.empty(len(points), np.int64)
    nearest_kernel(sites, np.ascontiguousarray(points), out)
    return out


def certified(sites, points):
    out = np.empty(len(points), np.int64)
    lattice_nearest_batch(sites, lattice_size(sites), np.ascontiguousarray(points), out)
    return out


def world_points(sites, uv):
    """Points at lattice coordinates uv (the exact inverse map, rounded once)."""
    a, b, t0, t1, _ = lattice_frame(sites, lattice_size(sites))
    s = a * a + b * b
    du, dv = uv[:, 0] - t0, uv[:, 1] - t1
    return np.stack([(a * du - b * dv) / s, (b * du + a * dv) / s], axis=1)


def ulp_neighbours(points, steps=(-3, -2, -1, 1, 2, 3)):
    """Each point moved by k ulps in x, in y, and in both."""
    out = [points]
    for k in steps:
        for mask in ((1, 0), (0, 1), (1, 1)):
            p = points.copy()
            for d in (0, 1):
                if mask[d]:
                    for _ in range(abs(k)):
                        p[:, d] = np.nextafter(p[:, d], np.sign(k) * np.inf)
            out.append(p)
    return np.concatenate(out)


@pytest.mark.parametrize("m, angle, world", [(20, 30.0, "model2"), (10, 45.0, "model2"),
                                             (20, 5.0, "model1"), (7, 33.3, "model2"),
                                             (20, 90.0, "model1"), (2, 60.0, "model2")])
def test_turned_lattices_are_found_and_others_refused(m, angle, world):
    sites = turned(m, angle, world)
    assert lattice_size(sites) == m
    a, b, t0, t1, margin = lattice_frame(sites, m)
    assert 0.0 < margin < 1e-8  # ~1e-9 cell widths: ~1 query in 10^8 falls back
    u, v = lattice_coords(sites[:, 0], sites[:, 1], a, b, t0, t1)
    k = np.arange(m * m)
    assert np.abs(u - (k % m + 0.5)).max() < 1e-2 * FRAME_TOL  # ~5e-15: the rotation's rounding
    assert np.abs(v - (k // m + 0.5)).max() < 1e-2 * FRAME_TOL
    rng = np.random.default_rng(m)
    lo, hi = BOXES[world]
    cell = float(hi[0] - lo[0]) / m
    assert lattice_size(jitter_sites(sites, 1e-9 * cell, rng)) == 0
    assert lattice_size(sites[rng.permutation(m * m)]) == 0  # not in row order
    assert lattice_size(sites[:, ::-1].copy()) == 0  # mirrored: j turns the other way
    assert lattice_size(sites[:-1]) == 0 and lattice_size(sites[:1]) == 0
    assert lattice_size(np.zeros((m * m, 2))) == 0  # coincident sites
    bad = sites.copy()
    bad[-1, 0] = np.nan
    assert lattice_size(bad) == 0
    assert lattice_size(np.zeros((m * m, 3))) == 0  # 2-D only


@pytest.mark.parametrize("m, angle", [(20, 30.0), (10, 45.0), (20, 0.0), (20, 90.0),
                                      (7, 33.3)])
def test_certified_cells_are_brute_forces_nearest_site(m, angle):
    """1.2 M random points over the box and beyond it, 0.6 M on and beside every cell edge of
    the lattice (the boundaries, to +-3 ulps, and margins from 1e-15 to 1e-6 cell widths),
    every lattice corner (four sites tie), and the arena's border and corners."""
    sites = turned(m, angle)
    lo, hi = BOXES["model2"]
    rng = np.random.default_rng(int(angle * 10) + m)
    parts = [rng.uniform(lo * 1.3, hi * 1.3, (1_200_000, 2))]
    # points on the cell edges (u or v an integer), then 1e-15 .. 1e-6 cell widths off them
    edge = rng.integers(-1, m + 2, 20_000).astype(np.float64)
    along = rng.uniform(-1.0, m + 1.0, 20_000)
    off = np.concatenate([np.zeros(4000), rng.choice([-1, 1], 16_000)
                          * 10.0 ** rng.uniform(-15, -6, 16_000)])
    on_u = np.stack([edge + off, along], axis=1)
    on_v = np.stack([along, edge + off], axis=1)
    corners = np.stack(np.meshgrid(np.arange(m + 1.0), np.arange(m + 1.0)), -1).reshape(-1, 2)
    near = world_points(sites, np.concatenate([on_u, on_v, corners]))
    parts.append(ulp_neighbours(near[:8000]))
    parts.append(near)
    side = np.linspace(lo[0], hi[0], 2001)
    border = np.concatenate([np.stack([side, np.full_like(side, c)], 1) for c in (lo[0], hi[0])]
                            + [np.stack([np.full_like(side, c), side], 1)
                               for c in (lo[0], hi[0])])
    parts.append(ulp_neighbours(border, (-1, 1)))
    points = np.concatenate(parts)
    got = certified(sites, points)
    want = brute_nearest(sites, points)
    ok = got >= 0
    np.testing.assert_array_equal(got[ok], want[ok])
    assert ok[:1_200_000].mean() > 1 - 1e-6  # random points: all but ~1e-9 of them certified
    assert (~ok[1_200_000:]).sum() > 1000  # the edges' points are refused ...
    # ... and need to be: there the naive cell (the float coordinates floored) is wrong
    a, b, t0, t1, _ = lattice_frame(sites, m)
    u, v = lattice_coords(points[:, 0], points[:, 1], a, b, t0, t1)
    naive = (np.clip(np.floor(u), 0, m - 1) + m * np.clip(np.floor(v), 0, m - 1)).astype(int)
    assert np.any(naive[~ok] != want[~ok])


def test_points_far_outside_and_not_numbers_are_refused():
    sites = turned(10, 30.0)
    points = np.array([[1e6, 0.0], [0.0, -1e6], [np.nan, 0.0], [0.0, np.inf], [-np.inf, 1.0]])
    assert np.all(certified(sites, points) == -1)


def test_the_store_knows_a_turned_lattice():
    lo, hi = BOXES["model2"]
    for angle, n in ((30.0, -20), (0.0, 20), (90.0, -20)):
        st = sites_store(turned(20, angle), 4, lo, hi)
        assert int(st.n[0]) == n  # aligned: the Q-Table's geometry (vqe.kernels.polar)
    rng = np.random.default_rng(3)
    assert int(sites_store(jitter_sites(turned(20, 30.0), 1.0, rng), 4, lo, hi).n[0]) == 0


def _without_arithmetic(runner):
    """The runner's store with n = 0: the candidate grid answers every lookup."""
    runner.store = runner.store._replace(n=np.zeros(1, np.int64))
    runner.clock[1] = -1
    runner.run(0)
    return runner


@pytest.mark.parametrize("world, n, angle, n_actions", [
    ("model2", 20, 30.0, 4), ("model2", 10, 45.0, 3), ("model2", 20, 85.0, 6),
    ("model1", 20, 30.0, 3), ("model1", 20, 45.0, 3)])
def test_trials_equal_the_candidate_grids_bit_for_bit(world, n, angle, n_actions):
    """The turn loop on a turned lattice, against the same trial with the arithmetic off;
    traced (every observation) and untraced."""
    env = EnvConfig(name=world, n_actions=n_actions)
    cfg = RunConfig(env=env, store=StoreConfig(name="vqe", n=n, angle=angle),
                    budget=BudgetConfig(episodes=1, turns=60_000))
    fast, slow = TrialRunner(cfg, 1), _without_arithmetic(TrialRunner(cfg, 1))
    assert int(fast.store.n[0]) == -n
    for runner in (fast, slow):
        runner.counts = runner.run(60_000)
    turns = 2000
    traces = []
    for runner in (fast, slow):
        d = runner.world.dim
        tr = (np.zeros((turns, d)), np.zeros((turns, d)), np.zeros(turns, np.int64),
              np.zeros(turns, np.int8), np.zeros(turns, np.int64))
        runner.run(turns, trace=tr)
        traces.append(tr)
    assert fast.counts == slow.counts
    for name, f in fast.store._asdict().items():  # (n differs; the slow set, n = 0 in
        # Model I, gets the polar sites table, a lookup aid)
        if isinstance(f, np.ndarray) and name not in ("n", *DERIVED_FIELDS):
            np.testing.assert_array_equal(f, getattr(slow.store, name))
    for f, s in zip(*traces, strict=True):
        np.testing.assert_array_equal(f, s)
    np.testing.assert_array_equal(fast.pos, slow.pos)
    np.testing.assert_array_equal(fast.rng, slow.rng)


@pytest.mark.parametrize("world, n, angle, n_actions, action_angle", [
    ("model2", 8, 30.0, 4, 45.0), ("model1", 9, 60.0, 3, 0.0)])
def test_trials_equal_the_plain_python_twin(world, n, angle, n_actions, action_angle):
    """run_trial end to end on a turned lattice (the path ch5_m2_rotation and ch5_m1_rotation
    take) against the twin, whose lookup scans every site."""
    env = EnvConfig(name=world, n_actions=n_actions)
    if world == "model2":
        env.action_angle, env.reward_radius = action_angle, 25.0
    cfg = RunConfig(env=env, store=StoreConfig(name="vqe", n=n, angle=angle),
                    budget=BudgetConfig(episodes=2, turns=3000), seed=5)
    kernel, twin = run_trial(cfg, 1), run_trial_twin(cfg, 1)
    assert int(TrialRunner(cfg, 1).store.n[0]) == -n
    np.testing.assert_array_equal(kernel.episodes["rewards"], twin.rewards)
    np.testing.assert_array_equal(kernel.episodes["wall_hits"], twin.wall_hits)
    np.testing.assert_array_equal(kernel.snapshot.q, twin.q)
    np.testing.assert_array_equal(kernel.snapshot.visits, twin.visits)
    assert kernel.episodes["rewards"].sum() > 0
