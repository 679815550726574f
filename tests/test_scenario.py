"""Scenario XML files: the paper's four load; malformed and hostile files are rejected clearly."""

from __future__ import annotations

import math

import pytest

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
BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE scenario [
  <!ENTITY lol "lol">
  <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
  <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
  <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
]>
<scenario name="&lol3;" format_version="1"><route><start x_m="0" y_m="0" heading_deg="0"/>
<straight length_m="1"/></route></scenario>
"""

EXTERNAL_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE scenario [ <!ENTITY x SYSTEM "file:///etc/passwd"> ]>
<scenario name="&x;" format_version="1"><route><start x_m="0" y_m="0" heading_deg="0"/>
<straight length_m="1"/></route></scenario>
"""

MALFORMED = {
    "unknown_element": (document(ROUTE_OK + '<spiral turns="3"/>'), ["spiral"]),
    "unknown_top_element": (document(extra="<weather/>"), ["weather"]),
    "unknown_attribute": (document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="5" colour="red"/>'),
                          ["colour", "straight"]),
    "unknown_start_attribute": (document(robot='<robot><start progress_m="0" speed="3"/></robot>'), ["speed"]),
    "missing_attribute": (document('<start x_m="0" y_m="0" heading_deg="0"/><straight/>'), ["length_m", "missing"]),
    "missing_heading": (document('<start x_m="0" y_m="0"/><straight length_m="5"/>'), ["heading_deg"]),
    "missing_direction": (document(ROUTE_OK + '<arc radius_m="5" angle_deg="30"/>'), ["direction"]),
    "not_a_number": (document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="ten"/>'),
                     ["length_m", "ten"]),
    "nan": (document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="nan"/>'), ["length_m", "nan"]),
    "infinite": (document('<start x_m="0" y_m="inf" heading_deg="0"/><straight length_m="5"/>'), ["y_m", "inf"]),
    "negative_length": (document('<start x_m="0" y_m="0" heading_deg="0"/><straight length_m="-5"/>'),
                        ["length_m", "-5"]),
    "zero_radius_arc": (document(ROUTE_OK + '<arc radius_m="0" angle_deg="30" direction="left"/>'), ["radius_m"]),
    "zero_angle": (document(ROUTE_OK + '<corner angle_deg="0" direction="left"/>'), ["angle_deg"]),
    "over_full_turn": (document(ROUTE_OK + '<arc radius_m="5" angle_deg="400" direction="left"/>'), ["angle_deg"]),
    "bad_direction": (document(ROUTE_OK + '<arc radius_m="5" angle_deg="30" direction="up"/>'), ["direction", "up"]),
    "start_off_route": (document(robot='<robot><start progress_m="10"/></robot>'), ["progress_m"]),
    "bad_pivot": (document(robot='<robot><start pivot="wheel"/></robot>'), ["pivot", "wheel"]),
    "bad_brightness": (document().replace('brightness="0.15"', 'brightness="1.5"'), ["brightness"]),
    "bad_version": (document(root_attrs='format_version="2"'), ["format_version"]),
    "no_start": (document('<straight length_m="5"/>'), ["start"]),
    "wrong_root": ('<robot name="x"/>', ["scenario", "robot"]),
    "not_well_formed": (document().replace("</route>", ""), ["well-formed"]),
    "billion_laughs": (BILLION_LAUGHS, ["DTD"]),
    "external_entity": (EXTERNAL_ENTITY, ["DTD"]),
}  # fmt: skip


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
