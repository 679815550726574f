"""Procedural routes: random, valid, never self-touching, and followable by the paper's robot.

:func:`random_route` draws a route from a numpy ``Generator``: a straight lead-in, then
straights and arcs of bounded curvature, and with some probability sharp corners, up to a total
length in bounds. Same generator state, same route (all randomness comes from ``rng``; retries
and backtracking draw from it too).

Followability rules (why the defaults are what they are). Numbers are derived from the robot
(:meth:`RouteGeneratorConfig.resolve`), not fixed, so a recalibrated robot gets routes fitted to
it. With ``v`` the cruise speed, ``reach = sensors.offset_m + half the array's span`` (how far
ahead and aside the array sees) and ``R_turn = track_width * cruise_duty / (2 * deltas_5[-1])``
(the radius the sharpest 5-manoeuvre command drives):

* arcs: radius >= ``max(4 R_turn, 2 reach)``: the controller needs headroom above its sharpest
  command, and the line must stay under the array (a radius below the array's reach lets the
  line leave it sideways);
* corners: up to 90 deg by default (the paper's Route-3; ``corner_angle_deg`` up to 150), only
  after a straight of at least
  ``corner_straight_m = max(5 reach, 5 s * v)`` and followed by one as long, so the robot is
  settled when it meets the corner and recovers after it;
* a straight lead-in of ``lead_in_m`` (the same length) at the start, where the robot starts
  aligned (progress 0, pivot "sensors");
* no two parts of the route more than ``4 clearance`` apart along it come within ``clearance =
  2 reach + line width`` of each other, so a robot on one part never sees another; the result is
  also valid under the scenario loader's rules (:func:`linefollow_env.tracks.layout_problems`).

Competition features (off by default, so :meth:`RouteGeneratorConfig.paper` draws the first
release's routes bit for bit; on in :meth:`RouteGeneratorConfig.competition`, with a
``difficulty`` in [0, 1] for a curriculum):

* crossings (``crossing_probability``, ``crossing_angle_deg``): a loop motif, a straight, an arc
  turning ``360 - angle`` deg and a straight back across the first one at ``angle``; both
  straights reach ``max(CROSSING_STRAIGHT_M, clearance / sin(angle))`` beyond the crossing
  point, so nothing but the crossing itself comes within the clearance there;
* gaps (``gap_probability``, ``gap_length_m``, ``dash_probability``): on straights, a single
  break or a dashed stretch, at least ``lead_in_m`` after the straight's start (the robot has
  settled) and ``GAP_LEAD_M`` before its end;
* acute corners (``corner_angle_deg`` up to 150 deg) and tight arcs (``tight_arc_factor``: the
  smallest radius as a fraction of the followable ``r_min``).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..controller import BatchManoeuvreController, drive, manoeuvre_duties
from ..floor import Floor
from ..geometry import neighbour_length
from ..parameters import (
    CROSSING_ANGLE_BAND_DEG,
    CROSSING_MIN_LOOP_M,
    CROSSING_STRAIGHT_M,
    GAP_LEAD_M,
    GAP_MAX_M,
    GROUND_BRIGHTNESS,
    LINE_BRIGHTNESS,
    ParameterError,
    Range,
    RobotParams,
    coerce_params,
    default_robot,
    shown,
)
from ..scenario import CLEARANCE_MARGIN_M, PieceSpec, Scenario, ScenarioRobot, route_from_spec
from ..simulator import BatchSimulator
from ..start import StartPose
from ..tracks import layout_problems

#: The sharpest corner the generator draws (deg): competition rule sets go beyond 90 deg.
CORNER_MAX_DEG = 150.0
PRESETS = ("paper", "competition")

Bounds = tuple[float, float]
#: Limits of a generator configuration (see :meth:`RouteGeneratorConfig.check`). The samples bound
#: caps the generator's memory: its clearance check compares every new sample with the samples
#: behind it (the shipped robot's routes need ~350; 4000 is a ~1.6 km route at its spacing). The
#: work bound caps attempts x samples, the generator's time: ~8 s at 2e7 (5000 attempts of a
#: 4000-sample route, all failing, on a 2-core machine); the default configuration of the shipped
#: robot needs 1.8e6.
GENERATOR_MAX_SAMPLES = 4000
GENERATOR_MAX_WORK = 2e7
GENERATOR_MAX_LENGTH_M = 1e5
GENERATOR_MAX_ATTEMPTS = 100_000
GENERATOR_START_XY = Range(-1e6, 1e6, "m")
#: New samples compared at once in the clearance check.
FITS_BLOCK = 256
#: The most generated routes a completion study or a held-out evaluation drives at once (all in one
#: batch, ~30 KB a route: 2.8 GB and ~35 min for a study here at the bound), so that a mistyped
#: count fails at once instead of filling the memory.
MAX_BATCH_ROUTES = 100_000


class GenerationError(RuntimeError):
    """No valid route was found within the attempt budget (the configuration is too tight)."""


@dataclass(frozen=True)
class RouteGeneratorConfig:
    """Bounds of a random route. ``None`` fields are derived from the robot (see the module doc).

    ``total_length_m``: total length bounds (default 60 s .. 150 s of cruise).
    ``straight_length_m``: straight piece bounds (default ``max(2 reach, 2 s v)`` .. ``max(20 reach, 15 s v)``).
    ``arc_radius_m``: arc radius bounds, i.e. bounded curvature (default ``r_min = max(4 R_turn, 2 reach)``
    .. ``20 r_min``). ``arc_angle_deg``: how far an arc turns. ``arc_probability``: chance that the
    piece after an arc is another arc (an S-bend or a longer curve) rather than a straight.
    ``corner_probability``: chance of a sharp corner after a long-enough straight;
    ``corner_angle_deg`` its bounds (at most 90). ``corner_straight_m``: straight before and after
    a corner. ``lead_in_m``: first straight. ``line_width_m``: default 1.5 sensor pitches (between
    the paper's one and two). ``clearance_m``: see the module doc. ``start_heading_deg``: ``None``
    draws it uniformly. ``max_attempts``: piece draws before giving up.

    Competition features (module doc): ``crossing_probability`` (chance, before a piece, of a
    crossing loop), ``crossing_angle_deg`` (within ``CROSSING_ANGLE_BAND_DEG``),
    ``gap_probability`` (chance a long-enough straight has a gap), ``gap_length_m`` (at most
    ``GAP_MAX_M``), ``dash_probability`` (chance such a straight is dashed rather than broken
    once), ``tight_arc_factor`` (in (0, 1]: smallest arc radius as a fraction of ``r_min``).
    """

    total_length_m: Bounds | None = None
    straight_length_m: Bounds | None = None
    arc_radius_m: Bounds | None = None
    arc_angle_deg: Bounds = (20.0, 180.0)
    arc_probability: float = 0.35
    corner_probability: float = 0.15
    corner_angle_deg: Bounds = (30.0, 90.0)
    corner_straight_m: float | None = None
    lead_in_m: float | None = None
    line_width_m: float | None = None
    clearance_m: float | None = None
    start_xy_m: tuple[float, float] = (0.0, 0.0)
    start_heading_deg: float | None = 90.0
    line_brightness: float = LINE_BRIGHTNESS
    ground_brightness: float = GROUND_BRIGHTNESS
    max_attempts: int = 5000
    crossing_probability: float = 0.0
    crossing_angle_deg: Range = (90.0, 90.0)
    gap_probability: float = 0.0
    gap_length_m: Range = (0.2, 0.6)
    dash_probability: float = 0.5
    tight_arc_factor: float = 1.0

    def __post_init__(self) -> None:
        self.check(derived=False)  # at construction, as every parameter set: the given fields' ranges

    @classmethod
    def paper(cls) -> RouteGeneratorConfig:
        """The first release's routes (straights, arcs, corners up to 90 deg), bit for bit."""
        return cls()

    @classmethod
    def competition(cls, difficulty: float = 1.0) -> RouteGeneratorConfig:
        """Competition-like routes: crossings, gaps and dashed lines, acute corners up to 150
        deg, tight arcs. ``difficulty`` in [0, 1] moves every feature linearly from the paper
        preset (0: equal to :meth:`paper`) to the full competition mix (1), for a curriculum."""
        if not (isinstance(difficulty, (int, float)) and 0.0 <= difficulty <= 1.0):
            raise ValueError(f"difficulty={difficulty!r} is invalid: expected a number in [0, 1]")
        d = float(difficulty)

        def lerp(a: float, b: float) -> float:
            return a + d * (b - a) if d else a

        return cls(
            corner_probability=lerp(0.15, 0.3),
            corner_angle_deg=(30.0, lerp(90.0, CORNER_MAX_DEG)),
            crossing_probability=lerp(0.0, 0.4),
            crossing_angle_deg=(lerp(90.0, 75.0), lerp(90.0, 105.0)),
            gap_probability=lerp(0.0, 0.4),
            gap_length_m=(lerp(0.2, 0.3), lerp(0.6, 1.2)),
            tight_arc_factor=lerp(1.0, 2.0 / 3.0),
        )

    @classmethod
    def coerce(cls, value: RouteGeneratorConfig | dict[str, Any] | str | None) -> RouteGeneratorConfig:
        """A config from a config, a dict of its fields, a preset name (``"paper"``,
        ``"competition"``) or None (paper)."""
        if isinstance(value, dict):
            value = coerce_params(cls, value, "route_config")
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, str) and value in PRESETS:
            return cls.paper() if value == "paper" else cls.competition()
        raise ParameterError(
            f"route_config={shown(value)} is invalid: expected a RouteGeneratorConfig, a dict of "
            f"its fields or one of {list(PRESETS)}"
        )

    def resolve(self, robot: RobotParams | None = None) -> RouteGeneratorConfig:
        """This configuration with every ``None`` derived from ``robot`` (default: the shipped one),
        checked for consistency."""
        robot = robot or default_robot()
        self.check(derived=False)  # the given fields, before any arithmetic on them
        v = robot.cruise_speed_m_s
        sensors = robot.sensors
        reach = max(sensors.offset_m, 0.0) + (sensors.count - 1) / 2.0 * sensors.pitch_m
        turn_radius = robot.track_width_m * robot.manoeuvres.cruise_duty / (2.0 * robot.manoeuvres.deltas_5[-1])
        r_min = max(4.0 * turn_radius, 2.0 * reach)
        width = self.line_width_m or 1.5 * sensors.pitch_m
        settle = max(5.0 * reach, 5.0 * v)
        mm = 6  # derived numbers to the micrometre: readable, and the same on every platform

        def pair(lo: float, hi: float) -> Bounds:
            return (round(lo, mm), round(hi, mm))

        width = round(width, mm)
        c = replace(
            self,
            total_length_m=self.total_length_m or pair(60.0 * v, 150.0 * v),
            straight_length_m=self.straight_length_m or pair(max(2.0 * reach, 2.0 * v), max(20.0 * reach, 15.0 * v)),
            arc_radius_m=self.arc_radius_m or pair(self.tight_arc_factor * r_min, 20.0 * r_min),
            corner_straight_m=self.corner_straight_m or round(settle, mm),
            lead_in_m=self.lead_in_m or round(settle, mm),
            line_width_m=width,
            clearance_m=self.clearance_m or round(max(2.0 * reach + width, width + CLEARANCE_MARGIN_M), mm),
        )
        c.check()
        return c

    def check(self, derived: bool = True) -> None:
        """Raise :class:`~linefollow_env.parameters.ParameterError` naming the first invalid or
        inconsistent field (with its value and the accepted range). ``derived=False``: check only
        the fields given (``None`` ones are derived later), not their consistency."""
        length = Range(0.0, GENERATOR_MAX_LENGTH_M, "m", low_open=True)
        for name, bound in (
            ("total_length_m", length),
            ("straight_length_m", length),
            ("arc_radius_m", length),
            ("arc_angle_deg", Range(0.0, 360.0, "deg", low_open=True)),
            ("corner_angle_deg", Range(0.0, CORNER_MAX_DEG, "deg", low_open=True)),
            ("crossing_angle_deg", Range(*CROSSING_ANGLE_BAND_DEG, "deg")),
            ("gap_length_m", Range(0.0, GAP_MAX_M, "m", low_open=True)),
        ):
            value = getattr(self, name)
            if value is None and not derived:
                continue
            if not (
                isinstance(value, tuple)
                and len(value) == 2
                and all(bound.contains(v) for v in value)
                and value[0] <= value[1]
            ):
                raise ParameterError(
                    f"route_config.{name}={shown(value)} is invalid: expected (low, high) with "
                    f"low <= high, each {bound}"
                )
        for name in ("corner_straight_m", "lead_in_m", "clearance_m", "line_width_m"):
            bound = Range(0.0, 10.0, "m", low_open=True) if name == "line_width_m" else length
            if getattr(self, name) is not None or derived:
                bound.check(f"route_config.{name}", getattr(self, name))
        for name in (
            "corner_probability",
            "arc_probability",
            "crossing_probability",
            "gap_probability",
            "dash_probability",
        ):
            Range(0.0, 1.0, "(a probability)").check(f"route_config.{name}", getattr(self, name))
        Range(0.0, 1.0, "(a fraction of r_min)", low_open=True).check(
            "route_config.tight_arc_factor", self.tight_arc_factor
        )
        for name in ("line_brightness", "ground_brightness"):
            Range(0.0, 1.0, "(brightness)").check(f"route_config.{name}", getattr(self, name))
        xy = self.start_xy_m
        if not (isinstance(xy, tuple) and len(xy) == 2 and all(GENERATOR_START_XY.contains(v) for v in xy)):
            raise ParameterError(
                f"route_config.start_xy_m={shown(xy)} is invalid: expected (x, y), each {GENERATOR_START_XY}"
            )
        if self.start_heading_deg is not None:
            Range(-360.0, 360.0, "deg (or None: drawn)").check("route_config.start_heading_deg", self.start_heading_deg)
        Range(1, GENERATOR_MAX_ATTEMPTS, integer=True).check("route_config.max_attempts", self.max_attempts)
        if not derived:
            return
        assert self.lead_in_m is not None and self.corner_straight_m is not None and self.clearance_m is not None
        assert self.total_length_m is not None and self.straight_length_m is not None and self.arc_radius_m is not None
        if self.lead_in_m + self.straight_length_m[0] > self.total_length_m[0]:
            raise ParameterError(
                f"route_config.total_length_m={self.total_length_m!r} is too short for "
                f"lead_in_m={self.lead_in_m}: expected a low >= lead-in + shortest straight"
            )
        if self.total_length_m[1] - self.straight_length_m[0] < self.total_length_m[0]:
            raise ParameterError(
                f"route_config.total_length_m={self.total_length_m!r} is too narrow: expected high - "
                f"low >= the shortest straight {self.straight_length_m[0]}"
            )
        if self.lead_in_m > self.straight_length_m[1]:
            raise ParameterError(
                f"route_config.lead_in_m={self.lead_in_m} is invalid: expected <= the longest "
                f"straight {self.straight_length_m[1]}"
            )
        if self.corner_straight_m > self.straight_length_m[1]:
            raise ParameterError(
                f"route_config.corner_straight_m={self.corner_straight_m} is invalid: expected <= the longest "
                f"straight {self.straight_length_m[1]}"
            )
        # The generator's work grows with the samples of the route (clearance check): bound them.
        spacing = self.clearance_m / 3.0
        longest_arc = self.arc_radius_m[1] * math.radians(self.arc_angle_deg[0])
        longest = max(self.total_length_m[1] + self.straight_length_m[0], self.straight_length_m[1], longest_arc)
        samples = longest / spacing
        if samples > GENERATOR_MAX_SAMPLES:
            raise ParameterError(
                f"route_config: a route of up to {longest:g} m sampled every {spacing:g} m (clearance_m / 3) needs "
                f"{samples:.0f} samples: expected at most {GENERATOR_MAX_SAMPLES} (shorten total_length_m, "
                f"straight_length_m or arc_radius_m, or widen clearance_m)"
            )
        if self.max_attempts * samples > GENERATOR_MAX_WORK:
            raise ParameterError(
                f"route_config.max_attempts={self.max_attempts} is invalid: with routes of {samples:.0f} samples, "
                f"expected at most {GENERATOR_MAX_WORK / samples:.0f} attempts (attempts x samples <= "
                f"{GENERATOR_MAX_WORK:g}, the generator's work bound)"
            )


@dataclass
class _Builder:
    """The route under construction: its pieces, end pose, and samples for the clearance check."""

    x: float
    y: float
    heading: float
    spacing: float
    pieces: list[PieceSpec] = field(default_factory=list)
    poses: list[tuple[float, float, float, float]] = field(default_factory=list)  # (x, y, heading, s) before piece
    points: list[np.ndarray] = field(default_factory=list)
    s_points: list[np.ndarray] = field(default_factory=list)
    length: float = 0.0
    #: Crossings made so far: (s1, s2, zone); pairs within ``zone`` of both passes may be close.
    zones: list[tuple[float, float, float]] = field(default_factory=list)
    #: Pieces that carry a crossing (no gap goes on them).
    crossing_pieces: set[int] = field(default_factory=set)
    #: For a crossing's second straight: its length after the crossing (what counts before a corner).
    settled_after: dict[int, float] = field(default_factory=dict)

    def trace(self, piece: PieceSpec) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float], float]:
        """Samples ``(n, 2)``, their arc lengths, the end pose and the length of ``piece`` from here."""
        x, y, h = self.x, self.y, self.heading
        if piece.tag == "corner":
            sign = 1.0 if piece.direction == "left" else -1.0
            return np.zeros((0, 2)), np.zeros(0), (x, y, h + sign * math.radians(piece.angle_deg)), 0.0
        if piece.tag == "straight":
            n = max(1, math.ceil(piece.length_m / self.spacing))
            t = piece.length_m * np.arange(1, n + 1) / n
            pts = np.column_stack([x + t * math.cos(h), y + t * math.sin(h)])
            end = (x + piece.length_m * math.cos(h), y + piece.length_m * math.sin(h), h)
            return pts, self.length + t, end, piece.length_m
        sign = 1.0 if piece.direction == "left" else -1.0
        angle = math.radians(piece.angle_deg)
        r = piece.radius_m
        cx, cy = x - sign * r * math.sin(h), y + sign * r * math.cos(h)
        phi0 = math.atan2(y - cy, x - cx)
        length = r * angle
        n = max(1, math.ceil(length / self.spacing))
        t = length * np.arange(1, n + 1) / n
        phi = phi0 + sign * t / r
        pts = np.column_stack([cx + r * np.cos(phi), cy + r * np.sin(phi)])
        end_phi = phi0 + sign * angle
        return pts, self.length + t, (cx + r * math.cos(end_phi), cy + r * math.sin(end_phi), h + sign * angle), length

    def fits(self, piece: PieceSpec, clearance: float) -> bool:
        """Does ``piece`` keep ``clearance`` from every part of the route far enough behind it?"""
        pts, s_new, _, _ = self.trace(piece)
        if not len(pts) or not self.points:
            return True
        old = np.concatenate(self.points)
        s_old = np.concatenate(self.s_points)
        neighbour = neighbour_length(clearance)
        # In blocks of new samples: memory stays ~FITS_BLOCK x (samples so far), whatever the piece.
        for first in range(0, len(pts), FITS_BLOCK):
            block, s_block = pts[first : first + FITS_BLOCK], s_new[first : first + FITS_BLOCK]
            far = s_old[None, :] <= s_block[:, None] - neighbour
            if not far.any():
                continue
            d2 = (block[:, None, 0] - old[None, :, 0]) ** 2 + (block[:, None, 1] - old[None, :, 1]) ** 2
            conflict = far & (d2 < clearance**2)
            # Crossings: contact is allowed inside each crossing's zone (both passes near it).
            for s1, s2, zone in self.zones:
                conflict &= ~((np.abs(s_old[None, :] - s1) <= zone) & (np.abs(s_block[:, None] - s2) <= zone))
            if conflict.any():
                return False
        return True

    def push(self, piece: PieceSpec) -> None:
        pts, s_new, (x, y, h), length = self.trace(piece)
        self.poses.append((self.x, self.y, self.heading, self.length))
        self.pieces.append(piece)
        self.points.append(pts)
        self.s_points.append(s_new)
        self.x, self.y, self.heading = x, y, h
        self.length += length

    def pop(self) -> PieceSpec:
        piece = self.pieces.pop()
        self.points.pop()
        self.s_points.pop()
        self.x, self.y, self.heading, self.length = self.poses.pop()
        self.zones = [zone for zone in self.zones if zone[1] < self.length]
        self.crossing_pieces.discard(len(self.pieces))
        self.settled_after.pop(len(self.pieces), None)
        return piece


def _uniform(rng: np.random.Generator, bounds: Bounds, digits: int) -> float:
    return round(float(rng.uniform(bounds[0], bounds[1])), digits)


def random_route(
    rng: np.random.Generator,
    config: RouteGeneratorConfig | None = None,
    robot: RobotParams | None = None,
    name: str = "random",
) -> Scenario:
    """A new valid, followable route drawn from ``rng``, as a one-robot :class:`Scenario`.

    ``robot`` only shapes the route (its geometry and cruise speed set the derived bounds, see
    :meth:`RouteGeneratorConfig.resolve`; default the shipped robot); the scenario's robot has no
    properties of its own and starts aligned at progress 0 (pivot "sensors"). Lengths are drawn
    to the millimetre and angles to 0.01 deg, so the route saves to a file and loads back equal.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng={shown(rng)} is invalid: expected a numpy Generator, e.g. np.random.default_rng(seed)")
    c = (config or RouteGeneratorConfig()).resolve(robot)
    assert c.total_length_m and c.straight_length_m and c.arc_radius_m and c.lead_in_m and c.corner_straight_m
    assert c.clearance_m and c.line_width_m
    heading_deg = c.start_heading_deg if c.start_heading_deg is not None else round(float(rng.uniform(-180, 180)), 2)
    spacing = c.clearance_m / 3.0
    attempts = 0
    while True:
        target = float(rng.uniform(c.total_length_m[0], c.total_length_m[1] - c.straight_length_m[0]))
        b = _Builder(c.start_xy_m[0], c.start_xy_m[1], math.radians(heading_deg), spacing)
        lead = round(max(c.lead_in_m, _uniform(rng, (c.lead_in_m, c.straight_length_m[1]), 3)), 3)
        b.push(PieceSpec("straight", length_m=lead))
        failures = 0
        backtracks = 0  # escalates: a dead end deeper than one piece needs more undone
        best = 0.0
        while b.length < target and attempts < c.max_attempts:
            attempts += 1
            if c.crossing_probability > 0 and rng.random() < c.crossing_probability and _cross(rng, c, b, target):
                failures = 0
                best = max(best, b.length)
                continue
            piece = _next_piece(rng, c, b, target)
            if b.fits(piece, c.clearance_m):
                b.push(piece)
                if piece.tag == "corner":
                    after_length = _uniform(rng, (c.corner_straight_m, c.straight_length_m[1]), 3)
                    after = PieceSpec("straight", length_m=after_length)
                    if not b.fits(after, c.clearance_m):
                        b.pop()
                        failures += 1
                        continue
                    b.push(after)
                failures = 0
                if b.length > best:
                    best, backtracks = b.length, 0
                continue
            failures += 1
            if failures >= 8 and len(b.pieces) > 1:  # stuck: undo 1, 2, 3, ... pieces (never the lead-in)
                backtracks += 1
                for _ in range(min(backtracks, len(b.pieces) - 1)):
                    b.pop()
                while len(b.pieces) > 1 and b.pieces[-1].tag == "corner":
                    b.pop()
                failures = 0
        if attempts >= c.max_attempts:
            raise GenerationError(f"no valid route in {c.max_attempts} piece draws: loosen the configuration {c}")
        if not _close(rng, c, b):
            continue
        pieces = _with_gaps(rng, c, b) if c.gap_probability > 0 else b.pieces
        route = route_from_spec(pieces, c.start_xy_m, heading_deg, c.line_width_m, name)
        if layout_problems(route, c.line_width_m + CLEARANCE_MARGIN_M):  # belt and braces: the loader's rules
            continue
        floor = Floor(c.line_brightness, c.ground_brightness)
        return Scenario(
            name, route, StartPose(), floor, "<random_route>", (ScenarioRobot(name="robot0"),), route_spec=tuple(pieces)
        )


def _next_piece(rng: np.random.Generator, c: RouteGeneratorConfig, b: _Builder, target: float) -> PieceSpec:
    assert c.straight_length_m and c.arc_radius_m and c.corner_straight_m
    last = b.pieces[-1]
    direction = "left" if rng.random() < 0.5 else "right"
    if last.tag == "straight":
        # A corner only after corner_straight_m of straight; after a crossing, of straight past it.
        settled = b.settled_after.get(len(b.pieces) - 1, last.length_m)
        if settled >= c.corner_straight_m and rng.random() < c.corner_probability:
            return PieceSpec("corner", angle_deg=_uniform(rng, c.corner_angle_deg, 2), direction=direction)
        kind = "arc"
    else:
        kind = "arc" if rng.random() < c.arc_probability else "straight"
    if kind == "straight":
        return PieceSpec("straight", length_m=_uniform(rng, c.straight_length_m, 3))
    radius = _uniform(rng, c.arc_radius_m, 3)
    angle = _uniform(rng, c.arc_angle_deg, 2)
    # Do not overshoot the target by more than a short straight.
    room = target + c.straight_length_m[0] - b.length
    if radius * math.radians(angle) > room:
        angle = max(c.arc_angle_deg[0], round(math.degrees(room / radius), 2))
    return PieceSpec("arc", radius_m=radius, angle_deg=angle, direction=direction)


def _cross(rng: np.random.Generator, c: RouteGeneratorConfig, b: _Builder, target: float) -> bool:
    """Try the crossing motif from the current end (module doc); True if it was added."""
    assert c.straight_length_m and c.arc_radius_m and c.clearance_m and c.total_length_m
    if b.pieces[-1].tag == "corner":
        return False
    angle = _uniform(rng, c.crossing_angle_deg, 2)
    direction = "left" if rng.random() < 0.5 else "right"
    turn = math.radians(360.0 - angle)  # the arc's turn; the second straight comes back at `angle`
    # Along the second straight from the arc's end to the crossing (t) and, on the first, from the
    # crossing to the arc's start (delta), per metre of radius.
    t_per_r = (1.0 - math.cos(turn)) / -math.sin(turn)
    delta_per_r = -(math.sin(turn) + t_per_r * math.cos(turn))
    zone = round(max(CROSSING_STRAIGHT_M, c.clearance_m / math.sin(math.radians(angle))) + b.spacing, 3)
    # A compact loop: the radius from the lowest 5 % of the arc bounds, the straights short.
    r_lo, r_hi = c.arc_radius_m
    radius = _uniform(rng, (r_lo, r_lo + 0.25 * (r_hi - r_lo) / 5.0), 3)
    radius = math.ceil(max(radius, zone / min(t_per_r, delta_per_r)) * 1000.0) / 1000.0
    before = _uniform(rng, (zone, max(zone, 2.0 * c.straight_length_m[0])), 3)
    after = _uniform(rng, (zone, max(zone, 2.0 * c.straight_length_m[0])), 3)
    t, delta = radius * t_per_r, radius * delta_per_r
    first = PieceSpec("straight", length_m=round(before + delta, 3))
    arc = PieceSpec("arc", radius_m=radius, angle_deg=round(360.0 - angle, 2), direction=direction)
    second = PieceSpec("straight", length_m=round(t + after, 3))
    if delta + radius * turn + t < CROSSING_MIN_LOOP_M:
        return False
    total = first.length_m + radius * turn + second.length_m
    if b.length + total > min(target + c.straight_length_m[0], c.total_length_m[1] - c.straight_length_m[0]):
        return False
    start = b.length
    for pushed, piece in enumerate((first, arc, second)):
        if piece is second:
            b.zones.append((start + before, b.length + t, zone))
        if not b.fits(piece, c.clearance_m):
            for _ in range(pushed):
                b.pop()
            b.zones = [z for z in b.zones if z[1] < b.length]
            return False
        b.push(piece)
    b.crossing_pieces.update({len(b.pieces) - 3, len(b.pieces) - 1})
    b.settled_after[len(b.pieces) - 1] = after
    return True


def _with_gaps(rng: np.random.Generator, c: RouteGeneratorConfig, b: _Builder) -> list[PieceSpec]:
    """The pieces, straights long enough given a break or a dashed stretch (``count`` gaps of
    one length, one period) starting ``lead_in_m`` into the straight, ending ``GAP_LEAD_M`` before
    its end."""
    assert c.lead_in_m
    pieces = list(b.pieces)
    for index, piece in enumerate(pieces):
        if piece.tag != "straight" or index in b.crossing_pieces or rng.random() >= c.gap_probability:
            continue
        at = c.lead_in_m  # the robot has settled on the straight
        length = _uniform(rng, c.gap_length_m, 3)
        period = round(length + _uniform(rng, (GAP_LEAD_M, 2.0 * GAP_LEAD_M), 3), 3)
        wanted = int(rng.integers(2, 6)) if rng.random() < c.dash_probability else 1
        room = piece.length_m - GAP_LEAD_M - at - length  # for the starts of the 2nd, 3rd, ... gaps
        count = min(wanted, 1 + int(room // period)) if room >= 0 else 0
        if count:
            pieces[index] = replace(piece, gaps=((at, length, count, period if count > 1 else 0.0),))
    return pieces


def _close(rng: np.random.Generator, c: RouteGeneratorConfig, b: _Builder) -> bool:
    """End with a straight (after a corner: a long one) inside the total-length bounds."""
    assert c.total_length_m and c.straight_length_m and c.corner_straight_m
    shortest = c.corner_straight_m if b.pieces[-1].tag == "corner" else c.straight_length_m[0]
    room = c.total_length_m[1] - b.length
    if room < shortest:
        return False
    low = max(shortest, c.total_length_m[0] - b.length)
    length = _uniform(rng, (low, min(room, max(low, c.straight_length_m[1]))), 3)
    length = min(max(length, low), room)
    if b.pieces[-1].tag == "straight":
        # Lengthen the last straight rather than add a second one.
        last = b.pop()
        merged = PieceSpec("straight", length_m=round(last.length_m + length, 3))
        if merged.length_m + b.length > c.total_length_m[1] or not b.fits(merged, c.clearance_m or 0.0):
            b.push(last)
            return False
        b.push(merged)
        return True
    piece = PieceSpec("straight", length_m=round(length, 3))
    if not b.fits(piece, c.clearance_m or 0.0):
        return False
    b.push(piece)
    return True


# ====================================================================== the completion study
def completion_study(
    n: int = 1000,
    seed: int = 0,
    config: RouteGeneratorConfig | None = None,
    robot: RobotParams | None = None,
    levels: int = 5,
) -> dict[str, Any]:
    """Drive the paper's ``levels``-manoeuvre controller on the routes of seeds ``seed .. seed+n-1``
    (all at once, one route per robot on one :class:`~linefollow_env.simulator.BatchSimulator`).

    Returns ``completed``/``n``/``rate``, ``lateral_rmse_m`` (over the completed runs' steps),
    ``causes`` (a Counter of how episodes ended:
    ``completed``, ``off_route`` (|e_y| beyond the bound), ``line_lost`` (unseen too long),
    ``time_limit``) and ``failures``: per failed route its seed, cause, progress and the piece
    being driven (tag and parameters), to see what kind of geometry defeats the controller.
    """
    robot = robot or default_robot()
    scenarios = [random_route(np.random.default_rng(seed + i), config, robot) for i in range(n)]
    sim = BatchSimulator([s.route for s in scenarios], robot, num_robots=n, floor=[s.floor for s in scenarios])
    sim.reset(np.arange(n), StartPose())
    controller = BatchManoeuvreController(n, levels, manoeuvre_duties(robot.manoeuvres, levels))
    run = drive(sim, controller, record=("progress_m", "sum_lateral_sq", "steps"))
    cause, where = run.cause, run.recorded["progress_m"]
    failures = []
    for i in np.flatnonzero(cause != "completed"):
        failures.append(
            {
                "seed": seed + int(i),
                "cause": cause[i],
                "progress_m": float(where[i]),
                "piece": _piece_at(scenarios[i], float(where[i])),
            }
        )
    completed = int(np.sum(cause == "completed"))
    # Lateral RMSE over the completed runs' steps, as they were when each run ended (robots go on
    # moving until all have ended).
    done = cause == "completed"
    steps = run.recorded["steps"][done]
    rmse = float(np.sqrt(run.recorded["sum_lateral_sq"][done].sum() / steps.sum())) if steps.sum() else math.nan
    return {
        "n": n,
        "completed": completed,
        "rate": completed / n,
        "causes": Counter(cause.tolist()),
        "failures": failures,
        "lateral_rmse_m": rmse,
    }


def _piece_at(scenario: Scenario, s: float) -> str:
    """The written piece covering arc length ``s`` (or the last one), as text."""
    length = 0.0
    spec = scenario.route_spec or ()
    previous = ""
    for index, piece in enumerate(spec):
        extent = piece.extent_m
        if piece.tag == "corner":
            previous = f"corner {piece.angle_deg:g} deg {piece.direction}"
            continue
        if length <= s <= length + extent:
            what = (
                f"straight {piece.length_m:g} m"
                if piece.tag == "straight"
                else f"arc R={piece.radius_m:g} m {piece.angle_deg:g} deg {piece.direction}"
            )
            after = f"; after {previous}" if previous else ""
            following = spec[index + 1] if index + 1 < len(spec) else None
            # Failing within a metre of a corner is failing at that corner.
            if following is not None and following.tag == "corner" and length + extent - s < 1.0:
                after += f"; before corner {following.angle_deg:g} deg {following.direction}"
            return f"{what} (at {s - length:.1f} m into it{after})"
        previous = ""
        length += extent
    return "end"
