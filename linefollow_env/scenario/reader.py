"""Reading scenario files, strictly and safely.

Loading is strict: a DTD, entities or external references (defusedxml), an encoding other than
UTF-8, ASCII or Latin-1, malformed XML, a size over one of the documented limits
(:data:`~.schema.LIMITS`: file bytes and nesting depth and element count while parsing, route
parts, route length, robots, obstacles, patches before anything of that size is built, value
ranges when read), an unknown element or attribute (``length_cm`` is told it is in the wrong
unit), a missing or out-of-range value, a non-finite number, a route that touches itself
(:func:`linefollow_env.geometry.route_self_contacts`) other than at a valid crossing, a crossing
or a gap breaking the track rules (:mod:`linefollow_env.tracks`: angle band, straight zones,
spacing, gap length and placement), a line narrower than a robot's sensor
pitch, a robot starting off the route or inside an obstacle: each raises :class:`ScenarioError`
naming the file, the line, the element and field, and what is valid. Nothing is clamped.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..collisions import Collisions, Footprint, Shape, obstacle_hits, rectangles_overlap
from ..floor import Floor, Ground, GroundNoise, check_floor
from ..geometry import piece_bounds
from ..parameters import (
    GAP_LEAD_M,
    GROUND_BRIGHTNESS,
    LINE_BRIGHTNESS,
    LINE_WIDTH_M,
    TIME_STEP_S,
    EpisodeParams,
    ParameterError,
    RobotParams,
    checked_robot,
    default_robot,
)
from ..route import Route, RouteError, Straight
from ..start import StartPose, start_pose_on_route
from ..tracks import layout_problems
from .limits import MAX_FILE_BYTES, MAX_ROUTE_LENGTH_M, MAX_ROUTE_PARTS
from .model import (
    ROBOT_FIELDS,
    AbsolutePose,
    PieceSpec,
    PieceSpecError,
    RouteTooLongError,
    Scenario,
    ScenarioRobot,
    robot_with_properties,
    route_from_spec,
)
from .safe_xml import Node, ScenarioError, parse_xml
from .schema import (
    READABLE_VERSIONS,
    SCHEMA,
    AttributeSpec,
    ElementSpec,
)

#: Encodings a file may declare (expat reads these itself; anything else would go through
#: Python's codec registry, where an unknown or text-transform codec is no XML encoding).
# ASCII digits only: Python's \d (and float()) also take other scripts' digits ("١٠" is 10).
_DECIMAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?\d+", re.ASCII)
#: Extra distance (m), beyond the line width, that non-neighbouring parts of a route keep apart.
CLEARANCE_MARGIN_M = 0.10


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
            raise self.error(node, "is not a known element here", node.tag)  # parent reports it better; fallback
        if node.text.strip():
            raise self.error(
                node,
                f"contains text {node.text.strip()[:40]!r}: expected values in attributes only and no text",
                "text",
            )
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
                    self.source,
                    child.line,
                    child.tag,
                    child.tag,
                )
            counts[child.tag] = counts.get(child.tag, 0) + 1
        for tag, (lo, hi) in allowed.items():
            n = counts.get(tag, 0)
            if n < lo or (hi is not None and n > hi):
                want = f"exactly {lo}" if lo == hi else (f"at least {lo}" if hi is None else f"at most {hi}")
                raise self.error(node, f"needs {want} <{tag}>, found {n}", tag)
        if spec.group_limit is not None:
            tags, most = spec.group_limit
            n = sum(counts.get(tag, 0) for tag in tags)
            if n > most:
                shown = " and ".join(f"<{tag}>" for tag in tags)
                raise self.error(
                    node, f"has {n} {shown} elements: expected at most {most} together (a size limit)", tags[0]
                )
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


def _parse_route(reader: _Reader, node: Node, name: str) -> tuple[Route, tuple[PieceSpec, ...], list[Node]]:
    if node.children[0].tag != "start":
        raise reader.error(node.children[0], "comes before <start>: expected <route> to begin with <start>", "start")
    start = node.children[0]
    pieces = node.children[1:]
    if not pieces:
        raise reader.error(node, "has no pieces: expected a <straight>, <arc> or <polyline>", "straight")
    # Polyline points and <gap> elements first (cheap), each gap's count once read (below).
    parts = len(pieces) + sum(len(child.children) for child in pieces)
    _check_parts(reader, node, parts)
    specs: list[PieceSpec] = []
    for child in pieces:
        v = reader.value
        if child.tag == "straight":
            specs.append(PieceSpec("straight", length_m=v(child, "length_m")))
        elif child.tag == "arc":
            specs.append(
                PieceSpec(
                    "arc",
                    radius_m=v(child, "radius_m"),
                    angle_deg=v(child, "angle_deg"),
                    direction=v(child, "direction"),
                )
            )
        if child.tag in ("straight", "arc"):
            specs[-1] = _parse_gaps(reader, child, specs[-1])
            parts += sum(count - 1 for _, _, count, _ in specs[-1].gaps)
            _check_parts(reader, node, parts)
        elif child.tag == "corner":
            specs.append(PieceSpec("corner", angle_deg=v(child, "angle_deg"), direction=v(child, "direction")))
        else:
            points = tuple((v(p, "x_m"), v(p, "y_m")) for p in _children(child, "point"))
            specs.append(PieceSpec("polyline", points=points))
    xy = (reader.value(start, "x_m"), reader.value(start, "y_m"))
    heading = reader.value(start, "heading_deg")
    width = reader.value(node, "line_width_m", LINE_WIDTH_M)
    try:
        route = route_from_spec(specs, xy, heading, width, name, max_length_m=MAX_ROUTE_LENGTH_M)
    except PieceSpecError as exc:
        culprit = pieces[exc.index]
        raise reader.error(culprit, f"makes an invalid route: {exc}", culprit.tag) from None
    except RouteTooLongError as exc:
        raise reader.error(
            node,
            f"is {exc.length_m!r} m long: expected at most {MAX_ROUTE_LENGTH_M:g} m (the route length limit)",
            "route",
        ) from None
    except RouteError as exc:
        raise reader.error(node, f"is invalid: {exc}", "route") from None
    return route, tuple(specs), pieces


def _check_parts(reader: _Reader, node: Node, parts: int) -> None:
    if parts > MAX_ROUTE_PARTS:
        raise reader.error(
            node,
            f"has {parts} pieces, polyline points and gaps: expected at most {MAX_ROUTE_PARTS} (the route parts limit)",
            "route",
        )


def _parse_gaps(reader: _Reader, node: Node, spec: PieceSpec) -> PieceSpec:
    """``spec`` with the <gap> children of its element, each inside the piece and not overlapping
    its own dashes (the rules across gaps, corners and crossings are checked on the whole route)."""
    gaps = []
    for gap in _children(node, "gap"):
        at, length = reader.value(gap, "at_m"), reader.value(gap, "length_m")
        count, period = reader.value(gap, "count", 1), reader.value(gap, "period_m")
        if count > 1 and period is None:
            raise reader.error(gap, f"count={count} needs period_m (from one gap's start to the next's)", "period_m")
        period = 0.0 if period is None else period
        if count > 1 and period < length + GAP_LEAD_M:
            raise reader.error(
                gap,
                f"period_m={period:g} makes its gaps overlap or leaves less than {GAP_LEAD_M:g} m "
                f"of line between them: expected period_m >= length_m + {GAP_LEAD_M:g} = "
                f"{length + GAP_LEAD_M:g}",
                "period_m",
            )
        end = at + (count - 1) * period + length
        if end >= spec.extent_m:
            raise reader.error(
                gap,
                f"ends at {end:g} m into its <{node.tag}> of {spec.extent_m:g} m: "
                f"expected at_m + (count - 1) * period_m + length_m < {spec.extent_m:g}",
                "at_m",
            )
        gaps.append((at, length, count, period))
    return replace(spec, gaps=tuple(gaps)) if gaps else spec


def _piece_nodes_by_s(route: Route, specs: tuple[PieceSpec, ...], nodes: list[Node]) -> list[tuple[float, float, Node]]:
    """Arc-length ranges of each written piece (a polyline's whole range maps to its element)."""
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


def _check_route_geometry(
    reader: _Reader, route: Route, specs: tuple[PieceSpec, ...], nodes: list[Node], route_node: Node
) -> None:
    clearance = route.line_width_m + CLEARANCE_MARGIN_M
    problems = layout_problems(route, clearance, enough=1)
    if not problems:
        return
    ranges = _piece_nodes_by_s(route, specs, nodes)
    problem = problems[0]
    if problem.contact is None:  # a crossing or gap rule: name the <gap>, or the piece
        gap_nodes = [
            (a, b, gap)
            for spec, node, (lo, _, _) in zip(specs, nodes, ranges, strict=True)
            for gap, (a, b) in zip(_gap_nodes(spec, node), spec.gap_intervals(lo), strict=True)
        ]
        starting = [gap for a, _, gap in gap_nodes if abs(a - problem.s_m) <= 1e-9]
        element = next(iter(starting), next((gap for a, b, gap in gap_nodes if a <= problem.s_m <= b), None))
        if element is None or problem.field not in ("gap", "length_m"):
            element = _node_at(ranges, problem.s_m)
        what = "breaks a gap rule" if problem.field in ("gap", "length_m") else "makes the route cross or touch itself"
        raise ScenarioError(
            f"<{element.tag}> {what}: {problem.message}", reader.source, element.line, element.tag, problem.field
        )
    contact = problem.contact
    first, second = _node_at(ranges, contact.s1), _node_at(ranges, contact.s2)
    raise ScenarioError(
        f"<{second.tag}> makes the route cross or touch itself: at arc length {contact.s2:.3f} m (this piece) it comes "
        f"within {contact.distance_m:.3f} m of its own line at {contact.s1:.3f} m (<{first.tag}> on line "
        f"{first.line}), near ({contact.xy_m[0]:.2f}, {contact.xy_m[1]:.2f}); expected parts more than "
        f"{4 * clearance:g} m apart along the route to stay >= line_width_m + {CLEARANCE_MARGIN_M:g} = "
        f"{clearance:g} m apart (only tangential rejoins at piece joints, like Route-4's circle, may touch)",
        reader.source,
        second.line,
        second.tag,
        "route",
    )


def _gap_nodes(spec: PieceSpec, node: Node) -> list[Node]:
    """The <gap> element of each of ``spec``'s gap intervals (a dashed one repeated per gap)."""
    return [gap for gap, (_, _, count, _) in zip(_children(node, "gap"), spec.gaps, strict=False) for _ in range(count)]


def _parse_robot(
    reader: _Reader, node: Node, index: int, route: Route, floor: Floor, base: RobotParams
) -> ScenarioRobot:
    name = reader.value(node, "name", f"robot{index}")
    properties: dict[tuple[str, str], Any] = {}
    element_of: dict[tuple[str, str], Node] = {}
    for key in ROBOT_FIELDS:
        element = node if key[0] == "robot" else _child(node, key[0])
        if element is not None and key[1] in element.attrib:
            properties[key] = reader.value(element, key[1])
            element_of[key] = element
    try:
        params = robot_with_properties(base, properties)
    except ParameterError as exc:
        # Name the element whose attribute the parameter came from; a default made invalid by a
        # property set beside it (the default deltas around a new cruise duty) names that property.
        message = str(exc)
        key = next((k for k in properties if ROBOT_FIELDS[k][1].split("[")[0] in message), None)
        if key is None:
            key = next((k for k in properties if message.startswith(f"{ROBOT_FIELDS[k][0]}.")), None)
        culprit = node if key is None else element_of[key]
        field_name = "robot" if key is None else key[1]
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
            raise reader.error(
                fp, f"rear_m={footprint.rear_m} is invalid: expected < length_m={footprint.length_m}", "rear_m"
            )
    # The floor must be readable by this robot's sensors.
    sensors_node = _child(node, "sensors") or node
    try:
        check_floor(floor, params.sensors)
    except ValueError as exc:
        raise reader.error(
            sensors_node,
            f"polarity of robot {name!r} cannot see this route's line: {exc}; expected "
            "a polarity and threshold that separate line and ground",
            "polarity",
        ) from None
    start, pose = _parse_start(reader, node, name, route, params)
    return ScenarioRobot(name, params, start, pose, tuple(properties.items()), footprint)


def _parse_start(
    reader: _Reader, robot_node: Node, name: str, route: Route, params: RobotParams
) -> tuple[StartPose, AbsolutePose | None]:
    node = _child(robot_node, "start")
    if node is None:
        return StartPose(), None
    bound = EpisodeParams().off_route_lateral_m
    absolute = [a for a in ("x_m", "y_m", "heading_deg") if a in node.attrib]
    relative = [a for a in ("progress_m", "lateral_offset_m", "heading_offset_deg", "pivot") if a in node.attrib]
    if absolute and relative:
        raise reader.error(
            node,
            f"mixes an absolute pose {absolute} with a route-relative one {relative}: expected one form",
            absolute[0],
        )
    pose = None
    if absolute:
        missing = sorted({"x_m", "y_m", "heading_deg"} - set(absolute))
        if missing:
            raise reader.error(
                node, f"absolute start is missing {missing}: expected x_m, y_m and heading_deg", missing[0]
            )
        pose = AbsolutePose(
            reader.value(node, "x_m"), reader.value(node, "y_m"), math.radians(reader.value(node, "heading_deg"))
        )
        projection = route.project_global([pose.x_m, pose.y_m])
        progress = float(projection.progress_m)
        lateral = float(projection.lateral_m)
        if progress >= route.total_length_m:
            raise reader.error(
                node,
                f"(x_m, y_m) = ({pose.x_m}, {pose.y_m}) projects onto the route's end: expected "
                f"a point beside the route before its end ({route.total_length_m:g} m)",
                "x_m",
            )
        if abs(lateral) > bound:
            raise reader.error(
                node,
                f"(x_m, y_m) = ({pose.x_m}, {pose.y_m}) is {abs(lateral):.3f} m off the route: "
                f"expected within the off-route bound {bound:g} m",
                "x_m",
            )
        heading = (pose.heading_rad - float(projection.tangent_rad) + math.pi) % (2 * math.pi) - math.pi
        return StartPose(progress, lateral, heading, "axle"), pose
    progress = reader.value(node, "progress_m", 0.0)
    if not progress < route.total_length_m:
        raise reader.error(
            node, f"progress_m={progress:g} is off the route: expected [0, {route.total_length_m:g}) m", "progress_m"
        )
    lateral = reader.value(node, "lateral_offset_m", 0.0)
    if abs(lateral) > bound:
        raise reader.error(
            node,
            f"lateral_offset_m={lateral:g} is off the route: expected |offset| <= {bound:g} m "
            "(the env's off-route bound)",
            "lateral_offset_m",
        )
    start = StartPose(
        progress,
        lateral,
        math.radians(reader.value(node, "heading_offset_deg", 0.0)),
        reader.value(node, "pivot", "sensors"),
    )
    return start, None


def _parse_shape(reader: _Reader, node: Node, index: int, obstacle: bool) -> Shape:
    v = reader.value
    name = v(node, "name", f"{node.tag}{index}") if obstacle else ""
    value = 0.0 if obstacle else v(node, "brightness")
    if node.tag == "circle":
        return Shape("circle", v(node, "x_m"), v(node, "y_m"), radius_m=v(node, "radius_m"), name=name, value=value)
    return Shape(
        "rectangle",
        v(node, "x_m"),
        v(node, "y_m"),
        length_m=v(node, "length_m"),
        width_m=v(node, "width_m"),
        heading_rad=math.radians(v(node, "heading_deg", 0.0)),
        name=name,
        value=value,
    )


def parse_scenario(data: bytes | str, source: str = "<memory>", robot: RobotParams | None = None) -> Scenario:
    """Build a validated :class:`Scenario` from XML text (see :func:`load_scenario`).

    ``robot`` is the base the robots' properties apply to (default: :func:`default_robot`).
    """
    robot = checked_robot(robot)
    root = parse_xml(data, source)
    if root.tag != "scenario":
        raise ScenarioError(
            f"the root element must be <scenario>, not <{root.tag}>", source, root.line, root.tag, "scenario"
        )
    version_text = root.attrib.get("format_version")
    if version_text not in READABLE_VERSIONS:
        raise ScenarioError(
            f"<scenario format_version={version_text!r}> is invalid: expected one of {list(READABLE_VERSIONS)}",
            source,
            root.line,
            "scenario",
            "format_version",
        )
    reader = _Reader(source, int(version_text))
    reader.check(root)
    name = reader.value(root, "name") or Path(source).stem
    route_node = _child(root, "route")
    assert route_node is not None
    route, specs, piece_nodes = _parse_route(reader, route_node, name)
    _check_route_geometry(reader, route, specs, piece_nodes, route_node)
    ground_node = _child(root, "ground")
    ground_brightness = (
        GROUND_BRIGHTNESS if ground_node is None else reader.value(ground_node, "brightness", GROUND_BRIGHTNESS)
    )
    noise = None
    patches: list[Shape] = []
    if ground_node is not None:
        noise_node = _child(ground_node, "noise")
        if noise_node is not None:
            noise = GroundNoise(
                reader.value(noise_node, "amplitude"),
                reader.value(noise_node, "cell_m", 0.5),
                reader.value(noise_node, "seed", 0),
            )
        patches = [_parse_shape(reader, c, i, False) for i, c in enumerate(ground_node.children) if c.tag != "noise"]
    floor = Floor(reader.value(route_node, "line_brightness", LINE_BRIGHTNESS), ground_brightness)
    if floor.line_brightness == floor.ground_brightness:
        raise reader.error(
            route_node,
            f"line_brightness={floor.line_brightness} equals the ground's: the line "
            "cannot be seen; expected a brightness on the other side of the sensors' threshold",
            "line_brightness",
        )
    base = robot or default_robot()
    robot_nodes = list(_children(root, "robot"))
    robots = tuple(_parse_robot(reader, n, i, route, floor, base) for i, n in enumerate(robot_nodes))
    names = [r.name for r in robots]
    for i, r in enumerate(robots):
        if names.index(r.name) != i:
            raise reader.error(
                robot_nodes[i], f"name={r.name!r} is already used by another robot: expected a unique name", "name"
            )
    if not robots:  # one default robot at the route's start: its sensors must see the line too
        try:
            check_floor(floor, base.sensors)
        except ValueError as exc:
            raise reader.error(
                route_node,
                f"line_brightness={floor.line_brightness} cannot be seen by the default robot: {exc}",
                "line_brightness",
            ) from None
        robots = (ScenarioRobot(params=base),)
    for r in robots:
        width = route.line_width_m
        pitch = r.params.sensors.pitch_m
        if width < pitch:
            raise ScenarioError(
                f"<route> line_width_m={width:g} is narrower than robot {r.name!r}'s sensor pitch {pitch:g} m: "
                f"the line would fall between sensors; expected line_width_m >= {pitch:g}",
                source,
                route_node.line,
                "route",
                "line_width_m",
            )
        if width >= 2 * pitch:
            warnings.warn(
                f"{source}, line {route_node.line}: line_width_m={width:g} is at least two sensor pitches of robot "
                f"{r.name!r} ({pitch:g} m): three sensors can see the line at once (the paper assumes at most two)",
                stacklevel=3,
            )
    objects_node = _child(root, "objects")
    objects = (
        ()
        if objects_node is None
        else tuple(_parse_shape(reader, c, i, True) for i, c in enumerate(objects_node.children))
    )
    collisions_node = _child(root, "collisions")
    collisions = (
        Collisions()
        if collisions_node is None
        else Collisions(reader.value(collisions_node, "robots", False), reader.value(collisions_node, "objects", False))
    )
    simulation = _child(root, "simulation")
    time_step = TIME_STEP_S if simulation is None else reader.value(simulation, "time_step_s", TIME_STEP_S)
    for r, robot_node in zip(robots, robot_nodes, strict=False):  # the array is read once per step at most
        period = r.params.timing.sensor_period_s
        if period is not None and period < time_step:
            raise reader.error(
                _child(robot_node, "timing") or robot_node,
                f"sensor_period_s={period:g} of robot "
                f"{r.name!r} is invalid: expected at least the time step {time_step:g} s",
                "sensor_period_s",
            )
    scenario = Scenario(
        name,
        route,
        robots[0].start,
        floor,
        source,
        robots,
        Ground(ground_brightness, noise, tuple(patches)),
        objects,
        collisions,
        time_step,
        specs,
    )
    _check_start_overlaps(reader, scenario, robot_nodes, objects_node)
    return scenario


def _check_start_overlaps(
    reader: _Reader, scenario: Scenario, robot_nodes: list[Node], objects_node: Node | None
) -> None:
    """With collisions on, no robot may start touching an obstacle or another robot (the file's
    robots, or the one default robot of a file without any)."""
    if not (scenario.collisions.objects or scenario.collisions.robots):
        return
    rects = np.concatenate([start_rectangle(scenario, i) for i in range(len(scenario.robots))])
    if scenario.collisions.objects and scenario.objects:
        hits = obstacle_hits(rects, scenario.objects)
        for i, j in zip(*np.nonzero(hits), strict=True):
            obstacle = scenario.objects[j]
            if not robot_nodes and objects_node is not None:  # the default robot, at the route's start
                raise reader.error(
                    objects_node.children[j],
                    f"touches the default robot at its start (the route's start): expected obstacle "
                    f"{obstacle.name!r} clear of it, or a <robot> with a <start> elsewhere",
                    "x_m",
                )
            node = robot_nodes[i]
            line = objects_node.children[j].line if objects_node is not None else "?"
            raise reader.error(
                _child(node, "start") or node,
                f"of robot {scenario.robots[i].name!r} starts touching "
                f"obstacle {obstacle.name!r} (line {line}): expected a start clear of every obstacle",
                "start",
            )
    if scenario.collisions.robots:
        overlap = rectangles_overlap(rects, rects)
        np.fill_diagonal(overlap, False)
        for i, j in zip(*np.nonzero(np.triu(overlap)), strict=True):
            node = robot_nodes[j]
            raise reader.error(
                _child(node, "start") or node,
                f"of robot {scenario.robots[j].name!r} starts touching "
                f"robot {scenario.robots[i].name!r}: expected starts that do not overlap",
                "start",
            )


def start_rectangle(scenario: Scenario, index: int) -> np.ndarray:
    """Footprint rectangle ``(1, 5)`` of robot ``index`` at its start pose."""
    robot = scenario.robots[index]
    return robot.body.rectangle(np.array(start_pose_on_route(scenario.route, robot.start, robot.params)))


def _read_bounded(path: Path) -> bytes:
    """The file's bytes, refusing more than :data:`MAX_FILE_BYTES` without reading them all."""
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file ({exc.strerror})", str(path)) from None
    if len(data) > MAX_FILE_BYTES:
        size = path.stat().st_size if path.is_file() else len(data)
        raise ScenarioError(
            f"file size {size} bytes is larger than the {MAX_FILE_BYTES}-byte limit", str(path), field="file size"
        )
    return data


def load_scenario(path: str | Path, robot: RobotParams | None = None) -> Scenario:
    """Load and validate a scenario XML file (format 1 or 2); any fault is a :class:`ScenarioError`."""
    path = Path(path)
    return parse_scenario(_read_bounded(path), str(path), robot)
