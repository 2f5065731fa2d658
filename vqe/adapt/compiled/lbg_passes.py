"""LBG's compiled passes (Model I's addition groups, thesis 6.4.2, docs/model.md §6):
assignment with Hamerly's bounds, refinement and the growth loop.

Twins (vqe.adapt.lbg): :func:`refine` is ``lbg._refine_reference``, :func:`assign` is
``nearest`` + ``group_error`` (the bounds skip only provably unchanged assignments), and
:func:`grow` is the growth loop of ``lbg.lbg``. Exactness: vqe.adapt.compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Assignments keep Hamerly's bounds per input: u >= distance to its QV, l <= distance to every
# other QV (both moved by the QVs' displacements). An input whose u is below its l, by a
# relative margin far above rounding, provably keeps its QV -- the one the twin's full argmin
# (ties -> lowest index) finds -- and is not rescanned; any other input gets the twin's scan.
# The labels, hence every centroid sum (taken over all inputs in input order), are the twin's.
_HI, _LO = 1.0 + 1e-9, 1.0 - 1e-9
# The passes avoid data-dependent branches (the tests' outcomes are close to random, and a
# mispredicted branch costs as much as scanning several QVs): the inputs the bounds do not
# decide are collected in an index list (branch-free) and scanned by blocks of _BLOCK, QV by QV,
# the block's inputs side by side in SIMD lanes. (Making u exact first, Hamerly's second chance,
# costs more than the scans it saves. The 2-D loops are written out: a loop over the dimensions
# inside a pass over the inputs about doubles the pass's cost.)
_BLOCK = 64


@njit(cache=True)
def _work(n, dim):
    """Scratch arrays of :func:`_labels` for n inputs of D dimensions: input indices (n,), a
    block of inputs by dimension (D, _BLOCK), their best and second best squared distance, a
    distance being summed (_BLOCK,) each, their best QV (_BLOCK,). (Separate arrays: rows of
    one would be possible aliases, which keeps the compiler from vectorising.)"""
    return (np.empty(n, np.int64), np.empty((dim, _BLOCK)), np.empty(_BLOCK), np.empty(_BLOCK),
            np.empty(_BLOCK), np.empty(_BLOCK, np.int64))


@njit(cache=True)
def assign(points, codebook, labels, u, l):
    """Nearest QV of each input (ties -> lowest index) into ``labels``, with the bounds u, l
    kept up to date; returns (per-QV squared error, counts) like ``group_error`` / bincount.
    Fresh bounds: labels 0, u = inf, l = 0 (every input scanned)."""
    return _assign(points, codebook, labels, u, l, _work(points.shape[0], points.shape[1]))


@njit(cache=True)
def _assign(points, codebook, labels, u, l, work):
    """:func:`assign` with its scratch arrays (:func:`_work`)."""
    _labels(points, codebook, labels, u, l, work)
    n, dim = points.shape
    k = codebook.shape[0]
    err = np.zeros(k)
    counts = np.zeros(k, np.int64)
    if dim == 2:
        for i in range(n):
            j = labels[i]
            d0 = points[i, 0] - codebook[j, 0]
            d1 = points[i, 1] - codebook[j, 1]
            err[j] += d0 * d0 + d1 * d1
            counts[j] += 1
        return err, counts
    for i in range(n):
        j = labels[i]
        s = 0.0
        for d in range(dim):
            diff = points[i, d] - codebook[j, d]
            s += diff * diff
        err[j] += s
        counts[j] += 1
    return err, counts


@njit(cache=True)
def _labels(points, codebook, labels, u, l, work):
    """The assignment step of :func:`assign`; returns whether a label changed. work: scratch
    (:func:`_work`).

    Besides l, Hamerly's second test: with h_j half the distance from QV j to its nearest
    other QV, an input whose u is below h of its QV (by the same margin) is nearer to it than
    to any other (triangle inequality), so it keeps it; l is then left as it is (a bound).
    The inputs neither test decides get the full scan (:func:`_scan`), which makes u and l
    exact."""
    n, dim = points.shape
    k = codebook.shape[0]
    idx = work[0]
    half = np.empty(k)
    for j in range(k):
        best = np.inf
        for m in range(k):
            if m != j:
                s = 0.0
                for d in range(dim):
                    diff = codebook[j, d] - codebook[m, d]
                    s += diff * diff
                best = min(best, s)
        half[j] = 0.5 * math.sqrt(best)
    m = 0
    for i in range(n):  # idx[:m]: the inputs whose bounds do not decide
        g = max(l[i], half[labels[i]]) * _LO
        idx[m] = i
        m += not u[i] * _HI < g
    return _scan(points, codebook, idx, m, labels, u, l, work)


@njit(cache=True)
def _scan(points, codebook, idx, m, labels, u, l, work):
    """The twin's full argmin for the inputs idx[:m] (squared distances summed in dimension
    order; ties -> lowest index): their labels, u (distance to the nearest QV) and l (to the
    second nearest). Returns whether a label changed.

    Best and second best are kept as ``second = min(second, max(best, s))``, ``best = min(best,
    s)``, the label taken when s < best: the twin's scan (``if s < second: if s < best: ...``)
    without branches."""
    dim = points.shape[1]
    k = codebook.shape[0]
    buf, best, second, dist, bi = work[1], work[2], work[3], work[4], work[5]
    changed = False
    for b0 in range(0, m, _BLOCK):
        nb = min(_BLOCK, m - b0)
        for d in range(dim):
            for t in range(nb):
                buf[d, t] = points[idx[b0 + t], d]
        for t in range(nb):
            best[t] = np.inf
            second[t] = np.inf
            bi[t] = 0
        if dim == 2:  # the models' case, written out (0.0 + a + b == a + b: same sums)
            x0, x1 = buf[0], buf[1]
            for j in range(k):
                c0, c1 = codebook[j, 0], codebook[j, 1]
                for t in range(nb):
                    d0 = x0[t] - c0
                    d1 = x1[t] - c1
                    s = d0 * d0 + d1 * d1
                    b = best[t]
                    second[t] = min(second[t], max(b, s))
                    bi[t] = j if s < b else bi[t]
                    best[t] = min(b, s)
        else:
            for j in range(k):
                for t in range(nb):
                    dist[t] = 0.0
                for d in range(dim):
                    c = codebook[j, d]
                    x = buf[d]
                    for t in range(nb):
                        diff = x[t] - c
                        dist[t] += diff * diff
                for t in range(nb):
                    s = dist[t]
                    b = best[t]
                    second[t] = min(second[t], max(b, s))
                    bi[t] = j if s < b else bi[t]
                    best[t] = min(b, s)
        for t in range(nb):
            i = idx[b0 + t]
            changed |= labels[i] != bi[t]
            labels[i] = bi[t]
            u[i] = math.sqrt(best[t])
            l[i] = math.sqrt(second[t])
    return changed


@njit(cache=True)
def refine(points, codebook, scale, threshold, max_iter, step, labels, u, l):
    """lbg._refine_reference compiled: assign / move until the relative movement is below
    threshold. labels, u, l: the inputs' assignment state (see :func:`assign`), kept."""
    return _refine(points, codebook, scale, threshold, max_iter, step, labels, u, l,
                   _work(points.shape[0], points.shape[1]))


@njit(cache=True)
def _refine(points, codebook, scale, threshold, max_iter, step, labels, u, l, work):
    """:func:`refine` with its scratch arrays (:func:`_work`). The groups' sums are taken
    again only after an assignment that changed a label (else they are the same sums, taken
    over the same inputs in the same order)."""
    n, dim = points.shape
    k = codebook.shape[0]
    cb = codebook.copy()
    sums = np.empty((k, dim))
    counts = np.empty(k, np.int64)
    shift = np.empty(k)
    lsh = np.empty(k)
    movement = np.inf
    it = 0
    fresh = False  # sums / counts are those of the current labels
    while it < max_iter:
        if _labels(points, cb, labels, u, l, work) or not fresh:
            sums[:] = 0.0
            counts[:] = 0
            if dim == 2:
                for i in range(n):
                    j = labels[i]
                    counts[j] += 1
                    sums[j, 0] += points[i, 0]
                    sums[j, 1] += points[i, 1]
            else:
                for i in range(n):
                    j = labels[i]
                    counts[j] += 1
                    for d in range(dim):
                        sums[j, d] += points[i, d]
            fresh = True
        top = 0.0
        for j in range(k):
            m2 = 0.0
            s2 = 0.0
            for d in range(dim):
                target = sums[j, d] / counts[j] if counts[j] > 0 else cb[j, d]
                moved = step * (target - cb[j, d])
                new = cb[j, d] + moved
                m2 += moved * moved
                s2 += (new - cb[j, d]) * (new - cb[j, d])
                cb[j, d] = new
            top = max(top, math.sqrt(m2))
            shift[j] = math.sqrt(s2) * _HI
        # the bounds follow the QVs' displacements (l by the largest other displacement)
        j1 = 0
        for j in range(1, k):
            if shift[j] > shift[j1]:
                j1 = j
        s1, s2 = shift[j1], 0.0
        for j in range(k):
            if j != j1:
                s2 = max(s2, shift[j])
        for j in range(k):
            lsh[j] = s2 if j == j1 else s1
        for i in range(n):
            j = labels[i]
            u[i] += shift[j]
            l[i] -= lsh[j]
        it += 1
        movement = top / scale
        if movement < threshold:
            break
    return cb, movement, it


@njit(cache=True)
def split_bounds(points, codebook, worst, shift, labels, u, l):
    """The bounds after a split: QV ``worst`` moved by at most ``shift``, a new QV appended
    (the last row of ``codebook``) whose exact distance caps every l."""
    n, dim = points.shape
    new = codebook.shape[0] - 1
    if dim == 2:
        q0, q1 = codebook[new, 0], codebook[new, 1]
        for i in range(n):
            w = labels[i] == worst
            u[i] = u[i] + shift if w else u[i]
            b = l[i] if w else l[i] - shift
            d0 = points[i, 0] - q0
            d1 = points[i, 1] - q1
            l[i] = min(b, math.sqrt(d0 * d0 + d1 * d1))
        return
    for i in range(n):
        w = labels[i] == worst
        u[i] = u[i] + shift if w else u[i]
        b = l[i] if w else l[i] - shift
        s = 0.0
        for d in range(dim):
            diff = points[i, d] - codebook[new, d]
            s += diff * diff
        l[i] = min(b, math.sqrt(s))


@njit(cache=True)
def grow(points, codebook, scale, threshold, max_iter, step, spread, k_max, labels, u, l,
         normals, norms, used):
    """The growth loop of ``lbg.lbg`` (its Python loop, the twin): while fewer than k_max QVs
    exist and the worst group (largest squared error, first on ties) has two inputs or more
    and an RMS radius above ``spread``, split its QV along the next random direction and
    refine. ``normals`` (m, D): the directions' draws, ``rng.standard_normal(D)`` each, in
    order; ``norms``: ``np.linalg.norm`` of each row (taken by the caller, so they are numpy's);
    ``used``: rows already taken. Returns (codebook, movement of the last refine or -1.0 if
    none ran, iterations, every refine converged, rows used, more): ``more`` is True when a
    split needs a row past the last, at the loop's top (nothing of that pass done): call again
    with more rows to go on."""
    n, dim = points.shape
    work = _work(n, dim)
    cb = codebook
    movement = -1.0
    iters = 0
    converged = True
    while cb.shape[0] < k_max:
        if used == normals.shape[0]:
            return cb, movement, iters, converged, used, True
        err, counts = _assign(points, cb, labels, u, l, work)
        k = cb.shape[0]
        worst = 0
        for j in range(1, k):
            if err[j] > err[worst]:
                worst = j
        radius = math.sqrt(err[worst] / max(counts[worst], 1))
        if counts[worst] < 2 or radius <= spread:
            break
        scale_d = 0.5 * radius
        den = max(norms[used], 1e-300)
        new = np.empty((k + 1, dim))
        new[:k] = cb
        s = 0.0
        for d in range(dim):
            delta = scale_d * normals[used, d] / den
            new[k, d] = cb[worst, d] + delta
            new[worst, d] = cb[worst, d] - delta
            diff = new[worst, d] - cb[worst, d]
            s += diff * diff
        used += 1
        split_bounds(points, new, worst, math.sqrt(s) * (1.0 + 1e-9), labels, u, l)
        cb, movement, it = _refine(points, new, scale, threshold, max_iter, step, labels, u, l,
                                   work)
        iters += it
        converged = converged and movement < threshold
    return cb, movement, iters, converged, used, False
