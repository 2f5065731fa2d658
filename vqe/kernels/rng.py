"""xoshiro256** for the compiled kernels.

Same generator, seeding and double conversion as the plain-Python ``vqe.rng.Xoshiro256``.
The turn loop keeps the four state words in local scalars (``step``), which numba compiles to
registers; ``uniform`` works on a uint64[4] array for setup code outside the loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_M5 = np.uint64(5)
_M9 = np.uint64(9)
_S17 = np.uint64(17)
_S11 = np.uint64(11)
TWO_M53 = 1.0 / 9007199254740992.0


@njit(cache=True, inline="always")
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@njit(cache=True, inline="always")
def step(s0, s1, s2, s3):
    """One xoshiro256** step on scalar state: returns (double in [0, 1), s0, s1, s2, s3)."""
    result = _rotl(s1 * _M5, 7) * _M9
    t = s1 << _S17
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    return float(result >> _S11) * TWO_M53, s0, s1, s2, s3


@njit(cache=True)
def uniform(s):
    """A double uniform in [0, 1) from the state array s (uint64[4], updated in place)."""
    u, s[0], s[1], s[2], s[3] = step(s[0], s[1], s[2], s[3])
    return u


@njit(cache=True)
def fill_uniform(s, out, scale):
    """out[...] = scale * U[0, 1), drawn in C order (Q values of rows created up front)."""
    s0, s1, s2, s3 = s[0], s[1], s[2], s[3]
    flat = out.reshape(-1)
    for k in range(flat.shape[0]):
        u, s0, s1, s2, s3 = step(s0, s1, s2, s3)
        flat[k] = u * scale
    s[0], s[1], s[2], s[3] = s0, s1, s2, s3
