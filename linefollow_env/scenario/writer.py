"""Writing scenarios: :func:`save_scenario` writes a format-2 file that loads back equal
(``load_scenario(save_scenario(s, path)) == s``), and saving what it loaded writes the same text again.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from ..collisions import Shape
from ..floor import Ground
from ..route import Route, Straight
from .limits import number_text
from .model import PieceSpec, Scenario


def _degrees_text(angle_rad: float) -> str:
    """Degrees text that reads back (via ``math.radians``) as exactly ``angle_rad`` if possible."""
    guess = math.degrees(angle_rad)
    candidate = guess
    for _ in range(8):
        if math.radians(candidate) == angle_rad:
            return number_text(candidate)
        candidate = math.nextafter(candidate, math.inf if math.radians(candidate) < angle_rad else -math.inf)
    return number_text(guess)


def _spec_of(route: Route) -> tuple[PieceSpec, ...]:
    specs = []
    s = 0.0
    for piece in route.pieces:
        if isinstance(piece, Straight):
            spec = PieceSpec("straight", length_m=piece.length_m)
        else:
            direction = "left" if piece.angle_rad > 0 else "right"
            degrees = float(_degrees_text(abs(piece.angle_rad)))
            tag = "corner" if piece.radius_m == 0 else "arc"
            spec = PieceSpec(tag, radius_m=piece.radius_m, angle_deg=degrees, direction=direction)
        extent = piece.length_m if isinstance(piece, Straight) else piece.radius_m * abs(piece.angle_rad)
        # A gap is written on the piece it starts on (the loader wants it inside that piece).
        gaps = tuple((a - s, b - a, 1, 0.0) for a, b in route.gaps if s <= a < s + extent)
        specs.append(replace(spec, gaps=gaps) if gaps else spec)
        s += extent
    return tuple(specs)


def _gap_lines(spec: PieceSpec) -> list[str]:
    lines = []
    for at, length, count, period in spec.gaps:
        pairs: list[tuple[str, Any]] = [("at_m", at), ("length_m", length)]
        if count > 1:
            pairs += [("count", count), ("period_m", period)]
        lines.append(f"      <gap{_attrs(pairs)}/>")
    return lines


def _attrs(pairs: list[tuple[str, Any]]) -> str:
    out = []
    for name, value in pairs:
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            text = str(value) if isinstance(value, int) else number_text(value)
        elif isinstance(value, tuple):
            text = " ".join(number_text(v) for v in value)
        else:
            text = str(value)
        out.append(f" {name}={quoteattr(text)}")
    return "".join(out)


def scenario_to_xml(scenario: Scenario) -> str:
    """The format-2 XML text of a scenario."""
    s = scenario
    r = s.route
    lines = ['<?xml version="1.0" encoding="utf-8"?>', f'<scenario{_attrs([("name", s.name)])} format_version="2">']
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
        if spec.tag in ("straight", "arc"):
            arc = [("radius_m", spec.radius_m), ("angle_deg", spec.angle_deg), ("direction", spec.direction)]
            pairs = [("length_m", spec.length_m)] if spec.tag == "straight" else arc
            gaps = _gap_lines(spec)
            head = f"    <{spec.tag}{_attrs(pairs)}"
            lines.extend([head + ">", *gaps, f"    </{spec.tag}>"] if gaps else [head + "/>"])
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
        for element in ("motor", "sensors", "manoeuvres", "timing"):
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
            pairs = [
                ("progress_m", st.progress_m),
                ("lateral_offset_m", st.lateral_offset_m),
                ("heading_offset_deg", offset),
                ("pivot", st.pivot),
            ]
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
        pairs += [
            ("length_m", shape.length_m),
            ("width_m", shape.width_m),
            ("heading_deg", float(_degrees_text(shape.heading_rad))),
        ]
    if not obstacle:
        pairs.append(("brightness", shape.value))
    return f"<{shape.kind}{_attrs(pairs)}/>"


def save_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write ``scenario`` as a format-2 file; ``load_scenario(path) == scenario`` (see :class:`Scenario`)."""
    path = Path(path)
    path.write_text(scenario_to_xml(scenario), encoding="utf-8")
    return path
