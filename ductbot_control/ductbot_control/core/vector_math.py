"""Elementary functions as plain arithmetic, so a loop over batch lanes vectorises.

numba compiles ``np.tanh`` (``np.sin``, ``np.cos``, ``np.arctan``) to a call of the C library's
scalar function; a call inside a loop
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

:func:`sincos` and :func:`atan` (the brush loads, Eqs. (10)-(14)) are FreeBSD msun's
``k_sin.c``, ``k_cos.c`` and ``s_atan.c`` (fdlibm) with their branches turned into selects.
sincos reduces x by n pi/2 (n = round(2x/pi); pi/2 in four parts as ``e_rem_pio2.c``, the
first three of 33 bits, so every n pi/2 part is exact for |n| < 2^20), then evaluates both
kernel polynomials on |r| <= pi/4 and picks the quadrant's signs; for |x| > 2^19 pi
(1.6e6 rad) the reduction is no longer exact and it returns NaN rather than a wrong number.
atan splits |x| at 7/16, 11/16, 19/16, 39/16 as s_atan.c does, with one division of selected
terms. Measured against numpy (test/core/test_vector_math.py, 2e5 uniform samples per scale):
sin and cos within 1 ulp for |x| <= 200 rad, 2 ulp to 1e4 rad, exact at the zeros and ones of
pi/2, pi, 3 pi/2; atan within 1 ulp at every scale from 1e-9 to 1e20; exact at +-0 (sign
kept) and NaN, atan(+-inf) = +-pi/2, sin and cos of +-inf NaN.
"""

from __future__ import annotations

import math

import numpy as np

from ductbot_control.core.jit import inline_kernel

__all__ = ["atan", "max3", "sincos", "tanh"]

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


# pi/2 = _PIO2_1 + _PIO2_2 + _PIO2_3 + _PIO2_3T + O(1e-47), the first three parts of 33
# significant bits (e_rem_pio2.c)
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_PIO2_3T = 8.47842766036889956997e-32
_TWO_OVER_PI = 6.36619772367581382433e-01
_TINY = 2.0 ** -27  # below it sin r rounds to r, cos r to 1 (k_sin.c, k_cos.c)
_SINCOS_MAX = 2.0 ** 19 * math.pi  # |n| < 2^20: the reduction's products are exact
# k_sin.c, k_cos.c minimax coefficients on [-pi/4, pi/4]
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, \
    -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, \
    1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, \
    2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, \
    -1.13596475577881948265e-11


@inline_kernel
def sincos(x):
    """(sin x, cos x) [-] of x [rad]: one reduction by n pi/2, both kernel polynomials, the
    quadrant n mod 4 as selects; NaN for |x| > 2^19 pi (module docstring)."""
    n = np.floor(x * _TWO_OVER_PI + 0.5)
    r = (((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3) - n * _PIO2_3T
    z = r * r
    w = z * z
    p = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    s = r + (z * r) * (_S1 + z * p)
    q = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    v = 1.0 - hz
    c = v + (((1.0 - v) - hz) + z * q)
    tiny = abs(r) < _TINY
    s = r if tiny else s
    c = 1.0 if tiny else c
    quad = n - 4.0 * np.floor(0.25 * n)
    sin_x = s if quad == 0.0 else (c if quad == 1.0 else (-s if quad == 2.0 else -c))
    cos_x = c if quad == 0.0 else (-s if quad == 1.0 else (-c if quad == 2.0 else s))
    if abs(x) > _SINCOS_MAX:
        return math.nan, math.nan
    return sin_x, cos_x


# s_atan.c: atan of the split points 0.5, 1, 1.5, inf (hi + lo) and the odd polynomial
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01,
            9.82793723247329054082e-01, 1.57079632679489655800e+00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17,
            1.39033110312309984516e-17, 6.12323399573676603587e-17)
_AT = (3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
       -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
       6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
       -3.65315727442169155270e-02, 1.62858201153657823623e-02)


@inline_kernel
def atan(x):
    """arctan x [rad]: s_atan.c's argument split as selects (module docstring).

    |x| < 7/16: t = |x|, (hi, lo) = 0; below 11/16: t = (2|x| - 1)/(2 + |x|) about atan 0.5;
    below 19/16: (|x| - 1)/(|x| + 1); below 39/16: (|x| - 1.5)/(1 + 1.5|x|); else -1/|x| about
    pi/2. Then atan|x| = hi - ((t P(t^2) - lo) - t), the sign of x restored.
    """
    a = abs(x)
    mid = a < 1.1875
    low = a < 0.6875
    high = a < 2.4375
    num = (2.0 * a - 1.0 if low else a - 1.0) if mid else (a - 1.5 if high else -1.0)
    den = (2.0 + a if low else a + 1.0) if mid else (1.0 + 1.5 * a if high else a)
    hi = (_ATAN_HI[0] if low else _ATAN_HI[1]) if mid else (_ATAN_HI[2] if high else _ATAN_HI[3])
    lo = (_ATAN_LO[0] if low else _ATAN_LO[1]) if mid else (_ATAN_LO[2] if high else _ATAN_LO[3])
    small = a < 0.4375
    t = num / den
    t = a if small else t
    hi = 0.0 if small else hi
    lo = 0.0 if small else lo
    z = t * t
    w = z * z
    s1 = z * (_AT[0] + w * (_AT[2] + w * (_AT[4] + w * (_AT[6] + w * (_AT[8] + w * _AT[10])))))
    s2 = w * (_AT[1] + w * (_AT[3] + w * (_AT[5] + w * (_AT[7] + w * _AT[9]))))
    r = hi - ((t * (s1 + s2) - lo) - t)
    r = a if a < _TINY else r
    r = _ATAN_HI[3] + _ATAN_LO[3] if a > 7.378697629483821e19 else r  # 2^66: pi/2 rounded
    return math.copysign(r, x)
