"""Observation modes: the observation spaces of the envs and the observations of a batch of robots.

Both envs build their observations with :class:`ObservationBuilder`, so an observation mode
means the same arrays in either.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from .parameters import RobotParams
from .simulator import BatchSimulator

#: "reading": the paper's 8 bits (MultiBinary(8)); "index": the reading as one integer
#: (Discrete(256)); "reading+speeds": a Dict of the bits and the two wheel speeds (m/s), what a
#: robot with wheel encoders knows; "reading_float": the same 8 bits as float32 0.0/1.0
#: (Box(0, 1, (8,))), for tools that take float Boxes only (SB3's VecNormalize, observation
#: normalisers, most continuous-control code).
OBSERVATION_MODES = ("reading", "index", "reading+speeds", "reading_float")
#: Headroom on the wheel-speed bound for float32 rounding.
SPEED_BOUND_MARGIN = 1.01


class ObservationBuilder:
    """The observation of an observation mode, for a batch of robots."""

    def __init__(self, observation_mode: str, robot: RobotParams, motor_gain_spread: float = 0.0) -> None:
        """``motor_gain_spread``: the domain randomisation's (a wheel's gain up to ``1 + spread`` x
        its own), which the wheel-speed bound takes in."""
        if observation_mode not in OBSERVATION_MODES:
            raise ValueError(
                f"observation_mode={observation_mode!r} is invalid: expected one of {list(OBSERVATION_MODES)}"
            )
        self.mode = observation_mode
        count = robot.sensors.count
        if observation_mode == "reading":
            self.space: spaces.Space = spaces.MultiBinary(count)
        elif observation_mode == "reading_float":
            self.space = spaces.Box(0.0, 1.0, shape=(count,), dtype=np.float32)
        elif observation_mode == "index":
            self.space = spaces.Discrete(2**count)
        else:
            motor = robot.motor
            bound = (
                robot.wheel_radius_m
                * motor.gain_rad_s_per_duty
                * max(motor.gain_left_scale, motor.gain_right_scale)
                * (1.0 + motor_gain_spread)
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
        if self.mode == "reading_float":
            return sim.bits.astype(np.float32)
        if self.mode == "index":
            return sim.reading.copy()
        return {"reading": sim.bits.astype(np.int8), "wheel_speeds": sim.wheel_speed_m_s.astype(np.float32)}

    def single(self, sim: BatchSimulator) -> Any:
        """The observation of robot 0 of a one-robot simulator."""
        if self.mode == "reading":
            return sim.bits[0].astype(np.int8)
        if self.mode == "reading_float":
            return sim.bits[0].astype(np.float32)
        if self.mode == "index":
            return int(sim.reading[0])
        return {"reading": sim.bits[0].astype(np.int8), "wheel_speeds": sim.wheel_speed_m_s[0].astype(np.float32)}
