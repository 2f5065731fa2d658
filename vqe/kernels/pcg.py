"""numpy's ``SeedSequence`` and ``PCG64`` in compiled code: the reset draws of an episode,
without leaving the compiled episodic loop.

An episodic task resets its env at episode e with ``seed = episode_seed(s, e)``
(``vqe.seeding``: ``SeedSequence([s, STREAM_ENV, e]).generate_state(1, uint64)``), and
Gymnasium seeds the env's ``np_random`` from it: ``Generator(PCG64(SeedSequence(seed)))``; a
classic world's reset then takes its ``N_RESET_DRAWS`` doubles, ``np_random.random(k)``
(``vqe.worlds.classic.envs``). Done in Python that costs ~40 us an episode (~100 us under
load), more than the 200 compiled steps of a MountainCar episode; :func:`reset_draws` computes
the same doubles in ~0.3 us. tests/test_classic_trial.py compares them with numpy.

The algorithms (numpy's ``bit_generator.pyx`` and ``pcg64.h``, O'Neill's PCG):

- SeedSequence: the entropy as 32-bit words (each non-negative int little-endian, at least one
  word; the ints of a list concatenated), mixed into a pool of 4 words (``hashmix`` / ``mix``),
  then ``generate_state``: the pool cycled through a second hash; 64-bit words are pairs of
  32-bit ones, low word first.
- PCG64: a 128-bit LCG (multiplier 0x2360ED051FC65DA44385DF649FCCF645), seeded from the 4
  64-bit words w of ``generate_state(4, uint64)``: initstate = (w0 << 64) | w1, increment =
  (((w2 << 64) | w3) << 1) | 1, then state = 0, one step, state += initstate, one step. Each
  output steps, then XSL-RR: (high ^ low) rotated right by the top 6 bits of the state. A
  double is ``(output >> 11) * 2**-53``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_MASK32 = np.uint64(0xFFFFFFFF)
_INIT_A = np.uint64(0x43B0D7E5)
_MULT_A = np.uint64(0x931E8875)
_INIT_B = np.uint64(0x8B51F9DD)
_MULT_B = np.uint64(0x58F38DED)
_MIX_MULT_L = np.uint64(0xCA01F9DD)
_MIX_MULT_R = np.uint64(0x4973F715)
_XSHIFT = np.uint64(16)
POOL_SIZE = 4
MAX_WORDS = 12  # entropy words the fixed buffers hold: three 64-bit ints
_PCG_MULT_HI = np.uint64(0x2360ED051FC65DA4)
_PCG_MULT_LO = np.uint64(0x4385DF649FCCF645)
_TWO_M53 = 1.0 / 9007199254740992.0


@njit(cache=True, inline="always")
def _hashmix(value, hash_const):
    """One ``hashmix`` of numpy's SeedSequence (32-bit words in uint64); returns (value,
    the next hash constant)."""
    value = (value ^ hash_const) & _MASK32
    hash_const = (hash_const * _MULT_A) & _MASK32
    value = (value * hash_const) & _MASK32
    value ^= value >> _XSHIFT
    return value, hash_const


@njit(cache=True, inline="always")
def _mix(x, y):
    """``mix`` of numpy's SeedSequence: (L x - R y) mod 2^32, then xor-shifted."""
    result = ((_MIX_MULT_L * x) - (_MIX_MULT_R * y)) & _MASK32
    result ^= result >> _XSHIFT
    return result


@njit(cache=True)
def int_words(n, words, at):
    """Append the 32-bit words of the non-negative int ``n`` (uint64) to ``words`` from index
    ``at``, low word first, one word for 0; returns the new length."""
    words[at] = n & _MASK32
    at += 1
    n = n >> np.uint64(32)
    while n > np.uint64(0):
        words[at] = n & _MASK32
        at += 1
        n = n >> np.uint64(32)
    return at


@njit(cache=True)
def seed_pool(words, n_words, pool):
    """SeedSequence's entropy pool (4 words, uint64 holding uint32) from the first
    ``n_words`` entropy words."""
    h = _INIT_A
    for i in range(POOL_SIZE):
        v = words[i] if i < n_words else np.uint64(0)
        pool[i], h = _hashmix(v, h)
    for i_src in range(POOL_SIZE):
        for i_dst in range(POOL_SIZE):
            if i_src != i_dst:
                v, h = _hashmix(pool[i_src], h)
                pool[i_dst] = _mix(pool[i_dst], v)
    for i_src in range(POOL_SIZE, n_words):
        for i_dst in range(POOL_SIZE):
            v, h = _hashmix(words[i_src], h)
            pool[i_dst] = _mix(pool[i_dst], v)


@njit(cache=True)
def generate_u64(pool, out):
    """``generate_state(len(out), uint64)`` of the SeedSequence whose pool is ``pool``."""
    h = _INIT_B
    for k in range(out.shape[0]):
        pair = np.uint64(0)
        for half in range(2):
            v = pool[(2 * k + half) % POOL_SIZE]
            v = (v ^ h) & _MASK32
            h = (h * _MULT_B) & _MASK32
            v = (v * h) & _MASK32
            v ^= v >> _XSHIFT
            pair |= v << np.uint64(32 * half)
        out[k] = pair


@njit(cache=True, inline="always")
def _mul64(a, b):
    """The full 128-bit product of two uint64: (high, low)."""
    a_lo, a_hi = a & _MASK32, a >> np.uint64(32)
    b_lo, b_hi = b & _MASK32, b >> np.uint64(32)
    ll = a_lo * b_lo
    lh = a_lo * b_hi
    hl = a_hi * b_lo
    hh = a_hi * b_hi
    mid = (ll >> np.uint64(32)) + (lh & _MASK32) + (hl & _MASK32)
    low = (ll & _MASK32) | (mid << np.uint64(32))
    high = hh + (lh >> np.uint64(32)) + (hl >> np.uint64(32)) + (mid >> np.uint64(32))
    return high, low


@njit(cache=True, inline="always")
def _pcg_step(s_hi, s_lo, i_hi, i_lo):
    """state * multiplier + increment, mod 2^128."""
    hi, lo = _mul64(s_lo, _PCG_MULT_LO)
    hi = hi + s_lo * _PCG_MULT_HI + s_hi * _PCG_MULT_LO
    new_lo = lo + i_lo
    carry = np.uint64(1) if new_lo < lo else np.uint64(0)
    return hi + i_hi + carry, new_lo


@njit(cache=True, inline="always")
def _pcg_double(s_hi, s_lo, i_hi, i_lo):
    """Step, then the next double in [0, 1): returns (double, s_hi, s_lo)."""
    s_hi, s_lo = _pcg_step(s_hi, s_lo, i_hi, i_lo)
    rot = s_hi >> np.uint64(58)
    x = s_hi ^ s_lo
    out = (x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63)))
    return float(out >> np.uint64(11)) * _TWO_M53, s_hi, s_lo


@njit(cache=True)
def pcg64_seed(words4, state):
    """PCG64's state (s_hi, s_lo, inc_hi, inc_lo) into ``state`` (uint64[4]) from the 4 words
    of ``SeedSequence.generate_state(4, uint64)``."""
    i_hi = (words4[2] << np.uint64(1)) | (words4[3] >> np.uint64(63))
    i_lo = (words4[3] << np.uint64(1)) | np.uint64(1)
    s_hi, s_lo = _pcg_step(np.uint64(0), np.uint64(0), i_hi, i_lo)
    lo = s_lo + words4[1]
    carry = np.uint64(1) if lo < s_lo else np.uint64(0)
    s_hi, s_lo = _pcg_step(s_hi + words4[0] + carry, lo, i_hi, i_lo)
    state[0], state[1], state[2], state[3] = s_hi, s_lo, i_hi, i_lo


@njit(cache=True)
def pcg64_doubles(state, out):
    """``Generator(PCG64).random(len(out))`` from ``state`` (pcg64_seed's), updated."""
    s_hi, s_lo, i_hi, i_lo = state[0], state[1], state[2], state[3]
    for k in range(out.shape[0]):
        out[k], s_hi, s_lo = _pcg_double(s_hi, s_lo, i_hi, i_lo)
    state[0], state[1] = s_hi, s_lo


@njit(cache=True)
def sequence_u64(ints, n_out, out):
    """``SeedSequence(list(ints)).generate_state(n_out, uint64)`` into ``out[:n_out]``
    (``ints``: uint64 values, at most three)."""
    words = np.zeros(MAX_WORDS, dtype=np.uint64)
    n = 0
    for k in range(ints.shape[0]):
        n = int_words(ints[k], words, n)
    pool = np.zeros(POOL_SIZE, dtype=np.uint64)
    seed_pool(words, n, pool)
    generate_u64(pool, out[:n_out])


@njit(cache=True)
def reset_draws(trial_seed, stream, episode, out, scratch):
    """The doubles a classic world's reset at ``episode`` takes (``out``: N_RESET_DRAWS of
    them): ``Generator(PCG64(SeedSequence(episode_seed)))`` 's first ``len(out)`` draws, with
    ``episode_seed = SeedSequence([trial_seed, stream, episode]).generate_state(1, uint64)``
    (``vqe.seeding.episode_seed``). ``scratch``: uint64[16], reused (no allocation)."""
    words = scratch[:MAX_WORDS]
    n = int_words(trial_seed, words, 0)
    n = int_words(stream, words, n)
    n = int_words(episode, words, n)
    pool = scratch[MAX_WORDS:MAX_WORDS + POOL_SIZE]
    seed_pool(words, n, pool)
    h = _INIT_B
    seed = np.uint64(0)
    for half in range(2):  # generate_state(1, uint64): two 32-bit words
        v = (pool[half] ^ h) & _MASK32
        h = (h * _MULT_B) & _MASK32
        v = (v * h) & _MASK32
        v ^= v >> _XSHIFT
        seed |= v << np.uint64(32 * half)
    n = int_words(seed, words, 0)
    seed_pool(words, n, pool)
    gen = words[:4]
    generate_u64(pool, gen)
    st = words[4:8]
    pcg64_seed(gen, st)
    pcg64_doubles(st, out)
