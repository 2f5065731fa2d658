"""Benchmark site sets: exact sizes, determinism, and each arrangement's defining property."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from vqe.nn.sites import (
    ARRANGEMENTS,
    lattice_divisions,
    make_queries,
    make_sites,
    rotate_pairs,
)


def rng(seed=0):
    return np.random.default_rng(seed)


@pytest.mark.parametrize("arrangement", ARRANGEMENTS)
@pytest.mark.parametrize("n_sites,dims", [(100, 2), (300, 4), (200, 40)])
def test_shape_and_determinism(arrangement, n_sites, dims):
    a = make_sites(arrangement, n_sites, dims, rng(1))
    b = make_sites(arrangement, n_sites, dims, rng(1))
    assert a.shape == (n_sites, dims) and a.dtype == np.float64
    assert np.array_equal(a, b)
    assert np.isfinite(a).all()


def test_lattice_divisions():
    assert lattice_divisions(100, 2) == 10 and lattice_divisions(10_000, 4) == 10
    assert lattice_divisions(1000, 2) == 32  # 31^2 = 961 < 1000 <= 32^2
    assert lattice_divisions(100_000, 40) == 2 and lattice_divisions(100_000, 16) == 3
    for n in (100, 1000, 10_000, 100_000):
        for d in (2, 4, 8, 16, 24, 32, 40):
            g = lattice_divisions(n, d)
            assert g**d >= n and (g == 2 or (g - 1) ** d < n)


def test_full_lattice_is_the_cell_centres():
    sites = make_sites("lattice", 100, 2, rng())
    assert np.array_equal(sites[:3], [[0.05, 0.05], [0.15, 0.05], [0.25, 0.05]])  # dim 0 fastest
    assert len(np.unique(sites, axis=0)) == 100


@pytest.mark.parametrize("n_sites,dims", [(1000, 2), (500, 24), (1000, 40)])
def test_partial_lattice_has_distinct_cells(n_sites, dims):
    sites = make_sites("lattice", n_sites, dims, rng(3))
    g = lattice_divisions(n_sites, dims)
    cells = np.round(sites * g - 0.5)
    assert np.allclose(cells, sites * g - 0.5) and cells.min() >= 0 and cells.max() <= g - 1
    assert len(np.unique(cells, axis=0)) == n_sites


def test_rotation_preserves_distances_and_jitter_is_bounded():
    lat = make_sites("lattice", 256, 4, rng(4))
    rot = rotate_pairs(lat, 30.0)
    d0 = np.linalg.norm(lat[:, None] - lat[None], axis=-1)
    d1 = np.linalg.norm(rot[:, None] - rot[None], axis=-1)
    assert np.allclose(d0, d1) and not np.allclose(lat, rot)
    assert np.array_equal(make_sites("rotated", 256, 4, rng(4), angle=30.0), rot)
    jit = make_sites("jittered", 256, 4, rng(4), jitter=0.25)
    g = lattice_divisions(256, 4)
    assert np.abs(jit - lat).max() <= 0.25 / g and np.abs(jit - lat).max() > 0.1 / g


@pytest.mark.parametrize("n_sites,dims", [(300, 2), (1500, 4), (300, 16), (200, 40)])
def test_radius_rule(n_sites, dims):
    """Grown sites lie in the cube and no two are within r (every site was created farther
    than r from all earlier ones)."""
    sites = make_sites("radius", n_sites, dims, rng(5))
    r = 0.5 * n_sites ** (-1.0 / dims)
    assert sites.min() >= 0.0 and sites.max() <= 1.0
    dist, _ = cKDTree(sites).query(sites, k=2)
    assert dist[:, 1].min() > r


def test_radius_rule_refuses_an_impossible_set():
    with pytest.raises(RuntimeError, match="radius arrangement"):
        make_sites("radius", 50, 2, rng(), radius_scale=5.0)


def test_queries():
    sites = make_sites("uniform", 500, 8, rng(6))
    uni = make_queries("uniform", 100, sites, rng(7))
    assert uni.shape == (100, 8) and uni.min() >= 0.0 and uni.max() < 1.0
    near = make_queries("near", 100, sites, rng(7))
    d_near = cKDTree(sites).query(near)[0]
    d_uni = cKDTree(sites).query(uni)[0]
    assert np.median(d_near) < 0.8 * np.median(d_uni)
    with pytest.raises(ValueError, match="query_kind"):
        make_queries("grid", 5, sites, rng())
    with pytest.raises(ValueError, match="arrangement"):
        make_sites("hexagonal", 5, 2, rng())
