"""Lattice cells without atan2 in Model I and the bait world: the turn loop's polar shortcut.

The observation of bait k (docs/model.md §3.2) is x_2k = |d| / norm and x_2k+1 = (the angle of d
relative to the heading + 180 degrees) / 360, d = bait - agent. On a lattice store (the Q-Table,
Q-Block, or a VQE set whose sites are the cell centres of an n^D lattice,
``vqe.stores.arrangements.lattice_of``) the row follows from one cell per dimension, and each
cell only needs to know on which side of the cell boundaries the observation falls:

- distance: u = (sqrt(|d|^2) / norm - lo) n / w in cell units; boundaries are the integers.
- angle: the boundaries lo + k w / n are directions relative to the heading. d rotated by minus
  the heading (with the heading's cos and sin, which the move has just computed) has the same
  relative angle, and a monotone stand-in for its angle, the pseudo-angle (:func:`pseudo_angle`,
  one division), is compared with the boundaries' pseudo-angles, looked up in a table of
  ``POLAR_BINS`` equal bins (:func:`polar_table`; at most one boundary a bin; one table for
  all baits, whose angle dimensions share one geometry on these stores).

The shortcut decides a cell only when the observation is farther than a margin from every
boundary (``U_MARGIN`` cell widths in distance, ``P_MARGIN`` in pseudo-angle, which moves by at
most one unit per radian), and the exact path (atan2, the observation, the store's own lookup)
runs otherwise: in a turn after a relocation (whose heading the loop has no cos and sin for),
when any bait's cell is that close to an edge (measured: 1 in 2 10^6 turns on Model I's 20
x 20 lattice, none in 2 10^6 on the 4-D and 2 10^5 on the 40-D bait world; relocations are
2-5 % of the turns), and in traced turns. The margins are 10^6 times the rounding of either
computation (~1e-15 of a cell, ~1e-15 rad), so both give the same row, bit for bit.
Interleaved A/B, M turns/s: Model I's 20 x 20 VQE lattice 5.0 -> 9.5 (ch5_m1_noise at noise 0,
the fixed references of ch6_m1_addition and ch7_integration), the 4-D bait world's 15 x 15
Q-Table 4.4 -> 7.3 (ch4_lattice), the 40-D bait world's Q-Block 0.57 -> 0.87 (ch2_qblock).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

POLAR_BINS = 256  # equal bins of the pseudo-angle's range (-2, 2]
P_MARGIN = 1e-9  # pseudo-angle units (<= 1 per radian)
U_MARGIN = 1e-7  # cell widths of a distance dimension
_PROBE = 1e-7  # pseudo-angle offset at which a bin's cells are read, either side of its boundary


@njit(cache=True, inline="always")
def pseudo_angle(rx, ry):
    """A strictly increasing function of atan2(ry, rx) on (-pi, pi] with values in (-2, 2]
    (-2 and 2 both at -pi/pi): ry / (|rx| + |ry|) for rx >= 0, +-2 minus that for rx < 0.
    NaN for rx = ry = 0."""
    total = abs(rx) + abs(ry)
    if total == 0.0:
        return np.nan
    p = ry / total
    if rx < 0.0:
        p = math.copysign(2.0, ry) - p
    return p


@njit(cache=True, inline="always")
def direction_of(p):
    """A direction (rx, ry) whose :func:`pseudo_angle` is p, in [-2, 2] (|rx| + |ry| = 1)."""
    if -1.0 <= p <= 1.0:
        return 1.0 - abs(p), p
    if p > 1.0:
        ry = 2.0 - p
        return ry - 1.0, ry
    ry = -2.0 - p
    return -1.0 - ry, ry


@njit(cache=True)
def _cell_at(p, lo1, inv_w1, n):
    """x1's lattice cell (clamped to [0, n - 1]) in the direction of pseudo-angle p."""
    p = min(max(p, -2.0 + 1e-12), 2.0 - 1e-12)
    rx, ry = direction_of(p)
    x1 = (math.atan2(ry, rx) + math.pi) / (2.0 * math.pi)
    return min(max(int(math.floor((x1 - lo1) * inv_w1)), 0), n - 1)


@njit(cache=True)
def polar_table(lo1, inv_w1, n, bound, cell_below, cell_above):
    """Fill the table of x1's lattice (origin lo1, inv_w1 cells per unit, n cells) over the
    pseudo-angle: bin b covers [-2 + 4 b / B, -2 + 4 (b + 1) / B), B = ``bound.shape[0]``.
    ``bound[b]`` is the pseudo-angle of the one boundary within ``P_MARGIN`` of the bin (+inf
    for none, NaN for more than one: the exact path then), and the cell is ``cell_above[b]``
    at pseudo-angles >= it, else ``cell_below[b]``. The boundaries are the cell edges lo1 + k /
    inv_w1 inside (0, 1) and the wrap from x1 near 1 to x1 near 0 behind the agent (-2, 2)."""
    bins = bound.shape[0]
    edges = np.empty(n + 1)
    n_edges = 0
    edges[n_edges] = -2.0
    n_edges += 1
    for k in range(1, n):
        x1 = lo1 + k / inv_w1
        if 0.0 < x1 < 1.0:
            angle = 2.0 * math.pi * x1 - math.pi
            edges[n_edges] = pseudo_angle(math.cos(angle), math.sin(angle))
            n_edges += 1
    edges[n_edges] = 2.0
    n_edges += 1
    for b in range(bins):
        p_lo = -2.0 + 4.0 * b / bins
        p_hi = -2.0 + 4.0 * (b + 1) / bins
        hits = 0
        at = 0.5 * (p_lo + p_hi)
        for k in range(n_edges):
            if p_lo - P_MARGIN <= edges[k] <= p_hi + P_MARGIN:
                hits += 1
                at = edges[k]
        bound[b] = np.inf if hits == 0 else (at if hits == 1 else np.nan)
        cell_below[b] = _cell_at(at - _PROBE, lo1, inv_w1, n)
        cell_above[b] = _cell_at(at + _PROBE, lo1, inv_w1, n)
