"""The (1 + eps)-approximate k-d tree keeps its guarantee and returns true site indices."""

from __future__ import annotations

import numpy as np
import pytest

from vqe.nn import ApproxKDTree, KDTree
from vqe.nn.brute import sqdist_numpy


@pytest.mark.parametrize("dims", (2, 8, 40))
@pytest.mark.parametrize("eps", (0.0, 0.5, 2.0))
def test_within_one_plus_eps_of_the_nearest(dims, eps):
    rng = np.random.default_rng(dims)
    sites, points = rng.random((800, dims)), rng.random((200, dims))
    got = ApproxKDTree(eps=eps).build(sites).query(points)
    assert got.dtype == np.int64 and np.all((got >= 0) & (got < len(sites)))
    d2 = sqdist_numpy(sites, points)
    exact = np.sqrt(d2.min(axis=1))
    found = np.sqrt(d2[np.arange(len(points)), got])
    assert np.all(found <= (1.0 + eps) * exact * (1 + 1e-12))
    if eps == 2.0:  # the approximation is in use (an exact tree passes the bound too)
        assert np.any(found > exact)
    if eps == 0.0:  # exact up to tie-breaking
        assert np.allclose(found, exact, rtol=1e-12, atol=0)
        want = KDTree().build(sites).query(points)
        assert np.mean(got == want) == 1.0  # random data: no ties


def test_eps_check():
    with pytest.raises(ValueError, match="eps"):
        ApproxKDTree(eps=-1.0)
