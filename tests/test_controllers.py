"""The paper's hand-coded 3- and 5-manoeuvre line followers."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from linefollow_agents.manoeuvre import ManoeuvreController, batch_actions, level_table, steering_level
from linefollow_env import ManoeuvreTable
from linefollow_env.manoeuvres import level_name, manoeuvre_duties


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
    grid point, ties to the milder level, sign of c."""
    grid = GRID[levels]
    for reading in range(1, 256):
        lit = [i for i, bit in enumerate(format(reading, "08b")) if bit == "1"]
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
