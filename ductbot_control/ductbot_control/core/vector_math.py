"""Elementary functions as plain arithmetic, so a loop over batch lanes vectorises.

numba compiles ``np.tanh`` to a call of the C library's scalar ``tanh``; a call inside a loop
stops LLVM from vectorising it (SIMD maths libraries such as Intel SVML need an SVML-patched
LLVM, which the llvmlite wheels of this venv do not have: ``llvmlite.binding.has_svml`` is
False). :func:`tanh` here is additions, multiplications, one division and selects, which LLVM
turns into SIMD instructions across lanes; :func:`max3` is the select form of
``max(a, b, c)`` with the built-in's order of comparisons (numba's built-in ``max`` of three
floats blocked the vectoriser).

Measured error of :func:`tanh` against ``np.tanh`` (2e5 normal samples at each of the scales
1e-6, 1e-3, 0.1, 1, 5, 30, test/core/test_vector_math.py): at most 9 ulp, relative error at
most 1.3e-15, mean 0.1-1.3 ulp; exact at 0, +-inf (+-1), NaN (NaN) and keeps the sign of -0.0.
A trajectory difference to the libm law over 60 s is reported in docs/model.md §7.
"""

from __future__ import annotations

import math

from ductbot_control.core.jit import inline_kernel

__all__ = ["max3", "tanh"]

# tanh(x) rounds to +-1 for |x| > 19.06: 2|x| is clamped at 40 before the exponential
_TWO_X_MAX = 40.0
# 2|x| is scaled by 2^-8 into [0, 0.157], where the degree-11 Taylor polynomial of expm1 has a
# truncation error below 3e-18 relative; eight doublings E(2z) = E(z) (E(z) + 2) undo the scale
_SCALE = 1.0 / 256.0


@inline_kernel
def tanh(x):
    """tanh(x) = E / (E + 2) with E = expm1(2|x|), the sign of x restored [-].

    expm1 on z = 2|x| / 256 from its Taylor polynomial (Estrin form), then E(2z) = E(z)(E(z) + 2)
    eight times. Error: module docstring.
    """
    y = 2.0 * abs(x)
    y = y if y < _TWO_X_MAX else _TWO_X_MAX
    z = y * _SCALE
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    p01 = (1.0 + z * (1.0 / 2.0)) + z2 * (1.0 / 6.0 + z * (1.0 / 24.0))
    p23 = (1.0 / 120.0 + z * (1.0 / 720.0)) + z2 * (1.0 / 5040.0 + z * (1.0 / 40320.0))
    p45 = (1.0 / 362880.0 + z * (1.0 / 3628800.0)) + z2 * (1.0 / 39916800.0)
    e = z * ((p01 + z4 * p23) + z8 * p45)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    t = math.copysign(e / (e + 2.0), x)
    return x if x != x else t


@inline_kernel
def max3(a, b, c):
    """max(a, b, c) as two selects, compared in the built-in's order (a NaN ``a`` is kept)."""
    m = b if b > a else a
    return c if c > m else m
