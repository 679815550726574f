"""The Gymnasium environment: one robot on the batched simulator (N = 1)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .manoeuvres import manoeuvre_duties
from .parameters import TIME_STEP_S, EpisodeParams, RobotParams, default_robot
from .scenario import Scenario, resolve_scenario
from .simulator import BatchSimulator, StartPose

ACTION_MODES = {"manoeuvre3": 3, "manoeuvre5": 5, "pwm": 0}
RESET_OPTIONS = {"progress", "lateral_offset", "heading_offset"}


class LineFollowEnv(gym.Env):
    """A car-like differential-drive robot following a line with an 8-sensor IR array.

    ## Description

    The virtual lab of Bakirci, "Simulation of Autonomous Driving for a Line-Following Robotic
    Vehicle: Determining the Optimal Manoeuvring Mode" (Elektronika ir Elektrotechnika, 2023):
    each wheel is driven through a third-order electric motor model (PWM duty in, wheel speed
    out, exact zero-order-hold discretisation), the body moves by the paper's midpoint-integrated
    kinematics, eq. (7), every 20 ms, and an array of 8 downward IR sensors 0.25 m ahead of the
    axle thresholds the floor brightness into an 8-bit reading. The robot must follow the line
    of a route (the paper's four, or a scenario file) to its end.

    ## Action Space

    Chosen by ``action_mode``:

    | action_mode  | space                          | meaning                                       |
    |--------------|--------------------------------|-----------------------------------------------|
    | "manoeuvre3" | ``Discrete(7)``                | level k-3 of the 3-manoeuvre mode             |
    | "manoeuvre5" | ``Discrete(11)``               | level k-5 of the 5-manoeuvre mode             |
    | "pwm"        | ``Box(-1, 1, (2,), float32)``  | (left, right) wheel PWM duty                  |

    A discrete index k is level ``k - N``: negative levels turn left (counter-clockwise),
    positive right (clockwise), ``N`` drives straight. Level j slows the inner wheel by the
    manoeuvre table's ``deltas[|j|-1]`` below the cruise duty and speeds the outer one up as
    much. An action outside the space, or a NaN, raises ``ValueError``.

    ## Observation Space

    ``MultiBinary(8)`` (int8): the IR reading, sensor 0 (leftmost) first = the most significant
    bit of the paper's notation. ``[0,0,0,1,1,0,0,0]`` is centred; ``[0,...,0,1]`` means the
    line is under the rightmost sensor (the robot is far left of it). Any of the 256 patterns can
    occur (large heading errors, corners). Each step returns a new array.

    ## Rewards

    Per step: ``ds / (v_cruise dt)`` (about +1 per step driven along the line at cruise speed)
    ``- 0.5 (e_y / 1 m)^2 - 0.5 (1 - cos e_psi) / 2``; +10 on completing the route, -10 on
    leaving it. The weights are :class:`~linefollow_env.parameters.EpisodeParams`.

    ## Starting State

    The route's start (its scenario file): for the paper's routes the array is centred on the
    line at the start and the robot is turned by the route's heading offset about the array's
    centre, wheels already at cruise speed. ``reset(options=...)`` overrides ``progress`` (m),
    ``lateral_offset`` (m, left positive) and ``heading_offset`` (rad, CCW positive).
    The dynamics are deterministic; the seed feeds ``self.np_random`` for future randomisation.

    ## Episode End

    Terminated when the axle midpoint reaches the route's end (``info["is_success"]`` True), or
    leaves the route: ``|e_y| > 1 m`` or the line unseen for more than 3 s. Truncated after
    ``3 x`` the route's length at cruise speed plus 10 s of simulated time.

    ## Arguments

    ``gym.make("linefollow_env:LineFollow-v0", route="route1", action_mode="manoeuvre5",
    robot=None, episode=None)``: ``route`` is ``"route1"`` .. ``"route4"``, a path to a scenario
    XML file or a :class:`~linefollow_env.scenario.Scenario`; ``robot`` a
    :class:`~linefollow_env.parameters.RobotParams` (default: the calibrated robot).

    ## Info

    Every step: ``x, y, theta`` (m, m, rad), ``v_left, v_right`` (wheel linear speeds, m/s,
    used in this step's kinematic update), ``omega`` (rad/s), ``lateral_error`` (m),
    ``heading_error`` (rad), ``progress`` (m), ``distance`` (m travelled), ``reading`` (0-255),
    ``line_lost``, ``pwm_left, pwm_right``, ``route_length`` (m); at the episode's end also
    ``is_success`` and ``episode_metrics``.

    ## Version History

    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "render_fps": round(1.0 / TIME_STEP_S)}

    def __init__(
        self,
        route: str | Path | Scenario = "route1",
        action_mode: str = "manoeuvre5",
        robot: RobotParams | None = None,
        episode: EpisodeParams | None = None,
        render_mode: str | None = None,
    ) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r} is invalid: expected one of {list(ACTION_MODES)}")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r} is not supported yet (rendering comes in a later version)")
        self.render_mode = render_mode
        self.scenario = resolve_scenario(route)
        self.robot = robot or default_robot()
        self.action_mode = action_mode
        self.levels = ACTION_MODES[action_mode]
        self.sim = BatchSimulator(self.scenario.route, self.robot, 1, self.scenario.floor, episode)
        if self.levels:
            self._duties = manoeuvre_duties(self.robot.manoeuvres, self.levels)
            self.action_space = spaces.Discrete(2 * self.levels + 1)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.MultiBinary(self.robot.sensors.count)
        self._omega = 0.0

    # ------------------------------------------------------------------ helpers
    def _duty_of(self, action: Any) -> np.ndarray:
        if self.levels:
            if isinstance(action, np.ndarray) and action.shape == ():
                action = action.item()
            if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
                raise ValueError(
                    f"action {action!r} is invalid for action_mode={self.action_mode!r}: expected an integer in "
                    f"[0, {self.action_space.n - 1}]"
                )
            if not 0 <= action < self.action_space.n:
                raise ValueError(
                    f"action {action} is outside Discrete({self.action_space.n}) of action_mode={self.action_mode!r}"
                )
            return self._duties[int(action)][None, :]
        duty = np.asarray(action, dtype=np.float64)
        if duty.shape != (2,):
            raise ValueError(
                f"action {action!r} is invalid: expected (left, right) duties of shape (2,), got {duty.shape}"
            )
        if not np.all(np.isfinite(duty)):
            raise ValueError(f"action {action!r} is invalid: duties must be finite (got NaN or inf)")
        if np.any(np.abs(duty) > 1.0):
            raise ValueError(f"action {action!r} is outside the duty range [-1, 1] of action_mode='pwm'")
        return duty[None, :]

    def _observation(self) -> np.ndarray:
        return self.sim.bits[0].astype(np.int8)

    def _info(self) -> dict[str, Any]:
        sim = self.sim
        reading = int(sim.reading[0])
        return {
            "x": float(sim.pose[0, 0]),
            "y": float(sim.pose[0, 1]),
            "theta": float(sim.pose[0, 2]),
            "v_left": float(sim.wheel_speed_m_s[0, 0]),
            "v_right": float(sim.wheel_speed_m_s[0, 1]),
            "omega": self._omega,
            "lateral_error": float(sim.lateral_error_m[0]),
            "heading_error": float(sim.heading_error_rad[0]),
            "progress": float(sim.progress_m[0]),
            "distance": float(sim.distance_m[0]),
            "reading": reading,
            "line_lost": reading == 0,
            "pwm_left": float(sim.duty[0, 0]),
            "pwm_right": float(sim.duty[0, 1]),
            "route_length": sim.route.total_length_m,
        }

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = self.scenario.start
        if options:
            unknown = sorted(set(options) - RESET_OPTIONS)
            if unknown:
                raise ValueError(f"unknown reset option(s) {unknown}: expected any of {sorted(RESET_OPTIONS)}")
            values = {}
            for key, field_name in (
                ("progress", "progress_m"),
                ("lateral_offset", "lateral_offset_m"),
                ("heading_offset", "heading_offset_rad"),
            ):
                value = options.get(key, getattr(start, field_name))
                if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)):
                    raise ValueError(f"reset option {key}={value!r} is invalid: expected a finite number")
                values[field_name] = float(value)
            if not 0.0 <= values["progress_m"] < self.sim.route.total_length_m:
                raise ValueError(
                    f"reset option progress={values['progress_m']} is off the route: expected [0, "
                    f"{self.sim.route.total_length_m:g}) m"
                )
            start = StartPose(pivot=start.pivot, **values)
        self.sim.reset(np.array([0]), start)
        self._omega = 0.0
        return self._observation(), self._info()

    def step(self, action: Any):
        duty = self._duty_of(action)
        result = self.sim.step(duty)
        self._omega = float(result["omega"][0])
        terminated = bool(result["terminated"][0])
        truncated = bool(result["truncated"][0])
        info = self._info()
        if terminated or truncated:
            info["is_success"] = bool(result["completed"][0])
            info["episode_metrics"] = self.sim.episode_metrics(0)
        return self._observation(), float(result["reward"][0]), terminated, truncated, info
