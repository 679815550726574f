"""What the single env and the vector env share: action decoding, observations, infos.

Both envs are thin faces on :class:`~linefollow_env.simulator.BatchSimulator`; everything that
turns a batch of actions into wheel duties, and the simulator's state into observations and
infos, lives here once, so the two cannot drift apart.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from .controller import manoeuvre_duties
from .parameters import RobotParams
from .simulator import BatchSimulator

ACTION_MODES = {"manoeuvre3": 3, "manoeuvre5": 5, "pwm": 0}
#: "reading": the paper's 8 bits (MultiBinary(8)); "index": the reading as one integer
#: (Discrete(256)); "reading+speeds": a Dict of the bits and the two wheel speeds (m/s), what a
#: robot with wheel encoders knows.
OBSERVATION_MODES = ("reading", "index", "reading+speeds")
#: Per-step info keys (all floats but ``reading`` (int) and ``line_lost`` (bool)).
INFO_KEYS = (
    "x",
    "y",
    "theta",
    "v_left",
    "v_right",
    "omega",
    "lateral_error",
    "heading_error",
    "progress",
    "distance",
    "reading",
    "line_lost",
    "pwm_left",
    "pwm_right",
    "route_length",
)
#: Headroom on the wheel-speed bound for float32 rounding.
SPEED_BOUND_MARGIN = 1.01


class ActionDecoder:
    """Validates a batch of actions of one action mode and turns it into wheel duties."""

    def __init__(self, action_mode: str, robot: RobotParams) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r} is invalid: expected one of {list(ACTION_MODES)}")
        self.action_mode = action_mode
        self.levels = ACTION_MODES[action_mode]
        if self.levels:
            self.duties = manoeuvre_duties(robot.manoeuvres, self.levels)
            # One (1, 2) row per action, so a single env's step needs no array building.
            self._rows = [self.duties[k : k + 1].copy() for k in range(len(self.duties))]
            self.space: spaces.Space = spaces.Discrete(2 * self.levels + 1)
        else:
            self.space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def decode_one(self, action: Any) -> np.ndarray:
        """Duties ``(1, 2)`` of a single env's action."""
        if self.levels:
            if isinstance(action, np.ndarray) and action.shape == ():
                action = action.item()
            if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
                raise ValueError(
                    f"action {action!r} is invalid for action_mode={self.action_mode!r}: expected an integer in "
                    f"[0, {self.space.n - 1}]"
                )
            if not 0 <= action < self.space.n:
                raise ValueError(
                    f"action {action} is outside Discrete({self.space.n}) of action_mode={self.action_mode!r}"
                )
            return self._rows[action]
        duty = np.asarray(action, dtype=np.float64)
        if duty.shape != (2,):
            raise ValueError(
                f"action {action!r} is invalid: expected (left, right) duties of shape (2,), got shape {duty.shape}"
            )
        left, right = duty.tolist()
        # Plain-float checks: a single env's step is too short for array-wide ones.
        if not (math.isfinite(left) and math.isfinite(right)):
            raise ValueError(f"action {duty!r} (env 0) is invalid: duties must be finite (got NaN or inf)")
        if abs(left) > 1.0 or abs(right) > 1.0:
            raise ValueError(f"action {duty!r} (env 0) is outside the duty range [-1, 1] of action_mode='pwm'")
        return duty.reshape(1, 2)

    def decode_batch(self, actions: Any) -> np.ndarray:
        """Duties ``(N, 2)`` of a batch of N actions (N indices, or N x 2 duties)."""
        actions = np.asarray(actions)
        if self.levels:
            if actions.ndim != 1 or not np.issubdtype(actions.dtype, np.integer):
                raise ValueError(
                    f"actions {actions!r} are invalid for action_mode={self.action_mode!r}: expected a 1-D array of "
                    f"integers in [0, {self.space.n - 1}]"
                )
            bad = (actions < 0) | (actions >= self.space.n)
            if bad.any():
                raise ValueError(
                    f"action {actions[bad][0]} (env {int(np.flatnonzero(bad)[0])}) is outside "
                    f"Discrete({self.space.n}) of action_mode={self.action_mode!r}"
                )
            return self.duties[actions]
        duty = actions.astype(np.float64, copy=False)
        if duty.ndim != 2 or duty.shape[1] != 2:
            raise ValueError(f"actions of shape {duty.shape} are invalid: expected (num_envs, 2) duties")
        finite = np.isfinite(duty)
        if not finite.all():
            env = int(np.flatnonzero(~finite.all(axis=1))[0])
            raise ValueError(f"action {duty[env]!r} (env {env}) is invalid: duties must be finite (got NaN or inf)")
        outside = np.abs(duty) > 1.0
        if outside.any():
            env = int(np.flatnonzero(outside.any(axis=1))[0])
            raise ValueError(f"action {duty[env]!r} (env {env}) is outside the duty range [-1, 1] of action_mode='pwm'")
        return duty


class ObservationBuilder:
    """The observation of an observation mode, for a batch of robots."""

    def __init__(self, observation_mode: str, robot: RobotParams) -> None:
        if observation_mode not in OBSERVATION_MODES:
            raise ValueError(
                f"observation_mode={observation_mode!r} is invalid: expected one of {list(OBSERVATION_MODES)}"
            )
        self.mode = observation_mode
        count = robot.sensors.count
        if observation_mode == "reading":
            self.space: spaces.Space = spaces.MultiBinary(count)
        elif observation_mode == "index":
            self.space = spaces.Discrete(2**count)
        else:
            motor = robot.motor
            bound = (
                robot.wheel_radius_m
                * motor.gain_rad_s_per_duty
                * max(motor.gain_left_scale, motor.gain_right_scale)
                * SPEED_BOUND_MARGIN
            )
            self.space = spaces.Dict(
                {
                    "reading": spaces.MultiBinary(count),
                    "wheel_speeds": spaces.Box(-bound, bound, shape=(2,), dtype=np.float32),
                }
            )

    def batch(self, sim: BatchSimulator) -> Any:
        """Observations of all robots (new arrays, never views of the simulator's state)."""
        if self.mode == "reading":
            return sim.bits.astype(np.int8)
        if self.mode == "index":
            return sim.reading.copy()
        return {"reading": sim.bits.astype(np.int8), "wheel_speeds": sim.wheel_speed_m_s.astype(np.float32)}

    def single(self, sim: BatchSimulator) -> Any:
        """The observation of robot 0 of a one-robot simulator."""
        if self.mode == "reading":
            return sim.bits[0].astype(np.int8)
        if self.mode == "index":
            return int(sim.reading[0])
        return {"reading": sim.bits[0].astype(np.int8), "wheel_speeds": sim.wheel_speed_m_s[0].astype(np.float32)}


def info_arrays(sim: BatchSimulator, omega: np.ndarray) -> dict[str, np.ndarray]:
    """The per-step info of every robot, as arrays of shape (N,)."""
    return {
        "x": sim.pose[:, 0].copy(),
        "y": sim.pose[:, 1].copy(),
        "theta": sim.pose[:, 2].copy(),
        "v_left": sim.wheel_speed_m_s[:, 0].copy(),
        "v_right": sim.wheel_speed_m_s[:, 1].copy(),
        "omega": np.asarray(omega, dtype=np.float64).copy(),
        "lateral_error": sim.lateral_error_m.copy(),
        "heading_error": sim.heading_error_rad.copy(),
        "progress": sim.progress_m.copy(),
        "distance": sim.distance_m.copy(),
        "reading": sim.reading.copy(),
        "line_lost": sim.reading == 0,
        "pwm_left": sim.duty[:, 0].copy(),
        "pwm_right": sim.duty[:, 1].copy(),
        "route_length": sim.route_length_m.copy(),
    }


def single_info(sim: BatchSimulator, omega: float) -> dict[str, Any]:
    """The per-step info of robot 0, as Python scalars (the same values as :func:`info_arrays`)."""
    x, y, theta = sim.pose[0].tolist()
    v_left, v_right = sim.wheel_speed_m_s[0].tolist()
    pwm_left, pwm_right = sim.duty[0].tolist()
    reading = int(sim.reading[0])
    return {
        "x": x,
        "y": y,
        "theta": theta,
        "v_left": v_left,
        "v_right": v_right,
        "omega": float(omega),
        "lateral_error": float(sim.lateral_error_m[0]),
        "heading_error": float(sim.heading_error_rad[0]),
        "progress": float(sim.progress_m[0]),
        "distance": float(sim.distance_m[0]),
        "reading": reading,
        "line_lost": reading == 0,
        "pwm_left": pwm_left,
        "pwm_right": pwm_right,
        "route_length": float(sim.route_length_m[0]),
    }
