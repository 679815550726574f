"""A line follower that knows where the line lies inside the reading's band: a Kalman observer of
the line and state feedback on it (the fourth baseline, beside the 3-, 5-mode and the PID).

**Why.** Eight sensors 0.098 m apart under a 0.15 m line: the reading ``00011000`` holds while
the line moves across +-0.026 m, and the next reading is 0.045 m wide. A controller on the
reading alone (the manoeuvre modes, the PID on its centroid) sees the line's position in steps
of about 5 cm, and to hold it tighter than the band it has to bounce between the band's edges.
But a change of reading is an exact measurement: at that moment the line lies on the boundary
between the two readings' bands. Between changes the robot knows what it commanded: a copy of
the motor model turns its duties into wheel speeds, so its offset and heading relative to the
line can be dead-reckoned. The line's curvature is the one unknown, a random walk in the filter.

**The observer**, per robot, state ``x = (e, psi, kappa)``: ``e`` the line's position right of the
array's centre (m, the PID's error), ``psi`` the robot's heading right of the line's tangent
(rad), ``kappa`` the line's curvature, positive turning right (1/m). With forward speed ``v``
and yaw rate to the right ``w`` (from the motor copy), the array ``L`` ahead of the axle and
small angles, one step ``dt``:

    e' = e - dt (v psi + L w),    psi' = psi + dt (w - v kappa),    kappa' = kappa

with process noise of spectral densities ``offset_noise_m2_s``, ``heading_noise_rad2_s``,
``curvature_noise_m2_s`` (variances per second). Measurements of ``e``:

- the reading changed to the next band: ``e`` = the two bands' shared boundary
  (std ``edge_std_m``);
- the reading held, the estimate outside its band: ``e`` = the band's nearest bound (std
  ``band_std_m``): the band is a hard fact a Gaussian estimate does not know by itself;
- the reading jumped past a band: ``e`` = the new band's centre, with its uniform variance;
- a reading no single line makes (a crossing, a branch): no update.

The bands are :func:`band_table`'s, for a line ``line_width_m`` wide (the paper's 0.15 m by
default: the builder knows the tape). When the line is lost, the PID's lost-line rules drive
(the PID runs on beside the observer, its memory kept); when it is seen again, the filter
restarts at the band's centre, heading and curvature unknown (``heading_std_rad``,
``curvature_std_per_m``).

**The control**, line seen: the yaw rate to the right
``w* = offset_gain_rad_s_per_m e - heading_gain_per_s psi + curvature_feedforward v kappa``,
turned into duties ``base +- w* W / (2 r K)`` (the wheel-speed difference that yaw rate needs at
steady state; ``W`` track width, ``r`` wheel radius, ``K`` motor gain), clipped to [-1, 1]; the
mean duty is the cruise duty, as the PID's and the 5-mode's.

**With wheel encoders** (``wheel_speeds_m_s`` given to each call; :class:`ObserverPolicy` with
``encoders=True``, ``--policy observer_encoders``): the dead-reckoning takes the measured wheel
speeds instead of the motor copy's, so it follows the robot's real wheels, and each wheel's gain
is estimated as the running ratio (time constant ``wheel_gain_time_constant_s``) of its measured
speed to the motor copy's, the duties then divided by it (times the two gains' mean, so the speed
stays the uncorrected robot's): a robot whose wheels differ drives as a matched one.

**Tuning** (:func:`tune_observer`, ``linefollow tune-observer``): a grid on the generated
routes of :data:`~linefollow_agents.pid.TUNING_SEEDS` (never a paper or held-out route), every
candidate beside the 5-manoeuvre mode on each route, scored by the dominance bar route by route:
the most tuning routes where it completes with lateral RMSE <= 0.7x, heading mean square <= 1x
and RMS wheel-speed difference <= 1x the 5-mode's; ties: the least median over the routes of
its worst ratio (``max(lateral / 0.7, heading, comfort)``). The lost-line rules are the shipped
PID's. The result ships as ``policies/observer.json``.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.motor import DiscreteMotor, wheel_speeds_rad_s
from linefollow_env.parameters import TIME_STEP_S, RobotParams, default_robot
from linefollow_env.sensors import pack_reading, unpack_reading

from .pid import (
    PID_FILE,
    TUNING_SEEDS,
    BatchPIDController,
    ControllerPolicy,
    PIDGains,
    RowSubsets,
    drive_candidates,
    load_pid,
    per_robot_gains,
)

#: Where the tuned observer ships (with its search record and metrics).
OBSERVER_FILE = Path(__file__).resolve().parent / "policies" / "observer.json"
#: The paper's line width (m): the default the bands are computed for.
PAPER_LINE_WIDTH_M = 0.15
#: The dominance bar the tuning scores each route by (ratios to the 5-manoeuvre mode).
BAR_LATERAL, BAR_HEADING, BAR_COMFORT = 0.7, 1.0, 1.0
#: Below this model wheel speed (m/s) a measured-to-model ratio says little of the wheel's gain
#: (a wheel nearly at rest): the estimate is held.
GAIN_MIN_SPEED_M_S = 0.05
#: The wheel-gain estimates' range (x nominal): a measured-to-model ratio outside it is a transient
#: (a late motor, a wheel reversing), not a gain, and a gain near 0 would divide the duties by it.
WHEEL_GAIN_BOUNDS = (0.5, 2.0)


@dataclass(frozen=True)
class ObserverGains:
    """Parameters of the observer and its feedback (see the module docstring); SI units.

    ``pid``: the PID whose lost-line rules drive while the line is lost (None: the shipped
    ``pid.json``'s, resolved when a controller is built). ``wheel_gain_time_constant_s``: with
    encoders only, how fast the wheel-gain estimates follow (0: no gain correction; 0.5 s chosen
    a priori, not tuned).
    """

    offset_gain_rad_s_per_m: float
    heading_gain_per_s: float
    curvature_feedforward: float = 1.0
    offset_noise_m2_s: float = 5e-8
    heading_noise_rad2_s: float = 5e-6
    curvature_noise_m2_s: float = 5e-4
    edge_std_m: float = 0.002
    band_std_m: float = 0.004
    heading_std_rad: float = 0.1
    curvature_std_per_m: float = 0.01
    line_width_m: float = PAPER_LINE_WIDTH_M
    wheel_gain_time_constant_s: float = 0.5
    pid: PIDGains | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "pid":
                continue
            value = getattr(self, f.name)
            positive = f.name in ("edge_std_m", "band_std_m", "line_width_m")
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
                or value < 0
                or (positive and value == 0)
            ):
                bound = "> 0" if positive else ">= 0"
                raise ValueError(f"observer.{f.name}={value!r} is invalid: expected a finite number {bound}")
        if self.pid is not None and not isinstance(self.pid, PIDGains):
            raise ValueError(f"observer.pid={self.pid!r} is invalid: expected PID gains (a table) or None")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ObserverGains:
        if not isinstance(data, dict):
            raise ValueError(f"observer gains {data!r} are invalid: expected a table of numbers")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown observer gain(s) {unknown}: expected any of {sorted(names)}")
        values = dict(data)
        if isinstance(values.get("pid"), dict):
            values["pid"] = PIDGains.from_dict(values["pid"])
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["pid"] = None if self.pid is None else self.pid.to_dict()
        return out

    def resolved(self) -> ObserverGains:
        """These gains with the lost-line PID filled in (the shipped ``pid.json``'s when None)."""
        if self.pid is not None or not PID_FILE.is_file():
            return self
        return replace(self, pid=load_pid())


def band_table(robot: RobotParams, line_width_m: float = PAPER_LINE_WIDTH_M) -> tuple[np.ndarray, np.ndarray]:
    """Per reading 0..255, the interval ``(low, high)`` (m) of the line's position ``e`` (right of
    the array's centre) that gives that reading under a straight line crossing the array square
    on; NaN for the readings no single line makes (none lit, gaps between lit sensors, an
    interval left empty)."""
    sensors = robot.sensors
    half = line_width_m / 2.0
    centres = (np.arange(sensors.count) - (sensors.count - 1) / 2.0) * sensors.pitch_m
    low, high = np.full(256, np.nan), np.full(256, np.nan)
    for reading, bits in enumerate(unpack_reading(np.arange(256)).astype(bool)):
        lit = np.flatnonzero(bits)
        if not len(lit) or lit[-1] - lit[0] + 1 != len(lit):
            continue
        lo, hi = centres[lit[-1]] - half, centres[lit[0]] + half  # every lit sensor within half a width
        first, last = lit[0], lit[-1]
        if first > 0:  # the dark neighbours are more than half a width away
            lo = max(lo, centres[first - 1] + half)
        if last < sensors.count - 1:
            hi = min(hi, centres[last + 1] - half)
        if lo < hi:
            low[reading], high[reading] = lo, hi
    return low, high


class BatchObserverController(RowSubsets):
    """The observer controller for ``num_robots`` robots: readings ``(N,)`` -> duties ``(N, 2)``.

    Call it once per step with the step's readings; ``executed`` (``(N, 2)``, optional) gives the
    duties the robots really drove with since the previous call when they were not this
    controller's own (a residual policy adds to them). :meth:`reset` at an episode's start (or with
    a mask of the robots that restart).
    """

    def __init__(
        self,
        num_robots: int,
        gains: ObserverGains | Sequence[ObserverGains],
        robot: RobotParams | None = None,
        dt_s: float | None = None,
    ) -> None:
        given = per_robot_gains(num_robots, gains, ObserverGains)
        resolved = {g: g.resolved() for g in set(given)}  # pid.json read once, not once a robot
        per_robot = [resolved[g] for g in given]
        n = self.num_robots = int(num_robots)
        robot = self.robot = robot or default_robot()
        if any(g.pid is None for g in per_robot):
            raise ValueError("observer gains name no lost-line PID and no shipped pid.json exists: give observer.pid")
        self.dt_s = TIME_STEP_S if dt_s is None else float(dt_s)

        def column(name: str) -> np.ndarray:
            return np.array([float(getattr(g, name)) for g in per_robot])

        self.k_offset, self.k_heading = column("offset_gain_rad_s_per_m"), column("heading_gain_per_s")
        self.k_curvature = column("curvature_feedforward")
        self.process_variance = np.stack(
            [column(k) * self.dt_s for k in ("offset_noise_m2_s", "heading_noise_rad2_s", "curvature_noise_m2_s")], 1
        )
        self.edge_variance, self.band_variance = column("edge_std_m") ** 2, column("band_std_m") ** 2
        self.start_variance = np.stack([column("heading_std_rad") ** 2, column("curvature_std_per_m") ** 2], 1)
        widths = sorted({g.line_width_m for g in per_robot})
        tables = {w: band_table(robot, w) for w in widths}
        index = np.array([widths.index(g.line_width_m) for g in per_robot])
        #: The bands of each line width (W, 256), and each robot's row of them: one table a width, not
        #: a robot (4 KB a robot at N = 10,000 was 40 MB of copies).
        self.band_low = np.stack([tables[w][0] for w in widths])
        self.band_high = np.stack([tables[w][1] for w in widths])
        self.band_row = index
        self.pid = BatchPIDController(n, [g.pid for g in per_robot], robot, self.dt_s)  # type: ignore[misc]
        self.motor = DiscreteMotor.from_params(robot.motor, self.dt_s)
        self.base = np.full(n, robot.manoeuvres.cruise_duty)
        #: Duty per rad/s of yaw rate to the right (steady state: w = 2 u r K / W).
        self.duty_per_yaw_rate = robot.track_width_m / (2.0 * robot.wheel_radius_m * self.motor.wheel_gains_rad_s)
        gain_time_s = column("wheel_gain_time_constant_s")  # each step moves a gain this share toward its ratio
        self.gain_rate = np.minimum(np.divide(self.dt_s, gain_time_s, out=np.zeros(n), where=gain_time_s > 0), 1.0)
        self.wheel_gain = np.ones((n, 2))  # estimated gain of each wheel over the nominal (encoders only)
        self.state = np.zeros((n, 3))
        self.covariance = np.zeros((n, 3, 3))
        self.motor_state = np.zeros((n, 2, 3))
        self.duties = np.zeros((n, 2))
        self.previous = np.zeros(n, dtype=np.int64)
        self.tracking = np.zeros(n, dtype=bool)  # the filter holds an estimate (the line was seen)
        self._fresh = np.ones(n, dtype=bool)
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the history of all robots, or of those in ``mask`` (the env starts them at cruise)."""
        rows = np.ones(self.num_robots, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self.pid.reset(rows)
        cruise = np.repeat(self.base[rows, None], 2, axis=1)
        self.motor_state[rows] = self.motor.steady_state(cruise)
        self.duties[rows] = cruise
        self.tracking[rows] = False
        self._fresh[rows] = True
        self.wheel_gain[rows] = 1.0

    def _predict(self, executed: np.ndarray, measured: np.ndarray | None) -> None:
        """Advance the motor copy under ``executed`` and the estimate by one step (on the
        ``measured`` wheel speeds when given, else on the motor copy's)."""
        self.motor.step(self.motor_state, executed, out=self.motor_state)
        modelled = wheel_speeds_rad_s(self.motor_state) * self.robot.wheel_radius_m
        if measured is not None:
            steady = np.abs(modelled) > GAIN_MIN_SPEED_M_S
            ratio = np.where(steady, measured / np.where(steady, modelled, 1.0), self.wheel_gain)
            ratio = np.clip(ratio, *WHEEL_GAIN_BOUNDS)
            self.wheel_gain += self.gain_rate[:, None] * (ratio - self.wheel_gain)
        wheels = modelled if measured is None else measured
        v = 0.5 * (wheels[:, 0] + wheels[:, 1])
        yaw_right = (wheels[:, 0] - wheels[:, 1]) / self.robot.track_width_m
        dt, arm = self.dt_s, self.robot.sensors.offset_m
        e, psi, kappa = self.state[:, 0], self.state[:, 1], self.state[:, 2]
        self.state = np.stack([e - dt * (v * psi + arm * yaw_right), psi + dt * (yaw_right - v * kappa), kappa], 1)
        transition = np.zeros_like(self.covariance)
        transition[:, 0, 0] = transition[:, 1, 1] = transition[:, 2, 2] = 1.0
        transition[:, 0, 1] = transition[:, 1, 2] = -v * dt
        self.covariance = transition @ self.covariance @ transition.transpose(0, 2, 1)
        self.covariance[:, [0, 1, 2], [0, 1, 2]] += self.process_variance

    def _update(self, readings: np.ndarray) -> None:
        """Correct the estimate with this step's readings (module docstring's measurements)."""
        low, high = self.band_low[self.band_row, readings], self.band_high[self.band_row, readings]
        known = ~np.isnan(low)
        start = known & ~self.tracking
        if start.any():
            self.state[start] = 0.0
            self.state[start, 0] = 0.5 * (low[start] + high[start])
            self.covariance[start] = 0.0
            self.covariance[start, 0, 0] = (high[start] - low[start]) ** 2 / 12.0
            self.covariance[start, 1, 1] = self.start_variance[start, 0]
            self.covariance[start, 2, 2] = self.start_variance[start, 1]
        self.tracking = np.where(readings == 0, False, self.tracking | start)
        before_low = self.band_low[self.band_row, self.previous]
        before_high = self.band_high[self.band_row, self.previous]
        steady = known & ~start
        changed = steady & (readings != self.previous)
        measured = np.full(self.num_robots, np.nan)
        variance = np.full(self.num_robots, np.nan)
        rising = changed & np.isclose(before_high, low, atol=1e-9)  # the line moved right into this band
        falling = changed & ~rising & np.isclose(before_low, high, atol=1e-9)
        measured[rising], measured[falling] = low[rising], high[falling]
        variance[rising | falling] = self.edge_variance[rising | falling]
        jumped = changed & ~rising & ~falling
        measured[jumped] = 0.5 * (low[jumped] + high[jumped])
        variance[jumped] = (high[jumped] - low[jumped]) ** 2 / 12.0
        e = self.state[:, 0]
        outside = steady & ~changed & ((e < low) | (e > high))
        measured[outside] = np.clip(e[outside], low[outside], high[outside])
        variance[outside] = self.band_variance[outside]
        update = ~np.isnan(measured)
        if update.any():
            p = self.covariance[update]
            gain = p[:, :, 0] / (p[:, 0, 0] + variance[update])[:, None]
            self.state[update] += gain * (measured[update] - self.state[update, 0])[:, None]
            self.covariance[update] = p - gain[:, :, None] * p[:, 0, :][:, None, :]
        self.previous = np.where(readings == 0, self.previous, readings)

    def __call__(
        self, readings: np.ndarray, executed: np.ndarray | None = None, wheel_speeds_m_s: np.ndarray | None = None
    ) -> np.ndarray:
        """The duties ``(N, 2)`` for this step's ``readings``; ``wheel_speeds_m_s`` ``(N, 2)``: the
        encoders' left and right wheel speeds now (module docstring), None without encoders."""
        readings = np.asarray(readings, dtype=np.int64)
        if readings.shape != (self.num_robots,):
            raise ValueError(f"readings of shape {readings.shape} are invalid: expected ({self.num_robots},)")
        measured = None
        if wheel_speeds_m_s is not None:
            measured = np.asarray(wheel_speeds_m_s, dtype=float)
            if measured.shape != (self.num_robots, 2) or not np.isfinite(measured).all():
                raise ValueError(
                    f"wheel_speeds_m_s of shape {measured.shape} are invalid: expected finite ({self.num_robots}, 2)"
                )
        fresh = self._fresh.copy()  # a fresh robot's motors are the env's start: nothing to advance
        applied = self.duties if executed is None else np.clip(np.asarray(executed, dtype=float), -1.0, 1.0)
        kept = (
            self.motor_state[fresh].copy(),
            self.state[fresh].copy(),
            self.covariance[fresh].copy(),
            self.wheel_gain[fresh].copy(),
        )
        self._predict(applied, measured)
        if fresh.any():
            self.motor_state[fresh], self.state[fresh], self.covariance[fresh], self.wheel_gain[fresh] = kept
        self._fresh[:] = False
        if measured is None:
            speed_m_s = 0.5 * self.robot.wheel_radius_m * wheel_speeds_rad_s(self.motor_state).sum(axis=1)
        else:
            speed_m_s = 0.5 * measured.sum(axis=1)
        self._update(readings)
        lost_line = self.pid(readings)  # the PID's memory runs on; its duties drive while the line is lost
        yaw_right = (
            self.k_offset * self.state[:, 0]
            - self.k_heading * self.state[:, 1]
            + self.k_curvature * speed_m_s * self.state[:, 2]
        )
        u = yaw_right[:, None] * self.duty_per_yaw_rate[None, :] * np.array([1.0, -1.0])
        seen = (readings != 0) & self.tracking
        duties = np.where(seen[:, None], np.clip(self.base[:, None] + u, -1.0, 1.0), lost_line)
        if measured is not None:  # each wheel's duty over its gain, the mean gain kept: matched wheels
            duties = np.clip(duties * (self.wheel_gain.mean(axis=1, keepdims=True) / self.wheel_gain), -1.0, 1.0)
        self.duties = duties
        return duties

    #: The per-robot arrays (parameters and memory): what a subset of robots is made of.
    _ROW_ARRAYS = (
        "k_offset", "k_heading", "k_curvature", "process_variance", "edge_variance", "band_variance",
        "start_variance", "band_row", "base", "state", "covariance", "motor_state", "duties", "previous",
        "tracking", "_fresh", "gain_rate", "wheel_gain",
    )  # fmt: skip

    def take_rows(self, rows: np.ndarray) -> BatchObserverController:
        subset = super().take_rows(rows)
        subset.pid = self.pid.take_rows(rows)  # the lost-line PID's memory goes with its robots
        return subset

    def put_rows(self, rows: np.ndarray, subset: BatchObserverController) -> None:
        super().put_rows(rows, subset)
        self.pid.put_rows(rows, subset.pid)

    def step_rows(
        self,
        readings: np.ndarray,
        rows: np.ndarray,
        executed: np.ndarray | None = None,
        wheel_speeds_m_s: np.ndarray | None = None,
    ) -> np.ndarray:
        """The duties ``(len(rows), 2)`` of robots ``rows`` alone (``executed``, ``wheel_speeds_m_s``:
        theirs, as in a call); the other robots' memory is untouched (robots that restart while the
        rest drive on)."""
        subset = self.take_rows(rows)
        duties = subset(readings, executed, wheel_speeds_m_s)
        self.put_rows(rows, subset)
        return duties

    def estimates(self) -> np.ndarray:
        """The estimates ``(N, 3)``: line offset (m), heading (rad), curvature (1/m); zeros while lost."""
        return np.where(self.tracking[:, None], self.state, 0.0)


class ObserverPolicy(ControllerPolicy):
    """The observer controller as a batch policy of :func:`linefollow_agents.evaluate.evaluate_batch`;
    ``encoders=True``: it sees the wheel encoders too (observation ``reading+speeds``) and drives
    on them (module docstring)."""

    controller_class = BatchObserverController

    def __init__(
        self,
        gains: ObserverGains | Sequence[ObserverGains],
        robot: RobotParams | None = None,
        name: str = "observer",
        encoders: bool = False,
    ) -> None:
        super().__init__(gains, robot, name)
        self.encoders = bool(encoders)
        self.observation_mode = "reading+speeds" if self.encoders else "index"
        self._speeds: np.ndarray | None = None

    def _take(self, observation: Any) -> None:
        if not self.encoders:
            return super()._take(observation)
        self._readings = pack_reading(np.asarray(observation["reading"], dtype=bool)).astype(np.int64)
        self._speeds = np.asarray(observation["wheel_speeds"], dtype=float)

    def begin(self, observation: Any) -> None:
        super().begin(observation)
        self._speeds = None  # the first step's motors are the env's start: nothing measured moved yet

    def act(self) -> np.ndarray:
        assert self._controller is not None
        return self._controller(self._readings, wheel_speeds_m_s=self._speeds)


def load_observer(path: str | Path = OBSERVER_FILE) -> ObserverGains:
    """The gains of a tuning result file (default: the shipped ``policies/observer.json``)."""
    return ObserverGains.from_dict(json.loads(Path(path).read_text())["gains"])


# ---------------------------------------------------------------------- tuning
#: The documented search: every combination of these (rad/s per m, 1/s, rad^2/s, 1/(m^2 s)).
GRID: dict[str, tuple[float, ...]] = {
    "offset_gain_rad_s_per_m": (3.0, 4.0, 6.0, 8.0, 12.0),
    "heading_gain_per_s": (3.0, 4.0, 6.0, 8.0, 12.0, 16.0),
    "heading_noise_rad2_s": (5e-6, 5e-5, 5e-4),
    "curvature_noise_m2_s": (5e-5, 1.5e-4, 5e-4, 1.5e-3),
}


def bar_ratios(row: dict[str, Any], reference: dict[str, Any]) -> tuple[float, float, float]:
    """A route's (lateral RMSE, heading mean square, RMS wheel-speed difference) over the 5-mode's."""
    return (
        row["lateral_rmse_m"] / reference["lateral_rmse_m"],
        row["heading_mse_rad2"] / reference["heading_mse_rad2"],
        row["rms_wheel_speed_difference_m_s"] / reference["rms_wheel_speed_difference_m_s"],
    )


def worst_ratio(row: dict[str, Any], reference: dict[str, Any]) -> float:
    """How far a route is from the dominance bar: ``max(lateral / 0.7, heading, comfort)`` (<= 1:
    inside it); inf when the route is not completed."""
    if not row["completed"]:
        return math.inf
    lateral, heading, comfort = bar_ratios(row, reference)
    return max(lateral / BAR_LATERAL, heading / BAR_HEADING, comfort / BAR_COMFORT)


def tune_observer(
    seeds: Sequence[int] = TUNING_SEEDS,
    grid: dict[str, Iterable[float]] = GRID,
    robot: RobotParams | None = None,
    pid: PIDGains | None = None,
    chunk: int = 2048,
) -> dict[str, Any]:
    """Grid search of the observer on the generated routes ``seeds`` (module docstring): every
    candidate and the 5-manoeuvre mode drive every route; the most routes inside the dominance bar
    wins, ties to the least median worst ratio. ``pid``: the lost-line PID (default the shipped
    one). Returns the gains, the objective, the record and every candidate's score."""
    from .evaluate import HandCodedPolicy, evaluate_batch

    robot = robot or default_robot()
    started = time.perf_counter()
    seeds = list(seeds)
    routes = [f"random:{s}" for s in seeds]
    reference = evaluate_batch(HandCodedPolicy(5), routes, robot)
    if not all(r["completed"] for r in reference):
        raise RuntimeError("the 5-manoeuvre mode fails a tuning route: the ratios would mean nothing")
    lost_line = pid or load_pid()
    names = list(grid)
    candidates = [
        ObserverGains(**dict(zip(names, values, strict=True)), pid=lost_line)
        for values in itertools.product(*grid.values())
    ]
    scores = []
    for gains, rows in zip(candidates, drive_candidates(candidates, routes, robot, chunk, ObserverPolicy), strict=True):
        worst = [worst_ratio(r, ref) for r, ref in zip(rows, reference, strict=True)]
        scores.append(
            {
                "gains": gains,
                "inside_bar": sum(w <= 1.0 for w in worst),
                "completed": sum(math.isfinite(w) for w in worst),
                "median_worst_ratio": float(np.median(worst)),
            }
        )
    best = max(scores, key=lambda s: (s["inside_bar"], -s["median_worst_ratio"]))
    return {
        "gains": best["gains"].to_dict(),
        "objective": "the most tuning routes completed inside the dominance bar (lateral RMSE <= 0.7x, heading "
        "mean square <= 1x, RMS wheel-speed difference <= 1x the 5-manoeuvre mode's); ties: the least median "
        "over the routes of max(lateral / 0.7, heading, comfort); lost-line rules: the shipped PID's",
        "tuning": {k: v for k, v in best.items() if k != "gains"},
        "search": {
            "method": "grid",
            "grid": {k: list(v) for k, v in grid.items()},
            "candidates": len(candidates),
            "seeds": [seeds[0], seeds[-1]],
            "routes": len(seeds),
            "generator": "linefollow_env.generator.random_route, default RouteGeneratorConfig",
            "wall_s": round(time.perf_counter() - started, 1),
        },
        "candidates": {
            "columns": [*names, "inside_bar", "completed", "median_worst_ratio"],
            "rows": [
                [s["gains"].to_dict()[k] for k in names]
                + [s["inside_bar"], s["completed"], round(s["median_worst_ratio"], 4)]
                for s in scores
            ],
        },
    }


__all__ = [
    "GRID",
    "OBSERVER_FILE",
    "BatchObserverController",
    "ObserverGains",
    "ObserverPolicy",
    "band_table",
    "bar_ratios",
    "load_observer",
    "tune_observer",
    "worst_ratio",
]
