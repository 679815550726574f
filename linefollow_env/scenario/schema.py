"""The scenario file's schema, written once: every element, its attributes, units, defaults and
valid ranges.

The reader (:mod:`.reader`) validates files against :data:`SCHEMA`, and ``docs/scenario_schema.md``
embeds the tables :func:`schema_markdown` generates from it (a test keeps the two equal).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..parameters import GAP_MAX_M, GROUND_BRIGHTNESS, LINE_BRIGHTNESS, LINE_WIDTH_M, MAX_LATENCY_STEPS, TIME_STEP_S
from .limits import (
    MAX_COORDINATE_M,
    MAX_GROUND_PATCHES,
    MAX_HEADING_DEG,
    MAX_LINE_WIDTH_M,
    MAX_NOISE_SEED,
    MAX_OBJECTS,
    MAX_RADIUS_M,
    MAX_ROBOTS,
    MAX_ROUTE_LENGTH_M,
    MAX_ROUTE_PARTS,
    MAX_SIZE_M,
    MAX_TIME_STEP_S,
    MIN_NOISE_CELL_M,
    MIN_TIME_STEP_S,
    _n,
    limits_markdown,
    number_text,
)

FORMAT_VERSION = "2"
READABLE_VERSIONS = ("1", "2")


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
            return f"{what} = {number_text(self.minimum)}"
        lo = "" if self.minimum is None else f"{'(' if self.min_open else '['}{number_text(self.minimum)}"
        hi = "" if self.maximum is None else f"{number_text(self.maximum)}{')' if self.max_open else ']'}"
        if lo and hi:
            return f"{what} in {lo}, {hi}"
        if lo:
            return f"{what} {'>' if self.min_open else '>='} {number_text(self.minimum)}"
        if hi:
            return f"{what} {'<' if self.max_open else '<='} {number_text(self.maximum)}"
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
    #: At most this many children of these tags together (a size limit), or None.
    group_limit: tuple[tuple[str, ...], int] | None = None

    @property
    def tag(self) -> str:
        return self.path.rsplit("/", 1)[-1]

    def attribute(self, name: str) -> AttributeSpec | None:
        return next((a for a in self.attributes if a.name == name), None)


def _num(name: str, unit: str, doc: str, **kw: Any) -> AttributeSpec:
    return AttributeSpec(name, "number", unit, doc, **kw)


_COORDINATE = {"minimum": -MAX_COORDINATE_M, "maximum": MAX_COORDINATE_M}
_HEADING = {"minimum": -MAX_HEADING_DEG, "maximum": MAX_HEADING_DEG}


def _xy(what: str) -> tuple[AttributeSpec, AttributeSpec]:
    return (
        _num("x_m", "m", f"x of {what}", required=True, **_COORDINATE),
        _num("y_m", "m", f"y of {what}", required=True, **_COORDINATE),
    )


_BRIGHT = {"minimum": 0.0, "maximum": 1.0}
_POSITIVE = {"minimum": 0.0, "min_open": True}
_SIZE = {"minimum": 0.0, "min_open": True, "maximum": MAX_SIZE_M}
_ROBOT_DOC = "from ``robot_default.json`` (the calibrated robot)"

SCHEMA: dict[str, ElementSpec] = {
    spec.path: spec
    for spec in (
        ElementSpec(
            "scenario",
            "The root: one scene.",
            (
                AttributeSpec(
                    "format_version", "choice", "-", "format of the file", required=True, choices=READABLE_VERSIONS
                ),
                AttributeSpec("name", "text", "-", "the scenario's name", default="the file's stem"),
            ),
            (
                ("simulation", 0, 1),
                ("ground", 0, 1),
                ("route", 1, 1),
                ("robot", 0, MAX_ROBOTS),
                ("objects", 0, 1),
                ("collisions", 0, 1),
            ),
        ),
        ElementSpec(
            "scenario/simulation",
            "How the scene is advanced.",
            (
                _num(
                    "time_step_s",
                    "s",
                    "the simulation step (the paper: 20 ms)",
                    default=number_text(TIME_STEP_S),
                    minimum=MIN_TIME_STEP_S,
                    maximum=MAX_TIME_STEP_S,
                ),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/ground",
            "The floor around the line; optionally textured (noise, patches).",
            (
                _num(
                    "brightness", "brightness", "0 black .. 1 white", default=number_text(GROUND_BRIGHTNESS), **_BRIGHT
                ),
            ),
            (("noise", 0, 1), ("rectangle", 0, None), ("circle", 0, None)),
            group_limit=(("rectangle", "circle"), MAX_GROUND_PATCHES),
        ),
        ElementSpec(
            "scenario/ground/noise",
            "Static brightness noise of the ground: value noise on a square grid, fixed in space.",
            (
                _num(
                    "amplitude", "brightness", "largest deviation from the ground brightness", required=True, **_BRIGHT
                ),
                _num(
                    "cell_m",
                    "m",
                    "grid spacing of the noise",
                    default="0.5",
                    minimum=MIN_NOISE_CELL_M,
                    maximum=MAX_SIZE_M,
                ),
                AttributeSpec(
                    "seed", "integer", "-", "seed of the noise pattern", default="0", minimum=0, maximum=MAX_NOISE_SEED
                ),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/ground/rectangle",
            "A rectangular patch of other brightness (painted over the ground).",
            (
                *_xy("the centre"),
                _num("length_m", "m", "extent along the heading", required=True, **_SIZE),
                _num("width_m", "m", "extent across the heading", required=True, **_SIZE),
                _num("heading_deg", "deg", "direction of the length, CCW from +x", default="0", **_HEADING),
                _num("brightness", "brightness", "the patch's brightness", required=True, **_BRIGHT),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/ground/circle",
            "A circular patch of other brightness.",
            (
                *_xy("the centre"),
                _num("radius_m", "m", "radius", required=True, **_SIZE),
                _num("brightness", "brightness", "the patch's brightness", required=True, **_BRIGHT),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/route",
            f"The line: a start pose, then pieces in order (at least one straight, arc or polyline; at most "
            f"{_n(MAX_ROUTE_PARTS)} pieces, polyline points and gaps together, at most "
            f"{_n(MAX_ROUTE_LENGTH_M)} m long).",
            (
                _num(
                    "line_width_m",
                    "m",
                    "width of the line",
                    default=number_text(LINE_WIDTH_M),
                    minimum=0.0,
                    min_open=True,
                    maximum=MAX_LINE_WIDTH_M,
                ),
                _num(
                    "line_brightness",
                    "brightness",
                    "the line's brightness",
                    default=number_text(LINE_BRIGHTNESS),
                    **_BRIGHT,
                ),
            ),
            (("start", 1, 1), ("straight", 0, None), ("arc", 0, None), ("corner", 0, None), ("polyline", 0, None)),
        ),
        ElementSpec(
            "scenario/route/start",
            "Where the line begins (first child of <route>).",
            (
                *_xy("the line's first point"),
                _num("heading_deg", "deg", "direction of the line there, CCW from +x", required=True, **_HEADING),
            ),
        ),
        ElementSpec(
            "scenario/route/straight",
            "A straight piece along the current heading.",
            (
                _num(
                    "length_m", "m", "its length", required=True, minimum=0.0, min_open=True, maximum=MAX_ROUTE_LENGTH_M
                ),
            ),
            (("gap", 0, None),),
        ),
        *(
            ElementSpec(
                f"scenario/route/{piece}/gap",
                f"A break in the painted line of its <{piece}> (the route, its progress and errors continue): the "
                "line is absent for the sensors and the drawing; with count > 1 a dashed stretch, a gap every "
                "period_m. Rules: docs/scenario_schema.md, 'Crossings and gaps'.",
                (
                    _num(
                        "at_m", "m", "where the (first) gap starts, from the piece's start", required=True, minimum=0.0
                    ),
                    _num(
                        "length_m",
                        "m",
                        "the gap's length along the line",
                        required=True,
                        minimum=0.0,
                        min_open=True,
                        maximum=GAP_MAX_M,
                    ),
                    AttributeSpec(
                        "count",
                        "integer",
                        "-",
                        "number of gaps (a dashed line)",
                        default="1",
                        minimum=1,
                        maximum=MAX_ROUTE_PARTS,
                    ),
                    _num(
                        "period_m",
                        "m",
                        "from one gap's start to the next's (count > 1)",
                        default="none",
                        minimum=0.0,
                        min_open=True,
                    ),
                ),
                since=2,
            )
            for piece in ("straight", "arc")
        ),
        ElementSpec(
            "scenario/route/arc",
            "A circular piece.",
            (
                _num(
                    "radius_m",
                    "m",
                    "its radius (use <corner> for a sharp turn)",
                    required=True,
                    minimum=0.0,
                    min_open=True,
                    maximum=MAX_RADIUS_M,
                ),
                _num("angle_deg", "deg", "how far it turns", required=True, minimum=0.0, maximum=360.0, min_open=True),
                AttributeSpec(
                    "direction", "choice", "-", "which way it turns", required=True, choices=("left", "right")
                ),
            ),
            (("gap", 0, None),),
        ),
        ElementSpec(
            "scenario/route/corner",
            "A sharp turn: the heading changes at a point.",
            (
                _num(
                    "angle_deg",
                    "deg",
                    "how far it turns",
                    required=True,
                    minimum=0.0,
                    maximum=180.0,
                    min_open=True,
                    max_open=True,
                ),
                AttributeSpec(
                    "direction", "choice", "-", "which way it turns", required=True, choices=("left", "right")
                ),
            ),
        ),
        ElementSpec(
            "scenario/route/polyline",
            "Straight lines from the current end through each <point> in turn, with a sharp corner at every "
            "vertex (and at its start, if its first line leaves at another heading).",
            (),
            (("point", 1, None),),
            since=2,
        ),
        ElementSpec(
            "scenario/route/polyline/point",
            "A vertex of the polyline, in world coordinates.",
            _xy("the vertex"),
            since=2,
        ),
        ElementSpec(
            "scenario/robot",
            "A robot: its properties (any left out take the calibrated default) and its start.",
            (
                AttributeSpec("name", "text", "-", "the robot's name", default="robot<i> (i from 0)", since=2),
                _num("track_width_m", "m", "distance between the wheels", default=_ROBOT_DOC, since=2, **_POSITIVE),
                _num("wheel_radius_m", "m", "wheel radius", default=_ROBOT_DOC, since=2, **_POSITIVE),
            ),
            (
                ("motor", 0, 1),
                ("sensors", 0, 1),
                ("manoeuvres", 0, 1),
                ("timing", 0, 1),
                ("footprint", 0, 1),
                ("start", 0, 1),
            ),
        ),
        ElementSpec(
            "scenario/robot/motor",
            "Each wheel's third-order motor: K / ((tau_m s + 1)(tau_d s + 1)(tau_e s + 1)).",
            (
                _num("gain_rad_s_per_duty", "rad/s per duty", "K", default=_ROBOT_DOC, **_POSITIVE),
                _num("tau_m_s", "s", "mechanical time constant", default=_ROBOT_DOC, **_POSITIVE),
                _num("tau_d_s", "s", "drive-train time constant", default=_ROBOT_DOC, **_POSITIVE),
                _num("tau_e_s", "s", "electrical time constant", default=_ROBOT_DOC, **_POSITIVE),
                _num("gain_left_scale", "ratio", "left wheel's K factor", default=_ROBOT_DOC, **_POSITIVE),
                _num("gain_right_scale", "ratio", "right wheel's K factor", default=_ROBOT_DOC, **_POSITIVE),
                _num(
                    "dead_band_duty",
                    "duty",
                    "|duty| below which no torque",
                    default=_ROBOT_DOC,
                    minimum=0.0,
                    maximum=1.0,
                    max_open=True,
                ),
                _num(
                    "saturation_duty",
                    "duty",
                    "largest effective |duty|",
                    default="none",
                    minimum=0.0,
                    maximum=1.0,
                    min_open=True,
                ),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/sensors",
            "The downward IR array (sensor 0 leftmost).",
            (
                AttributeSpec(
                    "count",
                    "integer",
                    "-",
                    "number of sensors (the reading is 8 bits)",
                    default=_ROBOT_DOC,
                    minimum=8,
                    maximum=8,
                ),
                _num("pitch_m", "m", "distance between neighbouring sensors", default=_ROBOT_DOC, **_POSITIVE),
                _num("offset_m", "m", "the row's distance ahead of the axle", default=_ROBOT_DOC),
                _num(
                    "threshold",
                    "brightness",
                    "line/ground decision level",
                    default=_ROBOT_DOC,
                    minimum=0.0,
                    maximum=1.0,
                    min_open=True,
                    max_open=True,
                ),
                _num("noise_std", "brightness", "Gaussian noise per sample", default=_ROBOT_DOC, **_BRIGHT),
                AttributeSpec(
                    "polarity",
                    "choice",
                    "-",
                    "which side of the threshold the line is on",
                    default=_ROBOT_DOC,
                    choices=("bright", "dark"),
                ),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/manoeuvres",
            "The hand-coded steering table (level k: cruise -/+ delta_k).",
            (
                _num(
                    "cruise_duty",
                    "duty",
                    "both wheels' duty driving straight",
                    default=_ROBOT_DOC,
                    minimum=0.0,
                    maximum=1.0,
                    min_open=True,
                    max_open=True,
                ),
                AttributeSpec(
                    "deltas_3_duty",
                    "numbers",
                    "duty",
                    "3-manoeuvre mode's differences, growing",
                    default=_ROBOT_DOC,
                    minimum=0.0,
                    maximum=1.0,
                    min_open=True,
                    size=3,
                ),
                AttributeSpec(
                    "deltas_5_duty",
                    "numbers",
                    "duty",
                    "5-manoeuvre mode's differences, growing",
                    default=_ROBOT_DOC,
                    minimum=0.0,
                    maximum=1.0,
                    min_open=True,
                    size=5,
                ),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/timing",
            "When the robot senses and acts (the defaults: the paper's robot, every step, no delay).",
            (
                AttributeSpec(
                    "sensor_latency_steps",
                    "integer",
                    "steps",
                    "the reading reaches the controller k control steps after it was sampled",
                    default="0",
                    minimum=0,
                    maximum=MAX_LATENCY_STEPS,
                ),
                AttributeSpec(
                    "actuator_latency_steps",
                    "integer",
                    "steps",
                    "a command reaches the motors k control steps after it was given",
                    default="0",
                    minimum=0,
                    maximum=MAX_LATENCY_STEPS,
                ),
                _num(
                    "sensor_period_s",
                    "s",
                    "the array's sampling period (at least the time step; the reading is held in between)",
                    default="the time step",
                    **_POSITIVE,
                ),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/footprint",
            "The body's rectangle for collisions, in the robot's frame (x forward from the axle midpoint).",
            (
                _num("length_m", "m", "extent along the heading", default="offset + 2 wheel radii", **_SIZE),
                _num("width_m", "m", "extent across", default="max(track, array span) + 0.05", **_SIZE),
                _num(
                    "rear_m",
                    "m",
                    "how far the body reaches behind the axle",
                    default="wheel radius",
                    minimum=0.0,
                    maximum=MAX_SIZE_M,
                ),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/robot/start",
            "Where the robot starts: on the route (progress/offsets) or at an absolute pose (x_m, y_m, "
            "heading_deg, all three; projected onto the route, pivot 'axle'). Not both.",
            (
                _num(
                    "progress_m",
                    "m",
                    "arc length along the route",
                    default="0",
                    minimum=0.0,
                    maximum=MAX_ROUTE_LENGTH_M,
                ),
                _num("lateral_offset_m", "m", "left of the route (within the off-route bound)", default="0"),
                _num("heading_offset_deg", "deg", "CCW from the route's tangent", default="0", **_HEADING),
                AttributeSpec(
                    "pivot",
                    "choice",
                    "-",
                    "what the heading offset turns about",
                    default="sensors",
                    choices=("axle", "sensors"),
                ),
                _num("x_m", "m", "absolute pose: x of the axle midpoint", since=2, **_COORDINATE),
                _num("y_m", "m", "absolute pose: y of the axle midpoint", since=2, **_COORDINATE),
                _num("heading_deg", "deg", "absolute pose: heading, CCW from +x", since=2, **_HEADING),
            ),
        ),
        ElementSpec(
            "scenario/objects",
            "Obstacles standing in the scene.",
            (),
            (("rectangle", 0, None), ("circle", 0, None)),
            since=2,
            group_limit=(("rectangle", "circle"), MAX_OBJECTS),
        ),
        ElementSpec(
            "scenario/objects/rectangle",
            "A rectangular obstacle.",
            (
                AttributeSpec("name", "text", "-", "its name", default="rectangle<i>"),
                *_xy("the centre"),
                _num("length_m", "m", "extent along the heading", required=True, **_SIZE),
                _num("width_m", "m", "extent across the heading", required=True, **_SIZE),
                _num("heading_deg", "deg", "direction of the length, CCW from +x", default="0", **_HEADING),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/objects/circle",
            "A circular obstacle (a post, a cone).",
            (
                AttributeSpec("name", "text", "-", "its name", default="circle<i>"),
                *_xy("the centre"),
                _num("radius_m", "m", "radius", required=True, **_SIZE),
            ),
            since=2,
        ),
        ElementSpec(
            "scenario/collisions",
            "Which contacts end a robot's episode (robots never see each other's lines either way).",
            (
                AttributeSpec("robots", "boolean", "-", "robot against robot", default="false"),
                AttributeSpec("objects", "boolean", "-", "robot against obstacle", default="false"),
            ),
            since=2,
        ),
    )
}


def schema_markdown() -> str:
    """The limits, then the schema as Markdown tables, one per element (``docs/scenario_schema.md``
    embeds it)."""
    lines = ["### Limits\n", limits_markdown()]
    for spec in SCHEMA.values():
        since = f" (format 2)" if spec.since == 2 else ""  # noqa: F541
        lines.append(f"### `<{spec.tag}>` — `{spec.path}`{since}\n")
        lines.append(spec.doc + "\n")
        if spec.children:
            kids = ", ".join(f"`<{tag}>` {lo}..{'n' if hi is None else hi}" for tag, lo, hi in spec.children)
            group = ""
            if spec.group_limit is not None:
                tags, most = spec.group_limit
                group = f" (at most {_n(most)} of {' and '.join(f'`<{t}>`' for t in tags)} together)"
            lines.append(f"Children: {kids}{group}.\n")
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
