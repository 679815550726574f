"""The downward IR array: where the sensors are, which see the line, the 8-bit reading.

(What brightness the floor has under them is :mod:`linefollow_env.floor`; the sensors' Gaussian noise on it
is drawn here.)

Sensor 0 is the leftmost (of the direction of travel) and the reading's most significant bit,
so ``0b00011000`` is the line under the two middle sensors, ``0b00000001`` the line under the
rightmost sensor (the robot is far left of the line), ``0b10000000`` the opposite.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .parameters import SensorParams

#: Bit weight of each sensor, sensor 0 = most significant bit.
BIT_WEIGHTS = (1 << np.arange(7, -1, -1)).astype(np.int64)


def sensor_positions(pose: np.ndarray, sensors: SensorParams) -> np.ndarray:
    """World positions ``(N, count, 2)`` of each robot's sensors, from poses ``(N, 3)``."""
    x, y, theta = pose[:, 0:1], pose[:, 1:2], pose[:, 2:3]
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    lateral = np.asarray(sensors.lateral_positions_m)[None, :]
    # Left normal of heading theta is (-sin, cos).
    sx = x + sensors.offset_m * cos_t - lateral * sin_t
    sy = y + sensors.offset_m * sin_t + lateral * cos_t
    return np.stack([sx, sy], axis=-1)


def detect_line(
    brightness: np.ndarray, sensors: SensorParams, threshold: np.ndarray | float | None = None
) -> np.ndarray:
    """Which sensors see the line (bool), by thresholding the brightness they sample.

    ``threshold`` overrides ``sensors.threshold`` (e.g. per robot, ``(N, 1)``, when it drifts)."""
    level = sensors.threshold if threshold is None else threshold
    if sensors.polarity == "bright":
        return brightness > level
    return brightness < level


def pack_reading(bits: np.ndarray) -> np.ndarray:
    """Integer readings (0-255) from bits ``(N, 8)``, sensor 0 as the most significant bit."""
    return bits.astype(np.int64) @ BIT_WEIGHTS


def unpack_reading(reading: int | np.ndarray) -> np.ndarray:
    """Bits ``(..., 8)`` (int8, sensor 0 first) of integer readings."""
    value = np.asarray(reading, dtype=np.int64)[..., None]
    return ((value & BIT_WEIGHTS) > 0).astype(np.int8)


def format_reading(reading: int) -> str:
    """The paper's notation: ``'00011000'``."""
    return format(int(reading), "08b")


def brightness_noise(
    robots: np.ndarray,
    std: np.ndarray,
    count: int,
    rng: np.random.Generator,
    robot_rngs: Any = None,
    quiet: np.ndarray | None = None,
) -> np.ndarray:
    """Gaussian brightness noise ``(len(robots), count)`` of robots ``robots`` with deviations
    ``std``: one block from ``rng``, or each noisy robot's row from its own generator
    ``robot_rngs[robot]`` (the values a one-robot simulator drawing from that generator gets: a
    ``(1, count)`` block is that row), but for the robots of the bool mask ``quiet``, which draw none."""
    if robot_rngs is None:
        return rng.standard_normal((len(robots), count)) * std[:, None]
    noise = np.zeros((len(robots), count))
    drawing = std > 0.0
    if quiet is not None:
        drawing &= ~quiet[robots]
    rows = np.flatnonzero(drawing)
    # Drawn in place and scaled in one product (the same bits as a row at a time): the per-robot
    # Python call is the cost of a noisy step, ~1.5 us of it the generator's own.
    for row, robot in zip(rows.tolist(), robots[rows].tolist(), strict=True):
        robot_rngs[robot].standard_normal(out=noise[row])
    noise *= std[:, None]
    return noise
