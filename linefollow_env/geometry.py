"""Route geometry shared by the scenario checks and the route generator: sampling, distances,
self-contact.

Everything is vectorised numpy: the scenario loader checks a route of thousands of metres for
self-contact in milliseconds, the generator checks a thousand random routes in seconds. Nothing
here knows about XML or robots. Points are ``(..., 2)`` arrays in metres. (Shapes and their
overlap tests are in :mod:`linefollow_env.collisions`.)
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .parameters import CROSSING_STRAIGHT_M
from .route import Arc, Piece, Route, Straight

#: Position (m) and heading (rad) tolerance for "the route passes the same point again with the
#: same heading" (a tangential rejoin, e.g. the end of Route-4's full circle).
REJOIN_POSITION_TOLERANCE_M = 1e-6
REJOIN_HEADING_TOLERANCE_RAD = 1e-6


# ---------------------------------------------------------------------- route sampling
def piece_bounds(route: Route) -> list[tuple[float, float, float, float, float]]:
    """Per piece of ``route``: ``(s_start, s_end, x_start, y_start, heading_start)``.

    Corners (arcs of radius 0) are pieces of zero length; the route's own segment table skips
    them, but error messages and the rejoin rule talk about pieces, so they are kept here.
    """
    bounds = []
    x, y = route.start_xy_m
    heading = route.start_heading_rad
    s = 0.0
    for piece in route.pieces:
        start = (s, x, y, heading)
        if isinstance(piece, Straight):
            x += piece.length_m * math.cos(heading)
            y += piece.length_m * math.sin(heading)
            s += piece.length_m
        elif piece.radius_m == 0:
            heading += piece.angle_rad
        else:
            sign = 1.0 if piece.angle_rad > 0 else -1.0
            cx = x - sign * piece.radius_m * math.sin(heading)
            cy = y + sign * piece.radius_m * math.cos(heading)
            phi = math.atan2(y - cy, x - cx) + piece.angle_rad
            x, y = cx + piece.radius_m * math.cos(phi), cy + piece.radius_m * math.sin(phi)
            heading += piece.angle_rad
            s += piece.radius_m * abs(piece.angle_rad)
        bounds.append((start[0], s, start[1], start[2], start[3]))
    return bounds


def end_pose(route: Route) -> tuple[float, float, float]:
    """The pose ``(x, y, heading)`` where the route ends."""
    x, y = route.end_xy_m
    return float(x), float(y), float(route.end_heading_rad)


def sample_route(route: Route, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Centreline points ``(P, 2)`` and their arc lengths ``(P,)``, at most ``spacing_m`` apart.

    Every segment's ends are samples, so joints are represented exactly.
    """
    pieces = []
    for s0, length in zip(route.s0, route.length, strict=True):
        count = max(1, math.ceil(length / spacing_m))
        pieces.append(s0 + length * np.arange(count) / count)
    pieces.append(np.array([route.total_length_m]))
    s = np.concatenate(pieces)
    x, y, _ = route.point_at(s)
    return np.stack([x, y], axis=-1), s


# ---------------------------------------------------------------------- distances
def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Smallest distance between segments ``p0-p1`` and ``q0-q1`` (arrays ``(..., 2)``).

    The closest-point computation of Ericson, *Real-Time Collision Detection* §5.1.9, written
    for arrays; degenerate (zero-length) segments are handled as points.
    """
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    tiny = 1e-300
    denom = a * e - b * b
    s = np.where(denom > 1e-18 * np.maximum(a * e, tiny), np.clip((b * f - c * e) / np.maximum(denom, tiny), 0, 1), 0.0)
    t = np.where(e > tiny, (b * s + f) / np.maximum(e, tiny), 0.0)
    # t outside [0, 1]: clamp it and recompute s for the clamped t.
    s = np.where(t < 0, np.where(a > tiny, np.clip(-c / np.maximum(a, tiny), 0, 1), 0.0), s)
    s = np.where(t > 1, np.where(a > tiny, np.clip((b - c) / np.maximum(a, tiny), 0, 1), 0.0), s)
    t = np.clip(t, 0, 1)
    closest_p = p0 + s[..., None] * d1
    closest_q = q0 + t[..., None] * d2
    return np.hypot(*np.moveaxis(closest_p - closest_q, -1, 0))


#: Candidate pairs :func:`close_pair_chunks` materialises at once (bounds the memory of a search
#: to tens of MB).
PAIR_CHUNK = 100_000
# Half of the 3x3 neighbourhood (and the cell itself) finds every pair once.
_HALF_NEIGHBOURHOOD = ((0, 0), (0, 1), (1, -1), (1, 0), (1, 1))


def close_pair_chunks(
    points: np.ndarray, radius: float, chunk: int = PAIR_CHUNK
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Index pairs ``(i, j)``, ``i < j``, of points closer than ``radius``, in chunks (grid hashing).

    Points are binned into square cells of side ``radius``; only points in the same or
    neighbouring cells are compared, so the cost grows with the number of points, not its square.
    The candidate pairs are expanded a block of first points at a time, about ``chunk`` pairs a
    block, so even points piled into one cell (a route passing the same place many times) need
    bounded memory; a caller that needs only some pairs stops iterating early.
    """
    points = np.asarray(points, dtype=float)
    count = len(points)
    if count < 2:
        return
    cell = np.floor((points - points.min(axis=0)) / radius).astype(np.int64)
    rows = int(cell[:, 1].max()) + 3
    key = cell[:, 0] * rows + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    ranges = []
    for dx, dy in _HALF_NEIGHBOURHOOD:
        target = key + dx * rows + dy
        ranges.append(
            (np.searchsorted(sorted_key, target, side="left"), np.searchsorted(sorted_key, target, side="right"))
        )
    per_point = np.cumsum(sum(hi - lo for lo, hi in ranges))
    start = 0
    while start < count:
        # The block of first points [start, stop) holds about `chunk` candidate pairs (at least one point).
        before = per_point[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(per_point, before + chunk, side="right")))
        firsts, seconds = [], []
        for (dx, dy), (lo_all, hi_all) in zip(_HALF_NEIGHBOURHOOD, ranges, strict=True):
            lo, counts = lo_all[start:stop], hi_all[start:stop] - lo_all[start:stop]
            total = int(counts.sum())
            if total == 0:
                continue
            first = np.repeat(np.arange(start, stop), counts)
            offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
            second = order[np.repeat(lo, counts) + offsets]
            if dx == 0 and dy == 0:
                keep = first < second
                first, second = first[keep], second[keep]
            firsts.append(first)
            seconds.append(second)
        start = stop
        if not firsts:
            continue
        i = np.concatenate(firsts)
        j = np.concatenate(seconds)
        near = np.hypot(*(points[i] - points[j]).T) < radius
        i, j = i[near], j[near]
        swap = i > j
        yield np.where(swap, j, i), np.where(swap, i, j)


def close_pairs(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)``, ``i < j``, of points closer than ``radius`` (all chunks of
    :func:`close_pair_chunks` together)."""
    chunks = list(close_pair_chunks(points, radius))
    if not chunks:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    return np.concatenate([i for i, _ in chunks]), np.concatenate([j for _, j in chunks])


# ---------------------------------------------------------------------- self-contact
@dataclass(frozen=True)
class SelfContact:
    """Two non-neighbouring parts of a route closer than the clearance.

    ``s1 < s2`` are the arc lengths (m) of the two parts, ``distance_m`` their distance and
    ``xy_m`` the place (the first part's point).
    """

    s1: float
    s2: float
    distance_m: float
    xy_m: tuple[float, float]


@dataclass(frozen=True)
class Rejoin:
    """The route passes a piece joint's point again, with the same heading (Route-4's circle).

    ``s1 < s2`` are the two arc lengths; contacts with both parts within ``zone_m`` of arc length
    of them are allowed.
    """

    s1: float
    s2: float
    zone_m: float


def _radius_of(piece: Piece) -> float:
    return piece.radius_m if isinstance(piece, Arc) and piece.radius_m > 0 else 0.0


def find_rejoins(route: Route, clearance_m: float, neighbour_m: float) -> list[Rejoin]:
    """Tangential rejoins at piece joints (see :func:`route_self_contacts`)."""
    bounds = piece_bounds(route)
    # Joints: the start of every piece and the route's end; pieces on either side of each.
    joints: list[tuple[float, float, float, float, list[int]]] = []
    for index, (s_start, _, x, y, heading) in enumerate(bounds):
        joints.append((s_start, x, y, heading, [index - 1, index]))
    ex, ey, eh = end_pose(route)
    joints.append((route.total_length_m, ex, ey, eh, [len(bounds) - 1]))
    # Joints on the same point: hashed into cells of the tolerance (Python ints: no overflow at any
    # coordinate), so the search is linear in the number of joints.
    tolerance = REJOIN_POSITION_TOLERANCE_M
    cells: dict[tuple[int, int], list[int]] = {}
    for index, (_, x, y, _, _) in enumerate(joints):
        cells.setdefault((math.floor(x / tolerance), math.floor(y / tolerance)), []).append(index)
    pairs = set()
    for (cx, cy), members in cells.items():
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for a in members:
                    pairs.update((a, b) for b in cells.get((cx + dx, cy + dy), ()) if b > a)
    rejoins = []
    for a, b in sorted(pairs):
        sa, xa, ya, ha, pa = joints[a]
        sb, xb, yb, hb, pb = joints[b]
        if sb - sa < neighbour_m:
            continue
        turn = (hb - ha + math.pi) % (2 * math.pi) - math.pi
        same_place = math.hypot(xb - xa, yb - ya) <= tolerance
        if same_place and abs(turn) <= REJOIN_HEADING_TOLERANCE_RAD:
            radius = max(_radius_of(route.pieces[p]) for p in pa + pb if 0 <= p < len(route.pieces))
            zone = max(neighbour_m, 2.0 * math.sqrt(2.0 * radius * clearance_m))
            rejoins.append(Rejoin(sa, sb, zone))
    return rejoins


def neighbour_length(clearance_m: float) -> float:
    """Arc-length separation below which two centreline points are neighbours (never a contact)."""
    return 4.0 * clearance_m


def route_self_contacts(
    route: Route,
    clearance_m: float,
    spacing_m: float | None = None,
    allow_rejoins: bool = True,
    enough: int | None = None,
    crossings: Sequence[Any] = (),
) -> list[SelfContact]:
    """Places where the route comes closer to itself than ``clearance_m``, worst first.

    The rule (documented in ``docs/scenario_schema.md``): two centreline points whose arc
    lengths differ by at least ``neighbour_length(clearance_m) = 4 x clearance`` must be at least
    ``clearance_m`` apart, except near a *tangential rejoin*: a piece joint whose point the route
    passes again, later, with the same heading (within 1 um and 1 urad), as the end of Route-4's
    full circle meets its own straight. There, pairs of points both within ``zone`` of arc length
    of the two passes are allowed, ``zone = max(4 x clearance, 2 sqrt(2 R clearance))`` with R the
    largest arc radius of the pieces meeting at the joint: the two passes separate as
    ``t^2 / 2R`` and have separated by ``clearance`` within half that zone.

    The centreline is sampled every ``spacing_m`` (default 40 % of the clearance, at most
    0.1 m) and neighbouring samples' chords are compared exactly, so the result is exact up to a
    chord's sagitta (``spacing^2 / 8R``, under a millimetre for R >= 1.25 m).

    ``enough``: stop searching once that many contacts are found and return that many, worst
    first among those found (the scenario loader needs one: a route folded onto itself many
    times has millions). Memory stays bounded either way (:func:`close_pair_chunks`).

    ``crossings`` (:class:`linefollow_env.tracks.Crossing`, anything with ``s1``/``s2``): near
    each, pairs with both parts within ``CROSSING_STRAIGHT_M`` of the two passes are allowed (the
    crossing's rules are checked by :mod:`linefollow_env.tracks`).
    """
    spacing = spacing_m or min(0.1, 0.4 * clearance_m)
    points, s = sample_route(route, spacing)
    neighbour = neighbour_length(clearance_m)
    rejoins = find_rejoins(route, clearance_m, neighbour) if allow_rejoins else []
    found: list[np.ndarray] = []
    total = 0
    # Any chord pair closer than the clearance has endpoints closer than clearance + spacing.
    for i, j in close_pair_chunks(points, clearance_m + spacing):
        keys = _contact_chords(i, j, points, s, spacing, clearance_m, neighbour, rejoins, crossings)
        found.append(keys)
        total += keys.size
        if enough is not None and total >= enough:
            break
    if total == 0:
        return []
    key = np.unique(np.concatenate(found))
    ci, cj = key // len(points), key % len(points)
    distance = segment_distance(points[ci], points[ci + 1], points[cj], points[cj + 1])
    order = np.lexsort((s[ci], distance))[:enough]
    where = points[ci]
    return [
        SelfContact(float(s[ci[k]]), float(s[cj[k]]), float(distance[k]), (float(where[k, 0]), float(where[k, 1])))
        for k in order
    ]


def far_chord_pairs(
    i: np.ndarray, j: np.ndarray, points: np.ndarray, s: np.ndarray, spacing: float, neighbour: float
) -> tuple[np.ndarray, np.ndarray]:
    """Chords ``(k, k + 1)`` of sampled centreline ``points`` (arc lengths ``s``, at most
    ``spacing`` apart) around close sample pairs ``(i, j)``, as index pairs ``ci < cj`` of chords
    at least ``neighbour`` apart along the route (neighbours never count)."""
    empty = np.zeros(0, dtype=np.int64)
    # Drop the (many) neighbour pairs before expanding to chords.
    keep = s[j] - s[i] >= neighbour - 2.0 * spacing
    i, j = i[keep], j[keep]
    if i.size == 0:
        return empty, empty
    last = len(points) - 1
    # Chords (k, k+1) around each close point pair.
    ci = np.concatenate([i - 1, i, i - 1, i])
    cj = np.concatenate([j - 1, j - 1, j, j])
    ok = (ci >= 0) & (cj >= 0) & (ci < last) & (cj < last)
    ci, cj = ci[ok], cj[ok]
    key = np.unique(np.minimum(ci, cj) * len(points) + np.maximum(ci, cj))
    ci, cj = key // len(points), key % len(points)
    # Neighbours along the route never conflict.
    far = s[cj] - s[ci + 1] >= neighbour
    return ci[far], cj[far]


def _contact_chords(
    i: np.ndarray,
    j: np.ndarray,
    points: np.ndarray,
    s: np.ndarray,
    spacing: float,
    clearance_m: float,
    neighbour: float,
    rejoins: list[Rejoin],
    crossings: Sequence[Any] = (),
) -> np.ndarray:
    """Chord pairs ``(k, k+1)``, ``(m, m+1)`` around close sample pairs ``(i, j)`` that are closer
    than the clearance and not allowed (a tangential rejoin, a valid crossing's zone), as keys
    ``k * len(points) + m``."""
    empty = np.zeros(0, dtype=np.int64)
    ci, cj = far_chord_pairs(i, j, points, s, spacing, neighbour)
    if ci.size == 0:
        return empty
    distance = segment_distance(points[ci], points[ci + 1], points[cj], points[cj + 1])
    close = distance < clearance_m
    ci, cj = ci[close], cj[close]
    for rejoin in rejoins:
        near_first = (np.abs(s[ci] - rejoin.s1) <= rejoin.zone_m) | (np.abs(s[ci + 1] - rejoin.s1) <= rejoin.zone_m)
        near_second = (np.abs(s[cj] - rejoin.s2) <= rejoin.zone_m) | (np.abs(s[cj + 1] - rejoin.s2) <= rejoin.zone_m)
        allowed = near_first & near_second
        ci, cj = ci[~allowed], cj[~allowed]
    for crossing in crossings:
        zone = CROSSING_STRAIGHT_M
        near_first = (np.abs(s[ci] - crossing.s1) <= zone) & (np.abs(s[ci + 1] - crossing.s1) <= zone)
        near_second = (np.abs(s[cj] - crossing.s2) <= zone) & (np.abs(s[cj + 1] - crossing.s2) <= zone)
        allowed = near_first & near_second
        ci, cj = ci[~allowed], cj[~allowed]
    return ci * len(points) + cj
