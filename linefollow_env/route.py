"""Route geometry: a centreline of straight segments and circular arcs, with exact projection.

A route is built from a start pose and a sequence of pieces: :class:`Straight` (a length) and
:class:`Arc` (a radius and a signed turning angle, counter-clockwise positive; radius 0 is a
sharp corner, a heading change at a vertex). Projection of a point gives, exactly: the nearest
centreline point, its arc length ``s`` (progress), the tangent heading there, the signed lateral
offset (left of the direction of travel positive) and the unsigned distance.

Projection is local: given each robot's current progress, only the part of the route within
``window_m`` of arc length of it is considered. Each step then costs the same on a 50 m route
and a 10 km one, and a route that touches itself (Route-4's full circle meets its own straight)
is seen as one continuous tape rather than two crossing ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import angles
from .state import SEGMENT_FLOATS, SEGMENT_INTS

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


ARRAY_FIELDS = ("kind", "s0", "length", "px", "py", "h0", "tx", "ty", "cx", "cy", "radius", "turn", "phi0")


class SegmentTable:
    """Flat arrays of centreline segments and the local projection over them.

    A :class:`Route` is a table of its own segments; a :class:`RouteBank` holds several routes'
    tables side by side, so robots on different routes are projected in one batched call.
    ``window_lo[i]..window_hi[i]`` are the segments that can hold a point within ``window_m``
    of arc length of segment ``i``; they never cross from one route into another.
    """

    kind: np.ndarray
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

    def _local_window(
        self, segment_hint: np.ndarray, progress_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        reference = progress_m[:, None, None]
        return self.candidates(segment_hint)[:, None, :], reference - self.window_m, reference + self.window_m

    def _nearest_on_candidates(
        self, points_xy: np.ndarray, candidates: np.ndarray, s_from: np.ndarray, s_to: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Arc length along each candidate segment ``(N, 1, W)`` of its nearest point to each point
        ``(N, K, 2)``, restricted to ``s`` in [s_from, s_to], and the distance to it (inf where the
        segment has no part in that range)."""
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
        tau_line = np.clip((px - ax) * tx + (py - ay) * ty, tau_lo, tau_hi)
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
        cross = np.cos(tangent) * (points_xy[..., 1] - qy) - np.sin(tangent) * (points_xy[..., 0] - qx)
        lateral = np.where(cross >= 0.0, best_distance, -best_distance)
        return Projection(best_distance, lateral, self.s0[segment] + tau, tangent, segment)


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
        self.kind = np.array(kind, dtype=np.int8)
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

    def __init__(self, routes: list[Route] | tuple[Route, ...], capacity: int | None = None) -> None:
        if not routes:
            raise RouteError("a route bank needs at least one route")
        self.capacity = int(capacity or max(route.segment_count for route in routes))
        self.window_m = float(routes[0].window_m)
        size = len(routes) * self.capacity
        for name in ARRAY_FIELDS:
            setattr(self, name, np.zeros(size, dtype=np.int8 if name == "kind" else float))
        self.window_lo = np.zeros(size, dtype=np.int64)
        self.window_hi = np.zeros(size, dtype=np.int64)
        self.routes: list[Route] = list(routes)
        self._packed: tuple[np.ndarray, np.ndarray] | None = None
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
        return route.segment_count <= self.capacity and route.window_m == self.window_m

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
        self.routes[slot] = route
        self._packed = None
        if route.window_size > self.window_size:
            self._set_window_size(route.window_size)

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The segments as two matrices, float ``(M, 12)`` and int ``(M, 3)`` (columns as in
        ``state.SEGMENT_FLOATS``/``SEGMENT_INTS``), for the numba kernel; rebuilt after :meth:`assign`."""
        if self._packed is None:
            floats = np.stack([getattr(self, name).astype(float) for name in SEGMENT_FLOATS], axis=1)
            ints = np.stack([getattr(self, name).astype(np.int64) for name in SEGMENT_INTS], axis=1)
            self._packed = (np.ascontiguousarray(floats), np.ascontiguousarray(ints))
        return self._packed
