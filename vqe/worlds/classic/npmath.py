"""numpy's scalar arithmetic, bit for bit, in compiled code: what Gymnasium's classic-control
environments compute with, reproduced for the compiled worlds of this package.

Gymnasium's environments compute with numpy scalars. Three of numpy's operations are not what
numba compiles for the same expression, and each function here gives numpy's result both as
plain Python (it calls numpy or the C library, so a world's ``.py_func`` computes exactly what
Gymnasium does) and compiled (an ``overload`` with the same result, tested value for value in
tests/test_worlds_classic.py):

- ``x ** 2`` of a numpy (or Python) float is the C library's ``pow(x, 2.0)``, which differs
  from ``x * x`` in the last bit for about 0.1 % of arguments; numba's ``x ** 2`` (and LLVM's
  ``pow(x, 2.0)``) is ``x * x``. :func:`pow64` and :func:`powf` call ``pow`` and ``powf`` as
  opaque library functions (LLVM's ``nobuiltin``), so LLVM cannot turn them into a product.
- numpy's float32 ``sin`` and ``cos`` are its own vectorised algorithm (a Cody-Waite reduction
  by pi/2 and two polynomials, with fused multiply-adds; numpy's
  ``loops_trigonometric.dispatch`` source), not the C library's ``sinf`` / ``cosf``: they
  differ in the last bit for about 0.1 % of arguments. :func:`sin32` and :func:`cos32`
  compute the same algorithm; numpy's build also fuses the quadrant's product and rounding
  shift into one multiply-add, and so does this. Arguments beyond the reduction's range
  (|x| > 71476.0625 for cos, 117435.992 for sin) go to the C library, as in numpy.
- ``Generator.uniform(low, high)`` is ``low + (high - low) * u`` for the generator's next
  double ``u`` in [0, 1): :func:`uniform`.

Float64 ``sin``, ``cos``, ``%`` and the four operations need nothing: numpy's float64 ``sin``
and ``cos`` are the C library's (numpy disabled its vectorised float64 versions), numba's float
``%`` follows Python's rule, which is numpy's, and numba does not reorder or fuse arithmetic
(no fast-math). docs/interpretations.md, "Classic control", says where this was measured.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload, register_jitable


def _opaque_libm(name: str, ty):
    """A compiled call of the C library's ``name(x, y)`` on ``ty`` values that LLVM may not
    replace by its own arithmetic (``nobuiltin``: ``pow(x, 2.0)`` stays a call)."""

    @intrinsic
    def call(typingctx, x, y):
        def codegen(context, builder, signature, args):
            lty = context.get_value_type(ty)
            fn = cgutils.get_or_insert_function(builder.module,
                                                ir.FunctionType(lty, [lty, lty]), name)
            fn.attributes.add("nobuiltin")
            return builder.call(fn, args)

        return ty(ty, ty), codegen

    return call


_libm_pow = _opaque_libm("pow", types.float64)
_libm_powf = _opaque_libm("powf", types.float32)


def pow64(x, y):
    """``x ** y`` of numpy float64 scalars and Python floats: the C library's ``pow``; a
    numpy float64 (so that, as in numpy, a float32 added to it makes a float64)."""
    return np.float64(math.pow(x, y))


@overload(pow64)
def _pow64_compiled(x, y):
    def impl(x, y):
        return _libm_pow(np.float64(x), np.float64(y))

    return impl


def powf(x, y):
    """``x ** y`` of numpy float32 scalars (a Python number ``y`` is taken as float32, numpy's
    rule): the C library's ``powf``; a float32 value."""
    return np.float32(x) ** np.float32(y)


@overload(powf)
def _powf_compiled(x, y):
    def impl(x, y):
        return _libm_powf(np.float32(x), np.float32(y))

    return impl


def cos32(x):
    """``np.cos`` of a numpy float32 scalar (numpy's float32 algorithm); a float32 value."""
    return np.cos(np.float32(x))


def sin32(x):
    """``np.sin`` of a numpy float32 scalar (numpy's float32 algorithm); a float32 value."""
    return np.sin(np.float32(x))


@overload(cos32)
def _cos32_compiled(x):
    def impl(x):
        return _sincos32(np.float32(x), True)

    return impl


@overload(sin32)
def _sin32_compiled(x):
    def impl(x):
        return _sincos32(np.float32(x), False)

    return impl


_F64_MANTISSA = 9007199254740992.0  # 2 ** 53


@njit(cache=True)
def fma32(a, b, c):
    """float32 fused multiply-add: ``a * b + c`` of float32 values, rounded once to float32.

    The product of two float32 values is exact in float64; the sum is rounded to float64 by
    rounding to odd (TwoSum gives the exact error; an inexact even result moves to its odd
    neighbour), which then rounds to float32 exactly as the exact sum would (53 >= 2 * 24 + 2
    bits: Boldo and Melquiond's rounding to odd)."""
    p = np.float64(a) * np.float64(b)
    c64 = np.float64(c)
    s = p + c64
    bp = s - p
    err = (p - (s - bp)) + (c64 - bp)
    if err != 0.0:
        m, _ = math.frexp(s)
        if np.int64(abs(m) * _F64_MANTISSA) % 2 == 0:
            s = np.nextafter(s, np.inf if err > 0.0 else -np.inf)
    return np.float32(s)


_TWO_OVER_PI = np.float32(float.fromhex("0x1.45f306p-1"))
_RINT_SHIFT = np.float32(float.fromhex("0x1.8p23"))
_PIO2_HIGH = np.float32(float.fromhex("-0x1.921fb0p+00"))
_PIO2_MED = np.float32(float.fromhex("-0x1.5110b4p-22"))
_PIO2_LOW = np.float32(float.fromhex("-0x1.846988p-48"))
_COS_C8 = np.float32(float.fromhex("0x1.98e616p-16"))
_COS_C6 = np.float32(float.fromhex("-0x1.6c06dcp-10"))
_COS_C4 = np.float32(float.fromhex("0x1.55553cp-05"))
_SIN_C9 = np.float32(float.fromhex("0x1.7d3bbcp-19"))
_SIN_C7 = np.float32(float.fromhex("-0x1.a06bbap-13"))
_SIN_C5 = np.float32(float.fromhex("0x1.11119ap-07"))
_SIN_C3 = np.float32(float.fromhex("-0x1.555556p-03"))
_COS_REDUCIBLE = np.float32(71476.0625)
_SIN_REDUCIBLE = np.float32(117435.992)


@njit(cache=True)
def _sincos32(x, want_cos):
    """numpy's float32 cos (``want_cos``) or sin of the float32 ``x``."""
    zero = np.float32(0.0)
    if not abs(x) <= (_COS_REDUCIBLE if want_cos else _SIN_REDUCIBLE):  # large, inf or nan
        return np.cos(x) if want_cos else np.sin(x)  # the C library's cosf / sinf
    quadrant = fma32(x, _TWO_OVER_PI, _RINT_SHIFT) - _RINT_SHIFT  # rint(x 2 / pi)
    r = fma32(quadrant, _PIO2_HIGH, x)  # r = x - quadrant pi / 2, in three parts
    r = fma32(quadrant, _PIO2_MED, r)
    r = fma32(quadrant, _PIO2_LOW, r)
    r2 = r * r
    cos_r = fma32(_COS_C8, r2, _COS_C6)
    cos_r = fma32(cos_r, r2, _COS_C4)
    cos_r = fma32(cos_r, r2, np.float32(-0.5))
    cos_r = fma32(cos_r, r2, np.float32(1.0))
    sin_r = fma32(_SIN_C9, r2, _SIN_C7)
    sin_r = fma32(sin_r, r2, _SIN_C5)
    sin_r = fma32(sin_r, r2, _SIN_C3)
    sin_r = fma32(sin_r, r2, zero)
    sin_r = fma32(sin_r, r, r)
    k = np.int64(quadrant) + (1 if want_cos else 0)
    out = sin_r if (k & 1) == 0 else cos_r
    return zero - out if (k & 2) == 2 else out


@register_jitable
def uniform(low, high, u):
    """numpy's ``Generator.uniform(low, high)`` for the generator's next double ``u``."""
    return low + (high - low) * u
