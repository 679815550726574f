"""Physical and episode parameters of the simulated robot, in SI units.

Every number the simulator uses lives here or in a route/scenario file. The robot's shipped
defaults are data, not code: they are read from ``data/robot_default.json`` (written by the
calibration tool under ``experiments/``), so a refit changes a file, not this module.

Units: metres, seconds, radians (degrees only appear in route files), PWM duty in [-1, 1].
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from importlib import resources
from typing import Any

#: The paper's simulation step: "advances all definitions ... typically set at 20 ms".
TIME_STEP_S = 0.02


class ParameterError(ValueError):
    """A parameter value is invalid; the message names the field and what would be valid."""


def _require(condition: bool, field_name: str, value: Any, valid: str) -> None:
    if not condition:
        raise ParameterError(f"{field_name}={value!r} is invalid: expected {valid}")


def coerce_params(cls: type, value: Any, name: str) -> Any:
    """``value`` as a ``cls`` dataclass: None and instances pass through; a dict (from YAML, JSON or
    a command line: lists become tuples) builds one, its unknown keys named in the error."""
    if value is None or isinstance(value, cls):
        return value
    if isinstance(value, dict):
        known = [f.name for f in fields(cls)]
        unknown = sorted(set(value) - set(known))
        if unknown:
            raise ParameterError(f"unknown {name} key(s) {unknown}: expected any of {known}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
    raise ParameterError(f"{name}={value!r} is invalid: expected None, a dict or a {cls.__name__}")


def _finite_positive(field_name: str, value: float) -> None:
    _require(
        isinstance(value, (int, float)) and math.isfinite(value) and value > 0,
        field_name,
        value,
        "a finite number > 0",
    )


@dataclass(frozen=True)
class MotorParams:
    """Third-order DC motor + drive-train model of one wheel, PWM duty -> wheel speed.

    ``G(s) = K / ((tau_m s + 1)(tau_d s + 1)(tau_e s + 1))``, K in rad/s per unit duty.
    ``gain_left_scale``/``gain_right_scale`` model mismatched wheels (K_left = K * scale).
    ``dead_band``: |u| below it gives no torque (static friction). ``saturation``: the drive's
    largest effective |duty| (``None``: no saturation beyond the valid range [-1, 1]).
    """

    gain_rad_s_per_duty: float = 20.0
    time_constants_s: tuple[float, float, float] = (0.10, 0.03, 0.01)
    gain_left_scale: float = 1.0
    gain_right_scale: float = 1.0
    dead_band: float = 0.0
    saturation: float | None = None

    def __post_init__(self) -> None:
        _finite_positive("motor.gain_rad_s_per_duty", self.gain_rad_s_per_duty)
        _require(
            len(self.time_constants_s) == 3,
            "motor.time_constants_s",
            self.time_constants_s,
            "three time constants (tau_m, tau_d, tau_e) in seconds",
        )
        for i, tau in enumerate(self.time_constants_s):
            _finite_positive(f"motor.time_constants_s[{i}]", tau)
        _finite_positive("motor.gain_left_scale", self.gain_left_scale)
        _finite_positive("motor.gain_right_scale", self.gain_right_scale)
        _require(
            isinstance(self.dead_band, (int, float)) and 0.0 <= self.dead_band < 1.0,
            "motor.dead_band",
            self.dead_band,
            "a duty in [0, 1)",
        )
        if self.saturation is not None:
            _require(
                isinstance(self.saturation, (int, float)) and 0.0 < self.saturation <= 1.0,
                "motor.saturation",
                self.saturation,
                "None or a duty in (0, 1]",
            )


@dataclass(frozen=True)
class SensorParams:
    """The downward IR array: ``count`` sensors in a row across the heading.

    Sensor 0 is the leftmost and the reading's most significant bit. ``offset_m`` is the
    distance of the row's centre ahead of the axle midpoint. ``threshold`` is the brightness
    (0 = black, 1 = white) that separates line from ground; ``polarity`` says which side of it
    the line is on ("bright": a light line on dark ground, "dark": a dark line on light ground).
    ``noise_std`` is Gaussian brightness noise per sample (0: the paper's noise-free sensors).
    """

    count: int = 8
    pitch_m: float = 0.10
    offset_m: float = 0.25
    threshold: float = 0.5
    polarity: str = "bright"
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        _require(
            self.count == 8,
            "sensors.count",
            self.count,
            "8 (the observation is the paper's 8-bit reading)",
        )
        _finite_positive("sensors.pitch_m", self.pitch_m)
        _require(
            isinstance(self.offset_m, (int, float)) and math.isfinite(self.offset_m),
            "sensors.offset_m",
            self.offset_m,
            "a finite distance in metres",
        )
        _require(
            isinstance(self.threshold, (int, float)) and 0.0 < self.threshold < 1.0,
            "sensors.threshold",
            self.threshold,
            "a brightness in (0, 1)",
        )
        _require(self.polarity in ("bright", "dark"), "sensors.polarity", self.polarity, "'bright' or 'dark'")
        _require(
            isinstance(self.noise_std, (int, float)) and math.isfinite(self.noise_std) and self.noise_std >= 0,
            "sensors.noise_std",
            self.noise_std,
            "a finite brightness standard deviation >= 0",
        )

    @property
    def lateral_positions_m(self) -> tuple[float, ...]:
        """Lateral position of each sensor, left positive, sensor 0 first."""
        half = (self.count - 1) / 2.0
        return tuple((half - i) * self.pitch_m for i in range(self.count))


@dataclass(frozen=True)
class ManoeuvreTable:
    """Wheel duties of the hand-coded steering commands.

    Level k (1..N) of a mode applies ``cruise_duty -/+ deltas[k-1]``: the wheel on the side of
    the turn slows by delta, the other speeds up by delta. Level 0 drives straight at cruise.
    """

    cruise_duty: float = 0.6
    deltas_3: tuple[float, float, float] = (0.08, 0.18, 0.32)
    deltas_5: tuple[float, float, float, float, float] = (0.04, 0.10, 0.18, 0.28, 0.40)

    #: The paper's names of the levels, mildest first.
    NAMES_3 = ("mid-slow", "mid-fast", "fast-sharp")
    NAMES_5 = ("slow", "mid", "mid-fast", "fast", "sharp")

    def __post_init__(self) -> None:
        _require(
            isinstance(self.cruise_duty, (int, float)) and 0.0 < self.cruise_duty < 1.0,
            "manoeuvres.cruise_duty",
            self.cruise_duty,
            "a duty in (0, 1)",
        )
        for name, deltas, size in (("deltas_3", self.deltas_3, 3), ("deltas_5", self.deltas_5, 5)):
            _require(len(deltas) == size, f"manoeuvres.{name}", deltas, f"{size} duty differences")
            previous = 0.0
            for i, delta in enumerate(deltas):
                _require(
                    isinstance(delta, (int, float)) and math.isfinite(delta) and delta > previous,
                    f"manoeuvres.{name}[{i}]",
                    delta,
                    f"a duty difference > {previous} (levels grow strictly)",
                )
                _require(
                    self.cruise_duty + delta <= 1.0 and self.cruise_duty - delta >= -1.0,
                    f"manoeuvres.{name}[{i}]",
                    delta,
                    f"a difference keeping both duties in [-1, 1] around cruise {self.cruise_duty}",
                )
                previous = delta

    def deltas(self, levels: int) -> tuple[float, ...]:
        """The duty differences of the 3- or 5-manoeuvre mode."""
        if levels == 3:
            return self.deltas_3
        if levels == 5:
            return self.deltas_5
        raise ParameterError(f"levels={levels!r} is invalid: expected 3 or 5")

    def names(self, levels: int) -> tuple[str, ...]:
        return self.NAMES_3 if levels == 3 else self.NAMES_5


@dataclass(frozen=True)
class RobotParams:
    """Geometry, motors, sensors and steering table of one robot."""

    track_width_m: float = 0.40
    wheel_radius_m: float = 0.05
    motor: MotorParams = field(default_factory=MotorParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    manoeuvres: ManoeuvreTable = field(default_factory=ManoeuvreTable)

    def __post_init__(self) -> None:
        _finite_positive("robot.track_width_m", self.track_width_m)
        _finite_positive("robot.wheel_radius_m", self.wheel_radius_m)

    @property
    def cruise_speed_m_s(self) -> float:
        """Steady-state forward speed at cruise duty on both wheels."""
        return self.wheel_radius_m * self.motor.gain_rad_s_per_duty * self.manoeuvres.cruise_duty

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RobotParams:
        data = dict(data)
        motor = data.pop("motor", {})
        if "time_constants_s" in motor:
            motor = {**motor, "time_constants_s": tuple(motor["time_constants_s"])}
        manoeuvres = {k: tuple(v) if isinstance(v, list) else v for k, v in data.pop("manoeuvres", {}).items()}
        try:
            return cls(
                motor=MotorParams(**motor),
                sensors=SensorParams(**data.pop("sensors", {})),
                manoeuvres=ManoeuvreTable(**manoeuvres),
                **data,
            )
        except TypeError as exc:  # an unknown key: name it rather than show a constructor error
            raise ParameterError(f"unknown robot parameter: {exc}") from None

    def with_changes(self, **changes: Any) -> RobotParams:
        return replace(self, **changes)


@dataclass(frozen=True)
class EpisodeParams:
    """When an episode ends and how it is rewarded.

    Reward per step = ``progress_weight * min(ds / (v_cruise * dt), progress_cap)``
    ``- lateral_weight * (e_y / off_route_lateral_m)^2 - heading_weight * (1 - cos e_psi) / 2``,
    plus ``completion_bonus`` on finishing the route and ``- off_route_penalty`` on leaving it.
    The progress term is about 1 per step at cruise speed on the line; both penalties lie in
    [0, weight], so the reward per step is bounded.

    ``progress_cap`` (default: none) caps the progress term, in units of cruise speed: with
    ``progress_cap=1`` driving faster than the hand-coded modes' cruise earns nothing, so a
    learned PWM policy is compared with them at their speed (errors averaged over time favour
    a faster robot's transients less than they would otherwise, and precision costs no reward).

    Two more terms, both 0 by default (so the registered ids' rewards are unchanged):
    ``- speed_tracking_weight * |v - v_cruise| / v_cruise`` holds a PWM policy to the hand-coded
    modes' speed (v the body speed, the mean of the wheel speeds: a manoeuvre's duties keep it
    at cruise), and ``- comfort_weight * ((v_r - v_l) / v_cruise)^2`` charges the squared
    wheel-speed difference, whose root mean square is the comfort metric
    (``rms_wheel_speed_difference_m_s``), so a learning sweep can trade comfort for precision.
    """

    off_route_lateral_m: float = 1.0
    line_lost_timeout_s: float = 3.0
    time_limit_factor: float = 3.0
    time_limit_margin_s: float = 10.0
    progress_weight: float = 1.0
    lateral_weight: float = 0.5
    heading_weight: float = 0.5
    completion_bonus: float = 10.0
    off_route_penalty: float = 10.0
    progress_cap: float = math.inf
    speed_tracking_weight: float = 0.0
    comfort_weight: float = 0.0

    def __post_init__(self) -> None:
        for name in ("off_route_lateral_m", "line_lost_timeout_s", "time_limit_factor"):
            _finite_positive(f"episode.{name}", getattr(self, name))
        for name in ("time_limit_margin_s", "progress_weight", "lateral_weight", "heading_weight",
                     "completion_bonus", "off_route_penalty", "speed_tracking_weight", "comfort_weight"):  # fmt: skip
            value = getattr(self, name)
            _require(
                isinstance(value, (int, float)) and math.isfinite(value) and value >= 0,
                f"episode.{name}",
                value,
                "a finite number >= 0",
            )
        cap = self.progress_cap
        _require(isinstance(cap, (int, float)) and not math.isnan(cap) and cap > 0, "episode.progress_cap", cap,
                 "a number > 0 (math.inf: no cap)")


#: Thresholds of the paper's "autonomous driving standard" [34]: lateral 0.2 m, heading 1.5 deg.
LATERAL_TOLERANCE_M = 0.2
HEADING_TOLERANCE_RAD = math.radians(1.5)

#: Arc length (m) of route kept visible around the robot's progress; longer than the sensor
#: array's reach, shorter than any loop of the route, so a route that touches itself (Route-4's
#: circle) is seen as one continuous tape.
ROUTE_WINDOW_M = 3.0

#: Default floor: a light line on dark ground (the paper's detector outputs 1 on light).
LINE_BRIGHTNESS = 0.85
GROUND_BRIGHTNESS = 0.15
LINE_WIDTH_M = 0.15


#: The robot files shipped in ``data/`` (``robot_<name>.json``), selectable by name: ``default`` is
#: the robot every scenario, policy and table uses; ``joint_fit`` is the fit of the tables and the
#: text's numbers together (docs/calibration.md says why it does not ship as the default).
SHIPPED_ROBOTS = ("default", "joint_fit")


def shipped_robot(name: str = "default") -> RobotParams:
    """A shipped robot by name (one of :data:`SHIPPED_ROBOTS`)."""
    if name not in SHIPPED_ROBOTS:
        raise ParameterError(f"robot {name!r} is invalid: expected one of {list(SHIPPED_ROBOTS)}")
    text = resources.files("linefollow_env").joinpath(f"data/robot_{name}.json").read_text()
    return RobotParams.from_dict(json.loads(text)["robot"])


def default_robot() -> RobotParams:
    """The shipped robot: the calibrated parameters in ``data/robot_default.json``."""
    return shipped_robot("default")
