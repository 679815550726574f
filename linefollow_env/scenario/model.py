"""The scenario's data model: the scene a file describes, as frozen dataclasses.

A :class:`Scenario` holds the route, its floor and ground (:mod:`linefollow_env.floor`), the
robots (:class:`ScenarioRobot`: parameters, start, footprint), the obstacles and which collisions
count (:mod:`linefollow_env.collisions`) and the time step. Nothing here reads or writes XML.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from ..collisions import Collisions, Footprint, Shape
from ..floor import Floor, Ground
from ..parameters import ROUTE_WINDOW_M, TIME_STEP_S, RobotParams, default_robot
from ..route import Arc, Piece, Route, RouteError, Straight
from ..start import StartPose


@dataclass(frozen=True)
class AbsolutePose:
    """A robot's start as written in a file's absolute form (axle midpoint, heading in rad)."""

    x_m: float
    y_m: float
    heading_rad: float


#: Robot properties a file may set: (element, attribute) -> how to apply it to RobotParams.
ROBOT_FIELDS: dict[tuple[str, str], tuple[str, str]] = {
    ("robot", "track_width_m"): ("", "track_width_m"),
    ("robot", "wheel_radius_m"): ("", "wheel_radius_m"),
    ("motor", "gain_rad_s_per_duty"): ("motor", "gain_rad_s_per_duty"),
    ("motor", "tau_m_s"): ("motor", "time_constants_s[0]"),
    ("motor", "tau_d_s"): ("motor", "time_constants_s[1]"),
    ("motor", "tau_e_s"): ("motor", "time_constants_s[2]"),
    ("motor", "gain_left_scale"): ("motor", "gain_left_scale"),
    ("motor", "gain_right_scale"): ("motor", "gain_right_scale"),
    ("motor", "dead_band_duty"): ("motor", "dead_band"),
    ("motor", "saturation_duty"): ("motor", "saturation"),
    ("sensors", "count"): ("sensors", "count"),
    ("sensors", "pitch_m"): ("sensors", "pitch_m"),
    ("sensors", "offset_m"): ("sensors", "offset_m"),
    ("sensors", "threshold"): ("sensors", "threshold"),
    ("sensors", "noise_std"): ("sensors", "noise_std"),
    ("sensors", "polarity"): ("sensors", "polarity"),
    ("manoeuvres", "cruise_duty"): ("manoeuvres", "cruise_duty"),
    ("manoeuvres", "deltas_3_duty"): ("manoeuvres", "deltas_3"),
    ("manoeuvres", "deltas_5_duty"): ("manoeuvres", "deltas_5"),
    ("timing", "sensor_latency_steps"): ("timing", "sensor_latency_steps"),
    ("timing", "actuator_latency_steps"): ("timing", "actuator_latency_steps"),
    ("timing", "sensor_period_s"): ("timing", "sensor_period_s"),
}


def robot_with_properties(base: RobotParams, properties: Mapping[tuple[str, str], Any]) -> RobotParams:
    """``base`` with file properties ``{(element, attribute): value}`` applied (may raise
    :class:`~linefollow_env.parameters.ParameterError`)."""
    top: dict[str, Any] = {}
    parts: dict[str, dict[str, Any]] = {"motor": {}, "sensors": {}, "manoeuvres": {}, "timing": {}}
    taus = list(base.motor.time_constants_s)
    for key, value in properties.items():
        group, name = ROBOT_FIELDS[key]
        if name.startswith("time_constants_s["):
            taus[int(name[-2])] = value
            parts["motor"]["time_constants_s"] = tuple(taus)
        elif group:
            parts[group][name] = tuple(value) if isinstance(value, (list, tuple)) else value
        else:
            top[name] = value
    return replace(
        base,
        motor=replace(base.motor, **parts["motor"]),
        sensors=replace(base.sensors, **parts["sensors"]),
        manoeuvres=replace(base.manoeuvres, **parts["manoeuvres"]),
        timing=replace(base.timing, **parts["timing"]),
        **top,
    )


@dataclass(frozen=True)
class ScenarioRobot:
    """One robot of a scene.

    ``properties`` are the ones the file sets, ``{(element, attribute): value}`` in file units
    (what :func:`save_scenario` writes back); ``params`` is the default robot with them applied.
    ``start`` is always route-relative; an absolute start is kept in ``pose`` as written and
    converted to ``start`` by projecting it onto the route (pivot ``"axle"``).
    """

    name: str = "robot0"
    params: RobotParams = field(default_factory=default_robot)
    start: StartPose = field(default_factory=StartPose)
    pose: AbsolutePose | None = None
    properties: tuple[tuple[tuple[str, str], Any], ...] = ()
    footprint: Footprint | None = None

    @property
    def body(self) -> Footprint:
        """The footprint, or the default one derived from the robot's geometry."""
        return self.footprint or Footprint.default(self.params)


@dataclass(frozen=True)
class PieceSpec:
    """A route piece as written in a file (file units), kept so saving writes it back as read."""

    tag: str  # "straight", "arc", "corner", "polyline"
    length_m: float = 0.0
    radius_m: float = 0.0
    angle_deg: float = 0.0
    direction: str = "left"
    points: tuple[tuple[float, float], ...] = ()
    #: Gaps of a straight or an arc, as written: ``(at_m, length_m, count, period_m)`` each.
    gaps: tuple[tuple[float, float, int, float], ...] = ()

    @property
    def extent_m(self) -> float:
        """Arc length of a straight or an arc (0 for a corner)."""
        if self.tag == "straight":
            return self.length_m
        return self.radius_m * math.radians(self.angle_deg) if self.tag == "arc" else 0.0

    def gap_intervals(self, s_start_m: float = 0.0) -> list[tuple[float, float]]:
        """The gaps as arc-length intervals, the piece starting at ``s_start_m``."""
        return [
            (s_start_m + at + k * period, s_start_m + at + k * period + length)
            for at, length, count, period in self.gaps
            for k in range(count)
        ]


@dataclass(frozen=True, eq=False)
class Scenario:
    """A scene: the route, its floor and ground, the robots, obstacles, time step.

    The first five fields are the first release's (``start`` is the first robot's start).
    Equality (:meth:`key`) compares content: the route by its pieces, start, width, window and
    name; robots, ground, objects, collisions, time step and floor; not ``source`` (where it was
    read from) nor ``route_spec`` (how its pieces were written).
    """

    name: str
    route: Route
    start: StartPose = field(default_factory=StartPose)
    floor: Floor = field(default_factory=Floor)
    source: str = "<memory>"
    robots: tuple[ScenarioRobot, ...] = ()
    ground: Ground | None = None
    objects: tuple[Shape, ...] = ()
    collisions: Collisions = field(default_factory=Collisions)
    time_step_s: float = TIME_STEP_S
    route_spec: tuple[PieceSpec, ...] | None = None

    def __post_init__(self) -> None:
        robots = tuple(self.robots)
        if not robots:
            robots = (ScenarioRobot(start=self.start),)
        elif self.start != StartPose() and self.start != robots[0].start:
            raise ValueError(f"start={self.start!r} differs from the first robot's start {robots[0].start!r}")
        object.__setattr__(self, "robots", robots)
        object.__setattr__(self, "start", robots[0].start)
        ground = self.ground
        if ground is None:
            ground = Ground(self.floor.ground_brightness)
        elif ground.brightness != self.floor.ground_brightness:
            if self.floor != Floor():
                raise ValueError(
                    f"ground brightness {ground.brightness} differs from floor.ground_brightness "
                    f"{self.floor.ground_brightness}"
                )
            object.__setattr__(self, "floor", Floor(self.floor.line_brightness, ground.brightness))
        object.__setattr__(self, "ground", ground)
        object.__setattr__(self, "objects", tuple(self.objects))

    def key(self) -> tuple[Any, ...]:
        """What equality compares."""
        r = self.route
        route_key = (r.name, r.pieces, r.start_xy_m, r.start_heading_rad, r.line_width_m, r.window_m, r.gaps)
        return (
            self.name,
            route_key,
            self.floor,
            self.robots,
            self.ground,
            self.objects,
            self.collisions,
            self.time_step_s,
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.key() == other.key()

    def __hash__(self) -> int:
        return hash((self.name, self.route.pieces, self.time_step_s))


class PieceSpecError(RouteError):
    """Piece ``index`` of the written pieces cannot be built (a polyline point repeating its
    predecessor or turning back): the reader names that piece's element."""

    def __init__(self, index: int, message: str) -> None:
        super().__init__(message)
        self.index = index


class RouteTooLongError(RouteError):
    """The written pieces add up to more than the length asked for (checked before the route,
    which samples itself, is built)."""

    def __init__(self, length_m: float, maximum_m: float) -> None:
        super().__init__(f"the pieces add up to {length_m!r} m: expected at most {maximum_m:g} m")
        self.length_m = length_m


def _signed(angle_deg: float, direction: str) -> float:
    return math.radians(angle_deg) * (1.0 if direction == "left" else -1.0)


def route_from_spec(
    specs: tuple[PieceSpec, ...] | list[PieceSpec],
    start_xy_m: tuple[float, float],
    start_heading_deg: float,
    line_width_m: float,
    name: str,
    max_length_m: float | None = None,
) -> Route:
    """The :class:`Route` of pieces as written in a file (polylines become corners + straights,
    gaps of straights and arcs arc-length intervals of the route).

    ``max_length_m``: raise :class:`RouteTooLongError` before building a longer route.
    """
    pieces: list[Piece] = []
    gaps: list[tuple[float, float]] = []
    x, y = start_xy_m
    heading = math.radians(start_heading_deg)
    s = 0.0
    for index, spec in enumerate(specs):
        gaps.extend(spec.gap_intervals(s))
        s += spec.extent_m if spec.tag != "polyline" else 0.0
        if spec.tag == "straight":
            pieces.append(Straight(spec.length_m))
        elif spec.tag in ("arc", "corner"):
            angle = _signed(spec.angle_deg, spec.direction)
            if angle == 0.0:  # e.g. 5e-324 deg: positive in degrees, zero in radians
                raise PieceSpecError(
                    index, f"angle_deg={spec.angle_deg!r} is no turn at all in radians: expected a larger angle"
                )
            pieces.append(Arc(spec.radius_m if spec.tag == "arc" else 0.0, angle))
        else:  # polyline
            for px, py in spec.points:
                length = math.hypot(px - x, py - y)
                if length < 1e-6:
                    raise PieceSpecError(
                        index, f"polyline point ({px}, {py}) repeats the previous point: expected a new point"
                    )
                direction = math.atan2(py - y, px - x)
                turn = (direction - heading + math.pi) % (2 * math.pi) - math.pi
                if abs(turn) > 1e-12:
                    if abs(abs(turn) - math.pi) < 1e-9:
                        raise PieceSpecError(index, f"polyline point ({px}, {py}) turns back by 180 deg: expected less")
                    pieces.append(Arc(0.0, turn))
                pieces.append(Straight(length))
                x, y, heading = px, py, direction
                s += length
            continue
        # Track the pose for a later polyline.
        piece = pieces[-1]
        if isinstance(piece, Straight):
            x += piece.length_m * math.cos(heading)
            y += piece.length_m * math.sin(heading)
        elif piece.radius_m == 0:
            heading += piece.angle_rad
        else:
            sign = 1.0 if piece.angle_rad > 0 else -1.0
            cx, cy = x - sign * piece.radius_m * math.sin(heading), y + sign * piece.radius_m * math.cos(heading)
            phi = math.atan2(y - cy, x - cx) + piece.angle_rad
            x, y = cx + piece.radius_m * math.cos(phi), cy + piece.radius_m * math.sin(phi)
            heading += piece.angle_rad
    if max_length_m is not None:
        length = sum(p.length_m if isinstance(p, Straight) else p.radius_m * abs(p.angle_rad) for p in pieces)
        if length > max_length_m:
            raise RouteTooLongError(length, max_length_m)
    return Route(
        pieces,
        start_xy_m,
        math.radians(start_heading_deg),
        line_width_m=line_width_m,
        name=name,
        window_m=ROUTE_WINDOW_M,
        gaps=tuple(gaps),
    )
