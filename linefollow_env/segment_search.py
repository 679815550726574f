"""The kernels' scalar searches of the route near a robot: the nearest point, whether a point is on
the painted line, whether a segment is within reach (numba-compiled where numba is installed).

They are exact where it matters and cheap where it does not: each passes over what is certainly too
far by squared distances or an arc's radial band before any ``hypot`` or ``atan2``, with a slack far
above the rounding, so that every result is the full search's to the bit (tests/test_sensor_reading.py
holds ``sees_line`` to ``nearest`` and ``nearest`` to the search that measures every segment).
``accelerated.py``'s step and reset call them; the numpy path's twin is ``RouteBank.project``.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel_cache
from . import state as st
from .angles import atan2_scalar as _atan2

try:
    from numba import njit
except ImportError:  # pragma: no cover - exercised where numba is not installed
    njit = None

TWO_PI = 2.0 * math.pi

#: Slack of ``nearest``'s cheap look-past (absolute m, and relative to the nearest distance so far):
#: a segment is passed over only if its squared distance, or its arc's radial band, is farther than
#: the nearest distance plus this. Rounding moves a squared-distance estimate by ~1e-16 of itself
#: (~1e-12 m at coordinates of ~1e4 m), so no segment that the exact distance would pick is passed over.
NEAREST_SLACK_M = 1e-9
NEAREST_SLACK_REL = 1e-12


def _mod_two_pi(angle):
    """``angle % TWO_PI`` (Python's floor modulo, as numpy's), with the common case first: an angle
    already in (0, 2 pi) is its own remainder, exactly (fmod is exact), and skips the library call
    (~6 % of a robot-step: the heading of every step). Zeros take the library's way (-0.0 % 2 pi is +0.0)."""
    if 0.0 < angle < TWO_PI:
        return angle
    return angle % TWO_PI


def _straight_offset(x, y, j, seg_f, tau_lo, tau_hi):
    """Point (x, y) against straight ``j``: its unclamped position along the straight (``raw``, m
    from the start), the nearest position in tau_lo..tau_hi and the offset from it: (raw, tau, dx, dy)."""
    ax, ay, tx, ty = seg_f[j, st.PX], seg_f[j, st.PY], seg_f[j, st.TX], seg_f[j, st.TY]
    raw = (x - ax) * tx + (y - ay) * ty
    tau = min(max(raw, tau_lo), tau_hi)
    return raw, tau, x - ax - tau * tx, y - ay - tau * ty


def _straight_cut(raw, size, flags):
    """Whether a point projecting to ``raw`` along a straight lies past a square end of its paint
    (a gap starts or ends there): then the painted search passes the straight over."""
    return (raw < 0.0 and (flags & st.BUTT_START) != 0) or (raw > size and (flags & st.BUTT_END) != 0)


def _arc_cut(along, size, r, flags):
    """Whether a point at angle position ``along`` (m, in 0..2 pi r) beyond an arc's length lies
    past a square end of its paint: the end it is nearer to, by the way round the circle, is cut."""
    if along <= size:
        return False
    nearer_end = along - size < TWO_PI * r - along
    return (flags & (st.BUTT_END if nearer_end else st.BUTT_START)) != 0


def _arc_ends(rx, ry, r, phi0, turn, tau_lo, tau_hi):
    """The nearer end of an arc's part tau_lo..tau_hi to the offset (rx, ry) from its centre:
    (distance, tau), the start's on a tie."""
    lo_angle = phi0 + turn * tau_lo / r
    hi_angle = phi0 + turn * tau_hi / r
    d_lo = math.hypot(rx - r * math.cos(lo_angle), ry - r * math.sin(lo_angle))
    d_hi = math.hypot(rx - r * math.cos(hi_angle), ry - r * math.sin(hi_angle))
    return (d_lo, tau_lo) if d_lo <= d_hi else (d_hi, tau_hi)


def _make_nearest(painted_only, look_past=True):
    """The nearest-segment search, with ``painted_only`` a compile-time constant: the plain search
    (the axle; the sensors on a route without gaps) compiles to the loop without any gap check.
    ``look_past=False`` builds the search without the cheap look-past (every segment measured
    exactly), the reference that tests/test_sensor_reading.py holds the kernel's search to."""

    def nearest(x, y, lo, hi, s_from, s_to, seg_f, seg_i):
        """Nearest point of segments lo..hi (restricted to s in [s_from, s_to]; with ``painted_only``
        only where the line is painted, square ends at gaps): (distance, tau, segment).

        A segment certainly farther than the nearest so far (by more than ``NEAREST_SLACK_M``) is
        passed over before its exact distance: a straight by its squared distance (no ``hypot``),
        an arc by its radial band |rho - r| (no ``atan2``, no ``hypot``), which bounds every
        distance to it from below. A segment that could replace the nearest is measured exactly,
        so the result is the full search's, ties included (the first of equals stays)."""
        best_distance = np.inf
        best_tau = 0.0
        best_segment = lo
        bound = bound_sq = np.inf  # best_distance + slack (and its square): no segment farther is nearer
        for j in range(lo, hi + 1):
            start, size = seg_f[j, st.S0], seg_f[j, st.LENGTH]
            tau_lo = min(max(s_from - start, 0.0), size)
            tau_hi = min(max(s_to - start, 0.0), size)
            if not (s_to >= start and s_from <= start + size):
                continue
            flags = seg_i[j, st.LINE]
            if painted_only and (flags & st.PAINTED) == 0:
                continue
            if seg_i[j, st.KIND] == 1:
                r, turn, phi0 = seg_f[j, st.RADIUS], seg_f[j, st.TURN], seg_f[j, st.PHI0]
                rx, ry = x - seg_f[j, st.CX], y - seg_f[j, st.CY]
                rho_sq, band_out, band_in = rx * rx + ry * ry, r + bound, r - bound
                if look_past and (rho_sq > band_out * band_out or (band_in > 0.0 and rho_sq < band_in * band_in)):
                    continue
                along = _mod_two_pi(turn * (_atan2(ry, rx) - phi0)) * r
                if painted_only and _arc_cut(along, size, r, flags):
                    continue
                if tau_lo <= along <= tau_hi:
                    distance = abs(math.hypot(rx, ry) - r)
                    tau = along
                else:
                    distance, tau = _arc_ends(rx, ry, r, phi0, turn, tau_lo, tau_hi)
            else:
                raw, tau, dx, dy = _straight_offset(x, y, j, seg_f, tau_lo, tau_hi)
                if painted_only and _straight_cut(raw, size, flags):
                    continue
                if look_past and dx * dx + dy * dy > bound_sq:
                    continue
                distance = math.hypot(dx, dy)
            if distance < best_distance:
                best_distance, best_tau, best_segment = distance, tau, j
                bound = distance * (1.0 + NEAREST_SLACK_REL) + NEAREST_SLACK_M
                bound_sq = bound * bound
        return best_distance, best_tau, best_segment

    return nearest


_nearest = _make_nearest(False)
_nearest_painted = _make_nearest(True)

#: Absolute slack (m) of the sensors' cheap in/out filters below. A filter decides only where the
#: squared-distance estimate is farther than this from the half line width; in between, the exact
#: distance of ``nearest`` decides. Rounding moves the estimate by ~1e-13 m at most (coordinates up
#: to ~1e4 m, radii up to ~1e3 m), so 1e-9 m leaves every reading exactly as the exact search's.
SEES_SLACK_M = 1e-9


def _make_sees_line(painted_only):
    """Whether a point is within ``half_width`` of segments lo..hi (restricted as in ``nearest``):
    exactly ``nearest(...)[0] <= half_width``, cheaper. The minimum over segments is within the
    half width iff some segment's distance is, so the search stops at the first such segment; a
    straight's squared distance decides where it is clearly in or out (no ``hypot``), and an arc is
    looked at (``atan2``, ``hypot``) only inside its radial band |rho - r| <= half width, outside
    which every distance to it, ends included, exceeds the half width."""

    def sees_line(x, y, lo, hi, s_from, s_to, seg_f, seg_i, half_width):
        outer = half_width + SEES_SLACK_M
        inner = half_width - SEES_SLACK_M
        outer_sq = outer * outer
        inner_sq = inner * inner if inner > 0.0 else -1.0
        for j in range(lo, hi + 1):
            start, size = seg_f[j, st.S0], seg_f[j, st.LENGTH]
            if not (s_to >= start and s_from <= start + size):
                continue
            flags = seg_i[j, st.LINE]
            if painted_only and (flags & st.PAINTED) == 0:
                continue
            tau_lo = min(max(s_from - start, 0.0), size)
            tau_hi = min(max(s_to - start, 0.0), size)
            if seg_i[j, st.KIND] == 1:
                r = seg_f[j, st.RADIUS]
                rx, ry = x - seg_f[j, st.CX], y - seg_f[j, st.CY]
                rho_sq = rx * rx + ry * ry
                band_out = r + outer
                band_in = r - outer
                if rho_sq > band_out * band_out or (band_in > 0.0 and rho_sq < band_in * band_in):
                    continue
                turn, phi0 = seg_f[j, st.TURN], seg_f[j, st.PHI0]
                along = _mod_two_pi(turn * (_atan2(ry, rx) - phi0)) * r
                if painted_only and _arc_cut(along, size, r, flags):
                    continue
                if tau_lo <= along <= tau_hi:
                    distance = abs(math.hypot(rx, ry) - r)
                else:
                    distance = _arc_ends(rx, ry, r, phi0, turn, tau_lo, tau_hi)[0]
            else:
                raw, _, dx, dy = _straight_offset(x, y, j, seg_f, tau_lo, tau_hi)
                if painted_only and _straight_cut(raw, size, flags):
                    continue
                distance_sq = dx * dx + dy * dy
                if distance_sq > outer_sq:
                    continue
                if distance_sq < inner_sq:
                    return True
                distance = math.hypot(dx, dy)
            if distance <= half_width:
                return True
        return False

    return sees_line


_sees_line = _make_sees_line(False)
_sees_line_painted = _make_sees_line(True)


def _within_reach(x, y, j, s_from, s_to, seg_f, seg_i, reach):
    """Whether point (x, y) may be within ``reach`` of segment j's part in [s_from, s_to] (False:
    certainly farther, or no such part). A straight: the exact clamped projection's squared
    distance; an arc: its radial band, as every point of the arc is at least |rho - r| away."""
    start, size = seg_f[j, st.S0], seg_f[j, st.LENGTH]
    if not (s_to >= start and s_from <= start + size):
        return False
    if seg_i[j, st.KIND] == 1:
        r = seg_f[j, st.RADIUS]
        rx, ry = x - seg_f[j, st.CX], y - seg_f[j, st.CY]
        rho_sq = rx * rx + ry * ry
        band_out, band_in = r + reach, r - reach
        return not (rho_sq > band_out * band_out or (band_in > 0.0 and rho_sq < band_in * band_in))
    tau_lo = min(max(s_from - start, 0.0), size)
    tau_hi = min(max(s_to - start, 0.0), size)
    dx, dy = _straight_offset(x, y, j, seg_f, tau_lo, tau_hi)[2:]
    return dx * dx + dy * dy <= reach * reach


if njit is not None:
    kernel_cache.install()  # before the first njit(cache=True): numba picks a locator at decoration
    _atan2 = njit(cache=True)(_atan2)
    _mod_two_pi = njit(cache=True, inline="always")(_mod_two_pi)
    _straight_offset = njit(cache=True, inline="always")(_straight_offset)
    _straight_cut = njit(cache=True, inline="always")(_straight_cut)
    _arc_cut = njit(cache=True, inline="always")(_arc_cut)
    _arc_ends = njit(cache=True, inline="always")(_arc_ends)
    _nearest = njit(cache=True)(_nearest)
    _nearest_painted = njit(cache=True)(_nearest_painted)
    _sees_line = njit(cache=True, inline="always")(_sees_line)
    _sees_line_painted = njit(cache=True, inline="always")(_sees_line_painted)
    _within_reach = njit(cache=True, inline="always")(_within_reach)
