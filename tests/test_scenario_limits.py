"""Scenario files against the loader's documented size limits (issue 12).

Every hostile file the fuzz campaign found is refused with a ScenarioError naming the field and
the limit, before anything of its size is built; the largest accepted scenario at each limit
loads within a second of CPU time and 200 MB.

The resource bounds are not benchmarks: they are ten to a hundred times what these loads take
(tens of milliseconds, tens of MB), so they only catch a blow-up (the files below took 10-40 s
and 1-6 GB before the limits), never a slow machine. The loading thread's CPU time
(``time.thread_time``) is used, not wall time, so that other processes on the machine (and other
threads of the test process: numba's, Ray's) do not count; memory is tracemalloc's
peak, which includes numpy's arrays.
"""

from __future__ import annotations

import math
import time
import tracemalloc
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from scenario_builders import AT_LIMITS, HEAD, NARROW_LINE_M, START, scenario, serpentine, zigzag_polyline

import linefollow_env  # noqa: F401  (registers the ids)
from linefollow_env import random_route
from linefollow_env.scenario import (
    LIMITS,
    SCHEMA,
    ScenarioError,
    example_path,
    load_scenario,
    parse_scenario,
    parse_xml,
    save_scenario,
)
from linefollow_env.scenario import reader as reader_module
from linefollow_env.scenario.limits import (
    MAX_COORDINATE_M,
    MAX_ELEMENTS,
    MAX_GROUND_PATCHES,
    MAX_NESTING_DEPTH,
    MAX_OBJECTS,
    MAX_RADIUS_M,
    MAX_ROBOTS,
    MAX_ROUTE_LENGTH_M,
    MAX_ROUTE_PARTS,
    MIN_TIME_STEP_S,
    limits_markdown,
)

#: Generous bounds that catch a blow-up (see the module docstring).
CPU_BOUND_S = 1.0
MEMORY_BOUND_B = 200e6


def cost(load: Callable[[], Any]) -> tuple[Any, float, float]:
    """``load()``'s result (or the ScenarioError it raised), its CPU seconds (the best of up to three
    runs) and traced peak bytes (a run of its own: tracemalloc slows Python down, so the time is
    taken without it)."""

    def run() -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                return load()
            except ScenarioError as exc:
                return exc

    # The best of up to three runs: a blow-up is slow every time, while a run that shares the
    # process with a long test session can be slowed by what came before it (caches, the GC).
    seconds = math.inf
    for _ in range(3):
        start = time.thread_time()
        result = run()
        seconds = min(seconds, time.thread_time() - start)
        if seconds < CPU_BOUND_S:
            break
    tracemalloc.start()
    try:
        run()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return result, seconds, peak


def refused(text: str | bytes, name: str = "hostile.xml") -> ScenarioError:
    """The ScenarioError ``text`` raises, checked to come cheaply."""
    error, seconds, peak = cost(lambda: parse_scenario(text, name))
    assert isinstance(error, ScenarioError), f"{name} loaded: {error!r}"
    assert seconds < CPU_BOUND_S and peak < MEMORY_BOUND_B, (name, seconds, peak)
    assert str(error).startswith(name), error
    return error


def one_piece(piece: str) -> str:
    return HEAD.format(name="t") + f"<route>{START}{piece}</route></scenario>\n"


# ------------------------------------------------------------------ the campaign's reproducers
@pytest.mark.parametrize(
    ("piece", "element", "field"),
    [
        ('<straight length_m="1e300"/>', "straight", "length_m"),  # was numpy "Maximum allowed size exceeded"
        ('<straight length_m="1.7976931348623157e308"/>', "straight", "length_m"),  # was OverflowError
        ('<straight length_m="1e9"/>', "straight", "length_m"),  # was MemoryError (74.5 GiB)
        ('<straight length_m="1e6"/>', "straight", "length_m"),  # the valid 227-byte file: 12.7 s, 4.2 GB
        ('<straight length_m="3e5"/>', "straight", "length_m"),  # passed 1 GB
        ('<straight length_m="1"/><arc radius_m="1e6" angle_deg="1" direction="left"/>', "arc", "radius_m"),
        ('<polyline><point x_m="1e9" y_m="0"/></polyline>', "polyline/point", "x_m"),  # was MemoryError
    ],
)
def test_huge_values_are_refused_naming_the_field_and_limit(piece, element, field):
    error = refused(one_piece(piece))
    assert error.field == field
    spec = SCHEMA[f"scenario/route/{element}"].attribute(field)
    assert spec is not None and spec.maximum is not None
    assert f"{spec.maximum:g}]" in str(error) and "out of range" in str(error)


def test_a_long_route_of_short_pieces_is_refused_on_its_total_length():
    # 30 straights of 100 m: each within its own limit, together 3 000 m.
    error = refused(one_piece('<straight length_m="100"/>' * 30))
    assert error.field == "route" and "3000" in str(error) and f"{MAX_ROUTE_LENGTH_M:g} m" in str(error)


def test_tiny_time_step_is_refused_at_gym_make(tmp_path):
    # Was an OverflowError at gym.make (and a cast of inf to int64).
    path = tmp_path / "dt.xml"
    path.write_text(
        HEAD.format(name="dt") + '<simulation time_step_s="1e-300"/>'
        f'<route>{START}<straight length_m="10"/></route></scenario>\n'
    )
    with pytest.raises(ScenarioError, match=r"time_step_s='1e-300' is out of range.*0\.0001") as info:
        gym.make("LineFollow-v0", route=str(path))
    assert info.value.field == "time_step_s"


def test_the_shortest_time_step_steps_finitely(tmp_path):
    path = tmp_path / "dt.xml"
    path.write_text(
        HEAD.format(name="dt") + f'<simulation time_step_s="{MIN_TIME_STEP_S!r}"/>'
        f'<route>{START}<straight length_m="10"/></route></scenario>\n'
    )
    env = gym.make("LineFollowPWM-v0", route=str(path))
    env.reset(seed=0)
    for _ in range(50):
        _, reward, *_, info = env.step(np.array([0.6, 0.6]))
        assert math.isfinite(reward) and all(math.isfinite(info[k]) for k in ("x", "y", "progress"))
    assert info["x"] > 0  # it moved, a tenth of a millisecond at a time
    env.close()


@pytest.mark.parametrize("encoding", ["utfn8", "rot13", "utf-16", "cp1252"])
def test_unsupported_encodings_are_refused(encoding):
    # "utfn8" was a LookupError; other codecs would reach Python's codec registry.
    text = f'<?xml version="1.0" encoding="{encoding}"?>\n' + one_piece('<straight length_m="1"/>').split("\n", 1)[1]
    error = refused(text)
    assert error.field == "encoding" and encoding in str(error) and "UTF-8" in str(error)


def test_an_unknown_encoding_behind_a_byte_order_mark_is_refused():
    # The declaration check looks at the file's start; behind a BOM expat itself meets the name.
    body = one_piece('<straight length_m="1"/>').split("\n", 1)[1]
    text = b"\xef\xbb\xbf" + b'<?xml version="1.0" encoding="utfn8"?>\n' + body.encode()
    error = refused(text, "bom.xml")
    assert error.field == "encoding" and "utfn8" in str(error)


@pytest.mark.parametrize("encoding", ["UTF-8", "us-ascii", "ISO-8859-1"])
def test_supported_encodings_load(encoding):
    text = f'<?xml version="1.0" encoding="{encoding}"?>\n' + one_piece('<straight length_m="1"/>').split("\n", 1)[1]
    assert parse_scenario(text).route.total_length_m == 1.0


def test_deep_nesting_is_refused_while_parsing():
    # 100 000 levels in 700 KB (under the file-size limit) took 11.6 s and 6 GB to build.
    depth = 100_000
    text = HEAD.format(name="deep") + "<a>" * depth + "</a>" * depth + "</scenario>\n"
    assert len(text) < 1_000_000
    error = refused(text)
    assert error.field == "nesting depth" and f"at most {MAX_NESTING_DEPTH}" in str(error)
    assert f"nested {MAX_NESTING_DEPTH + 1} elements deep" in str(error)


def test_nesting_at_the_depth_limit_is_parsed_then_refused_by_the_schema():
    inner = "<a>" * (MAX_NESTING_DEPTH - 1) + "</a>" * (MAX_NESTING_DEPTH - 1)
    error = refused(HEAD.format(name="d") + inner + "</scenario>\n")
    assert "unknown element <a>" in str(error) and error.field == "a"


def test_element_count_is_limited_while_parsing():
    filler = "<a/>" * (MAX_ELEMENTS - 1)  # with the root: exactly the limit
    root = parse_xml(f"<scenario>{filler}</scenario>")
    assert len(root.children) == MAX_ELEMENTS - 1
    error = refused(f'<scenario format_version="2">{filler}<a/></scenario>')
    assert error.field == "elements" and f"at most {MAX_ELEMENTS}" in str(error)


def test_ten_thousand_point_polyline_is_refused_while_parsing():
    # Took 40.8 s before being rejected; now its 10 000th element stops the parser.
    error = refused(scenario("poly", zigzag_polyline(10_000, 0.2, 0.05)))
    assert error.field == "elements" and f"at most {MAX_ELEMENTS}" in str(error)


def test_ten_thousand_and_one_pieces_are_refused():
    # Took 10 s.
    error = refused(one_piece('<straight length_m="0.1"/>' * 10_001))
    assert error.field == "elements"


def test_route_parts_are_limited_before_the_route_is_built():
    pieces = '<corner angle_deg="10" direction="left"/><straight length_m="0.1"/>' * (MAX_ROUTE_PARTS // 2)
    error = refused(one_piece(pieces + '<straight length_m="0.1"/>'))
    assert error.field == "route" and str(MAX_ROUTE_PARTS + 1) in str(error)
    assert f"at most {MAX_ROUTE_PARTS}" in str(error) and "route parts limit" in str(error)
    polyline = zigzag_polyline(MAX_ROUTE_PARTS, 0.2, 0.05)  # with its own element: one part too many
    assert refused(scenario("poly", polyline)).field == "route"


def test_five_thousand_robots_are_refused():
    # 5 000 robots with collisions passed 1 GB; their 10 000 elements stop the parser.
    robots = "".join(f'<robot><start progress_m="{k * 0.5}"/></robot>' for k in range(5000))
    text = scenario("crowd", '<straight length_m="2000"/>', after=robots + '<collisions robots="true"/>')
    assert refused(text).field == "elements"


def test_robots_are_limited():
    robots = "".join(f'<robot name="r{k}"/>' for k in range(MAX_ROBOTS + 1))
    error = refused(scenario("crowd", '<straight length_m="200"/>', after=robots + '<collisions robots="true"/>'))
    assert error.field == "robot" and f"at most {MAX_ROBOTS} <robot>, found {MAX_ROBOTS + 1}" in str(error)


@pytest.mark.parametrize(("where", "limit"), [("objects", MAX_OBJECTS), ("ground", MAX_GROUND_PATCHES)])
def test_obstacles_and_patches_are_limited(where, limit):
    brightness = ' brightness="0.4"' if where == "ground" else ""
    shapes = "".join(f'<circle x_m="{k}" y_m="9" radius_m="0.1"{brightness}/>' for k in range(limit + 1))
    element = f"<{where}>{shapes}</{where}>"
    text = scenario(
        "shapes",
        '<straight length_m="10"/>',
        before=element if where == "ground" else "",
        after=element if where == "objects" else "",
    )
    error = refused(text)
    assert error.field == "rectangle" and f"at most {limit}" in str(error) and str(limit + 1) in str(error)


def test_a_route_folded_onto_itself_is_refused_quickly():
    # 199 passes over the same 10 m: every sample is close to ~200 others (a 2 KB file that
    # ran out of memory before the self-contact search was chunked).
    points = "".join(f'<point x_m="{10 if k % 2 == 0 else 0}" y_m="{0.001 * k!r}"/>' for k in range(199))
    error = refused(one_piece(f"<polyline>{points}</polyline>"))
    assert error.field == "route" and "cross or touch itself" in str(error)


def test_text_errors_name_a_field():
    error = refused(one_piece('<straight length_m="1">ten metres</straight>'))
    assert error.field == "text" and error.element == "straight" and "ten metres" in str(error)


def test_gym_make_parses_the_file_once(tmp_path, monkeypatch):
    calls = []
    original = reader_module.parse_xml
    monkeypatch.setattr(reader_module, "parse_xml", lambda *a, **k: calls.append(a[1]) or original(*a, **k))
    path = tmp_path / "big.xml"
    path.write_text(serpentine())
    env = gym.make("LineFollow-v0", route=str(path))
    assert calls == [str(path)]
    env.close()


# ------------------------------------------------------------------ at the limits
@pytest.mark.parametrize("name", sorted(AT_LIMITS))
def test_the_largest_accepted_scenario_loads_within_a_second_and_200_mb(name):
    text = AT_LIMITS[name]()
    scenario_, seconds, peak = cost(lambda: parse_scenario(text, name))
    assert not isinstance(scenario_, ScenarioError), scenario_
    assert seconds < CPU_BOUND_S, f"{name}: {seconds:.2f} s CPU"
    assert peak < MEMORY_BOUND_B, f"{name}: {peak / 1e6:.0f} MB"


def test_the_at_limit_scenarios_are_at_their_limits():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parts = parse_scenario(AT_LIMITS["route_parts"]())
        longest = parse_scenario(AT_LIMITS["route_length_wide_line"]())
        crowd = parse_scenario(AT_LIMITS["robots_objects_patches"]())
        extremes = parse_scenario(AT_LIMITS["extreme_values"]())
    assert len(parts.route_spec[0].points) + 1 == MAX_ROUTE_PARTS and parts.route.line_width_m == NARROW_LINE_M
    assert longest.route.total_length_m == MAX_ROUTE_LENGTH_M
    assert len(crowd.robots) == MAX_ROBOTS and len(crowd.objects) == MAX_OBJECTS
    assert len(crowd.ground.patches) == MAX_GROUND_PATCHES
    assert extremes.route.start_xy_m == (MAX_COORDINATE_M, -MAX_COORDINATE_M)
    assert extremes.route.pieces[1].radius_m == MAX_RADIUS_M and extremes.time_step_s == MIN_TIME_STEP_S


def test_one_more_than_each_count_limit_is_refused():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        text = AT_LIMITS["route_parts"]().replace("</polyline>", '<point x_m="2000" y_m="0"/></polyline>')
        assert refused(text).field == "route"
        crowd = AT_LIMITS["robots_objects_patches"]()
        extra_robot = crowd.replace("<objects>", '<robot name="extra"><start progress_m="150"/></robot>\n<objects>')
        assert refused(extra_robot).field == "robot"
        extra_box = crowd.replace("</objects>", '<circle x_m="0" y_m="7" radius_m="0.1"/></objects>')
        assert refused(extra_box).field == "rectangle"


@pytest.mark.parametrize("name", ["extreme_values", "dense_serpentine", "route_parts"])
def test_an_env_on_an_at_limit_scenario_steps_finitely(tmp_path, name):
    path = tmp_path / f"{name}.xml"
    path.write_text(AT_LIMITS[name]())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("LineFollowManoeuvre5-v0", route=str(path))
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert math.isfinite(reward)
        assert all(math.isfinite(v) for v in info.values() if isinstance(v, float))
        if terminated or truncated:
            break
    env.close()


def test_shipped_scenarios_and_generated_routes_are_within_the_limits(tmp_path):
    for name in ("route1", "route2", "route2_gentle", "route3", "route4", "two_robots", "textured_ground"):
        load_scenario(example_path(name))
    rng = np.random.default_rng(12)
    for k in range(5):
        generated = random_route(rng)
        again = load_scenario(save_scenario(generated, tmp_path / f"generated{k}.xml"))
        assert again.route.total_length_m == pytest.approx(generated.route.total_length_m)


def test_the_limits_table_is_in_both_docs():
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs"
    table = limits_markdown()
    assert table in (docs / "scenario_schema.md").read_text()
    assert table in (docs / "security.md").read_text()
    assert len(LIMITS) >= 15
