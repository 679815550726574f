"""``atan2`` written out in plain arithmetic, so the numpy path and the numba kernel agree to the bit.

numpy's ``np.arctan2`` runs a SIMD implementation where the CPU has one (AVX-512: SVML) and the
C library's ``atan2`` elsewhere; the numba kernel calls the C library's. The two differ by one
unit in the last place for ~8 % of arguments, which made the two paths' ``progress`` and
``heading_error`` drift apart by ~1e-14 m on arcs. Here both evaluate the same sequence of
IEEE-754 operations (+, -, *, /, each correctly rounded; numba compiles them without fused
multiply-adds, as it does without ``fastmath``), so they round alike on every machine.

The method is Cephes' ``atan``: reduce |t| to [0, tan(pi/8)] with ``atan(t) = pi/4 + atan((t-1)/(t+1))``
or ``pi/2 + atan(-1/t)``, then a rational approximation of degree 4/5; accurate to ~2 ulp
(``tests/test_backends.py`` checks it against ``math.atan2``).
"""

from __future__ import annotations

import math

import numpy as np

# Cephes atan.c (S. L. Moshier): P/Q rational approximation on [0, 0.66].
P0, P1, P2, P3, P4 = (
    -8.750608600031904122785e-01,
    -1.615753718733365076637e01,
    -7.500855792314704667340e01,
    -1.228866684490136173410e02,
    -6.485021904942025371773e01,
)
Q0, Q1, Q2, Q3, Q4 = (
    2.485846490142306297962e01,
    1.650270098316988542046e02,
    4.328810604912902668951e02,
    4.853903996359136964868e02,
    1.945506571482613964425e02,
)
TAN_3PI_8 = 2.41421356237309504880  # tan(3 pi / 8)
REDUCE_AT = 0.66
MOREBITS = 6.123233995736765886130e-17  # pi/2 - float(pi/2)
HALF_PI = math.pi / 2.0
QUARTER_PI = math.pi / 4.0


def atan2_scalar(y: float, x: float) -> float:
    """The angle of (x, y) in [-pi, pi] (the scalar twin of :func:`atan2`, one function so that
    numba compiles it alone). Unlike the C library's, the sign of a zero ``y`` is ignored
    (atan2(-0.0, -1) = +pi, the same direction) and atan2(0, 0) = 0."""
    if x == 0.0:
        if y == 0.0:
            return 0.0
        return HALF_PI if y > 0.0 else -HALF_PI
    ratio = y / x
    t = ratio if ratio >= 0.0 else -ratio
    if t > TAN_3PI_8:
        base, extra, t = HALF_PI, MOREBITS, -1.0 / t
    elif t > REDUCE_AT:
        base, extra, t = QUARTER_PI, 0.5 * MOREBITS, (t - 1.0) / (t + 1.0)
    else:
        base, extra = 0.0, 0.0
    z = t * t
    p = (((P0 * z + P1) * z + P2) * z + P3) * z + P4
    q = ((((z + Q0) * z + Q1) * z + Q2) * z + Q3) * z + Q4
    angle = base + ((t * (z * p / q) + t) + extra)
    if ratio < 0.0:
        angle = -angle
    if x < 0.0:
        angle = angle + math.pi if y >= 0.0 else angle - math.pi
    return angle


def _atan_positive_array(t: np.ndarray) -> np.ndarray:
    high = t > TAN_3PI_8
    mid = ~high & (t > REDUCE_AT)
    with np.errstate(divide="ignore", invalid="ignore"):
        reduced = np.where(high, -1.0 / t, np.where(mid, (t - 1.0) / (t + 1.0), t))
    base = np.where(high, HALF_PI, np.where(mid, QUARTER_PI, 0.0))
    extra = np.where(high, MOREBITS, np.where(mid, 0.5 * MOREBITS, 0.0))
    z = reduced * reduced
    p = (((P0 * z + P1) * z + P2) * z + P3) * z + P4
    q = ((((z + Q0) * z + Q1) * z + Q2) * z + Q3) * z + Q4
    return base + ((reduced * (z * p / q) + reduced) + extra)


def atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Element-wise angle of (x, y) in [-pi, pi], bit-identical to :func:`atan2_scalar`."""
    y, x = np.broadcast_arrays(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = np.where(x == 0.0, 0.0, y / np.where(x == 0.0, 1.0, x))
    positive = _atan_positive_array(np.where(ratio >= 0.0, ratio, -ratio))
    angle = np.where(ratio < 0.0, -positive, positive)
    angle = np.where(x < 0.0, np.where(y >= 0.0, angle + math.pi, angle - math.pi), angle)
    axis = np.where(y > 0.0, HALF_PI, np.where(y < 0.0, -HALF_PI, 0.0))
    return np.where(x == 0.0, axis, angle)
