"""Competition tracks: crossings, gaps, the rules they obey, what the sensors see, and the generator.

Geometry is built by hand so every expected number is derived here: the figure-eight of
radius R crosses itself at the origin at 90 deg, at arc lengths R and 3R + 1.5 pi R.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from linefollow_env import BatchSimulator, StartPose, default_robot
from linefollow_env.generator import RouteGeneratorConfig, random_route
from linefollow_env.parameters import (
    CROSSING_MIN_LOOP_M,
    CROSSING_SPACING_M,
    CROSSING_STRAIGHT_M,
    GAP_LEAD_M,
    GAP_MAX_M,
    ParameterError,
)
from linefollow_env.route import Arc, Route, Straight
from linefollow_env.scenario import CLEARANCE_MARGIN_M
from linefollow_env.tracks import find_crossings, layout_problems

ROBOT = default_robot()
OFFSET = ROBOT.sensors.offset_m
CLEARANCE = 0.15 + CLEARANCE_MARGIN_M
BACKENDS = ["numpy", "numba"]


def corner(degrees: float) -> Arc:
    return Arc(0.0, math.radians(degrees))


def figure_eight(radius: float = 3.0, gaps: tuple[tuple[float, float], ...] = ()) -> Route:
    """Straight 2R through the origin at 45 deg, 270 deg left, straight 2R through the origin at
    -45 deg, 270 deg right: back at the start, crossing at the origin at 90 deg."""
    start = (-radius * math.cos(math.pi / 4), -radius * math.sin(math.pi / 4))
    pieces = [
        Straight(2 * radius),
        Arc(radius, math.radians(270)),
        Straight(2 * radius),
        Arc(radius, -math.radians(270)),
    ]
    return Route(pieces, start, math.radians(45), line_width_m=0.15, name="eight", gaps=gaps)


def drive(route: Route, levels: int = 5, backend: str = "numpy", start: StartPose | None = None):
    """The paper's controller on ``route``: per step (progress, lateral, reading), and the sim."""
    from linefollow_env.controller import batch_actions, level_table, manoeuvre_duties

    sim = BatchSimulator(route, ROBOT, backend=backend)
    sim.reset(np.array([0]), start or StartPose())
    table, duties = level_table(levels), manoeuvre_duties(ROBOT.manoeuvres, levels)
    last = np.zeros(1, dtype=np.int64)
    log = []
    for _ in range(sim.max_steps):
        out = sim.step(duties[batch_actions(sim.reading, last, table, levels)])
        log.append((sim.progress_m[0], sim.lateral_error_m[0], sim.reading[0]))
        if out["terminated"][0] or out["truncated"][0]:
            break
    return np.array(log), sim


def reading_at(route: Route, progress_m: float, lateral_m: float = 0.0, heading_deg: float = 0.0) -> int:
    """The reading of a robot placed with its array centre at ``progress_m`` (pivot 'sensors')."""
    sim = BatchSimulator(route, ROBOT, backend="numpy")
    sim.reset(np.array([0]), StartPose(progress_m - OFFSET, lateral_m, math.radians(heading_deg)))
    return int(sim.reading[0])


# ---------------------------------------------------------------------- crossings
def test_figure_eight_crosses_once_at_90_degrees_and_is_valid():
    radius = 3.0
    route = figure_eight(radius)
    (crossing,) = find_crossings(route, CLEARANCE)
    assert crossing.xy_m == pytest.approx((0.0, 0.0), abs=1e-9)
    assert crossing.s1 == pytest.approx(radius)
    assert crossing.s2 == pytest.approx(3 * radius + 1.5 * math.pi * radius)
    assert crossing.angle_deg == pytest.approx(90.0)
    assert layout_problems(route, CLEARANCE) == []


def test_reading_square_on_a_crossing_shows_the_crossing_line():
    route = figure_eight()
    crossing = find_crossings(route, CLEARANCE)[0]
    assert reading_at(route, crossing.s1) == 0b11111111  # the other pass lies under the whole array
    assert reading_at(route, crossing.s2) == 0b11111111
    # Half a line width plus a millimetre past it, only the robot's own line: 00011000.
    assert reading_at(route, crossing.s1 + 0.076) == 0b00011000
    # Route-4 style tangential rejoins stay one tape: the start of the eight (its end) reads centred.
    assert reading_at(route, 1.0) == 0b00011000


@pytest.mark.parametrize("backend", BACKENDS)
def test_five_mode_drives_the_figure_eight_with_errors_continuous_through_the_crossing(backend):
    from linefollow_env import accelerated

    if backend == "numba" and not accelerated.AVAILABLE:
        pytest.skip("numba not installed")
    route = figure_eight()
    log, sim = drive(route, 5, backend)
    metrics = sim.episode_metrics(0)
    assert metrics["completed"]
    step_m = ROBOT.cruise_speed_m_s * sim.dt_s
    progress, lateral, reading = log[:, 0], log[:, 1], log[:, 2].astype(int)
    # Progress never jumps to the other pass: it grows by about one cruise step, every step.
    assert np.all(np.diff(progress) > 0) and np.max(np.diff(progress)) < 1.5 * step_m
    for crossing in find_crossings(route, CLEARANCE):
        for s in (crossing.s1, crossing.s2):
            near = np.abs(progress - s) < 1.0
            assert near.sum() > 50
            # Lateral error continuous: no step changes it by more than the robot can move sideways.
            assert np.max(np.abs(np.diff(lateral[near]))) < step_m
            assert np.max(np.abs(lateral[near])) < 0.2
        # The array saw the crossing line (at least 6 sensors lit at once) on both passes.
        first = np.abs(progress - (crossing.s1 - OFFSET)) < 0.2
        second = np.abs(progress - (crossing.s2 - OFFSET)) < 0.2
        assert max(bin(r).count("1") for r in reading[first]) >= 6
        assert max(bin(r).count("1") for r in reading[second]) >= 6


def loop(angle_deg: float, radius: float, before: float = 2.0, after: float = 2.0, lead: list | None = None) -> Route:
    """The generator's crossing motif: straight, an arc of 360 - angle, a straight back across
    the first one at ``angle_deg``, each straight ``before``/``after`` m beyond the crossing."""
    turn = math.radians(360.0 - angle_deg)
    t = radius * (1.0 - math.cos(turn)) / -math.sin(turn)
    delta = -radius * (math.sin(turn) + t / radius * math.cos(turn))
    pieces = [*(lead or []), Straight(before + delta), Arc(radius, turn), Straight(t + after)]
    return Route(pieces, (0.0, 0.0), 0.0, line_width_m=0.15, name="loop")


@pytest.mark.parametrize("angle", [60.0, 75.0, 90.0, 105.0, 120.0])
def test_crossings_inside_the_band_are_valid(angle):
    route = loop(angle, 3.0)
    (crossing,) = find_crossings(route, CLEARANCE)
    assert crossing.angle_deg == pytest.approx(angle)
    assert crossing.xy_m[1] == pytest.approx(0.0, abs=1e-9) and crossing.s1 == pytest.approx(2.0)
    assert layout_problems(route, CLEARANCE) == []


@pytest.mark.parametrize("angle", [45.0, 135.0])
def test_crossing_angles_outside_the_band_are_refused(angle):
    problems = layout_problems(loop(angle, 3.0), CLEARANCE)
    assert problems[0].field == "angle_deg"
    assert f"angle_deg={angle:.1f}" in problems[0].message and "60..120 deg" in problems[0].message


def test_a_crossing_too_near_a_corner_or_an_arc_is_refused():
    # The crossing 0.5 m after a corner on its first pass (the rule asks for CROSSING_STRAIGHT_M).
    near_corner = loop(90.0, 3.0, before=0.5, lead=[Straight(3.0), corner(30.0)])
    messages = [p.message for p in layout_problems(near_corner, CLEARANCE) if p.field == "crossing"]
    assert any("a corner 0.500 m before it" in m and f"{CROSSING_STRAIGHT_M:g} m" in m for m in messages)
    # An arc begins 0.3 m after the crossing on the second pass.
    short = Route(
        [Straight(2.0 + 3.0), Arc(3.0, math.radians(270)), Straight(3.0 + 0.3), Arc(3.0, 1.0)],
        (0.0, 0.0),
        0.0,
        line_width_m=0.15,
    )
    messages = [p.message for p in layout_problems(short, CLEARANCE) if p.field == "crossing"]
    assert any("an arc (radius 3 m)" in m for m in messages)


def test_crossings_too_close_together_are_refused():
    # Two passes cross one straight 1 m apart (corners keep every straight zone clear).
    pieces = [
        Straight(10),
        corner(90),
        Straight(5),
        corner(90),
        Straight(4),
        corner(90),
        Straight(10),
        corner(90),
        Straight(1),
        corner(90),
        Straight(8),
    ]
    route = Route(pieces, (0.0, 0.0), 0.0, line_width_m=0.15)
    crossings = find_crossings(route, CLEARANCE)
    assert [c.xy_m for c in crossings] == [pytest.approx((6.0, 0.0)), pytest.approx((7.0, 0.0))]
    problems = layout_problems(route, CLEARANCE)
    assert [p.field for p in problems] == ["crossing"]
    assert f"1.000 m apart: expected at least {CROSSING_SPACING_M:g} m" in problems[0].message


def test_a_crossing_loop_shorter_than_twice_the_window_is_refused():
    pieces = [Straight(3), corner(90), Straight(1), corner(90), Straight(1), corner(90), Straight(3)]
    problems = layout_problems(Route(pieces, (0.0, 0.0), 0.0, line_width_m=0.15), CLEARANCE)
    assert any(p.field == "crossing" and f"at least {CROSSING_MIN_LOOP_M:g} m" in p.message for p in problems)


def test_near_parallel_passes_and_touching_stay_contacts():
    # A hairpin whose return runs 0.2 m beside the way out: no crossing, a contact.
    route = Route([Straight(10), Arc(0.1, math.pi), Straight(10)], (0.0, 0.0), 0.0, line_width_m=0.15)
    assert find_crossings(route, CLEARANCE) == []
    problems = layout_problems(route, CLEARANCE)
    assert problems and all(p.field == "route" and p.contact is not None for p in problems)


# ---------------------------------------------------------------------- gaps
def gapped(gaps: tuple[tuple[float, float], ...], arc: bool = False) -> Route:
    pieces = [Straight(20.0), Arc(10.0, math.radians(90))] if arc else [Straight(20.0)]
    return Route(pieces, (0.0, 0.0), 0.0, line_width_m=0.15, name="gapped", gaps=gaps)


def test_the_line_is_absent_over_a_gap_with_square_ends_and_the_route_continues():
    route = gapped(((10.0, 11.0),))
    assert reading_at(route, 9.0) == 0b00011000
    assert reading_at(route, 10.5) == 0  # the middle of the gap
    # 5 cm into the gap: a round end would still be seen (0.05 < half width 0.075); a square one is not.
    assert reading_at(route, 10.05) == 0
    assert reading_at(route, 9.95) == 0b00011000
    assert reading_at(route, 11.05) == 0b00011000
    # Projection ignores gaps: a robot over the gap, 0.1 m left, has that lateral error there.
    sim = BatchSimulator(route, ROBOT, backend="numpy")
    sim.reset(np.array([0]), StartPose(10.5, 0.1, pivot="axle"))
    assert sim.progress_m[0] == pytest.approx(10.5) and sim.lateral_error_m[0] == pytest.approx(0.1)


def test_a_gap_on_an_arc_is_absent_too():
    s_arc = 20.0 + 10.0 * math.radians(45)  # the arc's middle
    route = gapped(((s_arc - 0.5, s_arc + 0.5),), arc=True)
    assert reading_at(route, s_arc) == 0
    assert reading_at(route, s_arc - 0.6) != 0 and reading_at(route, s_arc + 0.6) != 0
    assert layout_problems(route, CLEARANCE) == []


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_longest_gap_crossed_at_cruise_does_not_end_the_episode(backend):
    from linefollow_env import accelerated

    if backend == "numba" and not accelerated.AVAILABLE:
        pytest.skip("numba not installed")
    route = Route([Straight(30.0)], (0.0, 0.0), 0.0, line_width_m=0.15, gaps=((10.0, 10.0 + GAP_MAX_M),))
    assert layout_problems(route, CLEARANCE) == []
    log, sim = drive(route, 5, backend)
    assert sim.episode_metrics(0)["completed"]
    near_gap = (log[:, 0] > 8.0) & (log[:, 0] < 13.0)
    lost_s = np.sum(log[near_gap, 2] == 0) * sim.dt_s
    step_s = sim.dt_s
    assert lost_s == pytest.approx(GAP_MAX_M / ROBOT.cruise_speed_m_s, abs=2 * step_s)  # blind for the gap
    assert np.all(log[near_gap & (log[:, 2] != 0), 2] == 0b00011000)  # and centred before and after it
    assert lost_s < sim.episode.line_lost_timeout_s


def test_dashed_line_and_crossing_agree_between_backends():
    from linefollow_env import accelerated

    if not accelerated.AVAILABLE:
        pytest.skip("numba not installed")
    # Gaps on the eight's lobes (arcs) and its second straight's far end, then a drive.
    gaps = ((7.0, 7.3), (7.8, 8.1), (8.6, 8.9), (12.0, 12.5), (25.0, 25.6))
    route = figure_eight(gaps=gaps)
    assert layout_problems(route, CLEARANCE) == []
    numpy_log, _ = drive(route, 5, "numpy")
    numba_log, _ = drive(route, 5, "numba")
    assert numpy_log.shape == numba_log.shape
    assert np.array_equal(numpy_log[:, 2], numba_log[:, 2])  # the same readings, step by step
    np.testing.assert_allclose(numpy_log[:, :2], numba_log[:, :2], atol=1e-9)
    assert np.any(numpy_log[:, 2] == 0)  # the gaps were seen as gaps


@pytest.mark.parametrize(
    ("gaps", "field", "fragment"),
    [
        (((5.0, 5.0 + GAP_MAX_M + 0.1),), "length_m", f"expected at most {GAP_MAX_M:g} m"),
        (((5.0, 6.0), (5.5, 6.5)), "gap", "overlaps the gap from 5.000 to 6.000 m"),
        (((5.0, 6.0), (6.2, 6.5)), "gap", f"expected at least {GAP_LEAD_M:g} m"),
        (((0.1, 0.5),), "gap", "of line after the route's start"),
        (((9.8, 10.5),), "gap", "is on a corner (at 10.000 m)"),
    ],
)
def test_gap_rules(gaps, field, fragment):
    route = Route([Straight(10.0), corner(90), Straight(10.0)], (0.0, 0.0), 0.0, line_width_m=0.15, gaps=gaps)
    problems = [p for p in layout_problems(route, CLEARANCE) if p.field == field]
    assert any(fragment in p.message for p in problems), problems


def test_a_gap_at_a_crossing_is_refused():
    route = figure_eight(gaps=((2.8, 3.2),))
    problems = layout_problems(route, CLEARANCE)
    assert any(p.field == "gap" and "clear of crossings" in p.message for p in problems)


# ---------------------------------------------------------------------- the generator
#: SHA-256 of the XML of the default generator's routes for seeds 0..199, recorded before
#: issue 13 (commit f141d93): the paper preset must still draw exactly these.
PAPER_ROUTES_DIGEST = "a01903b3cdb7fb188b034d9f72245cf0289136745cf06fe33f4605f1c053a526"


def test_paper_preset_draws_the_first_release_routes_bit_for_bit():
    import hashlib

    from linefollow_env.scenario import scenario_to_xml

    digest = hashlib.sha256()
    for seed in range(200):
        digest.update(scenario_to_xml(random_route(np.random.default_rng(seed), RouteGeneratorConfig.paper())).encode())
    assert digest.hexdigest() == PAPER_ROUTES_DIGEST
    assert RouteGeneratorConfig.competition(0.0) == RouteGeneratorConfig.paper() == RouteGeneratorConfig()


def competition_seeds() -> range:
    """All 1000 seeds with LINEFOLLOW_FULL_TRACKS=1 (~30 s), else the first 100."""
    return range(1000 if os.environ.get("LINEFOLLOW_FULL_TRACKS") == "1" else 100)


def test_competition_preset_routes_are_all_valid_and_have_every_feature():
    crossings = gaps = acute = 0
    for seed in competition_seeds():
        scenario = random_route(np.random.default_rng(seed), RouteGeneratorConfig.competition())
        route = scenario.route
        assert layout_problems(route, route.line_width_m + CLEARANCE_MARGIN_M) == [], seed
        crossings += len(find_crossings(route, route.line_width_m + CLEARANCE_MARGIN_M))
        gaps += len(route.gaps)
        acute += sum(spec.tag == "corner" and spec.angle_deg > 90 for spec in scenario.route_spec)
    n = len(competition_seeds())
    assert crossings > 0.5 * n and gaps > 0.5 * n and acute > 0.05 * n


def test_difficulty_moves_from_paper_to_competition():
    easy, mid, hard = (RouteGeneratorConfig.competition(d) for d in (0.0, 0.5, 1.0))
    assert easy.crossing_probability == 0 < mid.crossing_probability < hard.crossing_probability
    assert easy.corner_angle_deg[1] == 90 < mid.corner_angle_deg[1] < hard.corner_angle_deg[1] == 150
    assert easy.gap_probability == 0 < mid.gap_probability < hard.gap_probability
    with pytest.raises(ValueError, match=r"difficulty=1.5 is invalid: expected a number in \[0, 1\]"):
        RouteGeneratorConfig.competition(1.5)


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"corner_angle_deg": (30.0, 160.0)}, "in (0, 150] deg"),
        ({"crossing_angle_deg": (45.0, 90.0)}, "in [60, 120] deg"),
        ({"gap_length_m": (0.2, 2.0)}, f"in (0, {GAP_MAX_M:g}] m"),
        ({"crossing_probability": 1.5}, "in [0, 1] (a probability)"),
        ({"tight_arc_factor": 0.0}, "in (0, 1]"),
    ],
)
def test_bad_generator_options_are_named(change, fragment):
    from dataclasses import replace

    with pytest.raises(ParameterError, match=f"route_config.{next(iter(change))}=") as info:
        replace(RouteGeneratorConfig.competition(), **change).resolve()
    assert fragment in str(info.value)


def test_random_route_env_takes_a_preset_or_config_single_and_vector():
    import gymnasium as gym
    from gymnasium.utils import seeding

    env = gym.make("linefollow_env:LineFollow-v0", route="random", route_config="competition")
    env.reset(seed=3)
    expected = random_route(seeding.np_random(3)[0], RouteGeneratorConfig.competition())
    assert env.unwrapped.scenario.route.pieces == expected.route.pieces
    assert env.unwrapped.scenario.route.gaps == expected.route.gaps
    seeds_with_features = 0
    envs = gym.make_vec(
        "LineFollow-v0",
        num_envs=8,
        vectorization_mode="vector_entry_point",
        route="random",
        route_config=RouteGeneratorConfig.competition(),
    )
    envs.reset(seed=0)
    for scenario in envs.unwrapped.scenarios:
        route = scenario.route
        seeds_with_features += bool(route.gaps or find_crossings(route, CLEARANCE))
    assert seeds_with_features >= 4
    with pytest.raises(ValueError, match="route_config='hard' is invalid"):
        gym.make("linefollow_env:LineFollow-v0", route="random", route_config="hard")


# ---------------------------------------------------------------------- shipped competition tracks
def test_shipped_competition_tracks_load_by_name_with_their_features():
    import gymnasium as gym

    from linefollow_env.scenario import COMPETITION_ROUTES, resolve_scenario

    assert COMPETITION_ROUTES == ("competition1", "competition2", "competition3", "competition4")
    eight, gaps, corners, arcs = (resolve_scenario(name) for name in COMPETITION_ROUTES)
    (crossing,) = find_crossings(eight.route, CLEARANCE)
    assert crossing.angle_deg == pytest.approx(90.0) and crossing.s1 == pytest.approx(4.0)
    assert len(gaps.route.gaps) == 7 and max(b - a for a, b in gaps.route.gaps) == pytest.approx(1.2)
    assert sorted(s.angle_deg for s in corners.route_spec if s.tag == "corner") == [90, 120, 135]
    assert min(s.radius_m for s in arcs.route_spec if s.tag == "arc") == 0.8
    for name in COMPETITION_ROUTES:
        scenario = resolve_scenario(name)
        assert layout_problems(scenario.route, CLEARANCE) == []
        env = gym.make("linefollow_env:LineFollow-v0", route=name)
        assert env.reset(seed=0)[1]["route_length"] == pytest.approx(scenario.route.total_length_m)


def test_five_mode_completes_the_shipped_figure_eight_through_the_env_with_continuous_errors():
    import gymnasium as gym

    from linefollow_agents.manoeuvre import ManoeuvreController

    env = gym.make("linefollow_env:LineFollow-v0", route="competition1", action_mode="manoeuvre5")
    obs, info = env.reset(seed=0)
    controller = ManoeuvreController(5)
    steps = []
    while True:
        obs, _, terminated, truncated, info = env.step(controller.act(obs))
        steps.append((info["progress"], info["lateral_error"], info["heading_error"], info["reading"]))
        if terminated or truncated:
            break
    assert info["is_success"] and info["episode_metrics"]["completed"]
    progress, lateral, heading, reading = (np.array(column) for column in zip(*steps, strict=True))
    (crossing,) = find_crossings(env.unwrapped.scenario.route, CLEARANCE)
    step_m = ROBOT.cruise_speed_m_s * 0.02
    for s in (crossing.s1, crossing.s2):
        near = np.abs(progress - s) < 1.0
        assert np.all(np.diff(progress[near]) > 0) and np.max(np.diff(progress[near])) < 1.5 * step_m
        assert np.max(np.abs(np.diff(lateral[near]))) < step_m and np.max(np.abs(np.diff(heading[near]))) < 0.05
    assert np.any(reading == 0b11111111)  # square on the crossing line once at least


def test_renderer_draws_gaps_as_bare_floor_and_both_passes_of_a_crossing():
    pytest.importorskip("pygame")
    import gymnasium as gym

    from linefollow_env.rendering import COLOURS, SCALE_PX_PER_M, SCREEN_SIZE_PX

    def pixel(frame, robot_xy, point):
        scale = SCALE_PX_PER_M["top"]
        col = round(SCREEN_SIZE_PX[0] / 2 + (point[0] - robot_xy[0]) * scale)
        row = round(SCREEN_SIZE_PX[1] / 2 - (point[1] - robot_xy[1]) * scale)
        return tuple(int(v) for v in frame[row, col])

    env = gym.make("linefollow_env:LineFollow-v0", route="competition2", render_mode="rgb_array", view="top")
    _, info = env.reset(seed=0, options={"progress": 5.0})
    frame = env.render()
    robot = (info["x"], info["y"])
    route = env.unwrapped.scenario.route
    a, b = route.gaps[0]  # the 1.2 m break of the first straight
    inside = [float(v) for v in route.point_at((a + b) / 2)[:2]]
    before = [float(v) for v in route.point_at(a - 0.3)[:2]]
    assert pixel(frame, robot, inside) == COLOURS["ground"]
    assert pixel(frame, robot, before) == COLOURS["line"]
    env = gym.make("linefollow_env:LineFollow-v0", route="competition1", render_mode="rgb_array", view="top")
    _, info = env.reset(seed=0, options={"progress": 2.0})
    frame = env.render()
    robot = (info["x"], info["y"])
    route = env.unwrapped.scenario.route
    (crossing,) = find_crossings(route, CLEARANCE)
    other = [float(v) for v in route.point_at(crossing.s2 + 1.0)[:2]]  # the other pass, 1 m past the crossing
    assert pixel(frame, robot, other) == COLOURS["line"]


def test_gapped_scenarios_save_and_load_back_equal(tmp_path):
    from linefollow_env.scenario import load_scenario, resolve_scenario, save_scenario

    shipped = resolve_scenario("competition2")
    again = load_scenario(save_scenario(shipped, tmp_path / "c2.xml"))
    assert again == shipped and again.route.gaps == shipped.route.gaps
    seed = next(
        s for s in range(50) if random_route(np.random.default_rng(s), RouteGeneratorConfig.competition()).route.gaps
    )
    generated = random_route(np.random.default_rng(seed), RouteGeneratorConfig.competition())
    loaded = load_scenario(save_scenario(generated, tmp_path / "generated.xml"))
    assert loaded == generated and loaded.route.gaps == generated.route.gaps
    assert "<gap " in (tmp_path / "generated.xml").read_text()
    # A route built in code with a gap is written on the piece the gap starts on.
    coded = Route([Straight(10.0), Arc(5.0, 1.0)], (0.0, 0.0), 0.0, name="coded", gaps=((3.0, 3.5), (12.0, 12.4)))
    from linefollow_env.scenario import Scenario

    written = load_scenario(save_scenario(Scenario("coded", coded), tmp_path / "coded.xml"))
    assert np.ravel(written.route.gaps) == pytest.approx(np.ravel(coded.gaps))


def test_a_gapped_route_set_later_is_seen_by_both_backends_alike():
    from linefollow_env import accelerated

    if not accelerated.AVAILABLE:
        pytest.skip("numba not installed")
    plain = Route([Straight(30.0)], (0.0, 0.0), 0.0, line_width_m=0.15)
    gapped_route = Route([Straight(30.0)], (0.0, 0.0), 0.0, line_width_m=0.15, gaps=((3.0, 4.0),))
    readings = {}
    for backend in BACKENDS:
        sim = BatchSimulator([plain, plain], ROBOT, num_robots=2, backend=backend)
        sim.step(np.full((2, 2), 0.6))  # the kernel's buffers exist before the gapped route comes
        sim.set_route(1, gapped_route)
        sim.reset(np.arange(2), StartPose())
        rows = []
        for _ in range(250):  # 4.85 m at cruise: the array crosses the gap
            sim.step(np.full((2, 2), ROBOT.manoeuvres.cruise_duty))
            rows.append(sim.reading.copy())
        readings[backend] = np.array(rows)
    assert np.array_equal(readings["numpy"], readings["numba"])
    assert np.all(readings["numba"][:, 0] == 0b00011000) and np.any(readings["numba"][:, 1] == 0)
