"""The LBG vector quantiser grouping STVs in Model I's addition (thesis 6.4.2, docs/model.md §6).

Thesis steps: 1) put quantisation vectors (QVs) at random; 2) give each input vector to its
nearest QV; 3) move each QV toward its group's centroid; 4) repeat until the QVs stop moving
(movement below the threshold 0.1). The number of QVs is not known in advance: while the group
with the largest error is widely spread (its RMS radius above ``spread``), a QV is added by
splitting that group's QV in two, displaced in a random direction ("put on noise and move QV
in random direction"), and steps 2-4 run again, up to ``k_max`` QVs.

Movement is *relative*: the largest QV displacement of an iteration divided by the RMS radius
of all input vectors about their mean, so the threshold 0.1 does not depend on units.
Deterministic given the numpy Generator passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compiled import MAX_DIM
from .compiled.lbg_passes import assign as fast_assign
from .compiled.lbg_passes import grow as fast_grow
from .compiled.lbg_passes import refine as fast_refine
from .compiled.lbg_passes import split_bounds


@dataclass
class LbgResult:
    """codebook: (K, D) QVs; labels: (n,) nearest QV of each input (ties -> lowest index);
    error: (K,) sum of squared distances of each group to its QV; movement: relative movement
    of the last iteration; iterations: assign/move iterations in all; converged: every refine
    stopped below the threshold (not by ``max_iter``)."""

    codebook: np.ndarray
    labels: np.ndarray
    error: np.ndarray
    movement: float
    iterations: int
    converged: bool


def nearest(points: np.ndarray, codebook: np.ndarray) -> np.ndarray:
    """(n,) index of the nearest codebook vector (Euclidean; ties -> lowest index)."""
    d2 = ((points[:, None, :] - codebook[None, :, :]) ** 2).sum(-1)
    return np.argmin(d2, axis=1)


def group_error(points: np.ndarray, codebook: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(K,) sum of squared distances of each group's inputs to its QV."""
    sq = ((points - codebook[labels]) ** 2).sum(1)
    return np.bincount(labels, weights=sq, minlength=codebook.shape[0])


class _Bounds:
    """The inputs' assignment state of the compiled passes (labels, Hamerly's u and l)."""

    def __init__(self, n: int):
        self.labels = np.zeros(n, np.int64)
        self.u = np.full(n, np.inf)
        self.l = np.zeros(n)


def _refine(points, codebook, scale, threshold, max_iter, step, bounds):
    if bounds is not None:
        codebook, movement, it = fast_refine(points, codebook, scale, threshold, max_iter,
                                             step, bounds.labels, bounds.u, bounds.l)
        return codebook, movement, it, movement < threshold
    return _refine_reference(points, codebook, scale, threshold, max_iter, step)


def _assign(points, codebook, bounds):
    """(labels, error, counts) of a codebook."""
    if bounds is not None:
        err, counts = fast_assign(points, codebook, bounds.labels, bounds.u, bounds.l)
        return bounds.labels.copy(), err, counts
    labels = nearest(points, codebook)
    return (labels, group_error(points, codebook, labels),
            np.bincount(labels, minlength=codebook.shape[0]))


def _refine_reference(points, codebook, scale, threshold, max_iter, step):
    """Assign / move until the relative movement is below ``threshold`` (or max_iter)."""
    k = codebook.shape[0]
    movement, it = np.inf, 0
    while it < max_iter:
        labels = nearest(points, codebook)
        counts = np.bincount(labels, minlength=k)
        sums = np.zeros_like(codebook)
        np.add.at(sums, labels, points)
        have = counts > 0  # a QV without inputs stays where it is
        target = codebook.copy()
        target[have] = sums[have] / counts[have, None]
        moved = step * (target - codebook)
        codebook = codebook + moved
        it += 1
        movement = float(np.sqrt((moved ** 2).sum(1)).max()) / scale
        if movement < threshold:
            break
    return codebook, movement, it, movement < threshold


GROW_MAX_DIM = 7  # numpy sums a row of <= 7 terms in order, as the compiled loop does
GROW_BLOCK = 32  # random directions drawn ahead at first (then twice as many each time)


def _grow(points, codebook, scale, threshold, max_iter, step, spread, k_max, rng, bounds):
    """lbg's growth loop compiled (``vqe.adapt.compiled.lbg_passes.grow``), its random
    directions drawn ahead in blocks: the generator's state is then set back and advanced by
    the rows used, so the stream is the Python loop's (``standard_normal((m, D))`` draws what m
    calls of ``standard_normal(D)`` do). Returns what :func:`_grow_reference` does."""
    dim = points.shape[1]
    state = rng.bit_generator.state
    normals = np.zeros((0, dim))
    norms = np.zeros(0)
    used, iters, converged, movement = 0, 0, True, None
    block = max(1, min(k_max - codebook.shape[0], GROW_BLOCK))  # a split adds one QV
    while True:
        more = rng.standard_normal((block, dim))
        normals = np.concatenate([normals, more])
        # np.linalg.norm of a real vector is sqrt(x.dot(x)); taken so, without its overhead
        norms = np.concatenate([norms, np.sqrt([r.dot(r) for r in more])])
        codebook, moved, it, ok, used, again = fast_grow(
            points, codebook, scale, threshold, max_iter, step, spread, k_max, bounds.labels,
            bounds.u, bounds.l, normals, norms, used)
        iters += it
        converged &= ok
        if moved >= 0.0:
            movement = moved
        if not again:
            break
        block *= 2
    rng.bit_generator.state = state
    if used:
        rng.standard_normal((used, dim))
    return codebook, movement, iters, converged


def _grow_reference(points, codebook, scale, threshold, max_iter, step, spread, k_max, rng,
                    bounds):
    """lbg's growth loop (the reference of :func:`_grow`): while fewer than k_max QVs exist and
    the group of largest error is spread wider than ``spread``, split its QV in two, displaced
    in a random direction, and refine. Returns (codebook, movement of the last refine or None,
    iterations, converged)."""
    movement, iters, converged = None, 0, True
    while codebook.shape[0] < k_max:
        labels, err, counts = _assign(points, codebook, bounds)
        worst = int(np.argmax(err))
        radius = np.sqrt(err[worst] / max(counts[worst], 1))
        if counts[worst] < 2 or radius <= spread:
            break
        u = rng.standard_normal(points.shape[1])
        delta = 0.5 * radius * u / max(np.linalg.norm(u), 1e-300)
        old = codebook[worst].copy()
        codebook = np.vstack([codebook, codebook[worst] + delta])
        codebook[worst] -= delta
        if bounds is not None:
            moved = float(np.sqrt(((codebook[worst] - old) ** 2).sum())) * (1.0 + 1e-9)
            split_bounds(points, codebook, worst, moved, bounds.labels, bounds.u, bounds.l)
        codebook, movement, it, ok = _refine(points, codebook, scale, threshold, max_iter,
                                             step, bounds)
        iters += it
        converged &= ok
    return codebook, movement, iters, converged


def lbg(points: np.ndarray, k_max: int, rng: np.random.Generator, threshold: float = 0.1,
        max_iter: int = 100, step: float = 1.0, spread: float = 0.0,
        k_init: int = 1, fast: bool | None = None) -> LbgResult:
    """Quantise ``points`` (n, D) with at most ``k_max`` QVs.

    threshold: relative movement that ends a refine, > 0 (thesis: 0.1); max_iter: iterations
    per refine; step: fraction of the way to the centroid a QV moves per iteration, (0, 1]
    (1 = classical LBG / Lloyd); spread: split while the worst group's RMS radius exceeds this
    (observation units, >= 0); k_init: QVs placed at random input vectors to start (1..k_max);
    fast: compiled assign / refine passes (vqe.adapt.compiled.lbg_passes; default when D <= 7),
    else their numpy twins -- the same bytes either way.
    """
    points = np.ascontiguousarray(points, np.float64)
    fast = points.ndim == 2 and points.shape[1] <= MAX_DIM if fast is None else bool(fast)
    n = points.shape[0]
    if n == 0 or k_max < 1:
        raise ValueError("lbg needs at least one point and k_max >= 1")
    if not 0.0 < step <= 1.0 or threshold <= 0.0:
        raise ValueError(f"lbg step={step} must be in (0, 1], threshold={threshold} > 0")
    k0 = int(min(max(k_init, 1), k_max, n))
    codebook = points[np.sort(rng.choice(n, k0, replace=False))].copy()
    scale = float(np.sqrt(((points - points.mean(0)) ** 2).sum(1).mean()))
    if scale == 0.0:  # every input identical: one QV is exact
        return LbgResult(points[:1].copy(), np.zeros(n, np.int64), np.zeros(1), 0.0, 0, True)
    bounds = _Bounds(n) if fast else None
    codebook, movement, iters, ok = _refine(points, codebook, scale, threshold, max_iter, step,
                                            bounds)
    converged = ok
    grow = _grow if bounds is not None and points.shape[1] <= GROW_MAX_DIM else _grow_reference
    codebook, moved, more, conv = grow(points, codebook, scale, threshold, max_iter, step, spread,
                                       k_max, rng, bounds)
    movement = movement if moved is None else moved
    iters += more
    converged &= conv
    labels, err, _ = _assign(points, codebook, bounds)
    return LbgResult(codebook, labels, err, movement, iters, bool(converged))
