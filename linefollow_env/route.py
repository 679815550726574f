"""Route geometry: a centreline of straight segments and circular arcs, with exact projection.

A route is built from a start pose and a sequence of pieces: :class:`Straight` (a length) and
:class:`Arc` (a radius and a signed turning angle, counter-clockwise positive; radius 0 is a
sharp corner, a heading change at a vertex). Projection of a point gives, exactly: the nearest
centreline point, its arc length ``s`` (progress), the tangent heading there, the signed lateral
offset (left of the direction of travel positive) and the unsigned distance.

Projection is local: given each robot's current progress, only the part of the route within
``window_m`` of arc length of it is considered. Each step then costs the same on a 50 m route
and a 10 km one, and a route that touches itself (Route-4's full circle meets its own straight)
is seen as one continuous tape rather than two crossing ones. At a crossing the projection
stays on the robot's own pass for the same reason (the loader keeps the passes more than twice
the window apart along the route).

The line the sensors see is the centreline where it is *painted*: a route may have gaps,
arc-length intervals with no line (the route, and so progress and the errors, continues through
them; their ends are square). Sensors also see far parts of the route that come within
``near_radius_m`` of the robot's segment (a crossing's other pass): each segment keeps a short
list of those parts (:meth:`SegmentTable.distance_near`), so a step stays O(1).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import angles
from .parameters import NEAR_LINE_RADIUS_M, NEAR_MAX_PAIRS_PER_SAMPLE
from .state import BUTT_END, BUTT_START, PAINTED, SEGMENT_FLOATS, SEGMENT_INTS

LINE = 0
ARC = 1
TWO_PI = 2.0 * math.pi


class RouteError(ValueError):
    """The route description is invalid; the message names the piece and the field."""


@dataclass(frozen=True)
class Straight:
    """A straight piece of ``length_m`` metres along the current heading."""

    length_m: float


@dataclass(frozen=True)
class Arc:
    """A circular piece turning by ``angle_rad`` (CCW/left positive) at ``radius_m``.

    ``radius_m == 0`` is a sharp corner: the heading changes at a vertex.
    """

    radius_m: float
    angle_rad: float


Piece = Straight | Arc


class Projection(NamedTuple):
    """Nearest centreline points of a batch of query points, all arrays of the query's shape."""

    distance_m: np.ndarray
    lateral_m: np.ndarray
    progress_m: np.ndarray
    tangent_rad: np.ndarray
    segment: np.ndarray


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


ARRAY_FIELDS = ("kind", "line", "s0", "length", "px", "py", "h0", "tx", "ty", "cx", "cy", "radius", "turn", "phi0")
INT_FIELDS = ("kind", "line")
#: Sample spacing (m) of the search for far parts near each segment (rows are padded by it, so
#: a coarser spacing only widens them; 0.1 m cost 4x the time and memory on a dense file).
NEAR_SPACING_M = 0.2


class SegmentTable:
    """Flat arrays of centreline segments and the local projection over them.

    A :class:`Route` is a table of its own segments; a :class:`RouteBank` holds several routes'
    tables side by side, so robots on different routes are projected in one batched call.
    ``window_lo[i]..window_hi[i]`` are the segments that can hold a point within ``window_m``
    of arc length of segment ``i``; they never cross from one route into another.
    """

    kind: np.ndarray
    line: np.ndarray
    s0: np.ndarray
    length: np.ndarray
    px: np.ndarray
    py: np.ndarray
    h0: np.ndarray
    tx: np.ndarray
    ty: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    radius: np.ndarray
    turn: np.ndarray
    phi0: np.ndarray
    window_lo: np.ndarray
    window_hi: np.ndarray
    window_m: float
    near_lo: np.ndarray
    near_hi: np.ndarray
    near_segment: np.ndarray
    near_from: np.ndarray
    near_to: np.ndarray
    near_size: int
    has_gaps: bool

    def _set_window_size(self, size: int) -> None:
        self.window_size = int(size)
        self._offsets = np.arange(self.window_size)

    def candidates(self, segment_hint: np.ndarray) -> np.ndarray:
        """Candidate segment indices ``(N, W)`` around each robot's current segment."""
        lo = self.window_lo[segment_hint]
        hi = self.window_hi[segment_hint]
        return np.minimum(lo[:, None] + self._offsets, hi[:, None])

    def project_local(self, points_xy: np.ndarray, segment_hint: np.ndarray, progress_m: np.ndarray) -> Projection:
        """Project points ``(N, K, 2)`` of N robots onto the route near each robot's progress.

        Only centreline within ``window_m`` of arc length of ``progress_m[n]`` is considered.
        """
        candidates, s_from, s_to = self._local_window(segment_hint, progress_m)
        return self._project(points_xy, candidates, s_from, s_to)

    def distance_local(self, points_xy: np.ndarray, segment_hint: np.ndarray, progress_m: np.ndarray) -> np.ndarray:
        """Distance (m) of points ``(N, K, 2)`` to the route near each robot's progress."""
        candidates, s_from, s_to = self._local_window(segment_hint, progress_m)
        _, distance = self._nearest_on_candidates(points_xy, candidates, s_from, s_to)
        return distance.min(axis=-1)

    def line_distance(self, points_xy: np.ndarray, segment_hint: np.ndarray, progress_m: np.ndarray) -> np.ndarray:
        """Distance (m) of points ``(N, K, 2)`` to the *painted* line: the local window (gaps
        excluded) and the far parts listed near each robot's segment (a crossing's other pass)."""
        candidates, s_from, s_to = self._local_window(segment_hint, progress_m)
        _, distance = self._nearest_on_candidates(points_xy, candidates, s_from, s_to, painted_only=self.has_gaps)
        distance = distance.min(axis=-1)
        if self.near_size:
            distance = np.minimum(distance, self.distance_near(points_xy, segment_hint))
        return distance

    def distance_near(self, points_xy: np.ndarray, segment_hint: np.ndarray) -> np.ndarray:
        """Distance (m) of points ``(N, K, 2)`` to the painted far parts near each robot's segment
        (inf where there are none)."""
        lo, hi = self.near_lo[segment_hint], self.near_hi[segment_hint]
        rows = lo[:, None] + np.arange(max(self.near_size, 1))
        valid = rows < hi[:, None]
        rows = np.where(valid, rows, 0)
        if not len(self.near_segment):
            return np.full(points_xy.shape[:-1], np.inf)
        candidates = self.near_segment[rows][:, None, :]
        s_from = np.where(valid, self.near_from[rows], np.inf)[:, None, :]
        s_to = np.where(valid, self.near_to[rows], -np.inf)[:, None, :]
        _, distance = self._nearest_on_candidates(points_xy, candidates, s_from, s_to, painted_only=True)
        return distance.min(axis=-1)

    def _local_window(
        self, segment_hint: np.ndarray, progress_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        reference = progress_m[:, None, None]
        return self.candidates(segment_hint)[:, None, :], reference - self.window_m, reference + self.window_m

    def _nearest_on_candidates(
        self,
        points_xy: np.ndarray,
        candidates: np.ndarray,
        s_from: np.ndarray,
        s_to: np.ndarray,
        painted_only: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Arc length along each candidate segment ``(N, 1, W)`` of its nearest point to each point
        ``(N, K, 2)``, restricted to ``s`` in [s_from, s_to], and the distance to it (inf where the
        segment has no part in that range; with ``painted_only`` also where it is a gap, or where
        the nearest point is beyond a square end at a gap)."""
        px = points_xy[..., 0][..., None]
        py = points_xy[..., 1][..., None]
        s0 = self.s0[candidates]
        length = self.length[candidates]
        tau_lo = np.clip(s_from - s0, 0.0, length)
        tau_hi = np.clip(s_to - s0, 0.0, length)
        usable = (s_to >= s0) & (s_from <= s0 + length)

        # Straight segments: clamp the projection onto the usable sub-segment.
        tx, ty = self.tx[candidates], self.ty[candidates]
        ax, ay = self.px[candidates], self.py[candidates]
        raw_line = (px - ax) * tx + (py - ay) * ty
        tau_line = np.clip(raw_line, tau_lo, tau_hi)
        line_dx = px - ax - tau_line * tx
        line_dy = py - ay - tau_line * ty
        distance = np.hypot(line_dx, line_dy)
        tau = tau_line
        is_arc = self.kind[candidates] == ARC
        if is_arc.any():
            # Arcs: the angle along the arc from its start, or the nearer usable end.
            radius = np.where(is_arc, self.radius[candidates], 1.0)
            cx, cy = self.cx[candidates], self.cy[candidates]
            turn, phi0 = self.turn[candidates], self.phi0[candidates]
            rx, ry = px - cx, py - cy
            along = np.mod(turn * (angles.atan2(ry, rx) - phi0), TWO_PI) * radius
            inside = (along >= tau_lo) & (along <= tau_hi)
            lo_angle = phi0 + turn * tau_lo / radius
            hi_angle = phi0 + turn * tau_hi / radius
            d_lo = np.hypot(rx - radius * np.cos(lo_angle), ry - radius * np.sin(lo_angle))
            d_hi = np.hypot(rx - radius * np.cos(hi_angle), ry - radius * np.sin(hi_angle))
            arc_distance = np.where(inside, np.abs(np.hypot(rx, ry) - radius), np.minimum(d_lo, d_hi))
            tau_arc = np.where(inside, along, np.where(d_lo <= d_hi, tau_lo, tau_hi))
            tau = np.where(is_arc, tau_arc, tau_line)
            distance = np.where(is_arc, arc_distance, distance)
        if painted_only:
            flags = self.line[candidates]
            before, beyond = raw_line < 0.0, raw_line > length
            if is_arc.any():
                # Beyond the arc's end (nearer its end than its start, going round) or before it.
                past = along > length
                nearer_end = along - length < TWO_PI * radius - along
                before = np.where(is_arc, past & ~nearer_end, before)
                beyond = np.where(is_arc, past & nearer_end, beyond)
            square_cut = (before & ((flags & BUTT_START) != 0)) | (beyond & ((flags & BUTT_END) != 0))
            usable = usable & ~(((flags & PAINTED) == 0) | square_cut)
        return tau, np.where(usable, distance, np.inf)

    def _project(
        self, points_xy: np.ndarray, candidates: np.ndarray, s_from: np.ndarray, s_to: np.ndarray
    ) -> Projection:
        """Nearest point of candidate segments ``(N, 1, W)``, restricted to ``s`` in [s_from, s_to]."""
        tau, distance = self._nearest_on_candidates(points_xy, candidates, s_from, s_to)
        best = np.argmin(distance, axis=-1)[..., None]
        tau = np.take_along_axis(tau, best, axis=-1)[..., 0]
        best_distance = np.take_along_axis(distance, best, axis=-1)[..., 0]
        segment = np.take_along_axis(np.broadcast_to(candidates, distance.shape), best, axis=-1)[..., 0]
        is_arc = self.kind[segment] == ARC
        radius = np.where(is_arc, self.radius[segment], 1.0)
        bend = np.where(is_arc, self.turn[segment] * tau / radius, 0.0)
        tangent = self.h0[segment] + bend
        angle = self.phi0[segment] + bend
        qx = np.where(is_arc, self.cx[segment] + radius * np.cos(angle), self.px[segment] + tau * self.tx[segment])
        qy = np.where(is_arc, self.cy[segment] + radius * np.sin(angle), self.py[segment] + tau * self.ty[segment])
        # A straight's tangent is its h0, whose cosine and sine are tx, ty (the kernel reads them too).
        cos_tangent = np.where(is_arc, np.cos(tangent), self.tx[segment])
        sin_tangent = np.where(is_arc, np.sin(tangent), self.ty[segment])
        cross = cos_tangent * (points_xy[..., 1] - qy) - sin_tangent * (points_xy[..., 0] - qx)
        lateral = np.where(cross >= 0.0, best_distance, -best_distance)
        return Projection(best_distance, lateral, self.s0[segment] + tau, tangent, segment)


def _split_at_gaps(
    gaps: tuple[tuple[float, float], ...], total_m: float, columns: tuple[list, ...]
) -> tuple[list, ...]:
    """Segment columns with every segment cut at the gaps' ends; segments inside a gap unpainted,
    and the painted ends at a gap square (``BUTT_START``/``BUTT_END``)."""
    for a, b in gaps:
        if not (_finite(a) and _finite(b) and 0.0 < a < b < total_m):
            raise RouteError(f"gap ({a!r}, {b!r}) m is invalid: expected 0 < start < end < route length {total_m}")
    cuts = sorted({value for gap in gaps for value in gap})
    kind, _, s0, length, px, py, h0, cx, cy, radius, turn, phi0 = columns
    out: tuple[list, ...] = tuple([] for _ in columns)
    for index in range(len(kind)):
        start, size = s0[index], length[index]
        inner = [c for c in cuts if start < c < start + size]
        edges = [start, *inner, start + size]
        for lo, hi in itertools.pairwise(edges):
            tau = lo - start
            if kind[index] == ARC:
                bend = turn[index] * tau / radius[index]
                angle = phi0[index] + bend
                x0, y0 = cx[index] + radius[index] * math.cos(angle), cy[index] + radius[index] * math.sin(angle)
                heading, start_angle = h0[index] + bend, angle
            else:
                x0 = px[index] + tau * math.cos(h0[index])
                y0 = py[index] + tau * math.sin(h0[index])
                heading, start_angle = h0[index], phi0[index]
            mid = 0.5 * (lo + hi)
            in_gap = any(a <= mid <= b for a, b in gaps)
            flags = 0 if in_gap else PAINTED
            if not in_gap and any(abs(lo - b) < 1e-12 for _, b in gaps):
                flags |= BUTT_START
            if not in_gap and any(abs(hi - a) < 1e-12 for a, _ in gaps):
                flags |= BUTT_END
            values = (
                kind[index],
                flags,
                lo,
                hi - lo,
                x0,
                y0,
                heading,
                cx[index],
                cy[index],
                radius[index],
                turn[index],
                start_angle,
            )
            for column, value in zip(out, values, strict=True):
                column.append(value)
    return out


def _near_rows(
    owner: np.ndarray, s: np.ndarray, here: np.ndarray, there: np.ndarray, segments: int, spacing: float
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """Group sample pairs (a sample of segment ``owner[here]`` near sample ``there``) into rows
    ``(segment, s_from, s_to)`` per owning segment: one row per run of near samples of a segment."""
    key_owner, key_segment, key_s = owner[here], owner[there], s[there]
    order = np.lexsort((key_s, key_segment, key_owner))
    key_owner, key_segment, key_s = key_owner[order], key_segment[order], key_s[order]
    new_run = np.ones(len(order), dtype=bool)
    new_run[1:] = (
        (key_owner[1:] != key_owner[:-1])
        | (key_segment[1:] != key_segment[:-1])
        | (key_s[1:] - key_s[:-1] > 2.0 * spacing)
    )
    starts = np.flatnonzero(new_run)
    ends = np.append(starts[1:], len(order)) - 1
    row_owner = key_owner[starts]
    rows = (key_segment[starts].astype(np.int64), key_s[starts] - spacing, key_s[ends] + spacing)
    by_segment = np.searchsorted(row_owner, np.arange(segments + 1), side="left").astype(np.int64)
    return rows, by_segment


class Route(SegmentTable):
    """A route's centreline, its line width, and fast local projection onto it."""

    def __init__(
        self,
        pieces: list[Piece] | tuple[Piece, ...],
        start_xy_m: tuple[float, float] = (0.0, 0.0),
        start_heading_rad: float = 0.0,
        line_width_m: float = 0.15,
        name: str = "route",
        window_m: float = 3.0,
        gaps: tuple[tuple[float, float], ...] = (),
        near_radius_m: float = NEAR_LINE_RADIUS_M,
    ) -> None:
        if not pieces:
            raise RouteError(f"route {name!r}: needs at least one piece")
        if not (_finite(start_xy_m[0]) and _finite(start_xy_m[1]) and _finite(start_heading_rad)):
            raise RouteError(f"route {name!r}: start pose {start_xy_m}, {start_heading_rad} must be finite")
        if not (_finite(line_width_m) and line_width_m > 0):
            raise RouteError(f"route {name!r}: line_width_m={line_width_m!r} must be a finite number > 0")
        if not (_finite(window_m) and window_m > 0):
            raise RouteError(f"route {name!r}: window_m={window_m!r} must be a finite number > 0")
        self.name = name
        self.pieces = tuple(pieces)
        self.start_xy_m = (float(start_xy_m[0]), float(start_xy_m[1]))
        self.start_heading_rad = float(start_heading_rad)
        self.line_width_m = float(line_width_m)
        self.window_m = float(window_m)
        if not (_finite(near_radius_m) and near_radius_m >= 0):
            raise RouteError(f"route {name!r}: near_radius_m={near_radius_m!r} must be a finite number >= 0")
        self.near_radius_m = float(near_radius_m)
        self.gaps = tuple((float(a), float(b)) for a, b in gaps)
        self._build()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        kind, s0, length, px, py, h0, cx, cy, radius, turn, phi0 = ([] for _ in range(11))
        x, y = self.start_xy_m
        heading = self.start_heading_rad
        s = 0.0
        for index, piece in enumerate(self.pieces):
            where = f"route {self.name!r}, piece {index} ({type(piece).__name__})"
            if isinstance(piece, Straight):
                if not (_finite(piece.length_m) and piece.length_m > 0):
                    raise RouteError(f"{where}: length_m={piece.length_m!r} must be a finite number > 0")
                kind.append(LINE)
                s0.append(s)
                length.append(piece.length_m)
                px.append(x)
                py.append(y)
                h0.append(heading)
                cx.append(0.0)
                cy.append(0.0)
                radius.append(0.0)
                turn.append(0.0)
                phi0.append(0.0)
                x += piece.length_m * math.cos(heading)
                y += piece.length_m * math.sin(heading)
                s += piece.length_m
            elif isinstance(piece, Arc):
                if not (_finite(piece.radius_m) and piece.radius_m >= 0):
                    raise RouteError(f"{where}: radius_m={piece.radius_m!r} must be a finite number >= 0")
                if not (_finite(piece.angle_rad) and piece.angle_rad != 0 and abs(piece.angle_rad) <= TWO_PI):
                    raise RouteError(f"{where}: angle={piece.angle_rad!r} rad must be non-zero, at most one full turn")
                if piece.radius_m == 0:
                    heading += piece.angle_rad
                    continue
                sign = 1.0 if piece.angle_rad > 0 else -1.0
                centre_x = x - sign * piece.radius_m * math.sin(heading)
                centre_y = y + sign * piece.radius_m * math.cos(heading)
                start_angle = math.atan2(y - centre_y, x - centre_x)
                kind.append(ARC)
                s0.append(s)
                length.append(piece.radius_m * abs(piece.angle_rad))
                px.append(x)
                py.append(y)
                h0.append(heading)
                cx.append(centre_x)
                cy.append(centre_y)
                radius.append(piece.radius_m)
                turn.append(sign)
                phi0.append(start_angle)
                end_angle = start_angle + piece.angle_rad
                x = centre_x + piece.radius_m * math.cos(end_angle)
                y = centre_y + piece.radius_m * math.sin(end_angle)
                heading += piece.angle_rad
                s += length[-1]
            else:
                raise RouteError(f"{where}: expected Straight or Arc, got {piece!r}")
        if not kind:
            raise RouteError(f"route {self.name!r}: has corners only, no length")
        line = [PAINTED] * len(kind)
        if self.gaps:
            columns = _split_at_gaps(self.gaps, s, (kind, line, s0, length, px, py, h0, cx, cy, radius, turn, phi0))
            kind, line, s0, length, px, py, h0, cx, cy, radius, turn, phi0 = columns
        self.has_gaps = bool(self.gaps)
        self.kind = np.array(kind, dtype=np.int8)
        self.line = np.array(line, dtype=np.int8)
        self.s0 = np.array(s0)
        self.length = np.array(length)
        self.px, self.py, self.h0 = np.array(px), np.array(py), np.array(h0)
        self.cx, self.cy = np.array(cx), np.array(cy)
        self.radius, self.turn, self.phi0 = np.array(radius), np.array(turn), np.array(phi0)
        self.tx, self.ty = np.cos(self.h0), np.sin(self.h0)
        self.total_length_m = float(s)
        self.end_xy_m = (x, y)
        self.end_heading_rad = heading
        s_end = self.s0 + self.length
        # Segments that can hold a point within window_m of any point of segment i.
        self.window_lo = np.searchsorted(s_end, self.s0 - self.window_m, side="left")
        self.window_hi = np.searchsorted(self.s0, s_end + self.window_m, side="right") - 1
        self._set_window_size(int(np.max(self.window_hi - self.window_lo + 1)))
        self._build_near()

    def _build_near(self) -> None:
        """For each segment, the far parts of the route within ``near_radius_m`` of it.

        Far: more than ``window_m`` of arc length away from the segment's own samples, so the
        local window cannot hold them. Tangential rejoins (Route-4's circle meeting its own
        straight) are left out, over the zone where the two passes are within the radius: the
        route there is one continuous tape, seen through the local window.
        """
        from .geometry import close_pair_chunks, find_rejoins  # geometry builds on this module: imported here

        spacing = NEAR_SPACING_M
        count = np.maximum(1, np.ceil(self.length / spacing).astype(np.int64))
        owner = np.repeat(np.arange(self.segment_count), count + 1)
        offsets = np.arange(len(owner)) - np.repeat(np.cumsum(count + 1) - (count + 1), count + 1)
        s = self.s0[owner] + self.length[owner] * offsets / np.repeat(count, count + 1)
        x, y, _ = self.point_at(s)
        empty = np.zeros(0, dtype=np.int64)
        rows: tuple[np.ndarray, np.ndarray, np.ndarray] = (empty, np.zeros(0), np.zeros(0))
        by_segment = np.zeros(self.segment_count + 1, dtype=np.int64)
        if self.near_radius_m > 0:
            kept, bound = [], NEAR_MAX_PAIRS_PER_SAMPLE * len(s)
            for ci, cj in close_pair_chunks(np.stack([x, y], axis=-1), self.near_radius_m + spacing):
                far = np.abs(s[ci] - s[cj]) > self.window_m - spacing
                kept.append((ci[far], cj[far]))
                if sum(len(a) for a, _ in kept) > bound:  # bounded work and memory on hostile input
                    raise RouteError(
                        f"the route lies on itself over and over (more than {bound} close sample pairs "
                        "of far parts): expected a route that does not cross or touch itself "
                        "except at crossings"
                    )
            i = np.concatenate([a for a, _ in kept]) if kept else empty
            j = np.concatenate([b for _, b in kept]) if kept else empty
            for rejoin in find_rejoins(self, self.near_radius_m, 4.0 * self.near_radius_m) if len(i) else []:
                zone = rejoin.zone_m
                first = (np.abs(s[i] - rejoin.s1) <= zone) & (np.abs(s[j] - rejoin.s2) <= zone)
                second = (np.abs(s[j] - rejoin.s1) <= zone) & (np.abs(s[i] - rejoin.s2) <= zone)
                keep = ~(first | second)
                i, j = i[keep], j[keep]
            if len(i):
                rows, by_segment = _near_rows(
                    owner, s, np.concatenate([i, j]), np.concatenate([j, i]), self.segment_count, spacing
                )
        self.near_segment, self.near_from, self.near_to = rows
        self.near_lo = by_segment[:-1].copy()
        self.near_hi = by_segment[1:].copy()
        self.near_size = int(np.max(self.near_hi - self.near_lo)) if self.segment_count else 0

    @property
    def segment_count(self) -> int:
        return len(self.kind)

    # ------------------------------------------------------------------ queries
    def segment_at(self, progress_m: np.ndarray) -> np.ndarray:
        """Index of the segment holding each arc length."""
        index = np.searchsorted(self.s0, progress_m, side="right") - 1
        return np.clip(index, 0, self.segment_count - 1)

    def point_at(self, progress_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centreline point ``(x, y)`` and tangent heading at arc lengths (clipped to the route)."""
        s = np.clip(np.asarray(progress_m, dtype=float), 0.0, self.total_length_m)
        seg = self.segment_at(s)
        tau = s - self.s0[seg]
        is_arc = self.kind[seg] == ARC
        line_x = self.px[seg] + tau * self.tx[seg]
        line_y = self.py[seg] + tau * self.ty[seg]
        safe_radius = np.where(is_arc, self.radius[seg], 1.0)
        angle = self.phi0[seg] + self.turn[seg] * tau / safe_radius
        arc_x = self.cx[seg] + self.radius[seg] * np.cos(angle)
        arc_y = self.cy[seg] + self.radius[seg] * np.sin(angle)
        heading = self.h0[seg] + np.where(is_arc, self.turn[seg] * tau / safe_radius, 0.0)
        return np.where(is_arc, arc_x, line_x), np.where(is_arc, arc_y, line_y), heading

    def polyline(self, spacing_m: float = 0.1) -> np.ndarray:
        """Points ``(P, 2)`` along the centreline, for drawing."""
        count = max(2, math.ceil(self.total_length_m / spacing_m) + 1)
        x, y, _ = self.point_at(np.linspace(0.0, self.total_length_m, count))
        return np.stack([x, y], axis=-1)

    def painted_stretches(self, spacing_m: float = 0.1) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each painted stretch of the line (the route split at its gaps), for drawing: points
        ``(P, 2)`` at most ``spacing_m`` apart, ends exact, and the tangent heading at each."""
        edges = [0.0, *(value for gap in sorted(self.gaps) for value in gap), self.total_length_m]
        stretches = []
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            count = max(2, math.ceil((b - a) / spacing_m) + 1)
            x, y, heading = self.point_at(np.linspace(a, b, count))
            stretches.append((np.stack([x, y], axis=-1), heading))
        return stretches

    def project_global(self, points_xy: np.ndarray) -> Projection:
        """Project points ``(..., 2)`` onto the whole route (reset-time use: scans every segment)."""
        points = np.asarray(points_xy, dtype=float)
        flat = points.reshape(-1, 1, 2)
        candidates = np.arange(self.segment_count)[None, None, :]
        result = self._project(flat, candidates, np.array(-np.inf), np.array(np.inf))
        return Projection(*(a.reshape(points.shape[:-1]) for a in result))


class RouteBank(SegmentTable):
    """Several routes in one segment table: one slot per route, ``capacity`` segments a slot.

    Segment ``j`` of the route in slot ``k`` has the global index ``k * capacity + j``; unused
    entries are never candidates. :meth:`assign` replaces the route of a slot (e.g. a new random
    route at a robot's reset) without touching the others.
    """

    def __init__(
        self, routes: list[Route] | tuple[Route, ...], capacity: int | None = None, near_capacity: int | None = None
    ) -> None:
        if not routes:
            raise RouteError("a route bank needs at least one route")
        self.capacity = int(capacity or max(route.segment_count for route in routes))
        self.near_capacity = int(near_capacity or max(len(route.near_segment) for route in routes))
        self.window_m = float(routes[0].window_m)
        size = len(routes) * self.capacity
        for name in ARRAY_FIELDS:
            setattr(self, name, np.zeros(size, dtype=np.int8 if name in INT_FIELDS else float))
        self.window_lo = np.zeros(size, dtype=np.int64)
        self.window_hi = np.zeros(size, dtype=np.int64)
        self.near_lo = np.zeros(size, dtype=np.int64)
        self.near_hi = np.zeros(size, dtype=np.int64)
        near_size = len(routes) * self.near_capacity
        self.near_segment = np.zeros(near_size, dtype=np.int64)
        self.near_from = np.zeros(near_size)
        self.near_to = np.zeros(near_size)
        self.near_size = 0
        self.has_gaps = False
        self.routes: list[Route] = list(routes)
        self._packed: tuple[np.ndarray, ...] | None = None
        self._set_window_size(1)
        for slot, route in enumerate(routes):
            self.assign(slot, route)

    @property
    def slot_count(self) -> int:
        return len(self.routes)

    def base(self, slot: int | np.ndarray) -> int | np.ndarray:
        """Global index of the first segment of ``slot``."""
        return slot * self.capacity

    def fits(self, route: Route) -> bool:
        return (
            route.segment_count <= self.capacity
            and len(route.near_segment) <= self.near_capacity
            and route.window_m == self.window_m
        )

    def assign(self, slot: int, route: Route) -> None:
        """Put ``route`` in ``slot`` (it must fit: see :meth:`fits`)."""
        if not self.fits(route):
            raise RouteError(
                f"route {route.name!r} ({route.segment_count} segments, window {route.window_m} m) does not fit a "
                f"bank slot of {self.capacity} segments, window {self.window_m} m"
            )
        start = slot * self.capacity
        stop = start + route.segment_count
        for name in ARRAY_FIELDS:
            getattr(self, name)[start:stop] = getattr(route, name)
        self.window_lo[start:stop] = route.window_lo + start
        self.window_hi[start:stop] = route.window_hi + start
        near_start = slot * self.near_capacity
        near_stop = near_start + len(route.near_segment)
        self.near_lo[start:stop] = route.near_lo + near_start
        self.near_hi[start:stop] = route.near_hi + near_start
        self.near_segment[near_start:near_stop] = route.near_segment + start
        self.near_from[near_start:near_stop] = route.near_from
        self.near_to[near_start:near_stop] = route.near_to
        self.routes[slot] = route
        self._packed = None
        if route.window_size > self.window_size:
            self._set_window_size(route.window_size)
        # Gaps and far parts are looked at only when some route has them (the paper's have none).
        self.near_size = max(route.near_size for route in self.routes)
        self.has_gaps = any(route.has_gaps for route in self.routes)

    def packed(self) -> tuple[np.ndarray, ...]:
        """The segments as two matrices, float ``(M, 12)`` and int ``(M, 6)`` (columns as in
        ``state.SEGMENT_FLOATS``/``SEGMENT_INTS``), and the far-part rows as float ``(E, 2)``
        (``state.NEAR_FLOATS``) and their segments ``(E,)``, for the numba kernel; rebuilt after
        :meth:`assign`."""
        if self._packed is None:
            floats = np.stack([getattr(self, name).astype(float) for name in SEGMENT_FLOATS], axis=1)
            ints = np.stack([getattr(self, name).astype(np.int64) for name in SEGMENT_INTS], axis=1)
            near = np.stack([self.near_from, self.near_to], axis=1) if len(self.near_from) else np.zeros((1, 2))
            near_segment = self.near_segment if len(self.near_segment) else np.zeros(1, dtype=np.int64)
            self._packed = (
                np.ascontiguousarray(floats),
                np.ascontiguousarray(ints),
                np.ascontiguousarray(near),
                np.ascontiguousarray(near_segment, dtype=np.int64),
            )
        return self._packed
