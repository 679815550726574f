"""Route geometry: lengths, points, exact projection onto straights, arcs and corners."""

from __future__ import annotations

import math

import numpy as np
import pytest

from linefollow_env import Arc, Route, Straight
from linefollow_env.route import RouteError
from linefollow_env.scenario import example_path, load_scenario, paper_route_path

S2 = math.sqrt(2.0) / 2.0


@pytest.fixture(scope="module")
def left_route():
    """10 m along +x, a left (CCW) quarter circle of radius 5 about (10, 5), 4 m along +y."""
    return Route([Straight(10.0), Arc(5.0, math.pi / 2), Straight(4.0)], name="left")


@pytest.fixture(scope="module")
def right_route():
    """10 m along +x, a right (CW) quarter circle of radius 5 about (10, -5), 4 m along -y."""
    return Route([Straight(10.0), Arc(5.0, -math.pi / 2), Straight(4.0)], name="right")


@pytest.fixture(scope="module")
def paper_routes():
    routes = {name: load_scenario(paper_route_path(name)).route for name in ("route1", "route2", "route3", "route4")}
    routes["route2_gentle"] = load_scenario(example_path("route2_gentle")).route
    return routes


def project(route: Route, x: float, y: float):
    result = route.project_global(np.array([x, y]))
    return tuple(float(v) for v in result)  # distance, lateral, progress, tangent, segment


def project_near(route: Route, x: float, y: float, progress: float):
    seg = route.segment_at(np.array([progress]))
    result = route.project_local(np.array([[[x, y]]]), seg, np.array([progress]))
    return tuple(float(v[0, 0]) for v in result)


# ------------------------------------------------------------------ lengths and points
@pytest.mark.parametrize(
    ("name", "length"),
    [("route1", 60.0), ("route2", 20.0 + 50.0 * math.pi / 3.0), ("route3", 130.0), ("route4", 50.0 + 20.0 * math.pi)],
)
def test_paper_route_lengths(paper_routes, name, length):
    assert paper_routes[name].total_length_m == pytest.approx(length, abs=1e-9)


def test_route2_length_is_72_36(paper_routes):
    assert paper_routes["route2"].total_length_m == pytest.approx(72.36, abs=0.005)


@pytest.mark.parametrize(
    ("name", "end_xy", "end_heading_deg"),
    [
        ("route1", (0.0, 60.0), 90.0),
        # Winding: each right-left pair of 15 deg arcs (R = 50) shifts x by 2 R (1 - cos 15 deg) and
        # y by 2 R sin 15 deg, heading back at 90 deg; two pairs between the 10 m straights.
        (
            "route2",
            (4.0 * 50.0 * (1.0 - math.cos(math.radians(15.0))), 20.0 + 4.0 * 50.0 * math.sin(math.radians(15.0))),
            90.0,
        ),
        # The right-hand curve: centre (50, 10); end at 120 deg: (25, 10 + 25 sqrt 3); 10 m at 30 deg.
        ("route2_gentle", (25.0 + 5.0 * math.sqrt(3.0), 10.0 + 25.0 * math.sqrt(3.0) + 5.0), 30.0),
        ("route3", (-5.0, 95.0), 180.0),
        ("route4", (0.0, 50.0), 90.0 - 360.0),
    ],
)
def test_paper_route_end_points(paper_routes, name, end_xy, end_heading_deg):
    route = paper_routes[name]
    x, y, heading = route.point_at(route.total_length_m)
    assert (float(x), float(y)) == pytest.approx(end_xy, abs=1e-9)
    assert math.degrees(float(heading)) == pytest.approx(end_heading_deg, abs=1e-9)


@pytest.mark.parametrize(
    ("s", "xy", "heading"),
    [
        (0.0, (0.0, 0.0), 0.0),
        (5.0, (5.0, 0.0), 0.0),
        (10.0 + 5.0 * math.pi / 4, (10.0 + 5 * S2, 5.0 - 5 * S2), math.pi / 4),
        (10.0 + 5.0 * math.pi / 6, (10.0 + 2.5, 5.0 - 5.0 * math.sqrt(3) / 2), math.pi / 6),
        (10.0 + 2.5 * math.pi + 2.0, (15.0, 7.0), math.pi / 2),
        (-3.0, (0.0, 0.0), 0.0),  # clipped to the start
        (1000.0, (15.0, 9.0), math.pi / 2),  # clipped to the end
    ],
)
def test_point_at_left_route(left_route, s, xy, heading):
    x, y, h = left_route.point_at(s)
    assert (float(x), float(y)) == pytest.approx(xy, abs=1e-12)
    assert float(h) == pytest.approx(heading, abs=1e-12)


def test_point_at_right_arc(right_route):
    x, y, h = right_route.point_at(10.0 + 5.0 * math.pi / 4)
    assert (float(x), float(y)) == pytest.approx((10.0 + 5 * S2, -5.0 + 5 * S2), abs=1e-12)
    assert float(h) == pytest.approx(-math.pi / 4, abs=1e-12)
    assert right_route.end_xy_m == pytest.approx((15.0, -9.0), abs=1e-12)


def test_point_at_is_vectorised_and_arc_points_are_on_the_circle(left_route):
    s = np.linspace(10.0, 10.0 + 2.5 * math.pi, 50)
    x, y, _ = left_route.point_at(s)
    np.testing.assert_allclose(np.hypot(x - 10.0, y - 5.0), 5.0, atol=1e-12)
    steps = np.hypot(np.diff(x), np.diff(y))
    # Equal arc-length steps give equal chords 2 R sin(ds / 2R).
    ds = s[1] - s[0]
    np.testing.assert_allclose(steps, 2 * 5.0 * math.sin(ds / 10.0), atol=1e-12)


# ------------------------------------------------------------------ projection
@pytest.mark.parametrize(
    ("point", "lateral", "progress", "tangent"),
    [
        ((5.0, 0.3), 0.3, 5.0, 0.0),
        ((5.0, -0.2), -0.2, 5.0, 0.0),
        ((10.0 + 4 * S2, 5.0 - 4 * S2), 1.0, 10.0 + 5 * math.pi / 4, math.pi / 4),  # inside a left arc
        ((10.0 + 6 * S2, 5.0 - 6 * S2), -1.0, 10.0 + 5 * math.pi / 4, math.pi / 4),  # outside
        ((10.0 + 5.5 * 0.5, 5.0 - 5.5 * math.sqrt(3) / 2), -0.5, 10.0 + 5 * math.pi / 6, math.pi / 6),
        ((14.0, 7.0), 1.0, 10.0 + 2.5 * math.pi + 2.0, math.pi / 2),
        ((-1.0, 0.5), math.hypot(1.0, 0.5), 0.0, 0.0),  # before the start
        ((15.5, 11.0), -math.hypot(0.5, 2.0), 14.0 + 2.5 * math.pi, math.pi / 2),  # beyond the end
    ],
)
def test_projection_left_route(left_route, point, lateral, progress, tangent):
    distance, lat, s, tan, _ = project(left_route, *point)
    assert lat == pytest.approx(lateral, abs=1e-9)
    assert distance == pytest.approx(abs(lateral), abs=1e-9)
    assert s == pytest.approx(progress, abs=1e-9)
    assert tan == pytest.approx(tangent, abs=1e-9)
    # The local projection near the right progress agrees.
    local = project_near(left_route, *point, progress=min(max(progress, 0.0), left_route.total_length_m))
    assert local[1] == pytest.approx(lateral, abs=1e-9)
    assert local[2] == pytest.approx(progress, abs=1e-9)


@pytest.mark.parametrize(
    ("radius", "lateral"),
    [(4.0, -1.0), (6.0, 1.0), (4.9, -0.1), (5.0, 0.0)],  # inside a right turn is right (negative)
)
def test_projection_right_arc(right_route, radius, lateral):
    point = (10.0 + radius * S2, -5.0 + radius * S2)
    distance, lat, s, tan, segment = project(right_route, *point)
    assert lat == pytest.approx(lateral, abs=1e-9)
    assert distance == pytest.approx(abs(lateral), abs=1e-9)
    assert s == pytest.approx(10.0 + 5 * math.pi / 4, abs=1e-9)
    assert tan == pytest.approx(-math.pi / 4, abs=1e-9)
    assert segment == 1


def test_projection_beyond_the_end_of_a_final_arc():
    route = Route([Straight(10.0), Arc(5.0, math.pi / 2)])  # ends at (15, 5), heading +y
    distance, lat, s, tan, _ = project(route, 15.3, 6.0)
    assert distance == pytest.approx(math.hypot(0.3, 1.0), abs=1e-12)
    assert lat == pytest.approx(-math.hypot(0.3, 1.0), abs=1e-12)  # right of travel
    assert s == pytest.approx(10.0 + 2.5 * math.pi, abs=1e-12)
    assert tan == pytest.approx(math.pi / 2, abs=1e-12)


def test_projection_before_the_start_of_a_first_right_arc():
    route = Route([Arc(5.0, -math.pi / 2)])  # centre (0, -5), starts at (0, 0) heading +x
    distance, lat, s, tan, _ = project(route, -1.0, -0.5)
    assert distance == pytest.approx(math.hypot(1.0, 0.5), abs=1e-12)
    assert lat == pytest.approx(-math.hypot(1.0, 0.5), abs=1e-12)
    assert s == pytest.approx(0.0, abs=1e-12)
    assert tan == pytest.approx(0.0, abs=1e-12)


def test_projection_of_a_large_arc_point_beyond_half_a_turn():
    # A 270 deg left arc of radius 2 about (0, 2); a point 200 deg past the start, 0.5 m outside.
    route = Route([Arc(2.0, 1.5 * math.pi)])
    phi = -math.pi / 2 + math.radians(200)
    _, lat, s, _, _ = project(route, 2.5 * math.cos(phi), 2.0 + 2.5 * math.sin(phi))
    assert lat == pytest.approx(-0.5, abs=1e-12)
    assert s == pytest.approx(2.0 * math.radians(200), abs=1e-12)


# ------------------------------------------------------------------ corners
@pytest.fixture(scope="module")
def corner_route():
    """Route-3's first corner: 20 m up +y, a sharp right turn, 15 m along +x."""
    return Route([Straight(20.0), Arc(0.0, -math.pi / 2), Straight(15.0)], start_heading_rad=math.pi / 2)


def test_corner_changes_heading_at_a_vertex(corner_route):
    assert corner_route.total_length_m == pytest.approx(35.0)
    assert corner_route.segment_count == 2
    x, y, h = corner_route.point_at(27.0)
    assert (float(x), float(y), float(h)) == pytest.approx((7.0, 20.0, 0.0), abs=1e-12)


@pytest.mark.parametrize(("point", "distance"), [((-0.1, 20.1), math.hypot(0.1, 0.1)), ((-0.3, 20.4), 0.5)])
def test_corner_outside_vertex_is_the_nearest_point(corner_route, point, distance):
    d, lat, s, _, _ = project(corner_route, *point)
    assert d == pytest.approx(distance, abs=1e-12)
    assert lat == pytest.approx(distance, abs=1e-12)  # outside of a right turn is left
    assert s == pytest.approx(20.0, abs=1e-12)


@pytest.mark.parametrize(
    ("point", "progress", "tangent"),
    [((0.1, 19.8), 19.8, math.pi / 2), ((0.3, 19.9), 20.3, 0.0)],
)
def test_corner_inside_projects_onto_the_nearer_leg(corner_route, point, progress, tangent):
    d, lat, s, tan, _ = project(corner_route, *point)
    assert d == pytest.approx(0.1, abs=1e-12)
    assert lat == pytest.approx(-0.1, abs=1e-12)
    assert s == pytest.approx(progress, abs=1e-12)
    assert tan == pytest.approx(tangent, abs=1e-12)


# ------------------------------------------------------------------ Route-4's junction
@pytest.mark.parametrize(("s_from", "s_to"), [(16.0, 24.0), (79.0, 86.0)])
def test_route4_local_projection_stays_on_the_branch(paper_routes, s_from, s_to):
    """Walk a point 5 cm left of the centreline through the junction where the circle meets the
    straights; each projection starts from the previous progress, as the simulator's does."""
    route = paper_routes["route4"]
    progress = np.array([s_from])
    segment = route.segment_at(progress)
    for s in np.arange(s_from, s_to, 0.02):
        x, y, heading = (float(v) for v in route.point_at(s))
        point = np.array([[[x - 0.05 * math.sin(heading), y + 0.05 * math.cos(heading)]]])
        result = route.project_local(point, segment, progress)
        assert float(result.progress_m[0, 0]) == pytest.approx(s, abs=1e-9), f"jumped at s={s}"
        assert float(result.lateral_m[0, 0]) == pytest.approx(0.05, abs=1e-9)
        progress, segment = result.progress_m[:, 0], result.segment[:, 0]


def test_route4_junction_point_belongs_to_the_robots_branch(paper_routes):
    route = paper_routes["route4"]
    circle_end = 20.0 + 20.0 * math.pi
    # (-0.05, 20.1) is 5 cm left of both the circle just after its start and the final straight.
    first = project_near(route, -0.05, 20.1, progress=20.05)
    assert first[4] == 1 and 20.0 < first[2] < 20.2
    last = project_near(route, -0.05, 20.1, progress=circle_end + 0.05)
    assert last[4] == 2 and last[2] == pytest.approx(circle_end + 0.1, abs=1e-9)


# ------------------------------------------------------------------ invalid routes
@pytest.mark.parametrize(
    ("pieces", "index", "field"),
    [
        ([Straight(-1.0)], 0, "length_m"),
        ([Straight(0.0)], 0, "length_m"),
        ([Straight(5.0), Straight(math.nan)], 1, "length_m"),
        ([Straight(5.0), Arc(5.0, 0.0)], 1, "angle"),
        ([Straight(5.0), Arc(-1.0, 1.0)], 1, "radius_m"),
        ([Straight(5.0), Arc(math.nan, 1.0)], 1, "radius_m"),
        ([Straight(5.0), Arc(2.0, math.inf)], 1, "angle"),
        ([Straight(5.0), Arc(2.0, 7.0)], 1, "angle"),
        ([Straight(5.0), Straight(2.0), "bend"], 2, "expected Straight or Arc"),
    ],
)
def test_invalid_pieces_raise_route_error_naming_the_piece(pieces, index, field):
    with pytest.raises(RouteError, match=f"piece {index}") as info:
        Route(pieces, name="bad")
    assert field in str(info.value)
    assert "'bad'" in str(info.value)


def test_route_without_length_is_rejected():
    with pytest.raises(RouteError):
        Route([])
    with pytest.raises(RouteError, match="corners only"):
        Route([Arc(0.0, 1.0)])
    with pytest.raises(RouteError, match="line_width_m"):
        Route([Straight(1.0)], line_width_m=0.0)
