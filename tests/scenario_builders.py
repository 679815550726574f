"""Scenario files at the loader's documented limits (linefollow_env.scenario.schema), written
out element by element, for the resource-limit and hostile-file tests."""

from __future__ import annotations

import math

from linefollow_env.scenario.limits import (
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
    MIN_NOISE_CELL_M,
    MIN_TIME_STEP_S,
)

HEAD = '<?xml version="1.0" encoding="utf-8"?>\n<scenario name="{name}" format_version="2">\n'
START = '<start x_m="0" y_m="0" heading_deg="0"/>'
#: The default robot's sensor pitch is 0.0976 m: the narrowest line it may follow.
NARROW_LINE_M = 0.1


def scenario(
    name: str, pieces: str, *, start: str = START, line_width_m: float = 0.15, before: str = "", after: str = ""
) -> str:
    """A format-2 document: ``before`` the route (simulation, ground), ``after`` it (robots, objects)."""
    return (
        HEAD.format(name=name)
        + before
        + f'<route line_width_m="{line_width_m!r}">\n{start}\n{pieces}</route>\n'
        + after
        + "</scenario>\n"
    )


def zigzag_polyline(points: int, step_m: float, amplitude_m: float) -> str:
    """A polyline of ``points`` vertices along +x, ``step_m`` apart, alternately ``amplitude_m``
    left and right of the axis: every vertex a corner."""
    rows = "".join(
        f'<point x_m="{(k + 1) * step_m!r}" y_m="{amplitude_m if k % 2 == 0 else -amplitude_m!r}"/>\n'
        for k in range(points)
    )
    return f"<polyline>\n{rows}</polyline>\n"


def largest_route_parts() -> str:
    """One polyline with as many points as the route-parts limit allows (its own element counts
    as a part) and nearly the longest route: 4 999 vertices 0.38 m apart along x, +-5 cm across,
    with the narrowest line (the densest self-contact sampling)."""
    points = MAX_ROUTE_PARTS - 1
    step = 0.38
    assert points * math.hypot(step, 0.1) < MAX_ROUTE_LENGTH_M
    return scenario("parts", zigzag_polyline(points, step, 0.05), line_width_m=NARROW_LINE_M)


def longest_straight(line_width_m: float = MAX_LINE_WIDTH_M) -> str:
    """A single straight of the route-length limit (2 000 m), by default with the widest line
    (the largest self-contact neighbourhood)."""
    return scenario("straight", f'<straight length_m="{MAX_ROUTE_LENGTH_M!r}"/>\n', line_width_m=line_width_m)


def serpentine(leg_m: float = 20.0, radius_m: float = 0.15) -> str:
    """The densest valid route: legs of ``leg_m`` joined by alternately left and right U-turns of
    ``radius_m``, so neighbouring passes run ``2 radius`` = 0.3 m apart (the clearance is
    0.25 m), up to the route-length limit."""
    turn = math.pi * radius_m
    legs = int((MAX_ROUTE_LENGTH_M - leg_m) // (leg_m + turn)) + 1
    rows = [f'<straight length_m="{leg_m!r}"/>']
    for k in range(legs - 1):
        direction = "left" if k % 2 == 0 else "right"
        rows.append(f'<arc radius_m="{radius_m!r}" angle_deg="180" direction="{direction}"/>')
        rows.append(f'<straight length_m="{leg_m!r}"/>')
    return scenario("serpentine", "\n".join(rows) + "\n")


def most_robots_objects_patches() -> str:
    """100 robots 1 m apart on a 200 m straight, 1 000 obstacles and 1 000 ground patches beside
    it, noise, and collisions on (the robot-robot and robot-obstacle start checks)."""
    ground = [
        '<ground brightness="0.15">',
        f'<noise amplitude="0.05" cell_m="{MIN_NOISE_CELL_M!r}" seed="{MAX_NOISE_SEED}"/>',
    ]
    ground += [
        f'<circle x_m="{k * 0.2!r}" y_m="-5" radius_m="0.05" brightness="0.3"/>' for k in range(MAX_GROUND_PATCHES)
    ]
    ground.append("</ground>\n")
    robots = "".join(f'<robot name="r{k}"><start progress_m="{k}"/></robot>\n' for k in range(MAX_ROBOTS))
    objects = "".join(
        f'<rectangle name="box{k}" x_m="{k * 0.2!r}" y_m="5" length_m="0.1" width_m="0.1"/>\n'
        for k in range(MAX_OBJECTS)
    )
    after = robots + f"<objects>\n{objects}</objects>\n" + '<collisions robots="true" objects="true"/>\n'
    return scenario("crowd", '<straight length_m="200"/>\n', before="\n".join(ground), after=after)


def extreme_values() -> str:
    """Every value at its limit at once: the start at the coordinate limit and a heading of a
    whole turn, the largest arc radius, obstacles and patches of the largest size at the far
    corner, the finest noise, the shortest time step."""
    c = MAX_COORDINATE_M
    size = MAX_SIZE_M
    angle = math.degrees((MAX_ROUTE_LENGTH_M - 11.0) / MAX_RADIUS_M)
    start = f'<start x_m="{c!r}" y_m="{-c!r}" heading_deg="{-MAX_HEADING_DEG!r}"/>'
    pieces = (
        f'<straight length_m="5"/>\n<arc radius_m="{MAX_RADIUS_M!r}" angle_deg="{angle!r}" direction="left"/>\n'
        '<straight length_m="5"/>\n'
    )
    before = (
        f'<simulation time_step_s="{MIN_TIME_STEP_S!r}"/>\n<ground brightness="0.15">\n'
        f'<noise amplitude="0.1" cell_m="{MIN_NOISE_CELL_M!r}" seed="{MAX_NOISE_SEED}"/>\n'
        f'<rectangle x_m="{-c!r}" y_m="{c!r}" length_m="{size!r}" width_m="{size!r}" '
        f'heading_deg="{MAX_HEADING_DEG!r}" brightness="0.5"/>\n</ground>\n'
    )
    after = (
        f'<robot name="far"><footprint length_m="{size!r}" width_m="{size!r}" rear_m="{size / 2!r}"/>'
        f'<start progress_m="{MAX_ROUTE_LENGTH_M - 20.0!r}" heading_offset_deg="{MAX_HEADING_DEG!r}"/></robot>\n'
        f'<objects><circle x_m="{-c!r}" y_m="{-c!r}" radius_m="{size!r}"/></objects>\n'
    )
    return scenario("extremes", pieces, start=start, before=before, after=after)


#: The largest accepted scenario at each documented limit, by name.
AT_LIMITS = {
    "route_parts": largest_route_parts,
    "route_length_wide_line": longest_straight,
    "route_length_narrow_line": lambda: longest_straight(NARROW_LINE_M),
    "dense_serpentine": serpentine,
    "robots_objects_patches": most_robots_objects_patches,
    "extreme_values": extreme_values,
}
