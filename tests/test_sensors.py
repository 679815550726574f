"""The 8-sensor IR array: geometry, thresholding, bit order, readings on a straight line.

Expected readings are derived by hand: sensor i sits (3.5 - i) * 0.10 m left of the array
centre, and sees the line when it is within 0.15 / 2 = 0.075 m of the centreline.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from linefollow_env import Floor, SensorParams, StartPose
from linefollow_env.floor import floor_brightness
from linefollow_env.sensors import (
    detect_line,
    format_reading,
    pack_reading,
    sensor_positions,
    unpack_reading,
)


@pytest.fixture(scope="module")
def robot(reference_robot):
    """Bit patterns below are worked out by hand for pitch 0.10 m, offset 0.25 m, line 0.15 m."""
    return reference_robot


def reading_at(make_sim, lateral=0.0, heading=0.0, **kwargs) -> int:
    sim = make_sim(StartPose(progress_m=5.0, lateral_offset_m=lateral, heading_offset_rad=heading), **kwargs)
    return int(sim.reading[0])


def test_sensor_lateral_positions_and_order():
    np.testing.assert_allclose(
        SensorParams().lateral_positions_m, [0.35, 0.25, 0.15, 0.05, -0.05, -0.15, -0.25, -0.35], atol=1e-15
    )


@pytest.mark.parametrize("theta", [0.0, math.radians(30), -2.0])
def test_sensor_positions_are_the_rotated_body_frame_row(theta):
    pose = np.array([[1.0, 2.0, theta]])
    positions = sensor_positions(pose, SensorParams())[0]
    rotation = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    for i in range(8):
        body = np.array([0.25, (3.5 - i) * 0.10])  # ahead 0.25 m, left positive
        np.testing.assert_allclose(positions[i], np.array([1.0, 2.0]) + rotation @ body, atol=1e-14)
    if theta == 0.0:
        assert positions[0, 1] > positions[7, 1]  # sensor 0 is the leftmost


def test_floor_brightness_edge_and_detection():
    distance = np.array([0.0, 0.074, 0.075, 0.0751, 3.0])
    brightness = floor_brightness(distance, 0.15, 0.85, 0.15)
    np.testing.assert_array_equal(brightness, [0.85, 0.85, 0.85, 0.15, 0.15])
    np.testing.assert_array_equal(detect_line(brightness, SensorParams()), [True, True, True, False, False])
    dark = floor_brightness(distance, 0.15, 0.1, 0.9)
    np.testing.assert_array_equal(detect_line(dark, SensorParams(polarity="dark")), [True, True, True, False, False])


def test_pack_unpack_round_trip_for_all_256():
    values = np.arange(256)
    bits = unpack_reading(values)
    assert bits.shape == (256, 8)
    np.testing.assert_array_equal(pack_reading(bits), values)
    for value in (0, 1, 24, 128, 255, 0b10100101):
        np.testing.assert_array_equal(unpack_reading(value), [int(c) for c in format(value, "08b")])
        assert format_reading(value) == format(value, "08b")


def test_msb_is_sensor_zero():
    bits = np.zeros((1, 8), dtype=bool)
    bits[0, 0] = True
    assert pack_reading(bits)[0] == 0b10000000
    np.testing.assert_array_equal(unpack_reading(0b10000000), [1, 0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(unpack_reading(0b00000001), [0, 0, 0, 0, 0, 0, 0, 1])
    assert format_reading(24) == "00011000"


@pytest.mark.parametrize(
    ("lateral", "expected"),
    [
        (0.0, 0b00011000),  # sensors 3, 4 at +-0.05
        (0.05, 0b00001000),  # offsets +0.10, 0.00 -> only sensor 4
        (-0.05, 0b00010000),
        (0.10, 0b00001100),  # sensors 4, 5 at +0.05, -0.05
        (-0.10, 0b00110000),
        (0.30, 0b00000011),  # sensors 6, 7 at +0.05, -0.05
        (-0.30, 0b11000000),
        (0.35, 0b00000001),  # robot far left of the line: rightmost sensor only
        (-0.35, 0b10000000),  # robot far right: leftmost only
        (0.42, 0b00000001),
        (0.50, 0b00000000),  # nearest sensor 0.15 m from the line
    ],
)
def test_readings_for_lateral_offsets(make_sim, lateral, expected):
    got = reading_at(make_sim, lateral=lateral)
    assert got == expected, f"{format_reading(got)} != {format_reading(expected)}"


def expected_for_heading(psi: float) -> int:
    """Array centred on the line, turned by psi: sensor i is |(3.5 - i) 0.1 cos psi| off it."""
    value = 0
    for i in range(8):
        if abs((3.5 - i) * 0.10 * math.cos(psi)) <= 0.075:
            value |= 1 << (7 - i)
    return value


@pytest.mark.parametrize("degrees", [30, 50, 65, -70, 75, 80, -85])
def test_large_heading_errors_light_sensors_as_geometry_predicts(make_sim, degrees):
    psi = math.radians(degrees)
    expected = expected_for_heading(psi)
    got = reading_at(make_sim, heading=psi)
    assert got == expected, f"{format_reading(got)} != {format_reading(expected)}"
    if abs(degrees) >= 65:
        assert bin(got).count("1") >= 3


def test_hand_values_of_large_heading_patterns():
    # Hand check of the helper: cos 65 deg = 0.423 -> |l| <= 0.177; cos 75 = 0.259 -> |l| <= 0.29.
    assert expected_for_heading(math.radians(65)) == 0b00111100
    assert expected_for_heading(math.radians(75)) == 0b01111110
    assert expected_for_heading(math.radians(80)) == 0b11111111


@pytest.mark.parametrize("lateral", [0.0, 0.05, -0.10, 0.30, 0.35, 0.5])
def test_dark_line_polarity_gives_the_same_readings(make_sim, robot, lateral):
    bright = reading_at(make_sim, lateral=lateral)
    robot_dark = robot.with_changes(sensors=SensorParams(polarity="dark"))
    dark = reading_at(make_sim, lateral=lateral, robot_params=robot_dark, floor=Floor(0.1, 0.9))
    assert dark == bright


def test_polarity_that_cannot_see_the_line_is_rejected(make_sim, robot):
    with pytest.raises(ValueError, match="polarity"):
        make_sim(floor=Floor(0.1, 0.9))  # bright-line sensors on a dark line


def test_sensor_noise_is_applied_or_rejected(make_sim, robot):
    """SensorParams.noise_std is documented as Gaussian brightness noise per sample: it must change
    readings (or be rejected), not be silently ignored (it was, at commit 2ccfc6a)."""
    noisy = robot.with_changes(sensors=SensorParams(noise_std=0.3))
    try:
        sim = make_sim(StartPose(progress_m=5.0, heading_offset_rad=0.0), robot_params=noisy)
    except ValueError:
        return  # rejecting the option until it is implemented would be an acceptable fix too
    readings = {int(sim.reading[0])}
    for _ in range(100):
        sim.step(np.array([[0.6, 0.6]]))
        readings.add(int(sim.reading[0]))
    # Brightness 0.15/0.85 vs threshold 0.5 with sigma 0.3: each sample flips with p ~ 0.12.
    assert readings != {0b00011000}
