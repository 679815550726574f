"""Scenario files: a route, its floor and the robot's start, as XML.

The format (version 1) is small on purpose; the scenario issue grows it into the paper's full
configuration (robots, objects, ground textures). Example, Route-2::

    <scenario name="route2" format_version="1">
      <ground brightness="0.15"/>
      <route line_width_m="0.15" line_brightness="0.85">
        <start x_m="0" y_m="0" heading_deg="90"/>
        <straight length_m="10"/>
        <arc radius_m="50" angle_deg="60" direction="right"/>
        <straight length_m="10"/>
      </route>
      <robot>
        <start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/>
      </robot>
    </scenario>

Units are in the attribute names (metres, degrees); inside the package everything is radians.
``<corner angle_deg=".." direction=".."/>`` is a sharp turn (an arc of radius 0).
Parsing uses defusedxml (no external entities, no entity expansion) and rejects files over
:data:`MAX_FILE_BYTES`, unknown elements and attributes, and non-finite or missing numbers,
naming the file, the element and the attribute.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from .parameters import GROUND_BRIGHTNESS, LINE_BRIGHTNESS, LINE_WIDTH_M, ROUTE_WINDOW_M
from .route import Arc, Piece, Route, RouteError, Straight
from .simulator import Floor, StartPose

MAX_FILE_BYTES = 1_000_000
_DECIMAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
FORMAT_VERSION = "1"
PAPER_ROUTES = ("route1", "route2", "route3", "route4")


class ScenarioError(ValueError):
    """A scenario file is invalid; the message names the file, the element and the field."""


@dataclass(frozen=True)
class Scenario:
    """A route with its floor and the robot's start."""

    name: str
    route: Route
    start: StartPose = field(default_factory=StartPose)
    floor: Floor = field(default_factory=Floor)
    source: str = "<memory>"


def _number(element: ET.Element, name: str, where: str, default: float | None = None) -> float:
    text = element.get(name)
    if text is None:
        if default is None:
            raise ScenarioError(f"{where}: <{element.tag}> is missing required attribute {name!r}")
        return default
    if not _DECIMAL.fullmatch(text.strip()):
        # float() alone would also take "1_000", "nan" and "inf".
        raise ScenarioError(
            f"{where}: <{element.tag} {name}={text!r}> must be a finite decimal number (e.g. 12.5 or -3e-2)"
        )
    return float(text)


def _check_attributes(element: ET.Element, allowed: set[str], where: str) -> None:
    unknown = sorted(set(element.attrib) - allowed)
    if unknown:
        raise ScenarioError(
            f"{where}: <{element.tag}> has unknown attribute(s) {unknown}; allowed: {sorted(allowed)}"
        )


def _check_children(element: ET.Element, allowed: set[str], where: str) -> None:
    for child in element:
        if child.tag not in allowed:
            raise ScenarioError(
                f"{where}: <{element.tag}> has unknown element <{child.tag}>; allowed: {sorted(allowed)}"
            )


def _signed_angle(element: ET.Element, where: str) -> float:
    angle = _number(element, "angle_deg", where)
    direction = element.get("direction")
    if direction not in ("left", "right"):
        raise ScenarioError(f"{where}: <{element.tag} direction={direction!r}> must be 'left' or 'right'")
    if not 0 < angle <= 360:
        raise ScenarioError(f"{where}: <{element.tag} angle_deg={angle}> must be in (0, 360]")
    return math.radians(angle) * (1.0 if direction == "left" else -1.0)


def _parse_route(element: ET.Element, where: str, name: str) -> Route:
    _check_attributes(element, {"line_width_m", "line_brightness"}, where)
    _check_children(element, {"start", "straight", "arc", "corner"}, where)
    starts = element.findall("start")
    if len(starts) != 1 or element[0].tag != "start":
        raise ScenarioError(f"{where}: <route> must begin with exactly one <start x_m y_m heading_deg>")
    start = starts[0]
    _check_attributes(start, {"x_m", "y_m", "heading_deg"}, where)
    pieces: list[Piece] = []
    for index, child in enumerate(element[1:]):
        here = f"{where}, <route> piece {index} <{child.tag}>"
        if child.tag == "straight":
            _check_attributes(child, {"length_m"}, here)
            pieces.append(Straight(_number(child, "length_m", here)))
        elif child.tag == "arc":
            _check_attributes(child, {"radius_m", "angle_deg", "direction"}, here)
            radius = _number(child, "radius_m", here)
            if radius <= 0:
                raise ScenarioError(f"{here}: radius_m={radius} must be > 0 (use <corner> for a sharp turn)")
            pieces.append(Arc(radius, _signed_angle(child, here)))
        elif child.tag == "corner":
            _check_attributes(child, {"angle_deg", "direction"}, here)
            pieces.append(Arc(0.0, _signed_angle(child, here)))
    width = _number(element, "line_width_m", where, LINE_WIDTH_M)
    try:
        return Route(
            pieces,
            (_number(start, "x_m", where), _number(start, "y_m", where)),
            math.radians(_number(start, "heading_deg", where)),
            line_width_m=width,
            name=name,
            window_m=ROUTE_WINDOW_M,
        )
    except RouteError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def parse_scenario(root: ET.Element, source: str) -> Scenario:
    """Build a :class:`Scenario` from a parsed ``<scenario>`` element."""
    where = source
    if root.tag != "scenario":
        raise ScenarioError(f"{where}: the root element must be <scenario>, not <{root.tag}>")
    _check_attributes(root, {"name", "format_version"}, where)
    _check_children(root, {"ground", "route", "robot"}, where)
    version = root.get("format_version")
    if version != FORMAT_VERSION:
        raise ScenarioError(f"{where}: format_version={version!r}; this package reads {FORMAT_VERSION!r}")
    name = root.get("name") or Path(source).stem
    routes = root.findall("route")
    if len(routes) != 1:
        raise ScenarioError(f"{where}: needs exactly one <route>, found {len(routes)}")
    route = _parse_route(routes[0], where, name)
    ground_brightness = GROUND_BRIGHTNESS
    for ground in root.findall("ground"):
        _check_attributes(ground, {"brightness"}, where)
        ground_brightness = _number(ground, "brightness", where)
    line_brightness = _number(routes[0], "line_brightness", where, LINE_BRIGHTNESS)
    for label, value in (("line_brightness", line_brightness), ("ground brightness", ground_brightness)):
        if not 0.0 <= value <= 1.0:
            raise ScenarioError(f"{where}: {label}={value} must be in [0, 1]")
    start = StartPose()
    for robot in root.findall("robot"):
        _check_attributes(robot, set(), where)
        _check_children(robot, {"start"}, where)
        for element in robot.findall("start"):
            _check_attributes(element, {"progress_m", "lateral_offset_m", "heading_offset_deg", "pivot"}, where)
            pivot = element.get("pivot", "sensors")
            if pivot not in ("axle", "sensors"):
                raise ScenarioError(f"{where}: <start pivot={pivot!r}> must be 'axle' or 'sensors'")
            progress = _number(element, "progress_m", where, 0.0)
            if not 0.0 <= progress < route.total_length_m:
                raise ScenarioError(
                    f"{where}: <start progress_m={progress}> must be in [0, {route.total_length_m:g}) (on the route)"
                )
            start = StartPose(
                progress_m=progress,
                lateral_offset_m=_number(element, "lateral_offset_m", where, 0.0),
                heading_offset_rad=math.radians(_number(element, "heading_offset_deg", where, 0.0)),
                pivot=pivot,
            )
    return Scenario(name, route, start, Floor(line_brightness, ground_brightness), source)


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario XML file."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror})") from None
    if size > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: {size} bytes is larger than the {MAX_FILE_BYTES}-byte limit")
    try:
        root = SafeET.fromstring(path.read_bytes(), forbid_dtd=True)
    except DefusedXmlException as exc:
        raise ScenarioError(f"{path}: forbidden XML construct ({type(exc).__name__}: {exc})") from None
    except ET.ParseError as exc:
        raise ScenarioError(f"{path}: not well-formed XML ({exc})") from None
    return parse_scenario(root, str(path))


def paper_route_path(name: str) -> Path:
    """Path of a shipped paper scenario (``'route1'`` .. ``'route4'``)."""
    if name not in PAPER_ROUTES:
        raise ScenarioError(f"unknown route {name!r}: expected one of {list(PAPER_ROUTES)} or a path to a file")
    return Path(str(resources.files("linefollow_env.routes").joinpath(f"{name}.xml")))


def resolve_scenario(route: str | Path | Scenario) -> Scenario:
    """A scenario from a paper route's name, a file path or a :class:`Scenario`."""
    if isinstance(route, Scenario):
        return route
    if isinstance(route, str) and route in PAPER_ROUTES:
        return load_scenario(paper_route_path(route))
    if isinstance(route, (str, Path)):
        return load_scenario(route)
    raise ScenarioError(f"route={route!r} is invalid: expected one of {list(PAPER_ROUTES)}, a path or a Scenario")
