"""One batched simulator of N robots on one route: motors, kinematics, sensors, metrics.

Both the single env (N = 1) and any vector env step this class; there is no second
implementation. A step, for every robot at once:

1. the motors integrate the held PWM duties over ``dt`` (exact ZOH discretisation);
2. the wheel speeds at the end of the step drive eq. (7)'s midpoint kinematics;
3. the axle midpoint and the sensors are projected onto the route near each robot's progress;
4. the sensors threshold the floor brightness into the 8-bit reading;
5. per-step errors, reward, episode-end flags and episode metrics (:mod:`linefollow_env.metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import accelerated, metrics, state, threads, vector_kernel
from .floor import Floor, check_floor, floor_brightness
from .kinematics import body_rates, integrate_pose
from .metrics import END_TOLERANCE_M
from .motor import DiscreteMotor, wheel_speeds_rad_s
from .parameters import (
    HEADING_TOLERANCE_RAD,
    LATERAL_TOLERANCE_M,
    TIME_STEP_S,
    EpisodeParams,
    RobotParams,
    TimingParams,
)
from .route import Route, RouteBank
from .sensors import brightness_noise, detect_line, pack_reading, sensor_positions
from .start import StartPose, placement_arrays, start_pose_on_route
from .timing import DelayLine

BACKENDS = ("auto", "numpy", "numba")
#: Start placements a simulator remembers (one per route slot and start; randomised starts are new each time).
PLACEMENT_CACHE_SIZE = 256
#: The running totals' columns in the packed state (zeroed at reset in one assignment per table).
_TOTAL_COLUMNS = {
    "distance_m": state.DISTANCE,
    "sum_lateral_sq": state.SUM_LATERAL_SQ,
    "sum_heading_sq": state.SUM_HEADING_SQ,
    "max_abs_lateral_m": state.MAX_ABS_LATERAL,
    "sum_speed_difference_sq": state.SUM_SPEED_DIFFERENCE_SQ,
}
_TOTAL_INT_COLUMNS = {
    "steps": state.STEPS,
    "line_lost_steps": state.LINE_LOST_STEPS,
    "steps_within_lateral": state.WITHIN_LATERAL,
    "steps_within_heading": state.WITHIN_HEADING,
    "steps_line_lost": state.LINE_LOST_TOTAL,
    "manoeuvre_changes": state.CHANGES,
    "completed": state.COMPLETED,
}
if set(_TOTAL_COLUMNS) | set(_TOTAL_INT_COLUMNS) != set(metrics.RUNNING_TOTALS):  # pragma: no cover
    raise ImportError("simulator._TOTAL_COLUMNS is out of step with metrics.RUNNING_TOTALS")
_FLOAT_TOTALS = np.array(sorted(_TOTAL_COLUMNS.values()))
_INT_TOTALS = np.array(sorted(_TOTAL_INT_COLUMNS.values()))
#: step_one's outputs, at their flat indices in the kernel's (2, 1) and (4, 1) outputs.
_REWARD, _OMEGA = accelerated.OUT_REWARD, accelerated.OUT_OMEGA
_TERMINATED, _TRUNCATED = accelerated.OUT_TERMINATED, accelerated.OUT_TRUNCATED


def wrap_angle(angle_rad: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return np.mod(angle_rad + math.pi, 2.0 * math.pi) - math.pi


class BatchSimulator:
    """N robots of the same parameters, on one shared route or one route each, stepped together.

    ``route`` is one :class:`Route` shared by all robots, or a sequence of ``num_robots`` routes
    (robot i drives route i; :meth:`set_route` replaces one, e.g. a new random route at reset).
    ``floor`` likewise: one :class:`Floor` or one per robot.
    """

    def __init__(
        self,
        route: Route | Sequence[Route],
        robot: RobotParams,
        num_robots: int = 1,
        floor: Floor | Sequence[Floor] | None = None,
        episode: EpisodeParams | None = None,
        dt_s: float = TIME_STEP_S,
        backend: str = "auto",
        ground: Any = None,
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend={backend!r} is invalid: expected one of {list(BACKENDS)}")
        if backend == "numba" and not accelerated.AVAILABLE:
            raise ValueError('backend="numba" needs numba: pip install "linefollow-env[fast]"')
        #: "numba" (the compiled kernel) or "numpy" (the reference path).
        self.backend = "numba" if backend == "numba" or (backend == "auto" and accelerated.AVAILABLE) else "numpy"
        if not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_robots={num_robots!r} is invalid: expected an integer >= 1")
        n = self.num_robots = int(num_robots)
        routes = [route] if isinstance(route, Route) else list(route)
        if len(routes) not in (1, n):
            raise ValueError(f"got {len(routes)} routes for {n} robots: expected one shared route or one per robot")
        floors = [floor or Floor()] if floor is None or isinstance(floor, Floor) else list(floor)
        if len(floors) not in (1, n):
            raise ValueError(f"got {len(floors)} floors for {n} robots: expected one shared floor or one per robot")
        self.robot = robot
        self.episode = episode or EpisodeParams()
        self.dt_s = float(dt_s)
        self.motor = DiscreteMotor.from_params(robot.motor, self.dt_s)
        self.bank = RouteBank(routes)
        self.shared_route = isinstance(route, Route)
        self.robot_slot = np.zeros(n, dtype=np.int64) if self.shared_route else np.arange(n)
        self.floors = [floors[0]] * n if len(floors) == 1 else floors
        for item in set(self.floors):
            self._check_floor(item)
        self.line_lost_limit_steps = metrics.line_lost_limit_steps(self.episode, self.dt_s)
        self._cruise_duty = np.full(2, float(robot.manoeuvres.cruise_duty))  # the reset's duty (both wheels)
        # All per-robot scalars live in two arrays (see state.py); the attributes are column views.
        self.float_state = np.zeros((n, len(state.FLOATS)))
        self.int_state = np.zeros((n, len(state.INTS)), dtype=np.int64)
        self._bind_views()
        self.motor_state = np.zeros((n, 2, 3))
        self.bits = np.zeros((n, robot.sensors.count), dtype=bool)
        self.wheel_gain_scale[:] = 1.0
        self.threshold[:] = robot.sensors.threshold
        self.float_state[:, state.NOISE_STD] = robot.sensors.noise_std
        #: How many robots have sensor noise (kept by set_variation, the one writer of the column: its
        #: view is read-only), so that a step knows without a look along the column whether to draw.
        self.noisy_robots = n if robot.sensors.noise_std > 0.0 else 0
        for index in range(n):
            self._set_route_properties(index)
        #: Draws sensor noise; the envs seed it from their own seeded generators.
        self.rng = np.random.default_rng(0)
        #: One generator per robot (anything indexable by robot), or None: ``rng`` draws for all.
        #: The vector env sets its envs' own generators here, so that a robot's noise is the one its
        #: single env would draw, whatever the batch beside it (one draw per noisy robot a step).
        self.noise_rngs: Any = None
        self._quiet: np.ndarray | None = None  # robots that draw no noise in the current step
        # Textured ground (noise, patches: floor.Ground, anything with .textured and
        # .brightness_at(points)), one shared or one per robot; None or untextured: plain ground.
        grounds = ground if isinstance(ground, (list, tuple)) else [ground] * n
        if len(grounds) != n:
            raise ValueError(f"got {len(grounds)} grounds for {n} robots: expected one shared ground or one per robot")
        self.grounds = [g if g is not None and g.textured else None for g in grounds]
        self._textured_robots = sum(g is not None for g in self.grounds)
        #: Whether any robot drives on textured ground (which only the numpy path reads).
        self.textured = self._textured_robots > 0
        self._kernel_buffers: tuple[np.ndarray, ...] | None = None
        self._placements: dict[tuple[int, StartPose], tuple[np.ndarray, float, int]] = {}
        #: Counts the changes of route layout (set_route): a reset plan of an older layout is stale.
        self.layout_version = 0
        #: The kernel's choice of one or all numba threads (threads.ThreadChoice; N >= PARALLEL_MIN_ROBOTS).
        self.threads = threads.ThreadChoice()
        self._prepared: set[str] = set()  # the serial kernels compiled (or loaded) for this simulator
        self._spare_ends: tuple[np.ndarray, ...] | None = None  # step_autoreset's unused zeroed outputs
        self._direct: tuple[Any, ...] | None = None  # _single_plan's route arrays, entry, arguments, outputs
        #: Sensor/actuator latency and sampling (timing.py); None for the paper's timing, which
        #: then costs nothing and steps exactly as it always has.
        self.delays = DelayLine(n, robot.sensors.count, self.dt_s, robot.timing) if robot.timing.active else None

    def _bind_views(self) -> None:
        """Name the columns of the packed state (state.VIEWS; rebuilt on unpickling)."""
        self.__dict__.update(state.column_views(self.float_state, self.int_state))
        self.noise_std.flags.writeable = False  # set_variation writes it (and counts noisy_robots)
        #: The running totals of metrics.RUNNING_TOTALS, by name (the views above).
        self.totals = {name: getattr(self, name) for name in metrics.RUNNING_TOTALS}

    def __getstate__(self) -> dict[str, object]:
        # Views would pickle as separate copies; keep the packed arrays and rebuild the views.
        # Nor which kernels were compiled: an unpickled simulator (maybe in another process) prepares its own.
        return {k: v for k, v in self.__dict__.items() if k not in _VIEW_ATTRIBUTES and k not in _UNPICKLED}

    def __setstate__(self, saved: dict[str, object]) -> None:
        self.__dict__.update(saved)
        self._prepared, self._direct = set(), None
        self._bind_views()

    # ------------------------------------------------------------------ routes
    @property
    def route(self) -> Route:
        """The shared route (or robot 0's)."""
        return self.bank.routes[int(self.robot_slot[0])]

    @property
    def max_steps(self) -> int:
        """The longest time limit (steps) of any robot."""
        return int(self.max_steps_per_robot.max())

    def route_of(self, index: int) -> Route:
        return self.bank.routes[int(self.robot_slot[index])]

    def _set_route_properties(self, index: int) -> None:
        route, floor = self.route_of(index), self.floors[index]
        self.route_length_m[index] = route.total_length_m
        self.line_width_m[index] = route.line_width_m
        self.line_brightness[index] = floor.line_brightness
        self.ground_brightness[index] = floor.ground_brightness
        self.max_steps_per_robot[index] = metrics.time_limit_steps(
            route.total_length_m, self.robot.cruise_speed_m_s, self.episode, self.dt_s
        )

    def set_variation(
        self,
        index: int,
        gain_scale: tuple[float, float] = (1.0, 1.0),
        threshold: float | None = None,
        noise_std: float | None = None,
        floor: Floor | None = None,
        timing: TimingParams | None = None,
    ) -> None:
        """Vary robot ``index`` from the nominal robot (until changed again): per-wheel motor gain
        factors, sensor threshold and brightness noise, the floor it sees, and its sense/act timing."""
        sensors = self.robot.sensors
        threshold = sensors.threshold if threshold is None else float(threshold)
        floor = floor or self.floors[index]
        self._check_floor(floor, threshold)
        if not all(math.isfinite(g) and g > 0 for g in gain_scale):
            raise ValueError(f"gain_scale={gain_scale!r} is invalid: expected two finite factors > 0")
        noise = sensors.noise_std if noise_std is None else float(noise_std)
        if not (math.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise_std={noise_std!r} is invalid: expected a finite brightness deviation >= 0")
        if timing is not None and (timing.active or self.delays is not None):
            if self.delays is None:
                self.delays = DelayLine(self.num_robots, self.robot.sensors.count, self.dt_s, self.robot.timing)
            self.delays.set_robot(index, timing)
        self.wheel_gain_scale[index] = gain_scale
        self.threshold[index] = threshold
        self.noisy_robots += int(noise > 0.0) - int(self.float_state[index, state.NOISE_STD] > 0.0)
        self.float_state[index, state.NOISE_STD] = noise
        self.line_brightness[index] = floor.line_brightness
        self.ground_brightness[index] = floor.ground_brightness

    def set_route(self, index: int, route: Route, floor: Floor | None = None, ground: Any = None) -> None:
        """Give robot ``index`` a route of its own (takes effect at its next :meth:`reset`)."""
        if self.shared_route:
            raise ValueError("this simulator's robots share one route: build it with one route per robot")
        if floor is not None:
            self._check_floor(floor)
            self.floors[index] = floor
        if not self.bank.fits(route):
            # Grow every slot; re-base the robots' segment hints onto the new layout.
            local = self.segment - self.robot_slot * self.bank.capacity
            capacity = max(self.bank.capacity, route.segment_count)
            near_capacity = max(self.bank.near_capacity, len(route.near_segment))
            self.bank = RouteBank(self.bank.routes, capacity, near_capacity)
            self.segment[:] = self.robot_slot * capacity + local
        self.bank.assign(int(self.robot_slot[index]), route)
        self._placements.clear()
        self.layout_version += 1
        was_textured = self.grounds[index] is not None
        self.grounds[index] = ground if ground is not None and ground.textured else None
        self._textured_robots += (self.grounds[index] is not None) - was_textured
        self.textured = self._textured_robots > 0
        self._set_route_properties(index)

    def _check_floor(self, floor: Floor, threshold: float | None = None) -> None:
        check_floor(floor, self.robot.sensors, threshold)

    # ------------------------------------------------------------------ reset
    def start_pose(self, start: StartPose, route: Route | None = None) -> np.ndarray:
        """Axle-midpoint pose (x, y, theta) of a start specification on ``route`` (default: robot 0's)."""
        return np.array(start_pose_on_route(route or self.route, start, self.robot))

    def _placement(self, slot: int, start: StartPose) -> tuple[np.ndarray, float, int]:
        """Pose, progress and segment of ``start`` on route slot ``slot``, computed once per
        (slot, start) until the slot's route or the bank's layout changes (``set_route``)."""
        key = (slot, start)
        placed = self._placements.get(key)
        if placed is None:
            route = self.bank.routes[slot]
            progress = min(max(start.progress_m, 0.0), route.total_length_m)
            segment = self.bank.base(slot) + int(route.segment_at(progress))
            placed = self._placements[key] = (self.start_pose(start, route), progress, segment)
            if len(self._placements) > PLACEMENT_CACHE_SIZE:  # randomised starts: keep the cache small
                self._placements.pop(next(iter(self._placements)))
        return placed

    def reset(
        self,
        indices: np.ndarray,
        start: StartPose | Sequence[StartPose],
        initial_duty: float | np.ndarray | None = None,
    ) -> None:
        """Place robots ``indices`` at ``start`` (one for all, or one each) on their routes.

        ``initial_duty`` (scalar or one per robot; default the cruise duty) is held on both
        wheels long enough for the motors to be at rest: the paper's robots start at speed.
        """
        indices = np.atleast_1d(np.asarray(indices, dtype=np.int64))
        starts = [start] * len(indices) if isinstance(start, StartPose) else list(start)
        if len(starts) != len(indices):
            raise ValueError(f"got {len(starts)} starts for {len(indices)} robots")
        duty = self.robot.manoeuvres.cruise_duty if initial_duty is None else initial_duty
        duty = np.broadcast_to(np.asarray(duty, dtype=float).reshape(-1, 1), (len(indices), 2))
        slots = self.robot_slot[indices].tolist()
        keys = list(zip(slots, starts, strict=True))
        if (self.shared_route or len(set(slots)) == 1) and all(s is starts[0] for s in starts):
            keys = keys[:1]  # one route, one start object: one placement for all (the common reset)
        placed = {key: self._placement(*key) for key in dict.fromkeys(keys)}
        if self.backend == "numba" and not self.textured:
            self._reset_numba(indices, slots, starts, placed, duty)
        else:
            if len(placed) == 1:
                pose, progress, segment = next(iter(placed.values()))
                self.pose[indices], self.progress_m[indices], self.segment[indices] = pose, progress, segment
            else:
                for index, key in zip(indices, zip(slots, starts, strict=True), strict=True):
                    self.pose[index], self.progress_m[index], self.segment[index] = placed[key]
            self.start_xy[indices] = self.pose[indices, :2]
            self.duty[indices] = duty
            self.motor_state[indices] = self.motor.steady_state(duty, self.wheel_gain_scale[indices])
            speeds = wheel_speeds_rad_s(self.motor_state[indices])
            self.wheel_speed_m_s[indices] = speeds * self.robot.wheel_radius_m
            self.float_state[np.ix_(indices, _FLOAT_TOTALS)] = 0.0
            self.int_state[np.ix_(indices, _INT_TOTALS)] = 0
            self._observe(indices)
        if self.delays is not None:
            self.delays.reset(indices, self.reading[indices], self.bits[indices], duty)

    def _reset_numba(
        self,
        indices: np.ndarray,
        slots: list[int],
        starts: list[StartPose],
        placed: dict[tuple[int, StartPose], tuple[np.ndarray, float, int]],
        duty: np.ndarray,
    ) -> None:
        """:meth:`reset`'s placement, motors, totals and observation in one kernel call: robot
        ``indices[row]`` takes the placement ``placed`` holds for its (slot, start)."""
        params, sensor_lateral, zeros = self._kernel_arguments()
        arguments = (
            indices,
            *placement_arrays(placed, slots, starts),
            np.ascontiguousarray(duty, dtype=float),
            *self._state_and_route(),
            self.motor.wheel_gains_rad_s,
            _FLOAT_TOTALS,
            _INT_TOTALS,
            sensor_lateral,
            self._noise(indices, zeros),
            params,
        )
        self._prepare_once("reset", accelerated.reset_kernel, arguments)
        accelerated.reset_kernel(*arguments)

    def reset_plan(self, start: StartPose | Sequence[StartPose]) -> tuple[np.ndarray, ...]:
        """Every robot's placement at ``start`` (one for all or one each), as the kernels take it:
        (placement of each robot, poses, progresses, segments); valid while ``layout_version`` is."""
        starts = [start] * self.num_robots if isinstance(start, StartPose) else list(start)
        slots = self.robot_slot.tolist()
        placed = {key: self._placement(*key) for key in dict.fromkeys(zip(slots, starts, strict=True))}
        return placement_arrays(placed, slots, starts)

    # ------------------------------------------------------------------ step
    def _observe(self, indices: np.ndarray | slice) -> None:
        """Project the axle and the sensors of robots ``indices`` and read the floor."""
        pose = self.pose[indices]
        segment, progress = self.segment[indices], self.progress_m[indices]
        axle = self.bank.project_local(pose[:, None, :2], segment, progress)
        sensor_xy = sensor_positions(pose, self.robot.sensors)
        sensor_distance = self.bank.line_distance(sensor_xy, segment, progress)
        self.segment[indices] = axle.segment[:, 0]
        self.progress_m[indices] = axle.progress_m[:, 0]
        self.lateral_error_m[indices] = axle.lateral_m[:, 0]
        self.heading_error_rad[indices] = wrap_angle(pose[:, 2] - axle.tangent_rad[:, 0])
        ground = self.ground_brightness[indices, None]
        if self.textured:
            ground = np.broadcast_to(ground, sensor_distance.shape).copy()
            for row, index in enumerate(np.arange(self.num_robots)[indices]):
                if self.grounds[index] is not None:
                    ground[row] = self.grounds[index].brightness_at(sensor_xy[row])
        brightness = floor_brightness(
            sensor_distance,
            self.line_width_m[indices, None],
            self.line_brightness[indices, None],
            ground,
        )
        noise_std = self.noise_std[indices]
        if noise_std.any():
            brightness = brightness + self._draw_noise(np.arange(self.num_robots)[indices], noise_std)
        bits = detect_line(brightness, self.robot.sensors, self.threshold[indices, None])
        self.bits[indices] = bits
        self.reading[indices] = pack_reading(bits)

    def step(self, duty: np.ndarray, quiet: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Advance every robot by one step under wheel duties ``(N, 2)`` (validated by the caller).

        Returns the step's per-robot reward and episode-end flags. With latency or a sensor
        period (:class:`~linefollow_env.timing.DelayLine`) the duties reach the motors late and
        ``reading``/``bits`` are what the robot reads, not what its sensors see now. With
        ``noise_rngs``, the robots of the bool mask ``quiet`` draw no sensor noise: a step the
        caller discards (the vector env resets them instead, as a single env would, without a draw).
        """
        # The one check kept here: the compiled kernel reads one duty row per robot, so a batch of
        # another shape would be read out of bounds (the envs' action decoders check the rest).
        if not isinstance(duty, np.ndarray) or duty.shape != (self.num_robots, 2):
            raise ValueError(f"duty of shape {np.shape(duty)} is invalid: expected ({self.num_robots}, 2) wheel duties")
        self._quiet = quiet
        try:
            if self.delays is None:
                return self._step(duty)
            result = self._step(self.delays.actuate(np.asarray(duty, dtype=np.float64)))
            self.reading[:], self.bits[:] = self.delays.sense(self.reading, self.bits)
            return result
        finally:
            self._quiet = None

    def _step(self, duty: np.ndarray) -> dict[str, np.ndarray]:
        if self.backend == "numba" and not self.textured:  # the kernel knows plain ground only
            return self._step_numba(np.ascontiguousarray(duty, dtype=np.float64))
        previous_progress = self.progress_m.copy()
        changed = np.any(duty != self.duty, axis=1)
        self.duty[:] = duty
        self.motor.step(self.motor_state, duty, out=self.motor_state, gain_scale=self.wheel_gain_scale)
        self.wheel_speed_m_s[:] = wheel_speeds_rad_s(self.motor_state) * self.robot.wheel_radius_m
        v, omega = body_rates(self.wheel_speed_m_s[:, 0], self.wheel_speed_m_s[:, 1], self.robot.track_width_m)
        integrate_pose(self.pose, v, omega, self.dt_s)
        self._observe(slice(None))
        errors = (self.lateral_error_m, self.heading_error_rad)
        metrics.accumulate_step(self.totals, v, self.dt_s, *errors, self.reading, self.wheel_speed_m_s, changed)
        end = metrics.episode_end(
            self.progress_m,
            self.route_length_m,
            self.lateral_error_m,
            self.line_lost_steps,
            self.steps,
            self.max_steps_per_robot,
            self.episode,
            self.line_lost_limit_steps,
        )
        self.completed |= end["completed"]
        progress_gain = self.progress_m - previous_progress
        cruise = self.robot.cruise_speed_m_s
        reward = metrics.step_reward(
            progress_gain,
            *errors,
            end["completed"],
            end["off_route"],
            self.episode,
            cruise,
            self.dt_s,
            self.wheel_speed_m_s,
        )
        return {
            "reward": reward,
            "terminated": end["terminated"],
            "truncated": end["truncated"],
            "off_route": end["off_route"],
            "completed": end["completed"],
            "omega": omega,
        }

    def _kernel_arguments(self) -> tuple[np.ndarray, ...]:
        """The kernel's constant inputs: the packed parameters and the sensors' lateral positions."""
        robot, motor, ep = self.robot, self.motor, self.episode
        if self._kernel_buffers is None:
            values = {
                "dead_band": motor.dead_band,
                "saturation": motor.saturation or -1.0,
                "wheel_radius": robot.wheel_radius_m,
                "track_width": robot.track_width_m,
                "dt": self.dt_s,
                "window_m": self.bank.window_m,
                "sensor_offset": robot.sensors.offset_m,
                "bright_line": 1.0 if robot.sensors.polarity == "bright" else 0.0,
                "end_tolerance": END_TOLERANCE_M,
                "off_route_lateral": ep.off_route_lateral_m,
                "line_lost_limit": self.line_lost_limit_steps,
                "lateral_tolerance": LATERAL_TOLERANCE_M,
                "heading_tolerance": HEADING_TOLERANCE_RAD,
                "cruise_speed": robot.cruise_speed_m_s,
                "w_progress": ep.progress_weight,
                "w_lateral": ep.lateral_weight,
                "w_heading": ep.heading_weight,
                "w_completion": ep.completion_bonus,
                "w_off_route": ep.off_route_penalty,
                "progress_cap": ep.progress_cap,
                "w_speed_tracking": ep.speed_tracking_weight,
                "w_overspeed": ep.overspeed_weight,
                "w_comfort": ep.comfort_weight,
                "has_gaps": 0.0,  # set at every step: set_route may bring a route with gaps
            }
            self._kernel_buffers = (
                np.array([float(values[name]) for name in state.PARAMS]),
                np.asarray(robot.sensors.lateral_positions_m, dtype=float),
                np.zeros((1, robot.sensors.count)),  # the noise of a noise-free step: one row for all
            )
        params = self._kernel_buffers[0]
        params[state.P_HAS_GAPS] = 1.0 if self.bank.has_gaps else 0.0
        return self._kernel_buffers

    def _state_and_route(self) -> tuple[np.ndarray, ...]:
        """The robots' packed state and the route bank's packed arrays, in the kernels' order."""
        return (self.motor_state, self.bits, self.float_state, self.int_state, *self.bank.packed())

    def _prepare_once(self, name: str, kernel: object, arguments: tuple[object, ...]) -> None:
        """Compile (or load) ``kernel`` for these arguments' types the first time this simulator calls it."""
        if name not in self._prepared:
            accelerated.prepare(kernel, arguments)
            self._prepared.add(name)

    def _noise(self, indices: np.ndarray | None, zeros: np.ndarray) -> np.ndarray:
        """Brightness noise of robots ``indices`` (all: None), drawn as the numpy path draws it."""
        if self.noisy_robots == 0:
            return zeros
        if indices is not None and not self.noise_std[indices].any():
            return zeros
        std = self.noise_std if indices is None else self.noise_std[indices]
        return self._draw_noise(np.arange(self.num_robots) if indices is None else indices, std)

    def _draw_noise(self, robots: np.ndarray, std: np.ndarray) -> np.ndarray:
        return brightness_noise(robots, std, self.robot.sensors.count, self.rng, self.noise_rngs, self._quiet)

    def _step_numba(self, duty: np.ndarray) -> dict[str, np.ndarray]:
        n, motor = self.num_robots, self.motor
        params, sensor_lateral, zeros = self._kernel_arguments()
        noise = self._noise(None, zeros)
        # Fresh outputs every step (the caller keeps them; allocating is cheaper than copying).
        out_f = np.empty((2, n))
        out_b = np.empty((4, n), dtype=bool)
        arguments = (
            duty,
            *self._state_and_route(),
            motor.transition,
            motor.input_gain,
            motor.wheel_gains_rad_s,
            sensor_lateral,
            noise,
            params,
            out_f,
            out_b,
        )
        if n == 1 and duty.flags.writeable and duty.flags.aligned:  # one robot: its compiled entry, no dispatch
            entry, head, params = self._single_plan()[:3]
            entry(duty, *head, noise, params, out_f, out_b)
        else:
            self._prepare_once("step", accelerated.step_kernel, arguments)
            self._run_kernel((accelerated.step_kernel, accelerated.step_kernel_parallel), arguments)
        return {
            "reward": out_f[accelerated.OUT_REWARD],
            "omega": out_f[accelerated.OUT_OMEGA],
            "terminated": out_b[accelerated.OUT_TERMINATED],
            "truncated": out_b[accelerated.OUT_TRUNCATED],
            "off_route": out_b[accelerated.OUT_OFF_ROUTE],
            "completed": out_b[accelerated.OUT_COMPLETED],
        }

    def step_one(self, duty: np.ndarray) -> tuple[float, float, bool, bool]:
        """The step of a one-robot simulator (the single env) under duties ``(1, 2)``: its reward,
        omega, terminated and truncated as Python scalars, the values :meth:`step` returns. The
        kernel's case (plain ground, the paper's timing, C-contiguous writable float64 duties) calls
        the compiled entry with the arguments and outputs of :meth:`_single_plan`, made once: numba's
        dispatch, the argument packing and fresh outputs were ~4 us of a ~10 us single-env step."""
        flags = duty.flags if type(duty) is np.ndarray and duty.dtype == np.float64 else None
        if (
            flags is None
            or not (flags.c_contiguous and flags.writeable and flags.aligned)
            or duty.shape != (1, 2)
            or self.num_robots != 1
            or self.backend != "numba"
            or self.textured
            or self.delays is not None
        ):
            result = self.step(duty)
            terminated, truncated = bool(result["terminated"][0]), bool(result["truncated"][0])
            return result["reward"].item(), result["omega"].item(), terminated, truncated
        entry, head, params, out_f, out_b = self._single_plan()
        entry(duty, *head, self._noise(None, self._kernel_buffers[2]), params, out_f, out_b)
        return out_f.item(_REWARD), out_f.item(_OMEGA), out_b.item(_TERMINATED), out_b.item(_TRUNCATED)

    def _single_plan(self) -> tuple[Any, tuple[np.ndarray, ...], np.ndarray, np.ndarray, np.ndarray]:
        """A one-robot step kernel's compiled entry (``accelerated.entry_point``: no type checks), the
        arguments between the duties and the noise (the simulator's own arrays), the parameters and
        reusable outputs: made once, again when set_route brings new route arrays (whose tuple keys it)."""
        route = self.bank.packed()
        if self._direct is None or self._direct[0] is not route:
            params, sensor_lateral, zeros = self._kernel_arguments()
            motor = self.motor
            head = (*self._state_and_route(), motor.transition, motor.input_gain, motor.wheel_gains_rad_s)
            head += (sensor_lateral,)
            out_f, out_b = np.empty((2, 1)), np.empty((4, 1), dtype=bool)
            arguments = (np.zeros((1, 2)), *head, zeros, params, out_f, out_b)
            self._prepare_once("step", accelerated.step_kernel, arguments)
            entry = accelerated.entry_point(accelerated.step_kernel, arguments)
            self._direct = (route, entry, head, params, out_f, out_b)
        return self._direct[1:]

    @property
    def can_step_autoreset(self) -> bool:
        """Whether :meth:`step_autoreset` can run (the kernel, plain ground, the paper's timing)."""
        return self.backend == "numba" and not self.textured and self.delays is None

    def step_autoreset(
        self,
        duty: np.ndarray,
        duty_rows: np.ndarray,
        pending: np.ndarray,
        plan: tuple[np.ndarray, ...],
        time_limit: int,
    ) -> tuple[int, np.ndarray, np.ndarray, tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """A vector env's ``NEXT_STEP`` step in one kernel call (vector_kernel.py): robots ``pending``
        reset at ``plan`` (:meth:`reset_plan`), the others stepped under ``duty[duty_rows]`` and
        truncated at ``time_limit`` steps (0: none); noise drawn as :meth:`step` then :meth:`reset`
        would. Returns the count of episodes ended by the env's rules (-1: a duty row out of range,
        nothing done), the step's float and bool outputs, the infos (state columns, readings) and the
        episode-end outputs (the metrics, their counts, vector_kernel's E_ rows): fresh arrays, but
        the episode-end ones of a call where none ended (zeros, reused by the next call)."""
        n = self.num_robots
        if duty.ndim != 2 or duty.shape[1] != 2 or duty_rows.shape != (n,) or pending.shape != (n,):
            raise ValueError(f"duty {duty.shape}, rows {duty_rows.shape}, pending {pending.shape}: expected N={n}")
        params, sensor_lateral, zeros = self._kernel_arguments()
        out_f, out_b = np.empty((2, n)), np.empty((vector_kernel.BOOL_ROWS, n), dtype=bool)
        info, readings = np.empty((n, len(state.INFO_COLUMNS))), np.empty(n, dtype=np.int64)
        # Zeroing the episode-end outputs costs ~100 us at N = 16384: a call where no episode ended
        # leaves them as they came (zeros) and the caller only reads them if one did, so they serve again.
        ends = self._spare_ends or (
            np.zeros((len(accelerated.METRIC_FLOATS), n)),
            np.zeros((len(accelerated.METRIC_INTS), n), dtype=np.int64),
            np.zeros((vector_kernel.END_ROWS, n), dtype=bool),
        )
        self._spare_ends = None
        noise = reset_noise = zeros
        if self.noisy_robots:  # a bad duty row: refused before any draw
            if duty_rows.min() < 0 or duty_rows.max() >= len(duty):
                return -1, out_f, out_b, (info, readings), ends
            # Robots ``pending`` reset instead of stepping: with a generator each, they draw only their reset's noise.
            self._quiet = pending if self.noise_rngs is not None else None
            try:
                noise = self._noise(None, zeros)
            finally:
                self._quiet = None
            indices = np.flatnonzero(pending)
            drawn = self._noise(indices, zeros) if indices.size else zeros
            if drawn is not zeros:
                reset_noise = np.zeros((n, zeros.shape[1]))
                reset_noise[indices] = drawn
        motor, duty = self.motor, np.ascontiguousarray(duty, dtype=np.float64)
        arguments = (duty, duty_rows, pending, *plan, self._cruise_duty, *self._state_and_route())
        arguments += (motor.transition, motor.input_gain, motor.wheel_gains_rad_s, _FLOAT_TOTALS, _INT_TOTALS)
        arguments += (sensor_lateral, noise, reset_noise, params, int(time_limit), out_f, out_b, info, readings, *ends)
        kernels = (vector_kernel.vector_step_kernel, vector_kernel.vector_step_kernel_parallel)
        self._prepare_once("vector_step", kernels[0], arguments)
        ended = int(self._run_kernel(kernels, arguments))
        if ended <= 0:
            self._spare_ends = ends
        return ended, out_f, out_b, (info, readings), ends

    def _run_kernel(self, kernels: tuple[Any, Any], arguments: tuple[object, ...]) -> Any:
        """Run a kernel (serial build, parallel build) on ``arguments``: from PARALLEL_MIN_ROBOTS robots
        on, the build ``threads.ThreadChoice`` picks, below that the serial one. Its return value."""
        if self.num_robots >= threads.PARALLEL_MIN_ROBOTS:
            return self.threads.run(arguments, kernels)
        return kernels[0](*arguments)

    # ------------------------------------------------------------------ metrics
    def episode_metrics_batch(self, indices: np.ndarray) -> dict[str, np.ndarray]:
        """Metrics of robots ``indices``' episodes so far, one array per metric (float64, int64 or bool)."""
        indices = np.asarray(indices, dtype=np.int64)
        state_at_end = {name: getattr(self, name)[indices] for name in metrics.METRIC_INPUTS}
        return metrics.episode_metrics_from_totals(state_at_end, self.dt_s)

    def episode_metrics_spread(self, indices: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`episode_metrics_batch` of robots ``indices`` as arrays over all N robots (the
        metrics at ``indices``, zeros elsewhere): the layout of a vector env's end-of-episode info.
        The kernel computes them in one call (its twin of the numpy formulas)."""
        indices = np.asarray(indices, dtype=np.int64)
        n = self.num_robots
        if self.backend != "numba":
            spread = {}
            for key, values in self.episode_metrics_batch(indices).items():
                spread[key] = np.zeros(n, dtype=values.dtype)
                spread[key][indices] = values
            return spread
        floats = np.zeros((len(accelerated.METRIC_FLOATS), n))
        counts = np.zeros((len(accelerated.METRIC_INTS), n), dtype=np.int64)
        completed = np.zeros(n, dtype=bool)
        arguments = (indices, self.float_state, self.int_state, self.dt_s, floats, counts, completed)
        self._prepare_once("metrics", accelerated.metrics_kernel, arguments)
        accelerated.metrics_kernel(*arguments)
        return accelerated.metrics_by_key(floats, counts, completed)

    def episode_metrics(self, index: int) -> dict[str, float | int | bool]:
        """Metrics of robot ``index``'s episode so far (the paper's and a few more), as Python scalars."""
        return {key: value[0].item() for key, value in self.episode_metrics_batch(np.array([index])).items()}


#: What a pickled simulator leaves out: which kernels it compiled, the compiled entry it calls; and
#: the attributes that are views of ``float_state``/``int_state`` (they would pickle as copies).
_UNPICKLED = ("_prepared", "_direct")
_VIEW_ATTRIBUTES = (*state.VIEWS, "totals")
