"""LBG's compiled passes (Model I's addition groups, thesis 6.4.2, docs/model.md §6): a fast
``lbg.lbg`` after its first draw in one call (:func:`fit`: the first refine, the growth loop
and the last assignment), its assignments with Hamerly's bounds.

Twins (vqe.adapt.lbg): :func:`rms_radius` is lbg's ``scale``, :func:`assign` is ``nearest`` +
``group_error`` (the bounds skip only provably unchanged assignments), and :func:`fit` is
``_refine_reference`` + ``_grow_reference`` + the last ``nearest`` / ``group_error``.
Exactness: vqe.adapt.compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Assignments keep Hamerly's bounds per input: u >= distance to its QV, l <= distance to every
# other QV (both moved by the QVs' displacements). An input whose u is below its l, by a
# relative margin far above rounding, provably keeps its QV -- the one the twin's full argmin
# (ties -> lowest index) finds -- and is not rescanned; any other input gets the twin's scan.
# The labels, hence every centroid sum (taken over all inputs in input order), are the twin's;
# the bounds decide only which inputs are rescanned, never a result.
_HI, _LO = 1.0 + 1e-9, 1.0 - 1e-9
# The passes avoid data-dependent branches (the tests' outcomes are close to random, and a
# mispredicted branch costs as much as scanning several QVs): the inputs the bounds do not
# decide are collected in an index list (branch-free) and scanned by blocks of _BLOCK, QV by QV,
# the block's inputs side by side in SIMD lanes. (Making u exact first, Hamerly's second chance,
# costs more than the scans it saves. The 2-D loops are written out: a loop over the dimensions
# inside a pass over the inputs about doubles the pass's cost.) The passes are inlined into
# :func:`fit` by numba (``inline='always'``: about 4 % less time than calls).
_BLOCK = 64


@njit(cache=True)
def _block_work(dim):
    """Scratch arrays of :func:`_scan`: a block of inputs by dimension (D, _BLOCK), their best
    and second best squared distance and a distance being summed (_BLOCK,) each, their best
    QV (_BLOCK,). (Separate arrays: rows of one would be possible aliases, which keeps the
    compiler from vectorising. Passed one by one: a tuple of arrays as an argument costs
    about a third of a microsecond a call.)"""
    return (np.empty((dim, _BLOCK)), np.empty(_BLOCK), np.empty(_BLOCK), np.empty(_BLOCK),
            np.empty(_BLOCK, np.int64))


@njit(cache=True)
def _pairwise_run(a, lo, n):
    """numpy's pairwise sum of a run a[lo:lo + n] of at most 128: below 8 one by one from 0.0,
    else in 8 interleaved partial sums, combined as a tree, then the rest one by one."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = lo + 8
    end = lo + n - n % 8
    while i < end:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < lo + n:
        res += a[i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a, n):
    """numpy's pairwise sum of a contiguous float64 a[:n] (``np.add.reduce``): runs of up to
    128 as :func:`_pairwise_run`, longer ones halved at a multiple of 8, the halves' sums
    added. (numpy's recursion, on an explicit stack: a recursive function would not load
    from numba's cache.)"""
    if n <= 128:
        return _pairwise_run(a, 0, n)
    los = np.empty(64, np.int64)  # a frame per halving: its run and, once summed, its left
    ns = np.empty(64, np.int64)
    left = np.empty(64)
    right = np.zeros(64, np.bool_)  # the frame's left half is summed, its right one pending
    top = 0
    los[0], ns[0] = 0, n
    while True:
        if ns[top] > 128:  # halve: the left half first
            h = ns[top] // 2
            h -= h % 8
            los[top + 1], ns[top + 1], right[top + 1] = los[top], h, False
            top += 1
            continue
        val = _pairwise_run(a, los[top], ns[top])
        top -= 1
        while top >= 0 and right[top]:
            val = left[top] + val
            top -= 1
        if top < 0:
            return val
        left[top], right[top] = val, True
        h = ns[top] // 2
        h -= h % 8
        los[top + 1], ns[top + 1], right[top + 1] = los[top] + h, ns[top] - h, False
        top += 1


@njit(cache=True)
def rms_radius(points):
    """lbg's ``scale``, ``float(np.sqrt(((points - points.mean(0)) ** 2).sum(1).mean()))``, for
    D <= MAX_DIM: the mean over inputs summed in input order (numpy's reduction over the outer
    axis; pairwise when D == 1, the one contiguous axis), each row's D terms in order, their
    mean pairwise (tests/test_adapt_fast.py holds the two to the same bytes)."""
    n, dim = points.shape
    mean = np.zeros(dim)
    if dim == 1:
        mean[0] = _pairwise_sum(points[:, 0], n) / n
    elif dim == 2:  # (running sums in registers: the same additions, a shorter chain)
        m0, m1 = 0.0, 0.0
        for i in range(n):
            m0 += points[i, 0]
            m1 += points[i, 1]
        mean[0], mean[1] = m0 / n, m1 / n
    else:
        for i in range(n):
            for d in range(dim):
                mean[d] += points[i, d]
        for d in range(dim):
            mean[d] = mean[d] / n
    sq = np.empty(n)
    for i in range(n):
        s = 0.0
        for d in range(dim):
            diff = points[i, d] - mean[d]
            s += diff * diff
        sq[i] = s
    return math.sqrt(_pairwise_sum(sq, n) / n)


@njit(cache=True)
def assign(points, codebook, labels, u, l):
    """Nearest QV of each input (ties -> lowest index) into ``labels``, with the bounds u, l
    kept up to date; returns (per-QV squared error, counts) like ``group_error`` / bincount.
    Fresh bounds: labels 0, u = inf, l = 0 (every input scanned)."""
    n, dim = points.shape
    k = codebook.shape[0]
    buf, best, second, dist, bi = _block_work(dim)
    _labels(points, codebook, k, labels, u, l, -1, np.empty(n, np.int64), np.empty(k),
            np.zeros(k), np.zeros(k), buf, best, second, dist, bi)
    err = np.empty(k)
    _errors(points, codebook, k, labels, err)
    counts = np.zeros(k, np.int64)
    for i in range(n):
        counts[labels[i]] += 1
    return err, counts


@njit(cache=True, inline='always')
def _errors(points, cb, k, labels, err):
    """Each group's squared error (err[:k]), summed in input order as ``group_error`` does."""
    n, dim = points.shape
    for j in range(k):
        err[j] = 0.0
    if dim == 2:
        for i in range(n):
            j = labels[i]
            d0 = points[i, 0] - cb[j, 0]
            d1 = points[i, 1] - cb[j, 1]
            err[j] += d0 * d0 + d1 * d1
        return
    for i in range(n):
        j = labels[i]
        s = 0.0
        for d in range(dim):
            diff = points[i, d] - cb[j, d]
            s += diff * diff
        err[j] += s


@njit(cache=True, inline='always')
def _sums(points, k, labels, sums, counts):
    """Each group's coordinate sums and count (sums[:k], counts[:k]) over its inputs in input
    order, as ``np.add.at`` / bincount."""
    n, dim = points.shape
    for j in range(k):
        counts[j] = 0
        for d in range(dim):
            sums[j, d] = 0.0
    if dim == 2:
        for i in range(n):
            j = labels[i]
            counts[j] += 1
            sums[j, 0] += points[i, 0]
            sums[j, 1] += points[i, 1]
        return
    for i in range(n):
        j = labels[i]
        counts[j] += 1
        for d in range(dim):
            sums[j, d] += points[i, d]


@njit(cache=True, inline='always')
def _labels(points, cb, k, labels, u, l, added, idx, half, pu, pl, buf, best, second, dist,
            bi):
    """The assignment step to QVs cb[:k]; returns whether a label changed. pu, pl (cap,):
    displacements not yet applied to the bounds of each QV's inputs, to u and to l (zero:
    none), applied first and cleared; ``added`` >= 0: QV ``added`` is new, and its exact
    distance caps every l. idx (n,), half (cap,): scratch; buf ... bi: :func:`_block_work`.

    Besides l, Hamerly's second test: with h_j half the distance from QV j to its nearest
    other QV, an input whose u is below h of its QV (by the same margin) is nearer to it than
    to any other (triangle inequality), so it keeps it; l is then left as it is (a bound).
    The inputs neither test decides get the full scan (:func:`_scan`), which makes u and l
    exact."""
    n, dim = points.shape
    for j in range(k):
        half[j] = np.inf
    for j in range(k):  # squared distances between QVs (each pair once: the same sums)
        for m in range(j + 1, k):
            s = 0.0
            for d in range(dim):
                diff = cb[j, d] - cb[m, d]
                s += diff * diff
            half[j] = min(half[j], s)
            half[m] = min(half[m], s)
    for j in range(k):
        half[j] = 0.5 * math.sqrt(half[j])
    m = 0  # idx[:m]: the inputs whose bounds do not decide
    if added < 0:
        for i in range(n):
            j = labels[i]
            ui = u[i] + pu[j]
            li = l[i] - pl[j]
            u[i] = ui
            l[i] = li
            idx[m] = i
            m += not ui * _HI < max(li, half[j]) * _LO
    elif dim == 2:
        q0, q1 = cb[added, 0], cb[added, 1]
        for i in range(n):
            j = labels[i]
            ui = u[i] + pu[j]
            d0 = points[i, 0] - q0
            d1 = points[i, 1] - q1
            li = min(l[i] - pl[j], math.sqrt(d0 * d0 + d1 * d1))
            u[i] = ui
            l[i] = li
            idx[m] = i
            m += not ui * _HI < max(li, half[j]) * _LO
    else:
        for i in range(n):
            j = labels[i]
            ui = u[i] + pu[j]
            s = 0.0
            for d in range(dim):
                diff = points[i, d] - cb[added, d]
                s += diff * diff
            li = min(l[i] - pl[j], math.sqrt(s))
            u[i] = ui
            l[i] = li
            idx[m] = i
            m += not ui * _HI < max(li, half[j]) * _LO
    for j in range(k):
        pu[j] = 0.0
        pl[j] = 0.0
    return _scan(points, cb, k, idx, m, labels, u, l, buf, best, second, dist, bi)


@njit(cache=True, inline='always')
def _scan(points, cb, k, idx, m, labels, u, l, buf, best, second, dist, bi):
    """The twin's full argmin over cb[:k] for the inputs idx[:m] (squared distances summed in
    dimension order; ties -> lowest index): their labels, u (distance to the nearest QV) and l
    (to the second nearest). Returns whether a label changed.

    Best and second best are kept as ``second = min(second, max(best, s))``, ``best = min(best,
    s)``, the label taken when s < best: the twin's scan (``if s < second: if s < best: ...``)
    without branches."""
    dim = points.shape[1]
    changed = False
    for b0 in range(0, m, _BLOCK):
        nb = min(_BLOCK, m - b0)
        for t in range(nb):
            best[t] = np.inf
            second[t] = np.inf
            bi[t] = 0
        if dim == 2:  # the models' case, written out (0.0 + a + b == a + b: same sums)
            x0, x1 = buf[0], buf[1]
            for t in range(nb):
                i = idx[b0 + t]
                x0[t] = points[i, 0]
                x1[t] = points[i, 1]
            for j in range(k):
                c0, c1 = cb[j, 0], cb[j, 1]
                for t in range(nb):
                    d0 = x0[t] - c0
                    d1 = x1[t] - c1
                    s = d0 * d0 + d1 * d1
                    b = best[t]
                    second[t] = min(second[t], max(b, s))
                    bi[t] = j if s < b else bi[t]
                    best[t] = min(b, s)
        else:
            for d in range(dim):
                for t in range(nb):
                    buf[d, t] = points[idx[b0 + t], d]
            for j in range(k):
                for t in range(nb):
                    dist[t] = 0.0
                for d in range(dim):
                    c = cb[j, d]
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
        for t in range(nb):  # the roots side by side in SIMD lanes, then scattered
            best[t] = math.sqrt(best[t])
            second[t] = math.sqrt(second[t])
        for t in range(nb):
            i = idx[b0 + t]
            changed |= labels[i] != bi[t]
            labels[i] = bi[t]
            u[i] = best[t]
            l[i] = second[t]
    return changed


@njit(cache=True, inline='always')
def _refine(points, cb, k, scale, threshold, max_iter, step, labels, u, l, added, idx, half, pu,
            pl, shift, sums, counts, buf, best, second, dist, bi):
    """lbg._refine_reference on QVs cb[:k] (moved in place): assign / move until the relative
    movement is below threshold; returns (movement, iterations). labels, u, l: the inputs'
    assignment state (see :func:`assign`), kept; the last move's displacements are left
    pending in pu, pl (see :func:`_labels`, as ``added`` for the first assignment); shift,
    sums, counts (cap,): scratch. The groups' sums are taken again only after an assignment
    that changed a label (else they are the same sums, taken over the same inputs in the same
    order)."""
    dim = points.shape[1]
    movement = np.inf
    it = 0
    fresh = False  # sums / counts are those of the current labels
    while it < max_iter:
        if _labels(points, cb, k, labels, u, l, added, idx, half, pu, pl, buf, best, second,
                   dist, bi) or not fresh:
            _sums(points, k, labels, sums, counts)
            fresh = True
        added = -1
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
        # the bounds follow the QVs' displacements (l by the largest other displacement),
        # applied in the next assignment's pass over the inputs
        j1 = 0
        for j in range(1, k):
            if shift[j] > shift[j1]:
                j1 = j
        s1, s2 = shift[j1], 0.0
        for j in range(k):
            if j != j1:
                s2 = max(s2, shift[j])
        for j in range(k):
            pu[j] = shift[j]
            pl[j] = s2 if j == j1 else s1
        it += 1
        movement = top / scale
        if movement < threshold:
            break
    return movement, it


@njit(cache=True)
def fit(points, cb, k, scale, threshold, max_iter, step, spread, k_max, labels, u, l,
        normals, norms, used, first, movement, iters, converged):
    """``lbg.lbg`` after its first draw (the twin's refine, growth loop and last assignment):
    with ``first``, refine the k QVs cb[:k] (cb: a (cap, D) buffer, cap >= every count of QVs
    reached); then while fewer than k_max QVs exist and the worst group (largest squared
    error, first on ties) has two inputs or more and an RMS radius above ``spread``, split its
    QV along the next random direction and refine. ``normals`` (m, D): the directions' draws,
    ``rng.standard_normal(D)`` each, in order; ``norms``: ``np.linalg.norm`` of each row (taken
    by the caller, so they are numpy's); ``used``: rows already taken. labels, u, l: the
    inputs' assignment state (fresh: 0, inf, 0); movement, iters, converged: the totals so far
    (movement: the last refine's). Returns (cb, k, movement, iters, converged, used, more,
    err): cb the buffer (a larger one when the QVs outgrew it), its first k rows the QVs;
    labels then hold the nearest QV of each input and err (k,) each group's squared error,
    unless ``more``: a split needs a row past the last (state as at a loop's top): call again,
    with cb and k, ``first`` False, and more rows to go on."""
    n, dim = points.shape
    cap = cb.shape[0]
    idx = np.empty(n, np.int64)
    half, pu, pl, shift, err = np.empty(cap), np.zeros(cap), np.zeros(cap), np.empty(cap), \
        np.empty(cap)
    sums, counts = np.empty((cap, dim)), np.empty(cap, np.int64)
    buf, best, second, dist, bi = _block_work(dim)
    if first:
        movement, it = _refine(points, cb, k, scale, threshold, max_iter, step, labels, u, l,
                               -1, idx, half, pu, pl, shift, sums, counts, buf, best, second,
                               dist, bi)
        iters += it
        converged = converged and movement < threshold
    while True:
        _labels(points, cb, k, labels, u, l, -1, idx, half, pu, pl, buf, best, second, dist,
                bi)
        _errors(points, cb, k, labels, err)
        if k >= k_max:
            break
        worst = 0
        for j in range(1, k):
            if err[j] > err[worst]:
                worst = j
        members = 0
        for i in range(n):
            members += labels[i] == worst
        radius = math.sqrt(err[worst] / max(members, 1))
        if members < 2 or radius <= spread:
            break
        if used == normals.shape[0]:
            return cb, k, movement, iters, converged, used, True, err[:k].copy()
        if k == cap:  # (empty groups let k pass n) larger buffers
            cap = 2 * k
            bigger = np.empty((cap, dim))
            bigger[:k] = cb[:k]
            cb = bigger
            half, pu, pl, shift, err = np.empty(cap), np.zeros(cap), np.zeros(cap), \
                np.empty(cap), np.empty(cap)
            sums, counts = np.empty((cap, dim)), np.empty(cap, np.int64)
        scale_d = 0.5 * radius
        den = max(norms[used], 1e-300)
        s = 0.0
        for d in range(dim):
            delta = scale_d * normals[used, d] / den
            old = cb[worst, d]
            cb[k, d] = old + delta
            cb[worst, d] = old - delta
            diff = cb[worst, d] - old
            s += diff * diff
        used += 1
        moved = math.sqrt(s) * _HI  # QV worst's displacement; the new QV's distances: exact
        for j in range(k + 1):
            pl[j] = moved
        pu[worst] = moved
        pl[worst] = 0.0
        k += 1
        movement, it = _refine(points, cb, k, scale, threshold, max_iter, step, labels, u, l,
                               k - 1, idx, half, pu, pl, shift, sums, counts, buf, best,
                               second, dist, bi)
        iters += it
        converged = converged and movement < threshold
    return cb, k, movement, iters, converged, used, False, err[:k].copy()
