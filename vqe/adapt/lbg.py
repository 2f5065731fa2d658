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
from .compiled.lbg_passes import fit as fast_fit
from .compiled.lbg_passes import rms_radius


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


GROW_BLOCK = 32  # random directions drawn ahead at first (then twice as many each time)


def _fit(points, codebook, scale, threshold, max_iter, step, spread, k_max, rng):
    """lbg after its first draw compiled (``vqe.adapt.compiled.lbg_passes.fit``), the random
    directions drawn ahead in blocks: the generator's state is then set back and advanced by
    the rows used, so the stream is the Python loop's (``standard_normal((m, D))`` draws what m
    calls of ``standard_normal(D)`` do). Returns what :func:`_fit_reference` does."""
    n, dim = points.shape
    k = codebook.shape[0]
    cb = np.empty((max(k, min(k_max, n)), dim))  # QVs beyond n need empty groups: rare
    cb[:k] = codebook
    labels, u, l = np.zeros(n, np.int64), np.full(n, np.inf), np.zeros(n)
    block = min(k_max, n) - k  # a split adds one QV (and needs a group of two inputs)
    state = rng.bit_generator.state if block > 0 else None
    block = max(1, min(block, GROW_BLOCK))
    normals, norms = np.zeros((0, dim)), np.zeros(0)
    used, first, movement, iters, converged = 0, True, np.inf, 0, True
    while True:
        if state is not None:
            more = rng.standard_normal((block, dim))
            # np.linalg.norm of a real vector is sqrt(x.dot(x)); vecdot takes each row's dot
            # with the same loop (numpy's DOUBLE_dot), without a Python call per row
            normals = np.concatenate([normals, more]) if used else more
            norms = np.concatenate([norms, np.sqrt(np.vecdot(more, more))]) if used else \
                np.sqrt(np.vecdot(more, more))
        cb, k, movement, iters, converged, used, again, err = fast_fit(
            points, cb, k, scale, threshold, max_iter, step, spread, k_max, labels, u, l,
            normals, norms, used, first, movement, iters, converged)
        if not again:
            break
        if state is None:  # (only when a split was not expected)
            state = rng.bit_generator.state
        first = False
        block *= 2
    if state is not None:
        rng.bit_generator.state = state
        if used:
            rng.standard_normal((used, dim))
    return cb[:k].copy(), labels, err, movement, iters, converged


def _fit_reference(points, codebook, scale, threshold, max_iter, step, spread, k_max, rng):
    """lbg after its first draw (the reference of :func:`_fit`): refine, grow, assign.
    Returns (codebook, labels, error, movement, iterations, converged)."""
    codebook, movement, iters, converged = _refine_reference(points, codebook, scale,
                                                             threshold, max_iter, step)
    codebook, moved, more, ok = _grow_reference(points, codebook, scale, threshold, max_iter,
                                                step, spread, k_max, rng)
    labels = nearest(points, codebook)
    return (codebook, labels, group_error(points, codebook, labels),
            movement if moved is None else moved, iters + more, converged and ok)


def _grow_reference(points, codebook, scale, threshold, max_iter, step, spread, k_max, rng):
    """lbg's growth loop: while fewer than k_max QVs exist and the group of largest error is
    spread wider than ``spread``, split its QV in two, displaced in a random direction, and
    refine. Returns (codebook, movement of the last refine or None, iterations, converged)."""
    movement, iters, converged = None, 0, True
    while codebook.shape[0] < k_max:
        labels = nearest(points, codebook)
        err = group_error(points, codebook, labels)
        counts = np.bincount(labels, minlength=codebook.shape[0])
        worst = int(np.argmax(err))
        radius = np.sqrt(err[worst] / max(counts[worst], 1))
        if counts[worst] < 2 or radius <= spread:
            break
        u = rng.standard_normal(points.shape[1])
        delta = 0.5 * radius * u / max(np.linalg.norm(u), 1e-300)
        codebook = np.vstack([codebook, codebook[worst] + delta])
        codebook[worst] -= delta
        codebook, movement, it, ok = _refine_reference(points, codebook, scale, threshold,
                                                       max_iter, step)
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
    fast: after the first draw one compiled call (vqe.adapt.compiled.lbg_passes.fit; default
    when D <= 7), else the numpy twin -- the same bytes either way.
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
    if fast and points.ndim == 2 and points.shape[1] <= MAX_DIM:
        scale = rms_radius(points)
    else:
        scale = float(np.sqrt(((points - points.mean(0)) ** 2).sum(1).mean()))
    if scale == 0.0:  # every input identical: one QV is exact
        return LbgResult(points[:1].copy(), np.zeros(n, np.int64), np.zeros(1), 0.0, 0, True)
    fit = _fit if fast else _fit_reference
    codebook, labels, err, movement, iters, converged = fit(
        points, codebook, scale, threshold, max_iter, step, spread, k_max, rng)
    return LbgResult(codebook, labels, err, movement, iters, bool(converged))
