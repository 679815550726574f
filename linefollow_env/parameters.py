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

import numpy as np

#: The paper's simulation step: "advances all definitions ... typically set at 20 ms".
TIME_STEP_S = 0.02
#: The largest reward weight, bonus or penalty (EpisodeParams): any larger is a unit mistake.
MAX_WEIGHT = 1e6


class ParameterError(ValueError):
    """A parameter value is invalid; the message names the field and what would be valid."""


def shown(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters (a 10**400 or a huge list stays readable)."""
    try:
        text = " ".join(repr(value).split())  # one line: an array's repr spans several
    except ValueError:  # an int beyond Python's printable digits
        return f"<an integer of {value.bit_length()} bits>"
    return text if len(text) <= limit else f"{text[: limit - 5]}...{text[-2:]}"


def _require(condition: bool, field_name: str, value: Any, valid: str) -> None:
    if not condition:
        raise ParameterError(f"{field_name}={shown(value)} is invalid: expected {valid}")


REAL_TYPES = (int, float, np.integer, np.floating)


def is_real(value: Any) -> bool:
    """A real number: a Python or numpy integer or float, never a bool (nor a string, a complex
    number, an array or an object that merely converts to float)."""
    return isinstance(value, REAL_TYPES) and not isinstance(value, bool)


def is_natural(value: Any) -> bool:
    """An integer >= 0 (Python or numpy, not a bool): a seed, a count."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)) and value >= 0


def is_finite_real(value: Any) -> bool:
    """A real number (see :func:`is_real`) that is finite as a float (no NaN, inf or 10**400)."""
    if not is_real(value):
        return False
    if isinstance(value, (int, np.integer)):
        return -MAX_FLOAT <= value <= MAX_FLOAT
    return math.isfinite(value)


#: The largest finite float64.
MAX_FLOAT = float(np.finfo(np.float64).max)


@dataclass(frozen=True)
class Range:
    """The accepted values of one numeric parameter: ``low``..``high`` (each end open or closed).

    Bounds are compared with the value itself, never after a float conversion, so ``10**400`` is
    simply out of range. ``integer``: only integers are accepted (never 8.0 for a count)."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def contains(self, value: Any) -> bool:
        if not is_real(value) or (self.integer and not isinstance(value, (int, np.integer))):
            return False
        if isinstance(value, (int, np.integer)) and not -MAX_FLOAT <= value <= MAX_FLOAT:
            return False  # beyond float range: even an open-ended range takes floats only
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return bool(above and below)  # NaN compares False both ways

    def __str__(self) -> str:
        kind = "an integer" if self.integer else "a real number"
        ends = f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"
        return f"{kind} in {ends}{' ' + self.unit if self.unit else ''}"

    def check(self, field_name: str, value: Any) -> None:
        """Raise :class:`ParameterError` naming the field, the value and this range."""
        if not self.contains(value):
            raise ParameterError(f"{field_name}={shown(value)} is invalid: expected {self}")


def bounded(default: float, low: float, high: float, unit: str = "", **kinds: bool) -> Any:
    """A dataclass field whose value must lie in ``Range(low, high, unit, **kinds)`` (see :func:`check_ranges`)."""
    return field(default=default, metadata={"range": Range(low, high, unit, **kinds)})


def bounded_items(default: tuple[float, ...], low: float, high: float, unit: str = "", **kinds: bool) -> Any:
    """A tuple field of ``len(default)`` values, each in ``Range(low, high, unit, **kinds)``."""
    return field(default=default, metadata={"range": Range(low, high, unit, **kinds), "length": len(default)})


def check_ranges(params: Any, prefix: str) -> None:
    """Check every field of a parameter dataclass declared with :func:`bounded` or :func:`bounded_items`."""
    for item in fields(params):
        bound = item.metadata.get("range")
        if bound is None:
            continue
        value = getattr(params, item.name)
        name = f"{prefix}.{item.name}"
        if "length" in item.metadata:
            length = item.metadata["length"]
            _require(
                isinstance(value, tuple) and len(value) == length,
                name,
                value,
                f"a tuple of {length} values, each {bound}",
            )
            for i, entry in enumerate(value):
                bound.check(f"{name}[{i}]", entry)
        else:
            bound.check(name, value)


#: The fastest wheel rim speed (m/s) a robot may reach at full duty: ``wheel_radius_m x
#: gain_rad_s_per_duty x`` the larger wheel gain factor. 10 m/s (36 km/h) is far beyond any line
#: follower (the shipped robot: 1.7 m/s) and keeps every state, route and time limit finite and small.
MAX_WHEEL_SPEED_M_S = 10.0
#: The slowest cruise speed (m/s): the progress reward and the time limit divide by it.
MIN_CRUISE_SPEED_M_S = 0.01


def coerce_params(cls: type, value: Any, name: str) -> Any:
    """``value`` as a ``cls`` dataclass: None and instances pass through; a dict (from YAML, JSON or
    a command line: lists become tuples) builds one, its unknown keys named in the error."""
    if value is None or isinstance(value, cls):
        return value
    if isinstance(value, dict):
        known = [f.name for f in fields(cls)]
        unknown = sorted(map(repr, set(value) - set(known)))
        if unknown:
            raise ParameterError(f"unknown {name} key(s) {', '.join(unknown)}: expected any of {known}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
    raise ParameterError(f"{name}={shown(value)} is invalid: expected None, a dict or a {cls.__name__}")


@dataclass(frozen=True)
class MotorParams:
    """Third-order DC motor + drive-train model of one wheel, PWM duty -> wheel speed.

    ``G(s) = K / ((tau_m s + 1)(tau_d s + 1)(tau_e s + 1))``, K in rad/s per unit duty.
    ``gain_left_scale``/``gain_right_scale`` model mismatched wheels (K_left = K * scale).
    ``dead_band``: |u| below it gives no torque (static friction). ``saturation``: the drive's
    largest effective |duty| (``None``: no saturation beyond the valid range [-1, 1]).

    Ranges (checked at construction, :class:`ParameterError` otherwise): K in [0.1, 1000] rad/s
    per duty (a geared hobby motor to a direct-drive one at 9500 rpm); each time constant in
    [1e-4, 10] s (electrical lag to a heavy flywheel; the exact discretisation holds for any
    ratio to the step); each gain factor in [0.1, 10]; dead band in [0, 1); saturation ``None``
    or in (0, 1].
    """

    gain_rad_s_per_duty: float = bounded(20.0, 0.1, 1000.0, "rad/s per duty")
    time_constants_s: tuple[float, float, float] = bounded_items((0.10, 0.03, 0.01), 1e-4, 10.0, "s")
    gain_left_scale: float = bounded(1.0, 0.1, 10.0)
    gain_right_scale: float = bounded(1.0, 0.1, 10.0)
    dead_band: float = bounded(0.0, 0.0, 1.0, "duty", high_open=True)
    saturation: float | None = None

    def __post_init__(self) -> None:
        check_ranges(self, "motor")
        if self.saturation is not None:
            Range(0.0, 1.0, "duty (or None)", low_open=True).check("motor.saturation", self.saturation)


@dataclass(frozen=True)
class SensorParams:
    """The downward IR array: ``count`` sensors in a row across the heading.

    Sensor 0 is the leftmost and the reading's most significant bit. ``offset_m`` is the
    distance of the row's centre ahead of the axle midpoint. ``threshold`` is the brightness
    (0 = black, 1 = white) that separates line from ground; ``polarity`` says which side of it
    the line is on ("bright": a light line on dark ground, "dark": a dark line on light ground).
    ``noise_std`` is Gaussian brightness noise per sample (0: the paper's noise-free sensors).

    Ranges: ``count`` the integer 8 (the observation is the paper's 8-bit reading); pitch in
    [2 mm, 0.5 m]; offset in [-1, 2] m (behind or ahead of the axle); threshold in (0, 1);
    noise std in [0, 1] (brightness units: beyond 1 the reading is noise).
    """

    count: int = bounded(8, 8, 8, "(the observation is the paper's 8-bit reading)", integer=True)
    pitch_m: float = bounded(0.10, 0.002, 0.5, "m")
    offset_m: float = bounded(0.25, -1.0, 2.0, "m")
    threshold: float = bounded(0.5, 0.0, 1.0, "(brightness)", low_open=True, high_open=True)
    polarity: str = "bright"
    noise_std: float = bounded(0.0, 0.0, 1.0, "(brightness)")

    def __post_init__(self) -> None:
        check_ranges(self, "sensors")
        _require(self.polarity in ("bright", "dark"), "sensors.polarity", self.polarity, "'bright' or 'dark'")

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

    Ranges: cruise duty in (0, 1); each delta in (0, 2], strictly growing, keeping both duties
    in [-1, 1] around cruise.
    """

    cruise_duty: float = bounded(0.6, 0.0, 1.0, "duty", low_open=True, high_open=True)
    deltas_3: tuple[float, float, float] = bounded_items((0.08, 0.18, 0.32), 0.0, 2.0, "duty", low_open=True)
    deltas_5: tuple[float, float, float, float, float] = bounded_items(
        (0.04, 0.10, 0.18, 0.28, 0.40), 0.0, 2.0, "duty", low_open=True
    )

    #: The paper's names of the levels, mildest first.
    NAMES_3 = ("mid-slow", "mid-fast", "fast-sharp")
    NAMES_5 = ("slow", "mid", "mid-fast", "fast", "sharp")

    def __post_init__(self) -> None:
        check_ranges(self, "manoeuvres")
        for name, deltas in (("deltas_3", self.deltas_3), ("deltas_5", self.deltas_5)):
            previous = 0.0
            for i, delta in enumerate(deltas):
                _require(
                    delta > previous,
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
class TimingParams:
    """When the robot senses and acts, relative to the control step (all off by default).

    ``sensor_latency_steps``: the reading a controller gets at step t was sampled at step
    t - k (a filter, a bus, a slow ADC). ``actuator_latency_steps``: a command given at step t
    reaches the motors at step t + k (until then the previous ones act; at the start, the start
    duty). ``sensor_period_s``: the array is sampled every ``sensor_period_s`` (at least one
    control step; ``None``: every step), at the first control step at or after each sampling
    instant, and the reading is held in between. Defaults give the paper's robot, bit for bit.
    """

    sensor_latency_steps: int = 0
    actuator_latency_steps: int = 0
    sensor_period_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("sensor_latency_steps", "actuator_latency_steps"):
            value = getattr(self, name)
            _require(
                isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_LATENCY_STEPS,
                f"timing.{name}",
                value,
                f"an integer number of control steps in [0, {MAX_LATENCY_STEPS}]",
            )
        if self.sensor_period_s is not None:
            Range(0.0, 10.0, "s", low_open=True).check("timing.sensor_period_s", self.sensor_period_s)

    @property
    def active(self) -> bool:
        """Whether any of them differs from the paper's robot (sense and act at every step, no delay)."""
        return self != TimingParams()


#: Longest latency a robot may have (control steps): 10 s at 20 ms, far beyond any real robot's.
MAX_LATENCY_STEPS = 500


@dataclass(frozen=True)
class RobotParams:
    """Geometry, motors, sensors, steering table and sense/act timing of one robot.

    Ranges: track width in [2 cm, 5 m], wheel radius in [5 mm, 0.5 m]; together with the motor and
    the table, the top wheel speed (``wheel_radius_m x K x`` the larger gain factor) at most
    :data:`MAX_WHEEL_SPEED_M_S` and the cruise speed at least :data:`MIN_CRUISE_SPEED_M_S`.
    """

    track_width_m: float = bounded(0.40, 0.02, 5.0, "m")
    wheel_radius_m: float = bounded(0.05, 0.005, 0.5, "m")
    motor: MotorParams = field(default_factory=MotorParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    manoeuvres: ManoeuvreTable = field(default_factory=ManoeuvreTable)
    timing: TimingParams = field(default_factory=TimingParams)

    def __post_init__(self) -> None:
        check_ranges(self, "robot")
        for name, kind in (
            ("motor", MotorParams),
            ("sensors", SensorParams),
            ("manoeuvres", ManoeuvreTable),
            ("timing", TimingParams),
        ):
            _require(isinstance(getattr(self, name), kind), f"robot.{name}", getattr(self, name), f"a {kind.__name__}")
        motor = self.motor
        top = self.wheel_radius_m * motor.gain_rad_s_per_duty * max(motor.gain_left_scale, motor.gain_right_scale)
        _require(
            top <= MAX_WHEEL_SPEED_M_S,
            "robot.wheel_radius_m",
            self.wheel_radius_m,
            f"a radius whose top wheel speed (radius x motor gain {motor.gain_rad_s_per_duty:g} x gain factor) "
            f"is at most {MAX_WHEEL_SPEED_M_S:g} m/s; it is {top:g} m/s",
        )
        _require(
            self.cruise_speed_m_s >= MIN_CRUISE_SPEED_M_S,
            "manoeuvres.cruise_duty",
            self.manoeuvres.cruise_duty,
            f"a cruise duty whose cruise speed (wheel radius x motor gain x duty) is at least "
            f"{MIN_CRUISE_SPEED_M_S:g} m/s; it is {self.cruise_speed_m_s:g} m/s",
        )

    @property
    def cruise_speed_m_s(self) -> float:
        """Steady-state forward speed at cruise duty on both wheels."""
        return self.wheel_radius_m * self.motor.gain_rad_s_per_duty * self.manoeuvres.cruise_duty

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RobotParams:
        if not isinstance(data, dict):
            raise ParameterError(f"robot parameters {data!r} are invalid: expected a dict")
        data = dict(data)
        kinds = {"motor": MotorParams, "sensors": SensorParams, "manoeuvres": ManoeuvreTable, "timing": TimingParams}
        parts = {name: data.pop(name, {}) for name in kinds}
        for name, part in parts.items():
            if not isinstance(part, dict):
                raise ParameterError(f"robot.{name}={shown(part)} is invalid: expected a dict of its parameters")
        for prefix, given, kind in (("robot", data, cls), *((f"robot.{n}", parts[n], kinds[n]) for n in kinds)):
            known = [f.name for f in fields(kind)]
            unknown = sorted(map(str, set(given) - set(known)))
            if unknown:
                raise ParameterError(f"unknown {prefix} key(s) {unknown}: expected any of {known}")
        motor = parts["motor"]
        if isinstance(motor.get("time_constants_s"), list):
            motor = {**motor, "time_constants_s": tuple(motor["time_constants_s"])}
        manoeuvres = {k: tuple(v) if isinstance(v, list) else v for k, v in parts["manoeuvres"].items()}
        try:
            return cls(
                motor=MotorParams(**motor),
                sensors=SensorParams(**parts["sensors"]),
                manoeuvres=ManoeuvreTable(**manoeuvres),
                timing=TimingParams(**parts["timing"]),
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

    Three more terms, all 0 by default (so the registered ids' rewards are unchanged):
    ``- speed_tracking_weight * |v - v_cruise| / v_cruise`` holds a PWM policy to the hand-coded
    modes' speed (v the body speed, the mean of the wheel speeds: a manoeuvre's duties keep it
    at cruise); ``- overspeed_weight * max(v - v_cruise, 0) / v_cruise`` charges only driving
    faster than cruise, so slowing for a corner costs no more than the progress it forgoes; and
    ``- comfort_weight * ((v_r - v_l) / v_cruise)^2`` charges the squared wheel-speed difference,
    whose root mean square is the comfort metric (``rms_wheel_speed_difference_m_s``), so a
    learning sweep can trade comfort for precision.

    Ranges: off-route bound in (0, 10] m; line-lost timeout in (0, 3600] s; time-limit factor in
    (0, 100] and margin in [0, 3600] s (so the time limit stays a small integer of steps); every
    weight, bonus and penalty in [0, 1e6]; progress cap in (0, inf] (``math.inf``: no cap).
    """

    off_route_lateral_m: float = bounded(1.0, 0.0, 10.0, "m", low_open=True)
    line_lost_timeout_s: float = bounded(3.0, 0.0, 3600.0, "s", low_open=True)
    time_limit_factor: float = bounded(3.0, 0.0, 100.0, "(x the route's cruise time)", low_open=True)
    time_limit_margin_s: float = bounded(10.0, 0.0, 3600.0, "s")
    progress_weight: float = bounded(1.0, 0.0, MAX_WEIGHT)
    lateral_weight: float = bounded(0.5, 0.0, MAX_WEIGHT)
    heading_weight: float = bounded(0.5, 0.0, MAX_WEIGHT)
    completion_bonus: float = bounded(10.0, 0.0, MAX_WEIGHT)
    off_route_penalty: float = bounded(10.0, 0.0, MAX_WEIGHT)
    progress_cap: float = bounded(math.inf, 0.0, math.inf, "(x cruise speed; inf: no cap)", low_open=True)
    speed_tracking_weight: float = bounded(0.0, 0.0, MAX_WEIGHT)
    overspeed_weight: float = bounded(0.0, 0.0, MAX_WEIGHT)
    comfort_weight: float = bounded(0.0, 0.0, MAX_WEIGHT)

    def __post_init__(self) -> None:
        check_ranges(self, "episode")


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


def checked_robot(robot: Any) -> RobotParams | None:
    """An env's ``robot=`` argument: None (the scenario's robot) or a :class:`RobotParams`; anything
    else, a dict included (a partial dict would silently take the reference robot's other fields),
    raises :class:`ParameterError` naming it."""
    if robot is None or isinstance(robot, RobotParams):
        return robot
    raise ParameterError(
        f"robot={shown(robot)} is invalid: expected None (the scenario's robot) or a RobotParams "
        "(linefollow_env.default_robot(), RobotParams.from_dict(...), dataclasses.replace(...))"
    )


def default_robot() -> RobotParams:
    """The shipped robot: the calibrated parameters in ``data/robot_default.json``."""
    return shipped_robot("default")


# ---------------------------------------------------------------------- competition tracks
# Real line-following tracks (``../shared/track_rules.md``: All-Japan Robotrace, UKMARS, RoboCup
# Junior, Robotec) are drawn for robots whose line is 15-20 mm wide. This robot's line is
# 0.15 m and its sensor pitch 0.10 m, about 8x theirs (0.15 / 0.019 = 7.9), so their lengths
# are scaled by TRACK_SCALE; angles are kept.
TRACK_SCALE = 8.0
#: Crossings: the two passes meet at an angle in this band (directions of travel; the rules
#: say 90 +- 5 deg, DPRG discussed 70-110 deg; 60-120 deg keeps the reading a clear crossing).
CROSSING_ANGLE_BAND_DEG = (60.0, 120.0)
#: Close sample pairs per sample beyond which the crossing search gives up: a track's sample has
#: ~2 (its neighbours along the line) plus a few at a crossing; a route folded onto itself many more.
CROSSING_MAX_PAIRS_PER_SAMPLE = 16
#: Each pass straight for this long before and after the crossing point (the rules' >= 10 cm,
#: scaled: 8 x 0.10 m; 0.8 m is also 8 sensor pitches, so the whole array has crossed the other
#: line and sees only its own straight again before the pass may bend).
CROSSING_STRAIGHT_M = TRACK_SCALE * 0.10
#: Crossing points at least this far apart (each one's straight zone clear of the other's).
CROSSING_SPACING_M = 2.0 * CROSSING_STRAIGHT_M
#: Along the route, the two passes of a crossing at least this far apart (twice the projection
#: window): the local window around one pass never holds the other, so progress, lateral and
#: heading errors stay on the robot's own pass through the crossing.
CROSSING_MIN_LOOP_M = 2.0 * ROUTE_WINDOW_M
#: Gaps (breaks in the painted line, the route continues): at most this long (RoboCup Junior's
#: <= 20 cm, scaled: 1.6 m, 1.65 s at the calibrated cruise speed, under the 3 s line-lost timeout),
GAP_MAX_M = TRACK_SCALE * 0.20
#: with at least this much painted line before and after each (RoboCup Junior's 5 cm, scaled),
GAP_LEAD_M = TRACK_SCALE * 0.05
#: and at least this far (along the route) from a crossing point, so a crossing is never broken.
GAP_CROSSING_CLEARANCE_M = CROSSING_STRAIGHT_M
#: Sensors see every part of the route within this distance of the robot's current route
#: segment, not only the local window: the default off-route bound (1 m) + the array's reach from
#: the axle (hypot(0.25, 0.35) = 0.43 m) + half a line width, rounded up. Far parts closer than
#: this are what a crossing shows the array (tangential rejoins like Route-4's stay one tape).
NEAR_LINE_RADIUS_M = 1.5
#: Far-part sample pairs per sample beyond which a route is refused as lying on itself: one
#: parallel pass within the radius gives ~16 (0.2 m samples); a track never has 16 everywhere.
NEAR_MAX_PAIRS_PER_SAMPLE = 256
