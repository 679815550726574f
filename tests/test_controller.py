"""The paper's hand-coded 3- and 5-manoeuvre line followers: the rule, its tables, the drive loop."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.rollout import rollout
from linefollow_env import BatchSimulator, LineFollowEnv, ManoeuvreTable, StartPose, default_robot
from linefollow_env.controller import (
    BatchManoeuvreController,
    batch_actions,
    drive,
    level_name,
    level_table,
    manoeuvre_duties,
    steering_level,
)
from linefollow_env.scenario import resolve_scenario


def mirror(reading: int) -> int:
    return int(format(reading, "08b")[::-1], 2)


def bits_of(reading: int) -> np.ndarray:
    return np.array([int(c) for c in format(reading, "08b")], dtype=np.int8)


# The paper's bit patterns (line left of centre -> negative level = turn left).
PAPER_3 = {
    0b00110000: -1,  # mid-slow
    0b01100000: -2,  # mid-fast
    0b11000000: -3,  # fast-sharp
    0b00011000: 0,
    0b00010000: 0,
    0b00001000: 0,
}
PAPER_5 = {
    0b00010000: -1,  # slow
    0b00100000: -2,  # mid
    0b01100000: -3,  # mid-fast
    0b01000000: -4,  # fast
    0b11000000: -4,  # fast
    0b10000000: -5,  # sharp
    0b00011000: 0,
}
#: The modes' documented tables: level of |c| = 0, 0.5, ..., 3.5 sensor pitches.
GRID = {3: (0, 0, 1, 1, 2, 2, 3, 3), 5: (0, 1, 1, 2, 3, 4, 4, 5)}


def with_mirrors(table: dict[int, int]) -> list[tuple[int, int]]:
    cases = dict(table)
    cases.update({mirror(r): -level for r, level in table.items()})
    return sorted(cases.items())


@pytest.mark.parametrize(("reading", "level"), with_mirrors(PAPER_3))
def test_three_manoeuvre_paper_patterns(reading, level):
    assert steering_level(reading, 3) == level
    assert ManoeuvreController(3).act(reading) == level + 3


@pytest.mark.parametrize(("reading", "level"), with_mirrors(PAPER_5))
def test_five_manoeuvre_paper_patterns(reading, level):
    assert steering_level(reading, 5) == level
    assert ManoeuvreController(5).act(reading) == level + 5


def test_mirrored_patterns_of_the_paper_text():
    # "binary readings 00001100, 00000110 and 00000011 are used when the line is to the right".
    assert [steering_level(r, 3) for r in (0b00001100, 0b00000110, 0b00000011)] == [1, 2, 3]


@pytest.mark.parametrize(("levels", "name"), [(3, "mid-fast left"), (5, "mid left")])
def test_level_names(levels, name):
    assert level_name(ManoeuvreTable(), levels, -2) == name
    assert level_name(ManoeuvreTable(), levels, 0) == "straight"
    assert level_name(ManoeuvreTable(), levels, levels).endswith("right")


@pytest.mark.parametrize("levels", [3, 5])
def test_every_reading_has_a_level_in_range(levels):
    table = level_table(levels)
    assert table.shape == (256,)
    controller = ManoeuvreController(levels)
    for reading in range(1, 256):
        level = steering_level(reading, levels)
        assert level is not None
        assert -levels <= level <= levels
        assert table[reading] == level
        assert 0 <= controller.act(reading) <= 2 * levels
    assert steering_level(0, levels) is None


@pytest.mark.parametrize("levels", [3, 5])
def test_levels_are_the_nearest_grid_value_exactly(levels):
    """Independent exact derivation: c = mean lit index - 3.5 (as a Fraction), nearest half-pitch
    grid point, ties to the milder level, sign of c; two or more separate runs of lit sensors (a
    crossing, a junction) drive straight."""
    grid = GRID[levels]
    for reading in range(1, 256):
        text = format(reading, "08b")
        if len([run for run in text.split("0") if run]) >= 2:
            assert steering_level(reading, levels) == 0, text
            continue
        lit = [i for i, bit in enumerate(text) if bit == "1"]
        c = Fraction(sum(lit), len(lit)) - Fraction(7, 2)
        twice = 2 * abs(c)
        best = min(range(8), key=lambda k: (abs(twice - k), grid[k]))
        expected = grid[best] * (-1 if c < 0 else 1)
        assert steering_level(reading, levels) == expected, format(reading, "08b")


@pytest.mark.parametrize("levels", [3, 5])
def test_mirror_symmetry_for_all_readings(levels):
    for reading in range(256):
        level = steering_level(reading, levels)
        mirrored = steering_level(mirror(reading), levels)
        if level is None:
            assert mirrored is None
        else:
            assert mirrored == -level, format(reading, "08b")


@pytest.mark.parametrize("levels", [3, 5])
def test_balanced_readings_drive_straight(levels):
    for reading in (0b10000001, 0b01000010, 0b11111111, 0b10011001):
        assert steering_level(reading, levels) == 0


@pytest.mark.parametrize("levels", [3, 5])
def test_line_lost_repeats_the_last_action(levels):
    controller = ManoeuvreController(levels)
    assert controller.act(0) == levels  # nothing seen yet: straight
    turn = controller.act(0b11000000)
    assert turn < levels
    assert controller.act(0) == turn
    assert controller.act(np.zeros(8, dtype=np.int8)) == turn
    assert controller.act(0b00000011) == 2 * levels - turn
    assert controller.act(0) == 2 * levels - turn
    controller.reset()
    assert controller.act(0) == levels


@pytest.mark.parametrize("levels", [3, 5])
def test_observation_array_and_integer_agree(levels):
    controller = ManoeuvreController(levels)
    for reading in range(256):
        by_int = controller.act(reading)
        assert controller.act(bits_of(reading)) == by_int


@pytest.mark.parametrize("levels", [3, 5])
def test_batch_actions_equal_the_scalar_controller(levels):
    rng = np.random.default_rng(levels)
    robots, steps = 16, 300
    readings = rng.integers(0, 256, size=(steps, robots))
    readings[rng.random((steps, robots)) < 0.3] = 0  # plenty of line-lost steps
    readings[0, :4] = 0  # lost at the very start
    table = level_table(levels)
    last = np.zeros(robots, dtype=np.int64)
    controllers = [ManoeuvreController(levels) for _ in range(robots)]
    for row in readings:
        batch = batch_actions(row, last, table, levels)
        scalar = [c.act(int(r)) for c, r in zip(controllers, row, strict=True)]
        np.testing.assert_array_equal(batch, scalar)


def test_invalid_mode_is_rejected():
    with pytest.raises(ValueError, match="levels"):
        ManoeuvreController(4)


@pytest.mark.parametrize("levels", [3, 5])
def test_action_duties_turn_the_right_way(levels):
    table = ManoeuvreTable()
    duties = manoeuvre_duties(table, levels)
    deltas = table.deltas_3 if levels == 3 else table.deltas_5
    assert duties.shape == (2 * levels + 1, 2)
    np.testing.assert_allclose(duties[levels], [0.6, 0.6])
    for j, delta in enumerate(deltas, start=1):
        # level -j (left): left wheel slower, right faster; level +j mirrored.
        np.testing.assert_allclose(duties[levels - j], [0.6 - delta, 0.6 + delta])
        np.testing.assert_allclose(duties[levels + j], [0.6 + delta, 0.6 - delta])


# ---------------------------------------------------------------------- the batched controller
def test_batched_controller_mixes_modes_and_tables_as_the_scalar_controllers_do():
    """Robots of either mode and of their own manoeuvre tables on one batch, against one
    ManoeuvreController per robot looking its action up in the robot's own duties."""
    rng = np.random.default_rng(11)
    modes = [3, 5, 5, 3, 5, 3]
    tables = [ManoeuvreTable(cruise_duty=0.4 + 0.03 * i) for i in range(len(modes))]
    duties = [manoeuvre_duties(t, m) for t, m in zip(tables, modes, strict=True)]
    batch = BatchManoeuvreController(len(modes), modes, duties)
    scalars = [ManoeuvreController(m) for m in modes]
    readings = rng.integers(0, 256, size=(200, len(modes)))
    readings[rng.random(readings.shape) < 0.3] = 0
    for row in readings:
        expected = [d[c.act(int(r))] for d, c, r in zip(duties, scalars, row, strict=True)]
        np.testing.assert_array_equal(batch(row), expected)
    batch.reset()
    assert batch.last_levels.tolist() == [0] * len(modes)


def test_batched_controller_with_one_table_for_all_equals_the_batch_rule():
    duties = manoeuvre_duties(ManoeuvreTable(), 5)
    batch = BatchManoeuvreController(4, 5, duties)
    last, table = np.zeros(4, dtype=np.int64), level_table(5)
    for row in np.random.default_rng(2).integers(0, 256, size=(100, 4)):
        np.testing.assert_array_equal(batch(row), duties[batch_actions(row, last, table, 5)])


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((2, 4, np.zeros((9, 2))), "levels=4"),
        ((2, [3, 5, 5], np.zeros((11, 2))), "3 levels for 2 robots"),
        ((2, 5, np.zeros((7, 2))), r"shape \(7, 2\).*expected \(11, 2\)"),
        ((2, [3, 5], [np.zeros((7, 2))]), "1 duty tables for 2 robots"),
        ((0, 5, np.zeros((11, 2))), "num_robots=0"),
    ],
)
def test_batched_controller_rejects_bad_input_by_name(args, match):
    with pytest.raises(ValueError, match=match):
        BatchManoeuvreController(*args)


# ---------------------------------------------------------------------- the drive loop
def test_drive_equals_the_single_env_rollout_for_both_modes():
    """Both modes on one simulator (the calibration's and completion study's way) against
    LineFollowEnv + ManoeuvreController, metric for metric."""
    scenario = resolve_scenario("route1")
    robot = default_robot()
    sim = BatchSimulator(scenario.route, robot, 2, scenario.floor)
    sim.reset(np.arange(2), scenario.start)
    modes = [3, 5]
    controller = BatchManoeuvreController(2, modes, [manoeuvre_duties(robot.manoeuvres, m) for m in modes])
    run = drive(sim, controller, record=("progress_m", "sum_lateral_sq", "sum_heading_sq"))
    assert run.cause.tolist() == ["completed", "completed"]
    np.testing.assert_array_equal(run.recorded["progress_m"], [scenario.route.total_length_m] * 2)
    last = int(np.argmax(run.steps))
    assert run.steps[1 - last] < run.steps[last], "one finishes first and drives on: the recording must hold"
    for row, mode in enumerate(modes):
        alone = rollout(LineFollowEnv(route=scenario, action_mode=f"manoeuvre{mode}"), ManoeuvreController(mode))
        assert run.steps[row] == alone.metrics["steps"]
        assert run.recorded["sum_lateral_sq"][row] / run.steps[row] == alone.metrics["lateral_mse_m2"]
        assert run.recorded["sum_heading_sq"][row] / run.steps[row] == alone.metrics["heading_mse_rad2"]
        if row == last:  # the loop stopped at its end: everything is as it was then
            assert sim.episode_metrics(row) == alone.metrics


def test_drive_reports_how_and_when_each_episode_ended():
    scenario = resolve_scenario("route1")
    sim = BatchSimulator(scenario.route, default_robot(), 3, scenario.floor)
    sim.reset(
        np.arange(3),
        [
            StartPose(progress_m=5.0, heading_offset_rad=1.2),  # full speed away from the line
            StartPose(progress_m=5.0, lateral_offset_m=0.8),  # beside the line, never sees it
            StartPose(progress_m=5.0),  # spins on the spot
        ],
    )
    duties = np.array([[1.0, 1.0], [0.5, 0.5], [0.5, -0.5]])
    run = drive(
        sim, lambda reading: duties, max_steps=[1000, 1000, 300], record=("lateral_error_m", "line_lost_steps", "steps")
    )
    assert run.cause.tolist() == ["off_route", "line_lost", "time_limit"]
    lateral = np.abs(run.recorded["lateral_error_m"])
    assert lateral[0] > sim.episode.off_route_lateral_m
    # Line lost: unseen for more than the 3 s timeout, from the first step on, never 1 m off.
    assert run.steps[1] == run.recorded["line_lost_steps"][1] == round(3.0 / sim.dt_s) + 1
    assert lateral[1] < sim.episode.off_route_lateral_m
    assert run.steps[2] == 300
    np.testing.assert_array_equal(run.recorded["steps"], run.steps)
    assert sim.steps.tolist() == [300] * 3  # the loop stopped when the last episode ended


def test_drive_calls_on_step_once_per_step():
    scenario = resolve_scenario("route1")
    sim = BatchSimulator(scenario.route, default_robot(), 2, scenario.floor)
    sim.reset(np.arange(2), scenario.start)
    seen = []
    controller = BatchManoeuvreController(2, 5, manoeuvre_duties(default_robot().manoeuvres, 5))
    run = drive(sim, controller, max_steps=[40, 25], on_step=lambda out: seen.append(out["reward"]))
    assert len(seen) == 40 and run.steps.tolist() == [40, 25]
    assert run.cause.tolist() == ["time_limit", "time_limit"]
