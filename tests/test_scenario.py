"""Scenario XML files: the paper's four load bit-identically as format 2; version 1 still loads;
the schema doc matches the code; saving round-trips. (Faults: tests/test_malformed_scenarios.py.)"""

from __future__ import annotations

import math

import gymnasium as gym
import pytest
from test_malformed_scenarios import BILLION_LAUGHS as BILLION_LAUGHS_V2

from linefollow_env import PAPER_ROUTES, LineFollowEnv, ScenarioError, load_scenario
from linefollow_env.scenario import MAX_FILE_BYTES, paper_route_path, resolve_scenario

ROUTE_OK = '<start x_m="0" y_m="0" heading_deg="90"/><straight length_m="10"/>'


def document(route: str = ROUTE_OK, robot: str = "", extra: str = "", root_attrs: str = 'format_version="1"') -> str:
    return (
        f'<?xml version="1.0" encoding="utf-8"?>\n<scenario name="t" {root_attrs}>'
        f'<ground brightness="0.15"/><route line_width_m="0.15">{route}</route>{robot}{extra}</scenario>\n'
    )


@pytest.fixture
def write(tmp_path):
    def make(name: str, text: str | bytes):
        path = tmp_path / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        return path

    return make


# ------------------------------------------------------------------ the paper's files
@pytest.mark.parametrize(
    ("name", "length", "heading_offset_deg"),
    [
        ("route1", 60.0, 35.0),
        ("route2", 20.0 + 50.0 * math.pi / 3.0, 0.0),
        ("route3", 130.0, -50.0),
        ("route4", 50.0 + 20.0 * math.pi, -45.0),
    ],
)
def test_paper_files_load(name, length, heading_offset_deg):
    scenario = load_scenario(paper_route_path(name))
    assert scenario.name == name
    assert scenario.route.total_length_m == pytest.approx(length, abs=1e-9)
    assert scenario.route.start_xy_m == (0.0, 0.0)
    assert math.degrees(scenario.route.start_heading_rad) == pytest.approx(90.0)
    assert scenario.route.line_width_m == pytest.approx(0.15)
    assert (scenario.floor.line_brightness, scenario.floor.ground_brightness) == (0.85, 0.15)
    assert scenario.start.progress_m == 0.0
    assert scenario.start.lateral_offset_m == 0.0
    assert math.degrees(scenario.start.heading_offset_rad) == pytest.approx(heading_offset_deg)
    assert scenario.start.pivot == "sensors"
    assert resolve_scenario(name).route.total_length_m == scenario.route.total_length_m


def test_paper_route_names():
    assert PAPER_ROUTES == ("route1", "route2", "route3", "route4")
    with pytest.raises(ScenarioError, match="route9"):
        paper_route_path("route9")


def test_a_valid_file_loads_and_runs_in_the_env(write):
    path = write(
        "good.xml",
        document(
            '<start x_m="1" y_m="2" heading_deg="0"/><straight length_m="5"/>'
            '<arc radius_m="2" angle_deg="90" direction="left"/><corner angle_deg="45" direction="right"/>'
            '<straight length_m="3"/>',
            robot='<robot><start progress_m="1" lateral_offset_m="0.05" heading_offset_deg="10" pivot="axle"/></robot>',
        ),
    )
    scenario = load_scenario(path)
    assert scenario.route.total_length_m == pytest.approx(8.0 + math.pi)
    assert math.degrees(scenario.route.end_heading_rad) == pytest.approx(45.0)
    assert scenario.start.pivot == "axle"
    assert math.degrees(scenario.start.heading_offset_rad) == pytest.approx(10.0)
    assert scenario.source == str(path)
    env = LineFollowEnv(route=path, action_mode="manoeuvre3")
    _, info = env.reset()
    # Axle at (1 + 1, 2 + 0.05), turned 10 deg.
    assert (info["x"], info["y"]) == pytest.approx((2.0, 2.05), abs=1e-12)
    assert math.degrees(info["theta"]) == pytest.approx(10.0)


# ------------------------------------------------------------------ malformed files
# The same entity bomb as the version-2 one of test_malformed_scenarios, in a version-1 file.
BILLION_LAUGHS = BILLION_LAUGHS_V2.replace('format_version="2"', 'format_version="1"')

EXTERNAL_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE scenario [ <!ENTITY x SYSTEM "file:///etc/passwd"> ]>
<scenario name="&x;" format_version="1"><route><start x_m="0" y_m="0" heading_deg="0"/>
<straight length_m="1"/></route></scenario>
"""

MALFORMED = {
    "unknown_element": (document(ROUTE_OK + '<spiral turns="3"/>'), ["spiral"]),
    "unknown_top_element": (document(extra="<weather/>"), ["weather"]),
    "unknown_attribute": (
        document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="5" colour="red"/>'),
        ["colour", "straight"],
    ),
    "unknown_start_attribute": (document(robot='<robot><start progress_m="0" speed="3"/></robot>'), ["speed"]),
    "missing_attribute": (document('<start x_m="0" y_m="0" heading_deg="0"/><straight/>'), ["length_m", "missing"]),
    "missing_heading": (document('<start x_m="0" y_m="0"/><straight length_m="5"/>'), ["heading_deg"]),
    "missing_direction": (document(ROUTE_OK + '<arc radius_m="5" angle_deg="30"/>'), ["direction"]),
    "not_a_number": (
        document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="ten"/>'),
        ["length_m", "ten"],
    ),
    "nan": (document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="nan"/>'), ["length_m", "nan"]),
    "infinite": (document('<start x_m="0" y_m="inf" heading_deg="0"/><straight length_m="5"/>'), ["y_m", "inf"]),
    "negative_length": (
        document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="-5"/>'),
        ["length_m", "-5"],
    ),
    "zero_radius_arc": (document(ROUTE_OK + '<arc radius_m="0" angle_deg="30" direction="left"/>'), ["radius_m"]),
    "zero_angle": (document(ROUTE_OK + '<corner angle_deg="0" direction="left"/>'), ["angle_deg"]),
    "over_full_turn": (document(ROUTE_OK + '<arc radius_m="5" angle_deg="400" direction="left"/>'), ["angle_deg"]),
    "bad_direction": (document(ROUTE_OK + '<arc radius_m="5" angle_deg="30" direction="up"/>'), ["direction", "up"]),
    "start_off_route": (document(robot='<robot><start progress_m="10"/></robot>'), ["progress_m"]),
    "bad_pivot": (document(robot='<robot><start pivot="wheel"/></robot>'), ["pivot", "wheel"]),
    "bad_brightness": (document().replace('brightness="0.15"', 'brightness="1.5"'), ["brightness"]),
    "bad_version": (document(root_attrs='format_version="3"'), ["format_version"]),
    "no_start": (document('<straight length_m="5"/>'), ["start"]),
    "wrong_root": ('<robot name="x"/>', ["scenario", "robot"]),
    "not_well_formed": (document().replace("</route>", ""), ["well-formed"]),
    "billion_laughs": (BILLION_LAUGHS, ["DTD"]),
    "external_entity": (EXTERNAL_ENTITY, ["DTD"]),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_files_raise_scenario_error_naming_file_and_field(write, case):
    text, fields = MALFORMED[case]
    path = write(f"{case}.xml", text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert path.name in message
    for field in fields:
        assert field in message, f"{field!r} not named in: {message}"
    if case == "external_entity":
        assert "root:" not in message  # nothing of /etc/passwd leaks into the message


def test_oversize_file_is_rejected_before_parsing(write):
    padding = "<!--" + "x" * (MAX_FILE_BYTES + 10) + "-->"
    path = write("huge.xml", document() + padding)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "huge.xml" in str(info.value)
    assert "bytes" in str(info.value) and str(MAX_FILE_BYTES) in str(info.value)


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match=r"absent\.xml"):
        load_scenario(tmp_path / "absent.xml")


def test_env_rejects_a_bad_scenario_path(write):
    path = write("broken_env.xml", document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="-1"/>'))
    with pytest.raises(ScenarioError, match=r"broken_env\.xml"):
        LineFollowEnv(route=str(path))


# ------------------------------------------------------------------ format 2
import hashlib  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from linefollow_agents.manoeuvre import ManoeuvreController  # noqa: E402
from linefollow_env import Arc, Floor, RobotParams, Route, Scenario, StartPose, Straight, default_robot  # noqa: E402
from linefollow_env.scenario import (  # noqa: E402
    SCHEMA,
    _Reader,
    example_path,
    parse_xml,
    save_scenario,
    schema_markdown,
)

REPO = Path(__file__).resolve().parents[1]
SHIPPED = ("route1", "route2", "route2_gentle", "route3", "route4", "two_robots", "textured_ground")
#: The file that now holds each version-1 paper route: Route-2's right-hand curve moved to
#: route2_gentle.xml when the calibration chose the winding road for route2.xml (README).
V1_FILE = {"route1": "route1", "route2": "route2_gentle", "route3": "route3", "route4": "route4"}


def _old_paper_scenario(name: str) -> Scenario:
    """The paper's routes exactly as the version-1 files described them, built in code."""
    rad = math.radians
    pieces, offset = {
        "route1": ([Straight(60.0)], 35.0),
        "route2": ([Straight(10.0), Arc(50.0, -rad(60.0)), Straight(10.0)], 0.0),
        "route3": (
            [
                Straight(20.0),
                Arc(0.0, -rad(90.0)),
                Straight(15.0),
                Arc(0.0, rad(90.0)),
                Straight(75.0),
                Arc(0.0, rad(90.0)),
                Straight(20.0),
            ],
            -50.0,
        ),
        "route4": ([Straight(20.0), Arc(10.0, -rad(360.0)), Straight(30.0)], -45.0),
    }[name]
    route = Route(pieces, (0.0, 0.0), rad(90.0), line_width_m=0.15, name=name, window_m=3.0)
    return Scenario(name, route, StartPose(0.0, 0.0, rad(offset), "sensors"), Floor(0.85, 0.15))


def _trajectory(route, steps: int = 500) -> np.ndarray:
    env = LineFollowEnv(route=route, action_mode="manoeuvre5")
    controller = ManoeuvreController(5)
    obs, info = env.reset(seed=0)
    rows = [(info["x"], info["y"], info["theta"])]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(controller.act(obs))
        rows.append((info["x"], info["y"], info["theta"]))
        if terminated or truncated:
            break
    return np.array(rows)


#: SHA-256 of 500 steps of (x, y, theta) under the 5-manoeuvre controller, recorded from the
#: version-1 files before they became format 2, with the robot of the time (= RobotParams()).
RECORDED_SHA256 = {
    "route1": "96be9cd230861f16f096c61ad34c81ee7e65b72dbd5d26e8f89eca6127920a58",
    "route2": "9dd28211d9eddd4c7e97f8b8ae2d5909795d8288831d2ae7f656465d8ce0d322",
    "route3": "45fb18c9574ddac2e3c32d1ccf081f1077faf41280c60d74dac421cc5d7191f0",
    "route4": "7e211917d8fb9360b89ba6e854b75dc5547c13c9380741ef5e393e2904f26dd6",
}


@pytest.mark.parametrize("name", PAPER_ROUTES)
def test_paper_files_give_bit_identical_trajectories(name):
    from_file = _trajectory(load_scenario(example_path(V1_FILE[name])))
    assert np.array_equal(from_file, _trajectory(_old_paper_scenario(name)))
    assert load_scenario(example_path(V1_FILE[name])).route.pieces == _old_paper_scenario(name).route.pieces
    if default_robot() == RobotParams():  # the recording's robot; a recalibration changes the numbers
        assert hashlib.sha256(from_file.tobytes()).hexdigest() == RECORDED_SHA256[name]


def test_route2_is_the_winding_road_of_the_same_length_and_curvature():
    winding = load_scenario(paper_route_path("route2")).route
    gentle = load_scenario(example_path("route2_gentle")).route
    assert winding.pieces == (
        Straight(10.0),
        *(Arc(50.0, s * math.radians(15.0)) for s in (-1, 1, -1, 1)),
        Straight(10.0),
    )
    assert winding.total_length_m == pytest.approx(gentle.total_length_m, abs=1e-9)
    assert winding.start_xy_m == gentle.start_xy_m and winding.start_heading_rad == gentle.start_heading_rad


@pytest.mark.parametrize("name", PAPER_ROUTES)
def test_paper_files_are_format_2_valid_and_override_nothing(name):
    path = paper_route_path(name)
    root = parse_xml(path.read_bytes(), str(path))
    assert root.attrib["format_version"] == "2"
    _Reader(str(path), 2).check(root)  # every element and attribute is in SCHEMA, counts respected
    scenario = load_scenario(path)
    assert len(scenario.robots) == 1 and scenario.robots[0].properties == ()
    assert scenario.robots[0].params == default_robot()
    assert scenario.time_step_s == 0.02 and scenario.objects == () and not scenario.ground.textured


def test_schema_doc_contains_the_generated_tables():
    text = (REPO / "docs" / "scenario_schema.md").read_text()
    assert schema_markdown() in text
    for path in SCHEMA:
        assert f"`{path}`" in text


@pytest.mark.parametrize("name", SHIPPED)
def test_save_load_round_trips(tmp_path, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        original = load_scenario(example_path(name))
        saved = save_scenario(original, tmp_path / f"{name}.xml")
        again = load_scenario(saved)
    assert again == original
    assert again.source != original.source
    assert save_scenario(again, tmp_path / "twice.xml").read_text() == saved.read_text()


def test_equality_compares_content():
    a, b = load_scenario(paper_route_path("route2")), load_scenario(paper_route_path("route2"))
    assert a == b and a.route is not b.route
    assert a != load_scenario(paper_route_path("route1"))
    assert _old_paper_scenario("route2").route.pieces == load_scenario(example_path("route2_gentle")).route.pieces


def test_version_1_files_still_load(write):
    v1 = document(
        '<start x_m="0" y_m="0" heading_deg="90"/><straight length_m="10"/>'
        '<arc radius_m="50" angle_deg="60" direction="right"/><straight length_m="10"/>',
        robot='<robot><start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/></robot>',
    )
    old = load_scenario(write("v1.xml", v1))
    new = load_scenario(example_path("route2_gentle"))
    assert old.route.pieces == new.route.pieces and old.start == new.start and old.floor == new.floor
    with pytest.raises(ScenarioError, match="format_version 2"):
        load_scenario(write("v1_objects.xml", document(extra="<objects/>")))


def test_backwards_compatible_fields():
    scenario = load_scenario(example_path("two_robots"))
    assert scenario.start == scenario.robots[0].start
    assert scenario.floor == Floor(0.85, 0.15)
    assert [r.name for r in scenario.robots] == ["lead", "slow"]
    assert scenario.robots[1].params.manoeuvres.cruise_duty == 0.45
    assert scenario.robots[1].params.motor == default_robot().motor  # left out: the default
    assert scenario.collisions.robots and scenario.collisions.objects
    assert {o.name for o in scenario.objects} == {"post", "crate"}
    # A Scenario built the first release's way still works.
    code = Scenario("s", Route([Straight(5.0)]))
    assert code.robots[0].start == code.start == StartPose()


def test_absolute_start_is_projected_and_the_env_starts_there():
    scenario = load_scenario(example_path("textured_ground"))
    robot = scenario.robots[0]
    assert robot.pose is not None and robot.start.pivot == "axle"
    assert robot.params.track_width_m == 0.35 and robot.params.sensors.pitch_m == 0.09
    env = LineFollowEnv(route=scenario, action_mode="manoeuvre5", robot=robot.params)
    _, info = env.reset()
    assert (info["x"], info["y"], info["theta"]) == pytest.approx((0.1, 1.0, math.radians(95.0)), abs=1e-12)


def test_polyline_becomes_corners_and_straights():
    scenario = load_scenario(example_path("textured_ground"))
    polyline = next(spec for spec in scenario.route_spec if spec.tag == "polyline")
    assert polyline.points == ((-6.0, 16.0), (-6.0, 26.0), (0.0, 30.0))
    x, y, _ = scenario.route.point_at(scenario.route.total_length_m - 5.0)
    assert (float(x), float(y)) == pytest.approx((0.0, 30.0), abs=1e-9)


def test_a_line_two_pitches_wide_warns(write):
    text = document(root_attrs='format_version="2"').replace('line_width_m="0.15"', 'line_width_m="0.2"')
    with pytest.warns(UserWarning, match="two sensor pitches"):
        load_scenario(write("wide.xml", text))


def test_route4_rejoin_is_allowed_but_a_second_lap_is_not(write):
    assert load_scenario(paper_route_path("route4")).route.total_length_m > 100
    lap = document(
        '<start x_m="0" y_m="0" heading_deg="90"/><straight length_m="20"/>'
        '<arc radius_m="10" angle_deg="360" direction="right"/><straight length_m="5"/>'
        '<arc radius_m="10" angle_deg="360" direction="right"/><straight length_m="5"/>',
        root_attrs='format_version="2"',
    )
    with pytest.raises(ScenarioError, match="cross or touch itself"):
        load_scenario(write("laps.xml", lap))


@pytest.mark.parametrize("route", ["route9", "Route3", "competition5", "no/such/route.xml", "x" * 5000])
def test_an_unknown_route_name_is_refused_with_the_shipped_names(route):
    names = r"neither a shipped scenario nor an existing file.*'route1'.*'competition4'.*'two_robots'"
    with pytest.raises(ScenarioError, match=names):
        resolve_scenario(route)
    with pytest.raises(ScenarioError, match=f"^{route[:100]}.*: neither"):
        gym.make("LineFollowManoeuvre5-v0", route=route)


def test_loading_with_a_robot_that_is_not_robot_params_is_named():
    from linefollow_env.parameters import ParameterError

    for bad in ("joint_fit", {"track_width_m": 0.6}, 3, True):
        with pytest.raises(ParameterError, match=r"robot=.* is invalid: expected None .* or a RobotParams"):
            load_scenario(paper_route_path("route1"), robot=bad)


def test_the_default_robot_may_not_start_inside_an_obstacle():
    from linefollow_env.scenario import ScenarioError, parse_scenario

    text = (
        '<scenario name="post" format_version="2"><route><start x_m="0" y_m="0" heading_deg="0"/>'
        '<straight length_m="10"/></route><objects><circle name="post" x_m="{x}" y_m="0" radius_m="0.5"/>'
        '</objects><collisions objects="true"/></scenario>'
    )
    with pytest.raises(ScenarioError, match=r"<circle> touches the default robot at its start.*'post'"):
        parse_scenario(text.format(x=0))
    assert parse_scenario(text.format(x=5)).objects[0].name == "post"  # on the route ahead: allowed
