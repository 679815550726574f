"""Malformed and hostile scenario files: every fault is one ScenarioError naming file, line, field.

Each case edits one line of a valid format-2 document (each element on its own line) and names
the field the error must report and a marker locating the line it must point at. None may
escape as a raw parser, numpy or dataclass error.
"""

from __future__ import annotations

import warnings

import pytest

from linefollow_env.scenario import MAX_FILE_BYTES, ScenarioError, load_scenario

BASE = """<?xml version="1.0" encoding="utf-8"?>
<scenario name="t" format_version="2">
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="10"/>
    <arc radius_m="5" angle_deg="90" direction="right"/>
    <straight length_m="10"/>
  </route>
  <robot name="a">
    <sensors pitch_m="0.1" polarity="bright"/>
    <manoeuvres cruise_duty="0.6"/>
    <start progress_m="1"/>
  </robot>
  <objects>
    <circle name="post" x_m="5" y_m="2" radius_m="0.3"/>
  </objects>
  <collisions robots="true" objects="true"/>
</scenario>
"""

STRAIGHT = '<straight length_m="10"/>'
ARC = '<arc radius_m="5" angle_deg="90" direction="right"/>'
START = '<start progress_m="1"/>'
ROUTE_START = '<start x_m="0" y_m="0" heading_deg="90"/>'

# name: (old, new, field, marker of the line the error must name)
EDITS = {
    "unknown_element": (STRAIGHT, STRAIGHT + '\n    <spiral turns="3"/>', "spiral", "<spiral"),
    "unknown_top_element": ("  <objects>", '  <weather rain="1"/>\n  <objects>', "weather", "<weather"),
    "unknown_attribute": (STRAIGHT, '<straight length_m="10" colour="red"/>', "colour", "colour"),
    "wrong_unit_length_cm": (STRAIGHT, '<straight length_cm="1000"/>', "length_cm", "length_cm"),
    "wrong_unit_heading_rad": (
        ROUTE_START,
        '<start x_m="0" y_m="0" heading_rad="1.57"/>',
        "heading_rad",
        "heading_rad",
    ),
    "missing_length": (STRAIGHT, "<straight/>", "length_m", "<straight/>"),
    "missing_route_heading": (ROUTE_START, '<start x_m="0" y_m="0"/>', "heading_deg", '<start x_m="0" y_m="0"/>'),
    "missing_direction": (ARC, '<arc radius_m="5" angle_deg="90"/>', "direction", "<arc"),
    "missing_obstacle_radius": ('radius_m="0.3"', "", "radius_m", "<circle"),
    "not_a_number": (STRAIGHT, '<straight length_m="ten"/>', "length_m", '"ten"'),
    "nan": (STRAIGHT, '<straight length_m="nan"/>', "length_m", '"nan"'),
    "infinite": (ROUTE_START, '<start x_m="0" y_m="inf" heading_deg="90"/>', "y_m", '"inf"'),
    "overflow_to_infinity": (STRAIGHT, '<straight length_m="1e999"/>', "length_m", "1e999"),
    "underscore_number": (STRAIGHT, '<straight length_m="1_0"/>', "length_m", "1_0"),
    "arabic_indic_digits": (STRAIGHT, '<straight length_m="\u0661\u0660"/>', "length_m", "length_m"),
    "negative_length": (STRAIGHT, '<straight length_m="-5"/>', "length_m", '"-5"'),
    "negative_radius": (ARC, '<arc radius_m="-5" angle_deg="90" direction="right"/>', "radius_m", '"-5"'),
    "zero_radius_arc": (ARC, '<arc radius_m="0" angle_deg="90" direction="right"/>', "radius_m", 'radius_m="0"'),
    "negative_line_width": ('line_width_m="0.15"', 'line_width_m="-0.15"', "line_width_m", "line_width_m"),
    "negative_obstacle_radius": ('radius_m="0.3"', 'radius_m="-0.3"', "radius_m", "<circle"),
    "corner_180": (ARC, '<corner angle_deg="180" direction="left"/>', "angle_deg", "<corner"),
    "arc_over_full_turn": (ARC, '<arc radius_m="5" angle_deg="400" direction="right"/>', "angle_deg", '"400"'),
    "bad_direction": (ARC, '<arc radius_m="5" angle_deg="90" direction="up"/>', "direction", '"up"'),
    "bad_polarity": ('polarity="bright"', 'polarity="green"', "polarity", "green"),
    "polarity_cannot_see_line": ('polarity="bright"', 'polarity="dark"', "polarity", 'polarity="dark"'),
    "bad_pivot": (START, '<start progress_m="1" pivot="wheel"/>', "pivot", "wheel"),
    "bad_boolean": ('robots="true"', 'robots="yes"', "robots", "<collisions"),
    "brightness_above_one": ('<ground brightness="0.15"/>', '<ground brightness="1.5"/>', "brightness", "<ground"),
    "line_as_dark_as_ground": ('line_brightness="0.85"', 'line_brightness="0.15"', "line_brightness", "<route "),
    "zero_time_step": ('time_step_s="0.02"', 'time_step_s="0"', "time_step_s", "<simulation"),
    "sensor_count_7": ('<sensors pitch_m="0.1"', '<sensors count="7" pitch_m="0.1"', "count", "<sensors"),
    "deltas_wrong_count": (
        '<manoeuvres cruise_duty="0.6"/>',
        '<manoeuvres deltas_5_duty="0.1 0.2"/>',
        "deltas_5_duty",
        "<manoeuvres",
    ),
    "deltas_not_growing": (
        '<manoeuvres cruise_duty="0.6"/>',
        '<manoeuvres deltas_5_duty="0.04 0.1 0.08 0.28 0.4"/>',
        "deltas_5_duty",
        "<manoeuvres",
    ),
    "start_beyond_route_end": (START, '<start progress_m="40"/>', "progress_m", 'progress_m="40"'),
    "negative_progress": (START, '<start progress_m="-1"/>', "progress_m", 'progress_m="-1"'),
    "start_off_route_laterally": (
        START,
        '<start progress_m="1" lateral_offset_m="1.5"/>',
        "lateral_offset_m",
        "lateral_offset_m",
    ),
    "absolute_start_off_route": (START, '<start x_m="30" y_m="1" heading_deg="90"/>', "x_m", 'x_m="30"'),
    "absolute_start_incomplete": (START, '<start x_m="0" y_m="1"/>', "heading_deg", '<start x_m="0" y_m="1"/>'),
    "mixed_start_forms": (START, '<start progress_m="1" x_m="0" y_m="1" heading_deg="90"/>', "x_m", 'x_m="0" y_m="1"'),
    "start_inside_obstacle": ('x_m="5" y_m="2"', 'x_m="0.2" y_m="1.2"', "start", START),
    "line_narrower_than_pitch": ('<sensors pitch_m="0.1"', '<sensors pitch_m="0.2"', "line_width_m", "<route "),
    "self_intersecting_route": (
        ARC + "\n    " + STRAIGHT,
        '<corner angle_deg="120" direction="right"/>\n    <straight length_m="10"/>\n'
        '    <corner angle_deg="120" direction="right"/>\n    <straight length_m="12"/>',
        "route",
        'length_m="12"',
    ),
    "parallel_too_close": (
        ARC + "\n    " + STRAIGHT,
        '<arc radius_m="0.1" angle_deg="180" direction="right"/>\n    <straight length_m="10"/>',
        "route",
        'length_m="10"/>\n  </route>',
    ),
    "no_pieces": ("    " + STRAIGHT + "\n    " + ARC + "\n    " + STRAIGHT + "\n", "", "straight", "<route "),
    "piece_before_start": (ROUTE_START + "\n    " + STRAIGHT, STRAIGHT + "\n    " + ROUTE_START, "start", STRAIGHT),
    "two_routes": (
        "  </route>",
        '  </route>\n  <route><start x_m="0" y_m="0" heading_deg="0"/></route>',
        "route",
        "<scenario ",
    ),
    "duplicate_robot_name": (
        "  <objects>",
        '  <robot name="a"><start progress_m="8"/></robot>\n  <objects>',
        "name",
        '<robot name="a"><start',
    ),
    "text_in_element": (STRAIGHT, '<straight length_m="10">long</straight>', "text", "long"),
    "polyline_repeated_point": (
        ARC,
        '<polyline>\n      <point x_m="0" y_m="10"/>\n    </polyline>',
        "polyline",
        "<polyline>",
    ),
    "format_2_element_in_version_1": ('format_version="2"', 'format_version="1"', "simulation", "<simulation"),
    "bad_format_version": ('format_version="2"', 'format_version="3"', "format_version", "<scenario "),
}


def _line_of(text: str, marker: str) -> int:
    index = text.index(marker)
    return text.count("\n", 0, index) + 1


@pytest.fixture
def write(tmp_path):
    def make(name: str, data: str | bytes):
        path = tmp_path / name
        path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
        return path

    return make


def test_the_base_document_is_valid(write):
    scenario = load_scenario(write("base.xml", BASE))
    assert scenario.robots[0].name == "a" and scenario.collisions.objects


def assert_edit_fails(write, case: str, old: str, new: str, field: str, marker: str) -> str:
    """BASE with ``old`` replaced by ``new`` must fail to load with one ScenarioError naming the
    file, the line holding ``marker`` and ``field``; returns the message."""
    assert old in BASE, case
    text = BASE.replace(old, new, 1)
    path = write(f"{case}.xml", text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ScenarioError) as info:
            load_scenario(path)
    error = info.value
    message = str(error)
    line = _line_of(text, marker)
    assert message.startswith(f"{path}, line {line}:"), f"{case}: expected line {line}: {message}"
    assert error.line == line
    assert error.field == field, f"{case}: field {error.field!r} != {field!r}: {message}"
    if field:
        assert field in message, message
    return message


@pytest.mark.parametrize("case", sorted(EDITS))
def test_fault_is_a_scenario_error_naming_file_line_and_field(write, case):
    message = assert_edit_fails(write, case, *EDITS[case])
    assert "expected" in message or "allowed" in message or "needs" in message, message


def test_wrong_unit_names_the_right_one(write):
    path = write("unit.xml", BASE.replace(STRAIGHT, '<straight length_cm="1000"/>', 1))
    with pytest.raises(ScenarioError, match=r"wrong unit.*'length_m'"):
        load_scenario(path)


# ------------------------------------------------------------------ hostile and broken files
BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE scenario [
  <!ENTITY lol "lol">
  <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
  <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
  <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
]>
<scenario name="&lol3;" format_version="2"><route><start x_m="0" y_m="0" heading_deg="0"/>
<straight length_m="1"/></route></scenario>
"""


def test_entity_expansion_bomb(write):
    path = write("laughs.xml", BILLION_LAUGHS)
    with pytest.raises(ScenarioError, match="DTD") as info:
        load_scenario(path)
    assert info.value.line == 2 and info.value.field == "DTD"


def test_external_entity_cannot_read_a_local_file(write, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET")
    text = (
        f'<?xml version="1.0"?>\n<!DOCTYPE scenario [ <!ENTITY x SYSTEM "file://{secret}"> ]>\n'
        '<scenario name="&x;" format_version="2"><route><start x_m="0" y_m="0" heading_deg="0"/>'
        '<straight length_m="1"/></route></scenario>\n'
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(write("xxe.xml", text))
    assert "TOPSECRET" not in str(info.value)
    assert info.value.line == 2 and info.value.field == "DTD"


def test_plain_dtd_is_forbidden(write):
    text = BASE.replace("<scenario ", "<!DOCTYPE scenario>\n<scenario ", 1)
    with pytest.raises(ScenarioError, match="DTD") as info:
        load_scenario(write("dtd.xml", text))
    assert info.value.line == 2


def test_undeclared_entity_is_not_well_formed(write):
    text = BASE.replace('name="t"', 'name="&x;"')
    with pytest.raises(ScenarioError, match="well-formed") as info:
        load_scenario(write("entity.xml", text))
    assert info.value.line == 2 and info.value.field == "xml"


def test_truncated_file(write):
    text = BASE[: BASE.index("<robot")]
    with pytest.raises(ScenarioError, match="well-formed") as info:
        load_scenario(write("truncated.xml", text))
    assert info.value.line == text.count("\n") + 1


def test_wrong_root(write):
    with pytest.raises(ScenarioError, match="<scenario>") as info:
        load_scenario(write("root.xml", '<?xml version="1.0"?>\n<robot name="x"/>\n'))
    assert info.value.line == 2 and info.value.field == "scenario"


def test_oversize_file_is_refused_before_parsing(write):
    path = write("huge.xml", BASE + "<!--" + "x" * MAX_FILE_BYTES + "-->")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(MAX_FILE_BYTES) in str(info.value) and "huge.xml" in str(info.value)


def test_not_utf8_garbage(write):
    with pytest.raises(ScenarioError, match="well-formed"):
        load_scenario(write("garbage.xml", b"\xff\xfe\x00<scen"))


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"absent\.xml"):
        load_scenario(tmp_path / "absent.xml")


def test_there_are_at_least_25_distinct_faults():
    hostile = 9  # the file-level tests above
    assert len(EDITS) + hostile >= 25
