"""Competition-track features of a route: where it crosses itself, and the rules crossings and
gaps obey (one place for the scenario loader and the route generator).

The rules (numbers in :mod:`linefollow_env.parameters`, scaled from real competition rules by
``TRACK_SCALE = 8``: this robot's 0.15 m line against their 15-20 mm one, see
``../shared/track_rules.md``):

* **crossings**: two passes of the route meet at an angle in ``CROSSING_ANGLE_BAND_DEG``
  (60-120 deg between the directions of travel), each pass straight for ``CROSSING_STRAIGHT_M``
  (0.8 m: the rules' 10 cm x 8; also 8 sensor pitches) before and after the crossing point, with
  no corner or arc there; crossing points at least ``CROSSING_SPACING_M`` (1.6 m) apart; the two
  passes at least ``CROSSING_MIN_LOOP_M`` (twice the 3 m projection window) apart along the
  route, so the robot's progress and errors never jump to the other pass. Within
  ``CROSSING_STRAIGHT_M`` of a valid crossing on both passes the route may come near itself;
  everywhere else the self-contact rule (:func:`linefollow_env.geometry.route_self_contacts`)
  holds as before: near-parallel passes, overlaps and touching are errors.
* **gaps** (arc-length intervals with no painted line; the route continues): at most
  ``GAP_MAX_M`` (1.6 m: RoboCup Junior's 20 cm x 8) long, with at least ``GAP_LEAD_M`` (0.4 m)
  of painted line before and after each (so gaps never overlap or touch), no corner within
  that lead (a gap is on a straight or an arc, never on a corner), at least
  ``GAP_CROSSING_CLEARANCE_M`` from a crossing point, and inside the route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import (
    SelfContact,
    close_pair_chunks,
    far_chord_pairs,
    find_rejoins,
    neighbour_length,
    piece_bounds,
    route_self_contacts,
    sample_route,
)
from .parameters import (
    CROSSING_ANGLE_BAND_DEG,
    CROSSING_MAX_PAIRS_PER_SAMPLE,
    CROSSING_MIN_LOOP_M,
    CROSSING_SPACING_M,
    CROSSING_STRAIGHT_M,
    GAP_CROSSING_CLEARANCE_M,
    GAP_LEAD_M,
    GAP_MAX_M,
)
from .route import Arc, Route, Straight

#: Rounding allowance (deg) on the crossing-angle band: a crossing drawn at 60 deg measures 60 - 1e-12.
ANGLE_TOLERANCE_DEG = 1e-6


@dataclass(frozen=True)
class Crossing:
    """The route crosses its own line: at arc lengths ``s1 < s2`` (m), at ``xy_m``, the
    directions of travel ``angle_deg`` (0..180) apart."""

    s1: float
    s2: float
    xy_m: tuple[float, float]
    angle_deg: float


@dataclass(frozen=True)
class LayoutProblem:
    """A broken track rule: where (arc length ``s_m`` of the part to blame), which field, and
    the message (what is wrong and what is valid)."""

    s_m: float
    field: str
    message: str
    contact: SelfContact | None = None


def find_crossings(route: Route, clearance_m: float, spacing_m: float | None = None) -> list[Crossing]:
    """Every place where two parts of ``route`` more than ``4 x clearance_m`` apart along it
    cross (the centrelines intersect transversally), in order of ``s1``.

    The centreline is sampled every ``spacing_m`` (default as the self-contact check) and chords
    are intersected exactly (exact on straights, where valid crossings are). Tangential rejoins
    (Route-4's circle) touch rather than cross and are not crossings.
    """
    spacing = spacing_m or min(0.1, 0.4 * clearance_m)
    points, s = sample_route(route, spacing)
    neighbour = neighbour_length(clearance_m)
    # Chords that intersect have endpoints within two chord lengths of each other.
    chunks, pairs = [], 0
    for chunk in close_pair_chunks(points, 2.0 * spacing * (1.0 + 1e-9)):
        pairs += len(chunk[0])
        if pairs > CROSSING_MAX_PAIRS_PER_SAMPLE * len(points):
            # The route lies on itself over and over (no track does): no crossings, so the
            # self-contact check reports it, and the search stays bounded on hostile input.
            return []
        chunks.append(chunk)
    if not chunks:
        return []
    i, j = np.concatenate([c[0] for c in chunks]), np.concatenate([c[1] for c in chunks])
    ci, cj = far_chord_pairs(i, j, points, s, spacing, neighbour)
    if ci.size == 0:
        return []
    p0, p1, q0, q1 = points[ci], points[ci + 1], points[cj], points[cj + 1]
    d1, d2, r = p1 - p0, q1 - q0, q0 - p0
    denom = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    safe = np.where(np.abs(denom) > 1e-15, denom, 1.0)
    t = (r[:, 0] * d2[:, 1] - r[:, 1] * d2[:, 0]) / safe
    u = (r[:, 0] * d1[:, 1] - r[:, 1] * d1[:, 0]) / safe
    # Half-open chords: a crossing exactly at a sample point is found once.
    hit = (np.abs(denom) > 1e-15) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)
    s1 = s[ci] + t * (s[ci + 1] - s[ci])
    s2 = s[cj] + u * (s[cj + 1] - s[cj])
    xy = p0 + t[:, None] * d1
    for rejoin in find_rejoins(route, clearance_m, neighbour):
        hit &= ~((np.abs(s1 - rejoin.s1) <= rejoin.zone_m) & (np.abs(s2 - rejoin.s2) <= rejoin.zone_m))
    crossings: list[Crossing] = []
    for k in np.flatnonzero(hit)[np.argsort(s1[hit], kind="stable")]:
        if crossings and abs(s1[k] - crossings[-1].s1) < 2 * spacing and abs(s2[k] - crossings[-1].s2) < 2 * spacing:
            continue
        _, _, h1 = route.point_at(float(s1[k]))
        _, _, h2 = route.point_at(float(s2[k]))
        angle = abs(math.degrees((float(h2) - float(h1) + math.pi) % (2.0 * math.pi) - math.pi))
        crossings.append(Crossing(float(s1[k]), float(s2[k]), (float(xy[k, 0]), float(xy[k, 1])), angle))
    return crossings


def _not_straight(route: Route, s_m: float, half_m: float) -> str | None:
    """What keeps the route from being one straight line over [s - half, s + half] (None: it is)."""
    if s_m - half_m < 0.0:
        return f"the route's start {s_m:.3f} m before it"
    if s_m + half_m > route.total_length_m:
        return f"the route's end {route.total_length_m - s_m:.3f} m after it"
    for piece, (start, end, *_) in zip(route.pieces, piece_bounds(route), strict=True):
        if isinstance(piece, Straight) or end < s_m - half_m or start > s_m + half_m:
            continue
        assert isinstance(piece, Arc)
        if piece.radius_m == 0:
            if s_m - half_m <= start <= s_m + half_m:
                return f"a corner {abs(start - s_m):.3f} m {'before' if start < s_m else 'after'} it"
        elif end > s_m - half_m and start < s_m + half_m:
            return f"an arc (radius {piece.radius_m:g} m) from {start:.3f} to {end:.3f} m"
    return None


def crossing_problems(route: Route, crossings: list[Crossing]) -> list[LayoutProblem]:
    """The crossing rules (module doc) each crossing of ``route`` breaks."""
    lo, hi = CROSSING_ANGLE_BAND_DEG
    problems = []
    for c in crossings:
        place = f"({c.xy_m[0]:.2f}, {c.xy_m[1]:.2f})"
        where = f"the route crosses its own line at {place} (arc lengths {c.s1:.3f} and {c.s2:.3f} m)"
        if not lo - ANGLE_TOLERANCE_DEG <= c.angle_deg <= hi + ANGLE_TOLERANCE_DEG:
            problems.append(
                LayoutProblem(
                    c.s2,
                    "angle_deg",
                    f"{where} at angle_deg={c.angle_deg:.1f}: expected crossings "
                    f"at {lo:g}..{hi:g} deg between the two directions of travel",
                )
            )
        for s in (c.s1, c.s2):
            reason = _not_straight(route, s, CROSSING_STRAIGHT_M)
            if reason is not None:
                problems.append(
                    LayoutProblem(
                        s,
                        "crossing",
                        f"{where}: the pass at {s:.3f} m must be straight for "
                        f"{CROSSING_STRAIGHT_M:g} m before and after the crossing, found "
                        f"{reason}",
                    )
                )
        if c.s2 - c.s1 < CROSSING_MIN_LOOP_M:
            problems.append(
                LayoutProblem(
                    c.s2,
                    "crossing",
                    f"{where}: the two passes are {c.s2 - c.s1:.3f} m apart "
                    f"along the route, expected at least {CROSSING_MIN_LOOP_M:g} m (twice the "
                    f"projection window)",
                )
            )
    for a in range(len(crossings)):
        for b in range(a + 1, len(crossings)):
            ca, cb = crossings[a], crossings[b]
            distance = math.hypot(ca.xy_m[0] - cb.xy_m[0], ca.xy_m[1] - cb.xy_m[1])
            if distance < CROSSING_SPACING_M:
                problems.append(
                    LayoutProblem(
                        max(ca.s2, cb.s2),
                        "crossing",
                        f"crossings at ({ca.xy_m[0]:.2f}, "
                        f"{ca.xy_m[1]:.2f}) and ({cb.xy_m[0]:.2f}, {cb.xy_m[1]:.2f}) are "
                        f"{distance:.3f} m apart: expected at least {CROSSING_SPACING_M:g} m",
                    )
                )
    return problems


def gap_problems(route: Route, crossings: list[Crossing]) -> list[LayoutProblem]:
    """The gap rules (module doc) the gaps of ``route`` break."""
    problems = []
    gaps = sorted(route.gaps)
    corners = [
        start
        for piece, (start, *_) in zip(route.pieces, piece_bounds(route), strict=True)
        if isinstance(piece, Arc) and piece.radius_m == 0
    ]
    for index, (a, b) in enumerate(gaps):
        where = f"the gap from {a:.3f} to {b:.3f} m"
        if b - a > GAP_MAX_M:
            problems.append(
                LayoutProblem(a, "length_m", f"{where} is {b - a:.3f} m long: expected at most {GAP_MAX_M:g} m")
            )
        if index and a < gaps[index - 1][1]:
            problems.append(
                LayoutProblem(
                    a,
                    "gap",
                    f"{where} overlaps the gap from {gaps[index - 1][0]:.3f} to "
                    f"{gaps[index - 1][1]:.3f} m: expected gaps apart",
                )
            )
        elif index and a - gaps[index - 1][1] < GAP_LEAD_M:
            problems.append(
                LayoutProblem(
                    a,
                    "gap",
                    f"{where} leaves {a - gaps[index - 1][1]:.3f} m of line after "
                    f"the previous gap: expected at least {GAP_LEAD_M:g} m",
                )
            )
        if a < GAP_LEAD_M or b > route.total_length_m - GAP_LEAD_M:
            problems.append(
                LayoutProblem(
                    a,
                    "gap",
                    f"{where} must leave {GAP_LEAD_M:g} m of line after the route's "
                    f"start and before its end ({route.total_length_m:.3f} m)",
                )
            )
        for corner in corners:
            if a - GAP_LEAD_M <= corner <= b + GAP_LEAD_M:
                problems.append(
                    LayoutProblem(
                        a,
                        "gap",
                        f"{where} is on a corner (at {corner:.3f} m): expected gaps "
                        f"on straights or arcs, {GAP_LEAD_M:g} m of line from any corner",
                    )
                )
        for c in crossings:
            for s in (c.s1, c.s2):
                if a - GAP_CROSSING_CLEARANCE_M < s < b + GAP_CROSSING_CLEARANCE_M:
                    problems.append(
                        LayoutProblem(
                            a,
                            "gap",
                            f"{where} is within {GAP_CROSSING_CLEARANCE_M:g} m of "
                            f"the crossing at {s:.3f} m: expected gaps clear of crossings",
                        )
                    )
    return problems


def layout_problems(route: Route, clearance_m: float, enough: int | None = None) -> list[LayoutProblem]:
    """Every track rule ``route`` breaks: crossings, gaps, then self-contacts away from valid
    crossings (worst first; at most ``enough`` of them, as in
    :func:`~linefollow_env.geometry.route_self_contacts`), so the first problem is the one to report."""
    crossings = find_crossings(route, clearance_m)
    problems = crossing_problems(route, crossings) + gap_problems(route, crossings)
    for contact in route_self_contacts(route, clearance_m, enough=enough, crossings=crossings):
        message = (
            f"the route comes within {contact.distance_m:.3f} m of its own line at {contact.s1:.3f} m, near "
            f"({contact.xy_m[0]:.2f}, {contact.xy_m[1]:.2f})"
        )
        problems.append(LayoutProblem(contact.s2, "route", message, contact))
    return problems
