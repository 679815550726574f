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
from .parameters import (
    MAX_LATENCY_STEPS,
    TIME_STEP_S,
    ParameterError,
    RobotParams,
    TimingParams,
    bounded,
    check_ranges,
    coerce_params,
    shown,
)
from .start import StartPose


@dataclass(frozen=True)
class DomainRandomization:
    """Half-widths of uniform draws around the nominal values (0 = not randomised).

    ``motor_gain_spread``: each wheel's gain factor ~ U(1 - s, 1 + s), independently, so the
    wheels differ (a real robot drifts). ``sensor_noise_std_max``: the brightness noise std of
    the episode ~ U(0, max). ``threshold_drift``: threshold + U(-d, d). ``ambient_light``: added
    to both the line's and the ground's brightness, U(-a, a). ``line_brightness_spread``: line
    brightness + U(-b, b). ``start_lateral_m`` (m) / ``start_heading_rad`` (rad): added to the
    start's lateral and heading offsets. ``sensor_latency_steps_max`` / ``actuator_latency_steps_max``:
    the robot's latency + an integer drawn uniformly from 0..max (control steps).
    ``sensor_period_spread_s``: the sensor's sampling period (the control step if unset) + U(0, s).
    The timing draws come after the others, and only when asked for, so turning them on leaves
    the other draws of a seed as they were.

    Ranges: the gain spread in [0, 1) (gains stay > 0); the brightness spreads in [0, 1] (and
    :meth:`check` asks that every draw leaves a floor the sensors can read); the start lateral
    spread in [0, 10] m (the largest off-route bound) and the heading spread in [0, pi] rad; the
    latency maxima whole steps in [0, MAX_LATENCY_STEPS]; the sampling-period spread in [0, 1] s.
    """

    motor_gain_spread: float = bounded(0.0, 0.0, 1.0, low_open=False, high_open=True)
    sensor_noise_std_max: float = bounded(0.0, 0.0, 1.0, "(brightness)")
    threshold_drift: float = bounded(0.0, 0.0, 1.0, "(brightness)")
    ambient_light: float = bounded(0.0, 0.0, 1.0, "(brightness)")
    line_brightness_spread: float = bounded(0.0, 0.0, 1.0, "(brightness)")
    start_lateral_m: float = bounded(0.0, 0.0, 10.0, "m")
    start_heading_rad: float = bounded(0.0, 0.0, math.pi, "rad")
    sensor_latency_steps_max: int = 0
    actuator_latency_steps_max: int = 0
    sensor_period_spread_s: float = bounded(0.0, 0.0, 1.0, "s")

    def __post_init__(self) -> None:
        check_ranges(self, "randomize")
        for name in ("sensor_latency_steps_max", "actuator_latency_steps_max"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_LATENCY_STEPS:
                raise ParameterError(
                    f"randomize.{name}={shown(value)} is invalid: expected an integer number of "
                    f"control steps in [0, {MAX_LATENCY_STEPS}]"
                )

    @classmethod
    def coerce(cls, value: DomainRandomization | dict[str, Any] | None) -> DomainRandomization | None:
        return coerce_params(cls, value, "randomize")

    @property
    def enabled(self) -> bool:
        return any(getattr(self, item.name) for item in fields(self))

    def check(self, robot: RobotParams, floor: Floor, start: StartPose, off_route_m: float) -> None:
        """Every possible draw must leave a valid floor the sensors can read and, from the scenario's
        ``start``, put the robot within the env's off-route bound; say which would not."""
        self._check_start(robot, start, off_route_m)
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

    def _check_start(self, robot: RobotParams, start: StartPose, off_route_m: float) -> None:
        """The farthest off the route a drawn start can put the axle (on a straight: the start's
        lateral offset, its spread, and the array's offset times the sine of the heading when the
        robot turns about its sensors) must lie within the off-route bound, or that episode ends
        at its first step."""
        low, high = start.heading_offset_rad - self.start_heading_rad, start.heading_offset_rad + self.start_heading_rad
        if start.pivot != "sensors":
            swing = 0.0
        elif math.floor((high - math.pi / 2) / math.pi) != math.floor((low - math.pi / 2) / math.pi):
            swing = robot.sensors.offset_m  # the range holds a quarter turn: |sin| reaches 1
        else:
            swing = robot.sensors.offset_m * max(abs(math.sin(low)), abs(math.sin(high)))
        farthest = abs(start.lateral_offset_m) + self.start_lateral_m + swing
        if farthest > off_route_m:
            raise ParameterError(
                f"randomize: start_lateral_m={shown(self.start_lateral_m)} and start_heading_rad="
                f"{shown(self.start_heading_rad)} can start the axle {farthest:.3f} m off the route (the start's "
                f"lateral offset {start.lateral_offset_m:g} m, heading offset {start.heading_offset_rad:.3f} rad about "
                f"its {start.pivot}): beyond the off-route bound {off_route_m:g} m, such an episode ends at its "
                "first step"
            )

    def _sample_timing(self, rng: np.random.Generator, timing: TimingParams) -> dict[str, TimingParams]:
        """The timing variation, drawn only when asked for (so other seeds' draws are unchanged)."""
        if not (self.sensor_latency_steps_max or self.actuator_latency_steps_max or self.sensor_period_spread_s):
            return {}
        sensor, actuator, period = timing.sensor_latency_steps, timing.actuator_latency_steps, timing.sensor_period_s
        if self.sensor_latency_steps_max:
            sensor += int(rng.integers(0, self.sensor_latency_steps_max + 1))
        if self.actuator_latency_steps_max:
            actuator += int(rng.integers(0, self.actuator_latency_steps_max + 1))
        if self.sensor_period_spread_s:
            period = (period or TIME_STEP_S) + float(rng.uniform(0.0, self.sensor_period_spread_s))
        sensor, actuator = min(sensor, MAX_LATENCY_STEPS), min(actuator, MAX_LATENCY_STEPS)
        return {"timing": TimingParams(sensor, actuator, period)}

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
            **self._sample_timing(rng, robot.timing),
            "gain_scale": (float(gains[0]), float(gains[1])),
            "threshold": float(threshold),
            "noise_std": float(noise),
            "floor": Floor(float(line), float(floor.ground_brightness + light)),
            "start": replace(start, lateral_offset_m=float(lateral), heading_offset_rad=float(heading)),
        }
