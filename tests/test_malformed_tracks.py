"""Malformed competition tracks: every broken crossing or gap rule is one ScenarioError naming the
file, the line, the element and field, and the allowed range (tests/test_malformed_scenarios.py's
harness: one edit of its valid base document per case). Nothing is clamped.

Crossing bodies are the generator's loop motif (straight, arc of 360 - angle, straight back),
with the heading-90 start of the base document: for radius r the straights reach the crossing
after t = r (1 - cos phi) / -sin phi on the second and delta = -r (sin phi + t/r cos phi) before
the arc's start on the first (phi = 360 - angle); r = 3 m, 3 m of straight before the crossing.
"""

from __future__ import annotations

import pytest

from linefollow_env.parameters import CROSSING_SPACING_M, CROSSING_STRAIGHT_M, GAP_LEAD_M, GAP_MAX_M
from linefollow_env.scenario import load_scenario
from tests.test_malformed_scenarios import ARC, BASE, STRAIGHT, assert_edit_fails

BODY = STRAIGHT + "\n    " + ARC + "\n    " + STRAIGHT


#: A straight then a left right-angle corner.
CORNERED = '<straight length_m="{}"/>\n    <corner angle_deg="90" direction="left"/>'


def pieces(*lines: str) -> str:
    return "\n    ".join(lines)


def gapped(*gaps: str, piece: str = STRAIGHT) -> str:
    """The base's first straight with <gap> children."""
    inner = "".join(f"\n      {gap}" for gap in gaps)
    return piece.replace("/>", ">") + inner + "\n    </" + piece.split()[0][1:] + ">"


# name: (old, new, field, marker of the line the error must name, fragment of the allowed range)
EDITS = {
    "crossing_at_45_deg": (
        BODY,
        pieces(
            '<straight length_m="4.24264"/>',
            '<arc radius_m="3" angle_deg="315" direction="left"/>',
            '<straight length_m="4.74264"/>',
        ),
        "angle_deg",
        'length_m="4.74264"',
        "60..120 deg",
    ),
    "crossing_at_135_deg": (
        BODY,
        pieces(
            '<straight length_m="10.24264"/>',
            '<arc radius_m="3" angle_deg="225" direction="left"/>',
            '<straight length_m="10.74264"/>',
        ),
        "angle_deg",
        'length_m="10.74264"',
        "60..120 deg",
    ),
    "crossing_too_near_a_corner": (
        BODY,
        pieces(
            '<straight length_m="3"/>',
            '<corner angle_deg="30" direction="left"/>',
            '<straight length_m="3.5"/>',
            '<arc radius_m="3" angle_deg="270" direction="left"/>',
            '<straight length_m="6"/>',
        ),
        "crossing",
        'length_m="3.5"',
        f"straight for {CROSSING_STRAIGHT_M:g} m",
    ),
    "crossings_too_close": (
        BODY,
        pieces(*(CORNERED.format(n) for n in (10, 5, 4, 10, 1)), '<straight length_m="8"/>'),
        "crossing",
        'length_m="8"',
        f"expected at least {CROSSING_SPACING_M:g} m",
    ),
    "crossing_loop_too_short": (
        BODY,
        pieces(*(CORNERED.format(n) for n in (3, 1, 1)), '<straight length_m="3.5"/>'),
        "crossing",
        'length_m="3.5"',
        "at least 6 m",
    ),
    "gap_too_long": (STRAIGHT, gapped('<gap at_m="3" length_m="2"/>'), "length_m", "<gap", f"(0, {GAP_MAX_M:g}]"),
    "gap_beyond_its_piece": (STRAIGHT, gapped('<gap at_m="9" length_m="1.5"/>'), "at_m", "<gap", "< 10"),
    "dashes_overlapping": (
        STRAIGHT,
        gapped('<gap at_m="2" length_m="0.5" count="3" period_m="0.6"/>'),
        "period_m",
        "<gap",
        f"period_m >= length_m + {GAP_LEAD_M:g}",
    ),
    "dashes_without_period": (
        STRAIGHT,
        gapped('<gap at_m="2" length_m="0.5" count="3"/>'),
        "period_m",
        "<gap",
        "needs period_m",
    ),
    "gaps_overlapping": (
        STRAIGHT,
        gapped('<gap at_m="2" length_m="1"/>', '<gap at_m="2.5" length_m="1"/>'),
        "gap",
        '<gap at_m="2.5"',
        "expected gaps apart",
    ),
    "gaps_too_close": (
        STRAIGHT,
        gapped('<gap at_m="2" length_m="1"/>', '<gap at_m="3.2" length_m="1"/>'),
        "gap",
        '<gap at_m="3.2"',
        f"expected at least {GAP_LEAD_M:g} m",
    ),
    "gap_on_a_corner": (
        BODY,
        pieces(gapped('<gap at_m="9" length_m="0.8"/>'), '<corner angle_deg="90" direction="right"/>', STRAIGHT),
        "gap",
        "<gap",
        "is on a corner",
    ),
    "gap_inside_a_corner": (
        BODY,
        pieces(
            STRAIGHT,
            '<corner angle_deg="90" direction="right">\n      <gap at_m="0" length_m="0.5"/>\n    </corner>',
            STRAIGHT,
        ),
        "gap",
        "<gap",
        "allowed",
    ),
    "gap_at_a_crossing": (
        BODY,
        pieces(
            gapped('<gap at_m="2.8" length_m="0.5"/>', piece='<straight length_m="6"/>'),
            '<arc radius_m="3" angle_deg="270" direction="left"/>',
            '<straight length_m="6"/>',
        ),
        "gap",
        "<gap",
        "clear of crossings",
    ),
    "gap_at_the_start": (
        STRAIGHT,
        gapped('<gap at_m="0.1" length_m="0.5"/>'),
        "gap",
        "<gap",
        f"{GAP_LEAD_M:g} m of line after the route's start",
    ),
}


@pytest.mark.parametrize("case", sorted(EDITS))
def test_broken_track_rule_is_a_scenario_error_naming_file_line_field_and_range(tmp_path, case):
    old, new, field, marker, allowed = EDITS[case]
    message = assert_edit_fails(lambda name, text: _write(tmp_path / name, text), case, old, new, field, marker)
    assert allowed in message, message


def _write(path, text: str):
    path.write_text(text, encoding="utf-8")
    return path


def test_valid_crossing_and_gaps_load(tmp_path):
    dashed = gapped('<gap at_m="4" length_m="0.3" count="3" period_m="0.8"/>', piece='<straight length_m="8"/>')
    body = pieces(
        gapped('<gap at_m="0.5" length_m="0.3"/>', piece='<straight length_m="6"/>'),
        '<arc radius_m="3" angle_deg="270" direction="left"/>',
        dashed,
    )
    scenario = load_scenario(_write(tmp_path / "ok.xml", BASE.replace(BODY, body, 1)))
    s_second = 6.0 + 3.0 * 4.71238898038469
    expected = [(0.5, 0.8)] + [(s_second + 4 + 0.8 * k, s_second + 4.3 + 0.8 * k) for k in range(3)]
    assert len(scenario.route.gaps) == 4
    for got, want in zip(scenario.route.gaps, expected, strict=True):
        assert got == pytest.approx(want)
