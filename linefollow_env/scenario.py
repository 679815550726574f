"""Scenario files: the paper's XML configuration of a simulated scene, read strictly and safely.

The paper (section II) drives its simulator from one XML file that sets "the number of robots,
their properties, and the types and criteria of all objects", the ground and the geometry of
the line to follow, advanced every 20 ms. This module is that file: format version 2 (the
version-1 files of the first release still load). Example (``routes/two_robots.xml`` has more)::

    <scenario name="demo" format_version="2">
      <simulation time_step_s="0.02"/>
      <ground brightness="0.15"/>
      <route line_width_m="0.15" line_brightness="0.85">
        <start x_m="0" y_m="0" heading_deg="90"/>
        <straight length_m="10"/>
        <arc radius_m="5" angle_deg="90" direction="right"/>
      </route>
      <robot name="lead"><start progress_m="2"/></robot>
      <objects><circle name="cone" x_m="3" y_m="14" radius_m="0.3"/></objects>
    </scenario>

The schema lives once, in :data:`SCHEMA` (element by element: attributes, units, defaults,
valid ranges); the loader validates against it and ``docs/scenario_schema.md`` is generated
from it (:func:`schema_markdown`; a test keeps the two equal). Units are in attribute names:
metres ``_m``, degrees ``_deg``, seconds ``_s``; inside the package angles are radians.

Loading is strict: a DTD, entities or external references (defusedxml), a file over
:data:`MAX_FILE_BYTES`, malformed XML, an unknown element or attribute (``length_cm`` is told
it is in the wrong unit), a missing or out-of-range value, a non-finite number, a route that
touches itself (:func:`linefollow_env.geometry.route_self_contacts`), a line narrower than a
robot's sensor pitch, a robot starting off the route or inside an obstacle: each raises
:class:`ScenarioError` naming the file, the line, the element and field, and what is valid.
Nothing is clamped. :func:`save_scenario` writes a scenario that loads back equal.
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from .geometry import route_self_contacts
from .parameters import (
    GROUND_BRIGHTNESS,
    LINE_BRIGHTNESS,
    LINE_WIDTH_M,
    ROUTE_WINDOW_M,
    TIME_STEP_S,
    EpisodeParams,
    ParameterError,
    RobotParams,
    default_robot,
)
from .route import Arc, Piece, Route, RouteError, Straight
from .simulator import BatchSimulator, Floor, StartPose

MAX_FILE_BYTES = 1_000_000
_DECIMAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
FORMAT_VERSION = "2"
READABLE_VERSIONS = ("1", "2")
PAPER_ROUTES = ("route1", "route2", "route3", "route4")
#: Extra distance (m), beyond the line width, that non-neighbouring parts of a route keep apart.
CLEARANCE_MARGIN_M = 0.10


class ScenarioError(ValueError):
    """A scenario is invalid; the message names the file, the line, the element, the field and
    what would be valid (also kept as attributes for programs)."""

    def __init__(
        self, message: str, source: str = "<memory>", line: int | None = None, element: str = "", field: str = ""
    ) -> None:
        where = source if line is None else f"{source}, line {line}"
        super().__init__(f"{where}: {message}")
        self.source = source
        self.line = line
        self.element = element
        self.field = field


# ====================================================================== the schema
def _fmt(value: float | None) -> str:
    """Shortest text that reads back as the same float (``60`` rather than ``60.0``)."""
    if value is None:
        return ""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


@dataclass(frozen=True)
class AttributeSpec:
    """One attribute: its kind, unit, default and valid range (the doc table's row)."""

    name: str
    kind: str  # "number", "integer", "numbers", "choice", "boolean", "text"
    unit: str
    doc: str
    required: bool = False
    default: str = ""
    minimum: float | None = None
    maximum: float | None = None
    min_open: bool = False
    max_open: bool = False
    choices: tuple[str, ...] = ()
    size: int = 1
    since: int = 1

    def valid(self) -> str:
        """What a valid value is, in words (used in error messages and the doc)."""
        if self.kind == "choice":
            return " or ".join(repr(c) for c in self.choices)
        if self.kind == "boolean":
            return "'true' or 'false'"
        if self.kind == "text":
            return "text"
        what = {"number": "a finite decimal number", "integer": "an integer", "numbers": f"{self.size} numbers"}[
            self.kind
        ]
        if self.minimum is not None and self.minimum == self.maximum:
            return f"{what} = {_fmt(self.minimum)}"
        lo = "" if self.minimum is None else f"{'(' if self.min_open else '['}{_fmt(self.minimum)}"
        hi = "" if self.maximum is None else f"{_fmt(self.maximum)}{')' if self.max_open else ']'}"
        if lo and hi:
            return f"{what} in {lo}, {hi}"
        if lo:
            return f"{what} {'>' if self.min_open else '>='} {_fmt(self.minimum)}"
        if hi:
            return f"{what} {'<' if self.max_open else '<='} {_fmt(self.maximum)}"
        return what

    def in_range(self, value: float) -> bool:
        if self.minimum is not None and (value < self.minimum or (self.min_open and value == self.minimum)):
            return False
        return not (self.maximum is not None and (value > self.maximum or (self.max_open and value == self.maximum)))


@dataclass(frozen=True)
class ElementSpec:
    """One element: where it may appear, its attributes and children (min, max count)."""

    path: str
    doc: str
    attributes: tuple[AttributeSpec, ...] = ()
    children: tuple[tuple[str, int, int | None], ...] = ()
    since: int = 1

    @property
    def tag(self) -> str:
        return self.path.rsplit("/", 1)[-1]

    def attribute(self, name: str) -> AttributeSpec | None:
        return next((a for a in self.attributes if a.name == name), None)


def _num(name: str, unit: str, doc: str, **kw: Any) -> AttributeSpec:
    return AttributeSpec(name, "number", unit, doc, **kw)


def _xy(what: str) -> tuple[AttributeSpec, AttributeSpec]:
    return (_num("x_m", "m", f"x of {what}", required=True), _num("y_m", "m", f"y of {what}", required=True))


_BRIGHT = {"minimum": 0.0, "maximum": 1.0}
_POSITIVE = {"minimum": 0.0, "min_open": True}
_ROBOT_DOC = "from ``robot_default.json`` (the calibrated robot)"

SCHEMA: dict[str, ElementSpec] = {
    spec.path: spec
    for spec in (
        ElementSpec(
            "scenario",
            "The root: one scene.",
            (
                AttributeSpec("format_version", "choice", "-", "format of the file", required=True,
                              choices=READABLE_VERSIONS),
                AttributeSpec("name", "text", "-", "the scenario's name", default="the file's stem"),
            ),
            (("simulation", 0, 1), ("ground", 0, 1), ("route", 1, 1), ("robot", 0, None), ("objects", 0, 1),
             ("collisions", 0, 1)),
        ),
        ElementSpec(
            "scenario/simulation", "How the scene is advanced.",
            (_num("time_step_s", "s", "the simulation step (the paper: 20 ms)", default=_fmt(TIME_STEP_S),
                  minimum=0.0, maximum=1.0, min_open=True),),
            since=2,
        ),
        ElementSpec(
            "scenario/ground", "The floor around the line; optionally textured (noise, patches).",
            (_num("brightness", "brightness", "0 black .. 1 white", default=_fmt(GROUND_BRIGHTNESS), **_BRIGHT),),
            (("noise", 0, 1), ("rectangle", 0, None), ("circle", 0, None)),
        ),
        ElementSpec(
            "scenario/ground/noise",
            "Static brightness noise of the ground: value noise on a square grid, fixed in space.",
            (
                _num("amplitude", "brightness", "largest deviation from the ground brightness", required=True,
                     **_BRIGHT),
                _num("cell_m", "m", "grid spacing of the noise", default="0.5", **_POSITIVE),
                AttributeSpec("seed", "integer", "-", "seed of the noise pattern", default="0", minimum=0),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/ground/rectangle", "A rectangular patch of other brightness (painted over the ground).",
            (*_xy("the centre"),
             _num("length_m", "m", "extent along the heading", required=True, **_POSITIVE),
             _num("width_m", "m", "extent across the heading", required=True, **_POSITIVE),
             _num("heading_deg", "deg", "direction of the length, CCW from +x", default="0"),
             _num("brightness", "brightness", "the patch's brightness", required=True, **_BRIGHT)),
            since=2,
        ),
        ElementSpec(
            "scenario/ground/circle", "A circular patch of other brightness.",
            (*_xy("the centre"), _num("radius_m", "m", "radius", required=True, **_POSITIVE),
             _num("brightness", "brightness", "the patch's brightness", required=True, **_BRIGHT)),
            since=2,
        ),
        ElementSpec(
            "scenario/route",
            "The line: a start pose, then pieces in order (at least one straight, arc or polyline).",
            (_num("line_width_m", "m", "width of the line", default=_fmt(LINE_WIDTH_M), **_POSITIVE),
             _num("line_brightness", "brightness", "the line's brightness", default=_fmt(LINE_BRIGHTNESS),
                  **_BRIGHT)),
            (("start", 1, 1), ("straight", 0, None), ("arc", 0, None), ("corner", 0, None), ("polyline", 0, None)),
        ),
        ElementSpec(
            "scenario/route/start", "Where the line begins (first child of <route>).",
            (*_xy("the line's first point"),
             _num("heading_deg", "deg", "direction of the line there, CCW from +x", required=True)),
        ),
        ElementSpec(
            "scenario/route/straight", "A straight piece along the current heading.",
            (_num("length_m", "m", "its length", required=True, **_POSITIVE),),
        ),
        ElementSpec(
            "scenario/route/arc", "A circular piece.",
            (_num("radius_m", "m", "its radius (use <corner> for a sharp turn)", required=True, **_POSITIVE),
             _num("angle_deg", "deg", "how far it turns", required=True, minimum=0.0, maximum=360.0, min_open=True),
             AttributeSpec("direction", "choice", "-", "which way it turns", required=True,
                           choices=("left", "right"))),
        ),
        ElementSpec(
            "scenario/route/corner", "A sharp turn: the heading changes at a point.",
            (_num("angle_deg", "deg", "how far it turns", required=True, minimum=0.0, maximum=180.0, min_open=True,
                  max_open=True),
             AttributeSpec("direction", "choice", "-", "which way it turns", required=True,
                           choices=("left", "right"))),
        ),
        ElementSpec(
            "scenario/route/polyline",
            "Straight lines from the current end through each <point> in turn, with a sharp corner at every "
            "vertex (and at its start, if its first line leaves at another heading).",
            (), (("point", 1, None),), since=2,
        ),
        ElementSpec("scenario/route/polyline/point", "A vertex of the polyline, in world coordinates.",
                    _xy("the vertex"), since=2),
        ElementSpec(
            "scenario/robot",
            "A robot: its properties (any left out take the calibrated default) and its start.",
            (AttributeSpec("name", "text", "-", "the robot's name", default="robot<i> (i from 0)", since=2),
             _num("track_width_m", "m", "distance between the wheels", default=_ROBOT_DOC, since=2, **_POSITIVE),
             _num("wheel_radius_m", "m", "wheel radius", default=_ROBOT_DOC, since=2, **_POSITIVE)),
            (("motor", 0, 1), ("sensors", 0, 1), ("manoeuvres", 0, 1), ("footprint", 0, 1), ("start", 0, 1)),
        ),
        ElementSpec(
            "scenario/robot/motor",
            "Each wheel's third-order motor: K / ((tau_m s + 1)(tau_d s + 1)(tau_e s + 1)).",
            (_num("gain_rad_s_per_duty", "rad/s per duty", "K", default=_ROBOT_DOC, **_POSITIVE),
             _num("tau_m_s", "s", "mechanical time constant", default=_ROBOT_DOC, **_POSITIVE),
             _num("tau_d_s", "s", "drive-train time constant", default=_ROBOT_DOC, **_POSITIVE),
             _num("tau_e_s", "s", "electrical time constant", default=_ROBOT_DOC, **_POSITIVE),
             _num("gain_left_scale", "ratio", "left wheel's K factor", default=_ROBOT_DOC, **_POSITIVE),
             _num("gain_right_scale", "ratio", "right wheel's K factor", default=_ROBOT_DOC, **_POSITIVE),
             _num("dead_band_duty", "duty", "|duty| below which no torque", default=_ROBOT_DOC, minimum=0.0,
                  maximum=1.0, max_open=True),
             _num("saturation_duty", "duty", "largest effective |duty|", default="none", minimum=0.0, maximum=1.0,
                  min_open=True)),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/sensors", "The downward IR array (sensor 0 leftmost).",
            (AttributeSpec("count", "integer", "-", "number of sensors (the reading is 8 bits)", default=_ROBOT_DOC,
                           minimum=8, maximum=8),
             _num("pitch_m", "m", "distance between neighbouring sensors", default=_ROBOT_DOC, **_POSITIVE),
             _num("offset_m", "m", "the row's distance ahead of the axle", default=_ROBOT_DOC),
             _num("threshold", "brightness", "line/ground decision level", default=_ROBOT_DOC, minimum=0.0,
                  maximum=1.0, min_open=True, max_open=True),
             _num("noise_std", "brightness", "Gaussian noise per sample", default=_ROBOT_DOC, **_BRIGHT),
             AttributeSpec("polarity", "choice", "-", "which side of the threshold the line is on",
                           default=_ROBOT_DOC, choices=("bright", "dark"))),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/manoeuvres", "The hand-coded steering table (level k: cruise -/+ delta_k).",
            (_num("cruise_duty", "duty", "both wheels' duty driving straight", default=_ROBOT_DOC, minimum=0.0,
                  maximum=1.0, min_open=True, max_open=True),
             AttributeSpec("deltas_3_duty", "numbers", "duty", "3-manoeuvre mode's differences, growing",
                           default=_ROBOT_DOC, minimum=0.0, maximum=1.0, min_open=True, size=3),
             AttributeSpec("deltas_5_duty", "numbers", "duty", "5-manoeuvre mode's differences, growing",
                           default=_ROBOT_DOC, minimum=0.0, maximum=1.0, min_open=True, size=5)),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/footprint",
            "The body's rectangle for collisions, in the robot's frame (x forward from the axle midpoint).",
            (_num("length_m", "m", "extent along the heading", default="offset + 2 wheel radii", **_POSITIVE),
             _num("width_m", "m", "extent across", default="max(track, array span) + 0.05", **_POSITIVE),
             _num("rear_m", "m", "how far the body reaches behind the axle", default="wheel radius",
                  minimum=0.0)),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/start",
            "Where the robot starts: on the route (progress/offsets) or at an absolute pose (x_m, y_m, "
            "heading_deg, all three; projected onto the route, pivot 'axle'). Not both.",
            (_num("progress_m", "m", "arc length along the route", default="0", minimum=0.0),
             _num("lateral_offset_m", "m", "left of the route (within the off-route bound)", default="0"),
             _num("heading_offset_deg", "deg", "CCW from the route's tangent", default="0"),
             AttributeSpec("pivot", "choice", "-", "what the heading offset turns about", default="sensors",
                           choices=("axle", "sensors")),
             _num("x_m", "m", "absolute pose: x of the axle midpoint", since=2),
             _num("y_m", "m", "absolute pose: y of the axle midpoint", since=2),
             _num("heading_deg", "deg", "absolute pose: heading, CCW from +x", since=2)),
        ),
        ElementSpec("scenario/objects", "Obstacles standing in the scene.",
                    (), (("rectangle", 0, None), ("circle", 0, None)), since=2),
        ElementSpec(
            "scenario/objects/rectangle", "A rectangular obstacle.",
            (AttributeSpec("name", "text", "-", "its name", default="rectangle<i>"), *_xy("the centre"),
             _num("length_m", "m", "extent along the heading", required=True, **_POSITIVE),
             _num("width_m", "m", "extent across the heading", required=True, **_POSITIVE),
             _num("heading_deg", "deg", "direction of the length, CCW from +x", default="0")),
            since=2,
        ),
        ElementSpec(
            "scenario/objects/circle", "A circular obstacle (a post, a cone).",
            (AttributeSpec("name", "text", "-", "its name", default="circle<i>"), *_xy("the centre"),
             _num("radius_m", "m", "radius", required=True, **_POSITIVE)),
            since=2,
        ),
        ElementSpec(
            "scenario/collisions",
            "Which contacts end a robot's episode (robots never see each other's lines either way).",
            (AttributeSpec("robots", "boolean", "-", "robot against robot", default="false"),
             AttributeSpec("objects", "boolean", "-", "robot against obstacle", default="false")),
            since=2,
        ),
    )
}  # fmt: skip


def schema_markdown() -> str:
    """The schema as Markdown tables, one per element (``docs/scenario_schema.md`` embeds it)."""
    lines = []
    for spec in SCHEMA.values():
        since = f" (format 2)" if spec.since == 2 else ""  # noqa: F541
        lines.append(f"### `<{spec.tag}>` — `{spec.path}`{since}\n")
        lines.append(spec.doc + "\n")
        if spec.children:
            kids = ", ".join(
                f"`<{tag}>` {lo}..{'n' if hi is None else hi}" for tag, lo, hi in spec.children
            )
            lines.append(f"Children: {kids}.\n")
        if spec.attributes:
            lines.append("| attribute | unit | required / default | valid | meaning |")
            lines.append("|---|---|---|---|---|")
            for a in spec.attributes:
                need = "**required**" if a.required else (f"default {a.default}" if a.default else "optional")
                if a.since == 2 and spec.since == 1:
                    need += " (format 2)"
                lines.append(f"| `{a.name}` | {a.unit} | {need} | {a.valid()} | {a.doc} |")
            lines.append("")
        else:
            lines.append("No attributes.\n")
    return "\n".join(lines)


# ====================================================================== the model
@dataclass(frozen=True)
class GroundNoise:
    """Static value noise: brightness ``+- amplitude`` interpolated on a ``cell_m`` grid."""

    amplitude: float
    cell_m: float = 0.5
    seed: int = 0


@dataclass(frozen=True)
class Shape:
    """A rectangle (centre, ``length_m`` along ``heading_rad``, ``width_m``) or a circle (centre,
    ``radius_m``): ground patches and obstacles. ``value`` is a patch's brightness (obstacles: 0)."""

    kind: str
    x_m: float
    y_m: float
    length_m: float = 0.0
    width_m: float = 0.0
    heading_rad: float = 0.0
    radius_m: float = 0.0
    name: str = ""
    value: float = 0.0

    def as_rectangle(self) -> tuple[float, float, float, float, float]:
        """``(cx, cy, heading, half_length, half_width)`` (:mod:`linefollow_env.geometry`)."""
        return (self.x_m, self.y_m, self.heading_rad, self.length_m / 2.0, self.width_m / 2.0)


@dataclass(frozen=True)
class Ground:
    """The floor around the line: base brightness, optional noise and patches.

    The simulator today uses ``brightness`` only (via :attr:`Scenario.floor`);
    :meth:`brightness_at` is the reference of what a textured floor looks like.
    """

    brightness: float = GROUND_BRIGHTNESS
    noise: GroundNoise | None = None
    patches: tuple[Shape, ...] = ()

    @property
    def textured(self) -> bool:
        return self.noise is not None or bool(self.patches)

    def brightness_at(self, points_xy: Any) -> Any:
        """Ground brightness (without the line) at points ``(..., 2)``; later patches on top."""
        import numpy as np

        from .geometry import rectangles_overlap_circles

        points = np.asarray(points_xy, dtype=float)
        value = np.full(points.shape[:-1], self.brightness)
        if self.noise is not None:
            value = value + self.noise.amplitude * _value_noise(points, self.noise)
        flat = points.reshape(-1, 2)
        for patch in self.patches:
            if patch.kind == "circle":
                inside = np.hypot(flat[:, 0] - patch.x_m, flat[:, 1] - patch.y_m) <= patch.radius_m
            else:
                dots = np.column_stack([flat, np.zeros(len(flat))])
                inside = rectangles_overlap_circles(np.array([patch.as_rectangle()]), dots)[0]
            value = np.where(inside.reshape(value.shape), patch.value, value)
        return np.clip(value, 0.0, 1.0)


def _value_noise(points: Any, noise: GroundNoise) -> Any:
    """Smooth noise in [-1, 1]: hashed lattice values, bilinearly interpolated (fixed in space)."""
    import numpy as np

    grid = points / noise.cell_m
    base = np.floor(grid)
    frac = grid - base
    ix, iy = base[..., 0].astype(np.int64), base[..., 1].astype(np.int64)

    def lattice(a: Any, b: Any) -> Any:
        h = (a * 73856093) ^ (b * 19349663) ^ (noise.seed * 83492791)
        h = (h ^ (h >> 13)) * 1274126177
        return ((h & 0xFFFF) / 32767.5) - 1.0

    fx, fy = frac[..., 0], frac[..., 1]
    top = lattice(ix, iy) * (1 - fx) + lattice(ix + 1, iy) * fx
    bottom = lattice(ix, iy + 1) * (1 - fx) + lattice(ix + 1, iy + 1) * fx
    return top * (1 - fy) + bottom * fy


@dataclass(frozen=True)
class Footprint:
    """A robot body's rectangle in its own frame: from ``rear_m`` behind the axle midpoint to
    ``length_m - rear_m`` ahead of it, ``width_m`` wide (collisions only)."""

    length_m: float
    width_m: float
    rear_m: float

    @classmethod
    def default(cls, robot: RobotParams) -> Footprint:
        """Covers the wheels and the sensor array."""
        span = (robot.sensors.count - 1) * robot.sensors.pitch_m
        return cls(
            length_m=max(robot.sensors.offset_m, 0.0) + 2.0 * robot.wheel_radius_m,
            width_m=max(robot.track_width_m, span) + 0.05,
            rear_m=robot.wheel_radius_m,
        )

    def rectangle(self, pose: Any) -> Any:
        """Oriented rectangles ``(N, 5)`` of poses ``(N, 3)``."""
        import numpy as np

        pose = np.asarray(pose, dtype=float).reshape(-1, 3)
        ahead = self.length_m / 2.0 - self.rear_m
        cx = pose[:, 0] + ahead * np.cos(pose[:, 2])
        cy = pose[:, 1] + ahead * np.sin(pose[:, 2])
        half = np.full(len(pose), self.length_m / 2.0)
        return np.column_stack([cx, cy, pose[:, 2], half, np.full(len(pose), self.width_m / 2.0)])


@dataclass(frozen=True)
class AbsolutePose:
    """A robot's start as written in a file's absolute form (axle midpoint, heading in rad)."""

    x_m: float
    y_m: float
    heading_rad: float


#: Robot properties a file may set: (element, attribute) -> how to apply it to RobotParams.
_ROBOT_FIELDS: dict[tuple[str, str], tuple[str, str]] = {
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
}


def robot_with_properties(base: RobotParams, properties: Mapping[tuple[str, str], Any]) -> RobotParams:
    """``base`` with file properties ``{(element, attribute): value}`` applied (may raise
    :class:`~linefollow_env.parameters.ParameterError`)."""
    top: dict[str, Any] = {}
    parts: dict[str, dict[str, Any]] = {"motor": {}, "sensors": {}, "manoeuvres": {}}
    taus = list(base.motor.time_constants_s)
    for key, value in properties.items():
        group, name = _ROBOT_FIELDS[key]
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
class Collisions:
    """Which contacts end an episode (both off: robots and objects are ghosts)."""

    robots: bool = False
    objects: bool = False


@dataclass(frozen=True)
class PieceSpec:
    """A route piece as written in a file (file units), kept so saving writes it back as read."""

    tag: str  # "straight", "arc", "corner", "polyline"
    length_m: float = 0.0
    radius_m: float = 0.0
    angle_deg: float = 0.0
    direction: str = "left"
    points: tuple[tuple[float, float], ...] = ()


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
        route_key = (r.name, r.pieces, r.start_xy_m, r.start_heading_rad, r.line_width_m, r.window_m)
        return (self.name, route_key, self.floor, self.robots, self.ground, self.objects, self.collisions,
                self.time_step_s)  # fmt: skip

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.key() == other.key()

    def __hash__(self) -> int:
        return hash((self.name, self.route.pieces, self.time_step_s))


# ====================================================================== parsing
@dataclass
class Node:
    """A parsed element with the line its start tag is on (ElementTree keeps no line numbers)."""

    tag: str
    attrib: dict[str, str]
    line: int
    path: str = ""
    children: list[Node] = field(default_factory=list)
    text: str = ""


class _LineTreeBuilder:
    """Parser target building :class:`Node` trees, reading the expat parser's current line.

    It is driven by defusedxml's :class:`DefusedXMLParser` (the pure-Python XMLParser around
    expat), so the DTD / entity / external-reference guards stay in force.
    """

    def __init__(self) -> None:
        self.parser: Any = None
        self.stack: list[Node] = []
        self.root: Node | None = None

    def start(self, tag: str, attrib: dict[str, str]) -> None:
        line = int(self.parser.parser.CurrentLineNumber) if self.parser is not None else 0
        node = Node(tag, dict(attrib), line)
        if self.stack:
            node.path = f"{self.stack[-1].path}/{tag}"
            self.stack[-1].children.append(node)
        else:
            node.path = tag
            self.root = node
        self.stack.append(node)

    def end(self, tag: str) -> None:
        self.stack.pop()

    def data(self, text: str) -> None:
        if self.stack:
            self.stack[-1].text += text

    def close(self) -> Node | None:
        return self.root


def parse_xml(data: bytes | str, source: str = "<memory>") -> Node:
    """Parse scenario XML into a :class:`Node` tree with line numbers; hostile input is refused."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{len(data)} bytes is larger than the {MAX_FILE_BYTES}-byte limit", source)
    builder = _LineTreeBuilder()
    parser = DefusedXMLParser(target=builder, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    builder.parser = parser
    try:
        parser.feed(data)
        root = parser.close()
    except DefusedXmlException as exc:
        line = getattr(parser.parser, "CurrentLineNumber", None)
        raise ScenarioError(
            f"forbidden XML construct: {type(exc).__name__} (no DTD, entities or external references allowed)",
            source, line, field="DTD",
        ) from None
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise ScenarioError(f"not well-formed XML ({exc})", source, line, field="xml") from None
    if root is None:  # pragma: no cover - expat reports an empty document itself
        raise ScenarioError("empty document", source)
    return root


class _Reader:
    """Validates a :class:`Node` tree against :data:`SCHEMA` and reads typed values from it."""

    def __init__(self, source: str, version: int) -> None:
        self.source = source
        self.version = version

    def error(self, node: Node, message: str, attribute: str = "") -> ScenarioError:
        return ScenarioError(f"<{node.tag}> {message}", self.source, node.line, node.tag, attribute)

    def check(self, node: Node) -> None:
        """Every element and attribute known, counts respected, no stray text (recursively)."""
        spec = SCHEMA.get(node.path)
        if spec is None or spec.since > self.version:
            raise self.error(node, "is not a known element here")  # parent reports it better; fallback
        if node.text.strip():
            raise self.error(node, f"contains text {node.text.strip()[:40]!r}: expected values in attributes only")
        known = {a.name: a for a in spec.attributes if a.since <= self.version}
        for name in node.attrib:
            if name not in known:
                raise self.error(node, self._unknown_attribute(name, known, spec), name)
        for attribute in known.values():
            if attribute.required and attribute.name not in node.attrib:
                message = f"is missing required attribute {attribute.name!r}: expected {attribute.valid()}"
                raise self.error(node, message, attribute.name)
        allowed = {tag: (lo, hi) for tag, lo, hi in spec.children if SCHEMA[f"{spec.path}/{tag}"].since <= self.version}
        counts: dict[str, int] = {}
        for child in node.children:
            if child.tag not in allowed:
                later = f"{spec.path}/{child.tag}" in SCHEMA
                hint = " (it needs format_version 2)" if later and self.version < 2 else ""
                raise ScenarioError(
                    f"<{node.tag}> has unknown element <{child.tag}>{hint}; allowed: {sorted(allowed)}",
                    self.source, child.line, child.tag, child.tag,
                )
            counts[child.tag] = counts.get(child.tag, 0) + 1
        for tag, (lo, hi) in allowed.items():
            n = counts.get(tag, 0)
            if n < lo or (hi is not None and n > hi):
                want = f"exactly {lo}" if lo == hi else (f"at least {lo}" if hi is None else f"at most {hi}")
                raise self.error(node, f"needs {want} <{tag}>, found {n}", tag)
        for child in node.children:
            self.check(child)

    def _unknown_attribute(self, name: str, known: dict[str, AttributeSpec], spec: ElementSpec) -> str:
        stem, _, unit = name.rpartition("_")
        for other in known:
            other_stem, _, other_unit = other.rpartition("_")
            if stem and stem == other_stem and unit != other_unit:
                return (
                    f"has attribute {name!r} in the wrong unit: this format takes {other!r} "
                    f"({known[other].unit}); allowed: {sorted(known)}"
                )
        later = spec.attribute(name)
        hint = " (it needs format_version 2)" if later is not None else ""
        return f"has unknown attribute {name!r}{hint}; allowed: {sorted(known)}"

    def value(self, node: Node, name: str, default: Any = None) -> Any:
        """The typed, range-checked value of an attribute (``default`` when absent)."""
        spec = SCHEMA[node.path].attribute(name)
        assert spec is not None, f"{node.path}@{name} not in SCHEMA"
        text = node.attrib.get(name)
        if text is None:
            return default
        shown = f"{name}={text!r}"
        if spec.kind == "text":
            return text
        if spec.kind == "choice":
            if text not in spec.choices:
                raise self.error(node, f"{shown} is invalid: expected {spec.valid()}", name)
            return text
        if spec.kind == "boolean":
            if text not in ("true", "false"):
                raise self.error(node, f"{shown} is invalid: expected {spec.valid()}", name)
            return text == "true"
        if spec.kind == "integer":
            if not _INTEGER.fullmatch(text.strip()):
                raise self.error(node, f"{shown} is invalid: expected {spec.valid()}", name)
            number: Any = int(text)
            if not spec.in_range(number):
                raise self.error(node, f"{shown} is out of range: expected {spec.valid()}", name)
            return number
        parts = text.split() if spec.kind == "numbers" else [text.strip()]
        if len(parts) != spec.size:
            raise self.error(node, f"{shown} is invalid: expected {spec.valid()} separated by spaces", name)
        values = []
        for part in parts:
            # float() alone would also take "1_000", "nan" and "inf".
            if not _DECIMAL.fullmatch(part):
                raise self.error(
                    node, f"{shown} is invalid: expected {spec.valid()} (finite decimal, e.g. 12.5 or -3e-2)", name
                )
            number = float(part)
            if not math.isfinite(number):  # e.g. 1e999
                raise self.error(node, f"{shown} is invalid: expected a finite number ({spec.valid()})", name)
            if not spec.in_range(number):
                unit = f" ({spec.unit})" if spec.unit not in ("-", "") else ""
                raise self.error(node, f"{shown} is out of range: expected {spec.valid()}{unit}", name)
            values.append(number)
        return tuple(values) if spec.kind == "numbers" else values[0]


def _children(node: Node, tag: str) -> Iterator[Node]:
    return (child for child in node.children if child.tag == tag)


def _child(node: Node, tag: str) -> Node | None:
    return next(_children(node, tag), None)


def _signed(angle_deg: float, direction: str) -> float:
    return math.radians(angle_deg) * (1.0 if direction == "left" else -1.0)


def route_from_spec(
    specs: tuple[PieceSpec, ...] | list[PieceSpec],
    start_xy_m: tuple[float, float],
    start_heading_deg: float,
    line_width_m: float,
    name: str,
) -> Route:
    """The :class:`Route` of pieces as written in a file (polylines become corners + straights)."""
    pieces: list[Piece] = []
    x, y = start_xy_m
    heading = math.radians(start_heading_deg)
    for spec in specs:
        if spec.tag == "straight":
            pieces.append(Straight(spec.length_m))
        elif spec.tag == "arc":
            pieces.append(Arc(spec.radius_m, _signed(spec.angle_deg, spec.direction)))
        elif spec.tag == "corner":
            pieces.append(Arc(0.0, _signed(spec.angle_deg, spec.direction)))
        else:  # polyline
            for px, py in spec.points:
                length = math.hypot(px - x, py - y)
                if length < 1e-6:
                    raise RouteError(f"polyline point ({px}, {py}) repeats the previous point: expected a new point")
                direction = math.atan2(py - y, px - x)
                turn = (direction - heading + math.pi) % (2 * math.pi) - math.pi
                if abs(turn) > 1e-12:
                    if abs(abs(turn) - math.pi) < 1e-9:
                        raise RouteError(f"polyline point ({px}, {py}) turns back by 180 deg: expected less")
                    pieces.append(Arc(0.0, turn))
                pieces.append(Straight(length))
                x, y, heading = px, py, direction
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
    return Route(pieces, start_xy_m, math.radians(start_heading_deg), line_width_m=line_width_m, name=name,
                 window_m=ROUTE_WINDOW_M)  # fmt: skip


def _parse_route(reader: _Reader, node: Node, name: str) -> tuple[Route, tuple[PieceSpec, ...], list[Node]]:
    if node.children[0].tag != "start":
        raise reader.error(node.children[0], "comes before <start>: expected <route> to begin with <start>", "start")
    start = node.children[0]
    pieces = node.children[1:]
    if not pieces:
        raise reader.error(node, "has no pieces: expected a <straight>, <arc> or <polyline>", "straight")
    specs: list[PieceSpec] = []
    for child in pieces:
        v = reader.value
        if child.tag == "straight":
            specs.append(PieceSpec("straight", length_m=v(child, "length_m")))
        elif child.tag == "arc":
            specs.append(PieceSpec("arc", radius_m=v(child, "radius_m"), angle_deg=v(child, "angle_deg"),
                                   direction=v(child, "direction")))  # fmt: skip
        elif child.tag == "corner":
            specs.append(PieceSpec("corner", angle_deg=v(child, "angle_deg"), direction=v(child, "direction")))
        else:
            points = tuple((v(p, "x_m"), v(p, "y_m")) for p in _children(child, "point"))
            specs.append(PieceSpec("polyline", points=points))
    xy = (reader.value(start, "x_m"), reader.value(start, "y_m"))
    heading = reader.value(start, "heading_deg")
    width = reader.value(node, "line_width_m", LINE_WIDTH_M)
    try:
        route = route_from_spec(specs, xy, heading, width, name)
    except RouteError as exc:
        # Name the piece: find which one by building prefixes (errors are rare; cost is fine).
        for count in range(1, len(specs) + 1):
            try:
                route_from_spec(specs[:count], xy, heading, width, name)
            except RouteError:
                raise reader.error(pieces[count - 1], f"makes an invalid route: {exc}", pieces[count - 1].tag) from None
        raise reader.error(node, f"is invalid: {exc}") from None
    return route, tuple(specs), pieces


def _piece_nodes_by_s(route: Route, specs: tuple[PieceSpec, ...], nodes: list[Node]) -> list[tuple[float, float, Node]]:
    """Arc-length ranges of each written piece (a polyline's whole range maps to its element)."""
    from .geometry import piece_bounds

    bounds = piece_bounds(route)
    ranges = []
    index = 0
    for spec, node in zip(specs, nodes, strict=True):
        count = _polyline_piece_count(route, index, spec) if spec.tag == "polyline" else 1
        first, last = bounds[index], bounds[index + count - 1]
        ranges.append((first[0], last[1], node))
        index += count
    return ranges


def _polyline_piece_count(route: Route, index: int, spec: PieceSpec) -> int:
    """How many route pieces (corners + straights) polyline ``spec`` became, starting at ``index``."""
    count = 0
    straights = 0
    while straights < len(spec.points):
        if isinstance(route.pieces[index + count], Straight):
            straights += 1
        count += 1
    return count


def _node_at(ranges: list[tuple[float, float, Node]], s: float) -> Node:
    for lo, hi, node in ranges:
        if lo <= s <= hi and hi > lo:
            return node
    return ranges[-1][2]


def _check_route_geometry(reader: _Reader, route: Route, specs: tuple[PieceSpec, ...], nodes: list[Node],
                          route_node: Node) -> None:  # fmt: skip
    clearance = route.line_width_m + CLEARANCE_MARGIN_M
    contacts = route_self_contacts(route, clearance)
    if not contacts:
        return
    contact = contacts[0]
    ranges = _piece_nodes_by_s(route, specs, nodes)
    first, second = _node_at(ranges, contact.s1), _node_at(ranges, contact.s2)
    raise ScenarioError(
        f"<{second.tag}> makes the route cross or touch itself: at arc length {contact.s2:.3f} m (this piece) it comes "
        f"within {contact.distance_m:.3f} m of its own line at {contact.s1:.3f} m (<{first.tag}> on line "
        f"{first.line}), near ({contact.xy_m[0]:.2f}, {contact.xy_m[1]:.2f}); expected parts more than "
        f"{4 * clearance:g} m apart along the route to stay >= line_width_m + {CLEARANCE_MARGIN_M:g} = "
        f"{clearance:g} m apart (only tangential rejoins at piece joints, like Route-4's circle, may touch)",
        reader.source, second.line, second.tag, "route",
    )


def _parse_robot(reader: _Reader, node: Node, index: int, route: Route, floor: Floor,
                 base: RobotParams) -> ScenarioRobot:  # fmt: skip
    name = reader.value(node, "name", f"robot{index}")
    properties: dict[tuple[str, str], Any] = {}
    element_of: dict[tuple[str, str], Node] = {}
    for key in _ROBOT_FIELDS:
        element = node if key[0] == "robot" else _child(node, key[0])
        if element is not None and key[1] in element.attrib:
            properties[key] = reader.value(element, key[1])
            element_of[key] = element
    try:
        params = robot_with_properties(base, properties)
    except ParameterError as exc:
        # Name the element whose attribute the parameter came from.
        key = next((k for k in properties if _ROBOT_FIELDS[k][1].split("[")[0] in str(exc)), None)
        culprit = node if key is None else element_of[key]
        field_name = "" if key is None else key[1]
        raise reader.error(culprit, f"{field_name} of robot {name!r} is invalid: {exc}", field_name) from None
    footprint = None
    fp = _child(node, "footprint")
    if fp is not None:
        default = Footprint.default(params)
        footprint = Footprint(
            reader.value(fp, "length_m", default.length_m),
            reader.value(fp, "width_m", default.width_m),
            reader.value(fp, "rear_m", default.rear_m),
        )
        if footprint.rear_m >= footprint.length_m:
            raise reader.error(fp, f"rear_m={footprint.rear_m} is invalid: expected < length_m={footprint.length_m}",
                               "rear_m")  # fmt: skip
    # The floor must be readable by this robot's sensors.
    sensors_node = _child(node, "sensors") or node
    try:
        BatchSimulator._check_floor(_FloorCheck(params), floor)  # type: ignore[arg-type]
    except ValueError as exc:
        raise reader.error(sensors_node, f"polarity of robot {name!r} cannot see this route's line: {exc}; expected "
                           "a polarity and threshold that separate line and ground", "polarity") from None
    start, pose = _parse_start(reader, node, name, route, params)
    return ScenarioRobot(name, params, start, pose, tuple(properties.items()), footprint)


class _FloorCheck:
    """Just enough of a simulator for :meth:`BatchSimulator._check_floor` (one rule, one place)."""

    def __init__(self, robot: RobotParams) -> None:
        self.robot = robot


def _parse_start(reader: _Reader, robot_node: Node, name: str, route: Route,
                 params: RobotParams) -> tuple[StartPose, AbsolutePose | None]:  # fmt: skip
    node = _child(robot_node, "start")
    if node is None:
        return StartPose(), None
    bound = EpisodeParams().off_route_lateral_m
    absolute = [a for a in ("x_m", "y_m", "heading_deg") if a in node.attrib]
    relative = [a for a in ("progress_m", "lateral_offset_m", "heading_offset_deg", "pivot") if a in node.attrib]
    if absolute and relative:
        raise reader.error(node, f"mixes an absolute pose {absolute} with a route-relative one {relative}: expected "
                           "one form",
                           absolute[0])  # fmt: skip
    pose = None
    if absolute:
        missing = sorted({"x_m", "y_m", "heading_deg"} - set(absolute))
        if missing:
            raise reader.error(node, f"absolute start is missing {missing}: expected x_m, y_m and heading_deg",
                               missing[0])
        pose = AbsolutePose(reader.value(node, "x_m"), reader.value(node, "y_m"),
                            math.radians(reader.value(node, "heading_deg")))  # fmt: skip
        projection = route.project_global([pose.x_m, pose.y_m])
        progress = float(projection.progress_m)
        lateral = float(projection.lateral_m)
        if progress >= route.total_length_m:
            raise reader.error(node, f"(x_m, y_m) = ({pose.x_m}, {pose.y_m}) projects onto the route's end: expected "
                               f"a point beside the route before its end ({route.total_length_m:g} m)",
                               "x_m")  # fmt: skip
        if abs(lateral) > bound:
            raise reader.error(node, f"(x_m, y_m) = ({pose.x_m}, {pose.y_m}) is {abs(lateral):.3f} m off the route: "
                               f"expected within the off-route bound {bound:g} m", "x_m")  # fmt: skip
        heading = (pose.heading_rad - float(projection.tangent_rad) + math.pi) % (2 * math.pi) - math.pi
        return StartPose(progress, lateral, heading, "axle"), pose
    progress = reader.value(node, "progress_m", 0.0)
    if not progress < route.total_length_m:
        raise reader.error(node, f"progress_m={progress:g} is off the route: expected [0, {route.total_length_m:g}) m",
                           "progress_m")  # fmt: skip
    lateral = reader.value(node, "lateral_offset_m", 0.0)
    if abs(lateral) > bound:
        raise reader.error(node, f"lateral_offset_m={lateral:g} is off the route: expected |offset| <= {bound:g} m "
                           "(the env's off-route bound)", "lateral_offset_m")  # fmt: skip
    start = StartPose(progress, lateral, math.radians(reader.value(node, "heading_offset_deg", 0.0)),
                      reader.value(node, "pivot", "sensors"))  # fmt: skip
    return start, None


def _parse_shape(reader: _Reader, node: Node, index: int, obstacle: bool) -> Shape:
    v = reader.value
    name = v(node, "name", f"{node.tag}{index}") if obstacle else ""
    value = 0.0 if obstacle else v(node, "brightness")
    if node.tag == "circle":
        return Shape("circle", v(node, "x_m"), v(node, "y_m"), radius_m=v(node, "radius_m"), name=name, value=value)
    return Shape("rectangle", v(node, "x_m"), v(node, "y_m"), length_m=v(node, "length_m"), width_m=v(node, "width_m"),
                 heading_rad=math.radians(v(node, "heading_deg", 0.0)), name=name, value=value)  # fmt: skip


def parse_scenario(data: bytes | str, source: str = "<memory>", robot: RobotParams | None = None) -> Scenario:
    """Build a validated :class:`Scenario` from XML text (see :func:`load_scenario`).

    ``robot`` is the base the robots' properties apply to (default: :func:`default_robot`).
    """
    root = parse_xml(data, source)
    if root.tag != "scenario":
        raise ScenarioError(f"the root element must be <scenario>, not <{root.tag}>", source, root.line, root.tag,
                            "scenario")  # fmt: skip
    version_text = root.attrib.get("format_version")
    if version_text not in READABLE_VERSIONS:
        raise ScenarioError(
            f"<scenario format_version={version_text!r}> is invalid: expected one of {list(READABLE_VERSIONS)}",
            source, root.line, "scenario", "format_version",
        )
    reader = _Reader(source, int(version_text))
    reader.check(root)
    name = reader.value(root, "name") or Path(source).stem
    route_node = _child(root, "route")
    assert route_node is not None
    route, specs, piece_nodes = _parse_route(reader, route_node, name)
    _check_route_geometry(reader, route, specs, piece_nodes, route_node)
    ground_node = _child(root, "ground")
    ground_brightness = GROUND_BRIGHTNESS if ground_node is None else reader.value(ground_node, "brightness",
                                                                                   GROUND_BRIGHTNESS)
    noise = None
    patches: list[Shape] = []
    if ground_node is not None:
        noise_node = _child(ground_node, "noise")
        if noise_node is not None:
            noise = GroundNoise(reader.value(noise_node, "amplitude"), reader.value(noise_node, "cell_m", 0.5),
                                reader.value(noise_node, "seed", 0))  # fmt: skip
        patches = [_parse_shape(reader, c, i, False) for i, c in enumerate(ground_node.children) if c.tag != "noise"]
    floor = Floor(reader.value(route_node, "line_brightness", LINE_BRIGHTNESS), ground_brightness)
    if floor.line_brightness == floor.ground_brightness:
        raise reader.error(route_node, f"line_brightness={floor.line_brightness} equals the ground's: the line "
                           "cannot be seen; expected a brightness on the other side of the sensors' threshold",
                           "line_brightness")  # fmt: skip
    base = robot or default_robot()
    robot_nodes = list(_children(root, "robot"))
    robots = tuple(_parse_robot(reader, n, i, route, floor, base) for i, n in enumerate(robot_nodes))
    names = [r.name for r in robots]
    for i, r in enumerate(robots):
        if names.index(r.name) != i:
            raise reader.error(robot_nodes[i], f"name={r.name!r} is already used by another robot: expected a unique "
                               "name", "name")  # fmt: skip
    if not robots:  # one default robot at the route's start
        robots = (ScenarioRobot(params=base),)
    for r in robots:
        width = route.line_width_m
        pitch = r.params.sensors.pitch_m
        if width < pitch:
            raise ScenarioError(
                f"<route> line_width_m={width:g} is narrower than robot {r.name!r}'s sensor pitch {pitch:g} m: "
                f"the line would fall between sensors; expected line_width_m >= {pitch:g}",
                source, route_node.line, "route", "line_width_m",
            )
        if width >= 2 * pitch:
            warnings.warn(
                f"{source}, line {route_node.line}: line_width_m={width:g} is at least two sensor pitches of robot "
                f"{r.name!r} ({pitch:g} m): three sensors can see the line at once (the paper assumes at most two)",
                stacklevel=3,
            )
    objects_node = _child(root, "objects")
    objects = () if objects_node is None else tuple(
        _parse_shape(reader, c, i, True) for i, c in enumerate(objects_node.children)
    )
    collisions_node = _child(root, "collisions")
    collisions = Collisions() if collisions_node is None else Collisions(
        reader.value(collisions_node, "robots", False), reader.value(collisions_node, "objects", False)
    )
    simulation = _child(root, "simulation")
    time_step = TIME_STEP_S if simulation is None else reader.value(simulation, "time_step_s", TIME_STEP_S)
    scenario = Scenario(
        name, route, robots[0].start, floor, source, robots,
        Ground(ground_brightness, noise, tuple(patches)), objects, collisions, time_step, specs,
    )
    _check_start_overlaps(reader, scenario, robot_nodes, objects_node)
    return scenario


def _check_start_overlaps(reader: _Reader, scenario: Scenario, robot_nodes: list[Node],
                          objects_node: Node | None) -> None:  # fmt: skip
    """With collisions on, no robot may start touching an obstacle or another robot."""
    if not (scenario.collisions.objects or scenario.collisions.robots) or not robot_nodes:
        return
    import numpy as np

    from .geometry import rectangles_overlap, rectangles_overlap_circles

    rects = np.concatenate([start_rectangle(scenario, i) for i in range(len(scenario.robots))])
    if scenario.collisions.objects and scenario.objects:
        hits = obstacle_hits(rects, scenario.objects)
        for i, j in zip(*np.nonzero(hits), strict=True):
            obstacle = scenario.objects[j]
            node = robot_nodes[i]
            line = objects_node.children[j].line if objects_node is not None else "?"
            raise reader.error(_child(node, "start") or node, f"of robot {scenario.robots[i].name!r} starts touching "
                               f"obstacle {obstacle.name!r} (line {line}): expected a start clear of every obstacle",
                               "start")  # fmt: skip
    if scenario.collisions.robots:
        overlap = rectangles_overlap(rects, rects)
        np.fill_diagonal(overlap, False)
        for i, j in zip(*np.nonzero(np.triu(overlap)), strict=True):
            node = robot_nodes[j]
            raise reader.error(_child(node, "start") or node, f"of robot {scenario.robots[j].name!r} starts touching "
                               f"robot {scenario.robots[i].name!r}: expected starts that do not overlap", "start")
    del rectangles_overlap_circles


def start_rectangle(scenario: Scenario, index: int) -> Any:
    """Footprint rectangle ``(1, 5)`` of robot ``index`` at its start pose."""
    robot = scenario.robots[index]
    sim = BatchSimulator(scenario.route, robot.params, 1, scenario.floor)
    return robot.body.rectangle(sim.start_pose(robot.start, scenario.route))


def obstacle_hits(rects: Any, objects: tuple[Shape, ...]) -> Any:
    """``(N, M)`` bool: robot rectangles ``(N, 5)`` against obstacles."""
    import numpy as np

    from .geometry import rectangles_overlap, rectangles_overlap_circles

    hits = np.zeros((len(rects), len(objects)), dtype=bool)
    circles = [i for i, o in enumerate(objects) if o.kind == "circle"]
    boxes = [i for i, o in enumerate(objects) if o.kind == "rectangle"]
    if circles:
        hits[:, circles] = rectangles_overlap_circles(
            rects, np.array([(objects[i].x_m, objects[i].y_m, objects[i].radius_m) for i in circles])
        )
    if boxes:
        hits[:, boxes] = rectangles_overlap(rects, np.array([objects[i].as_rectangle() for i in boxes]))
    return hits


def _read_bounded(path: Path) -> bytes:
    """The file's bytes, refusing more than :data:`MAX_FILE_BYTES` without reading them all."""
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file ({exc.strerror})", str(path)) from None
    if len(data) > MAX_FILE_BYTES:
        size = path.stat().st_size if path.is_file() else len(data)
        raise ScenarioError(f"{size} bytes is larger than the {MAX_FILE_BYTES}-byte limit", str(path))
    return data


def load_scenario(path: str | Path, robot: RobotParams | None = None) -> Scenario:
    """Load and validate a scenario XML file (format 1 or 2); any fault is a :class:`ScenarioError`."""
    path = Path(path)
    return parse_scenario(_read_bounded(path), str(path), robot)


# ====================================================================== saving
def _degrees_text(angle_rad: float) -> str:
    """Degrees text that reads back (via ``math.radians``) as exactly ``angle_rad`` if possible."""
    guess = math.degrees(angle_rad)
    candidate = guess
    for _ in range(8):
        if math.radians(candidate) == angle_rad:
            return _fmt(candidate)
        candidate = math.nextafter(candidate, math.inf if math.radians(candidate) < angle_rad else -math.inf)
    return _fmt(guess)


def _spec_of(route: Route) -> tuple[PieceSpec, ...]:
    specs = []
    for piece in route.pieces:
        if isinstance(piece, Straight):
            specs.append(PieceSpec("straight", length_m=piece.length_m))
        else:
            direction = "left" if piece.angle_rad > 0 else "right"
            degrees = float(_degrees_text(abs(piece.angle_rad)))
            tag = "corner" if piece.radius_m == 0 else "arc"
            specs.append(PieceSpec(tag, radius_m=piece.radius_m, angle_deg=degrees, direction=direction))
    return tuple(specs)


def _attrs(pairs: list[tuple[str, Any]]) -> str:
    out = []
    for name, value in pairs:
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            text = str(value) if isinstance(value, int) else _fmt(value)
        elif isinstance(value, tuple):
            text = " ".join(_fmt(v) for v in value)
        else:
            text = str(value)
        out.append(f" {name}={quoteattr(text)}")
    return "".join(out)


def scenario_to_xml(scenario: Scenario) -> str:
    """The format-2 XML text of a scenario."""
    s = scenario
    r = s.route
    lines = ['<?xml version="1.0" encoding="utf-8"?>', f"<scenario{_attrs([('name', s.name)])} format_version=\"2\">"]
    lines.append(f"  <simulation{_attrs([('time_step_s', s.time_step_s)])}/>")
    ground = s.ground or Ground(s.floor.ground_brightness)
    head = f"  <ground{_attrs([('brightness', ground.brightness)])}"
    if not ground.textured:
        lines.append(head + "/>")
    else:
        lines.append(head + ">")
        if ground.noise is not None:
            n = ground.noise
            lines.append(f"    <noise{_attrs([('amplitude', n.amplitude), ('cell_m', n.cell_m), ('seed', n.seed)])}/>")
        for p in ground.patches:
            lines.append("    " + _shape_xml(p, obstacle=False))
        lines.append("  </ground>")
    lines.append(f"  <route{_attrs([('line_width_m', r.line_width_m), ('line_brightness', s.floor.line_brightness)])}>")
    x, y = r.start_xy_m
    heading = float(_degrees_text(r.start_heading_rad))
    lines.append(f"    <start{_attrs([('x_m', x), ('y_m', y), ('heading_deg', heading)])}/>")
    for spec in s.route_spec or _spec_of(r):
        if spec.tag == "straight":
            lines.append(f"    <straight{_attrs([('length_m', spec.length_m)])}/>")
        elif spec.tag == "arc":
            pairs = [("radius_m", spec.radius_m), ("angle_deg", spec.angle_deg), ("direction", spec.direction)]
            lines.append(f"    <arc{_attrs(pairs)}/>")
        elif spec.tag == "corner":
            lines.append(f"    <corner{_attrs([('angle_deg', spec.angle_deg), ('direction', spec.direction)])}/>")
        else:
            lines.append("    <polyline>")
            lines.extend(f"      <point{_attrs([('x_m', px), ('y_m', py)])}/>" for px, py in spec.points)
            lines.append("    </polyline>")
    lines.append("  </route>")
    for robot in s.robots:
        props = dict(robot.properties)
        top = [("name", robot.name)] + [(k[1], v) for k, v in props.items() if k[0] == "robot"]
        lines.append(f"    <robot{_attrs(top)}>".replace("    <robot", "  <robot"))
        for element in ("motor", "sensors", "manoeuvres"):
            pairs = [(k[1], v) for k, v in props.items() if k[0] == element]
            if pairs:
                lines.append(f"    <{element}{_attrs(pairs)}/>")
        if robot.footprint is not None:
            f = robot.footprint
            pairs = [("length_m", f.length_m), ("width_m", f.width_m), ("rear_m", f.rear_m)]
            lines.append(f"    <footprint{_attrs(pairs)}/>")
        if robot.pose is not None:
            p = robot.pose
            pairs = [("x_m", p.x_m), ("y_m", p.y_m), ("heading_deg", float(_degrees_text(p.heading_rad)))]
        else:
            st = robot.start
            offset = float(_degrees_text(st.heading_offset_rad))
            pairs = [("progress_m", st.progress_m), ("lateral_offset_m", st.lateral_offset_m),
                     ("heading_offset_deg", offset), ("pivot", st.pivot)]  # fmt: skip
        lines.append(f"    <start{_attrs(pairs)}/>")
        lines.append("  </robot>")
    if s.objects:
        lines.append("  <objects>")
        lines.extend("    " + _shape_xml(o, obstacle=True) for o in s.objects)
        lines.append("  </objects>")
    c = s.collisions
    lines.append(f"  <collisions{_attrs([('robots', c.robots), ('objects', c.objects)])}/>")
    lines.append("</scenario>")
    return "\n".join(lines) + "\n"


def _shape_xml(shape: Shape, obstacle: bool) -> str:
    pairs: list[tuple[str, Any]] = [("name", shape.name)] if obstacle else []
    pairs += [("x_m", shape.x_m), ("y_m", shape.y_m)]
    if shape.kind == "circle":
        pairs.append(("radius_m", shape.radius_m))
    else:
        pairs += [("length_m", shape.length_m), ("width_m", shape.width_m),
                  ("heading_deg", float(_degrees_text(shape.heading_rad)))]  # fmt: skip
    if not obstacle:
        pairs.append(("brightness", shape.value))
    return f"<{shape.kind}{_attrs(pairs)}/>"


def save_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write ``scenario`` as a format-2 file; ``load_scenario(path) == scenario`` (see :class:`Scenario`)."""
    path = Path(path)
    path.write_text(scenario_to_xml(scenario), encoding="utf-8")
    return path


# ====================================================================== lookup
def paper_route_path(name: str) -> Path:
    """Path of a shipped paper scenario (``'route1'`` .. ``'route4'``)."""
    if name not in PAPER_ROUTES:
        raise ScenarioError(f"unknown route {name!r}: expected one of {list(PAPER_ROUTES)} or a path to a file")
    return Path(str(resources.files("linefollow_env.routes").joinpath(f"{name}.xml")))


def example_path(name: str) -> Path:
    """Path of any shipped scenario file by stem (``'route3'``, ``'two_robots'``)."""
    path = Path(str(resources.files("linefollow_env.routes").joinpath(f"{name}.xml")))
    if not path.is_file():
        raise ScenarioError(f"no shipped scenario {name!r}")
    return path


def resolve_scenario(route: str | Path | Scenario) -> Scenario:
    """A scenario from a paper route's name, a file path or a :class:`Scenario`."""
    if isinstance(route, Scenario):
        return route
    if isinstance(route, str) and route in PAPER_ROUTES:
        return load_scenario(paper_route_path(route))
    if isinstance(route, (str, Path)):
        return load_scenario(route)
    raise ScenarioError(f"route={route!r} is invalid: expected one of {list(PAPER_ROUTES)}, a path or a Scenario")


__all__ = [
    "FORMAT_VERSION",
    "MAX_FILE_BYTES",
    "PAPER_ROUTES",
    "SCHEMA",
    "AbsolutePose",
    "Collisions",
    "Footprint",
    "Ground",
    "GroundNoise",
    "Scenario",
    "ScenarioError",
    "ScenarioRobot",
    "Shape",
    "load_scenario",
    "parse_scenario",
    "save_scenario",
    "schema_markdown",
]
