"""Domain randomisation: per-episode variations of the robot, its sensors, the floor and the start.

Off by default (every spread 0), so the paper's experiment stays exact. When on, each reset
draws, from the env's seeded generator and always in the same order, one variation per robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .floor import Floor
from .parameters import ParameterError, RobotParams, coerce_params
from .start import StartPose


@dataclass(frozen=True)
class DomainRandomization:
    """Half-widths of uniform draws around the nominal values (0 = not randomised).

    ``motor_gain_spread``: each wheel's gain factor ~ U(1 - s, 1 + s), independently, so the
    wheels differ (a real robot drifts). ``sensor_noise_std_max``: the brightness noise std of
    the episode ~ U(0, max). ``threshold_drift``: threshold + U(-d, d). ``ambient_light``: added
    to both the line's and the ground's brightness, U(-a, a). ``line_brightness_spread``: line
    brightness + U(-b, b). ``start_lateral_m`` (m) / ``start_heading_rad`` (rad): added to the
    start's lateral and heading offsets.
    """

    motor_gain_spread: float = 0.0
    sensor_noise_std_max: float = 0.0
    threshold_drift: float = 0.0
    ambient_light: float = 0.0
    line_brightness_spread: float = 0.0
    start_lateral_m: float = 0.0
    start_heading_rad: float = 0.0

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ParameterError(f"randomize.{item.name}={value!r} is invalid: expected a finite number >= 0")
        if self.motor_gain_spread >= 1:
            raise ParameterError(f"randomize.motor_gain_spread={self.motor_gain_spread} must be < 1 (gains stay > 0)")

    @classmethod
    def coerce(cls, value: DomainRandomization | dict[str, Any] | None) -> DomainRandomization | None:
        return coerce_params(cls, value, "randomize")

    @property
    def enabled(self) -> bool:
        return any(getattr(self, item.name) for item in fields(self))

    def check(self, robot: RobotParams, floor: Floor) -> None:
        """Every possible draw must leave a valid floor the sensors can read; say which would not."""
        sensors = robot.sensors
        light = self.ambient_light
        line_lo = floor.line_brightness - light - self.line_brightness_spread
        line_hi = floor.line_brightness + light + self.line_brightness_spread
        ground_lo, ground_hi = floor.ground_brightness - light, floor.ground_brightness + light
        if min(line_lo, ground_lo) < 0 or max(line_hi, ground_hi) > 1:
            raise ParameterError(
                f"randomize: ambient_light={light} and line_brightness_spread={self.line_brightness_spread} can push "
                f"the floor (line {floor.line_brightness}, ground {floor.ground_brightness}) outside brightness [0, 1]"
            )
        t_lo, t_hi = sensors.threshold - self.threshold_drift, sensors.threshold + self.threshold_drift
        bright = sensors.polarity == "bright"
        ok = (line_lo > t_hi and ground_hi < t_lo) if bright else (line_hi < t_lo and ground_lo > t_hi)
        if not ok:
            raise ParameterError(
                f"randomize: with threshold {sensors.threshold} +/- {self.threshold_drift} some draws could not tell "
                f"the line (brightness {line_lo:.2f}..{line_hi:.2f}) from the ground ({ground_lo:.2f}..{ground_hi:.2f})"
            )

    def sample(self, rng: np.random.Generator, robot: RobotParams, floor: Floor, start: StartPose) -> dict[str, Any]:
        """One variation: keyword arguments of ``BatchSimulator.set_variation`` plus ``start``."""
        gains = 1.0 + rng.uniform(-1.0, 1.0, size=2) * self.motor_gain_spread
        noise = rng.uniform(0.0, 1.0) * self.sensor_noise_std_max
        threshold = robot.sensors.threshold + rng.uniform(-1.0, 1.0) * self.threshold_drift
        light = rng.uniform(-1.0, 1.0) * self.ambient_light
        line = floor.line_brightness + light + rng.uniform(-1.0, 1.0) * self.line_brightness_spread
        lateral = start.lateral_offset_m + rng.uniform(-1.0, 1.0) * self.start_lateral_m
        heading = start.heading_offset_rad + rng.uniform(-1.0, 1.0) * self.start_heading_rad
        return {
            "gain_scale": (float(gains[0]), float(gains[1])),
            "threshold": float(threshold),
            "noise_std": float(noise),
            "floor": Floor(float(line), float(floor.ground_brightness + light)),
            "start": replace(start, lateral_offset_m=float(lateral), heading_offset_rad=float(heading)),
        }
