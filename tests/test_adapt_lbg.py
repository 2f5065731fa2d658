"""LBG: recovers well-separated clusters exactly, honours its stopping rules, is seeded."""

import numpy as np
import pytest
from scipy.cluster.vq import kmeans2

from vqe.adapt.lbg import group_error, lbg, nearest

CENTRES = np.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [0.9, 0.9], [0.5, 0.5]])


def _clusters(seed, per=200, sd=0.01):
    rng = np.random.default_rng(seed)
    pts = np.concatenate([c + sd * rng.standard_normal((per, 2)) for c in CENTRES])
    truth = np.repeat(np.arange(len(CENTRES)), per)
    return pts, truth


def _match(codebook, centres):
    """Permutation putting codebook rows in the order of the nearest centre."""
    order = nearest(centres, codebook)
    assert len(set(order.tolist())) == len(centres)
    return codebook[order]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_exact_cluster_means(seed):
    pts, truth = _clusters(seed)
    res = lbg(pts, k_max=5, rng=np.random.default_rng(seed), spread=0.05)
    assert res.codebook.shape == (5, 2) and res.converged
    exact = np.array([pts[truth == j].mean(0) for j in range(5)])
    np.testing.assert_allclose(_match(res.codebook, exact), exact, atol=1e-12)
    # the same answer as scipy's k-means started at the true centres
    km, _ = kmeans2(pts, CENTRES.copy(), minit="matrix", iter=50)
    np.testing.assert_allclose(_match(res.codebook, km), km, atol=1e-12)


def test_spread_stops_splitting_before_k_max():
    pts, _ = _clusters(3, sd=0.01)
    res = lbg(pts, k_max=20, rng=np.random.default_rng(0), spread=0.05)
    assert res.codebook.shape[0] == 5  # each group's RMS radius ~0.014 <= 0.05: no more splits
    radius = np.sqrt(res.error / np.bincount(res.labels))
    assert radius.max() <= 0.05
    more = lbg(pts, k_max=8, rng=np.random.default_rng(0), spread=0.0)
    assert more.codebook.shape[0] == 8  # spread 0: splits up to k_max


def test_movement_threshold_is_the_stopping_rule():
    pts, _ = _clusters(4, sd=0.2)
    for thr in (0.3, 0.1, 1e-6):
        res = lbg(pts, k_max=1, rng=np.random.default_rng(1), threshold=thr, step=0.3,
                  max_iter=1000)
        assert res.converged and res.movement < thr
    # with step 0.3 a refine ends by the threshold: a looser threshold stops earlier
    loose = lbg(pts, 1, np.random.default_rng(1), threshold=0.3, step=0.3)
    tight = lbg(pts, 1, np.random.default_rng(1), threshold=1e-6, step=0.3, max_iter=1000)
    assert loose.iterations < tight.iterations
    np.testing.assert_allclose(tight.codebook[0], pts.mean(0), atol=1e-5)
    capped = lbg(pts, 1, np.random.default_rng(1), threshold=1e-12, step=0.01, max_iter=3)
    assert not capped.converged and capped.iterations == 3


def test_deterministic_and_errors_consistent():
    pts, _ = _clusters(5, sd=0.05)
    a = lbg(pts, 7, np.random.default_rng(9))
    b = lbg(pts, 7, np.random.default_rng(9))
    assert np.array_equal(a.codebook, b.codebook) and np.array_equal(a.labels, b.labels)
    np.testing.assert_allclose(a.error, group_error(pts, a.codebook, a.labels))
    assert np.array_equal(a.labels, nearest(pts, a.codebook))


def test_degenerate_inputs():
    same = np.ones((10, 2))
    res = lbg(same, 5, np.random.default_rng(0))
    assert res.codebook.shape == (1, 2) and res.error.sum() == 0
    with pytest.raises(ValueError):
        lbg(np.zeros((0, 2)), 3, np.random.default_rng(0))
