"""xoshiro256** in plain Python: the twin's random stream, draw for draw the kernel's.

The compiled kernels use the same generator (``vqe.kernels.rng``); a trial's stream is seeded
from its 64-bit seed through splitmix64, and doubles are ``(next >> 11) * 2**-53`` in [0, 1).
Reference: Blackman & Vigna, "Scrambled linear pseudorandom number generators" (2021).
"""

from __future__ import annotations

import numpy as np

MASK = 0xFFFFFFFFFFFFFFFF
TWO_M53 = 1.0 / 9007199254740992.0


def splitmix64_state(seed: int) -> np.ndarray:
    """The 4-word xoshiro256** state for a 64-bit seed (as a uint64 array)."""
    x = int(seed) & MASK
    out = []
    for _ in range(4):
        x = (x + 0x9E3779B97F4A7C15) & MASK
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        out.append(z ^ (z >> 31))
    return np.array(out, dtype=np.uint64)


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & MASK


class Xoshiro256:
    """Plain-Python xoshiro256**; ``state`` is shared in layout with the kernel's uint64[4]."""

    def __init__(self, state: np.ndarray):
        self.s = [int(v) for v in state]

    @classmethod
    def from_seed(cls, seed: int) -> Xoshiro256:
        return cls(splitmix64_state(seed))

    def state(self) -> np.ndarray:
        return np.array(self.s, dtype=np.uint64)

    def next_u64(self) -> int:
        s = self.s
        result = (_rotl((s[1] * 5) & MASK, 7) * 9) & MASK
        t = (s[1] << 17) & MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        return result

    def uniform(self) -> float:
        """A double uniform in [0, 1)."""
        return (self.next_u64() >> 11) * TWO_M53

    def below(self, n: int) -> int:
        """An integer uniform in [0, n) (from one uniform draw, as the kernel does)."""
        return min(int(self.uniform() * n), n - 1)
