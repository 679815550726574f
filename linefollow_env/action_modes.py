"""Action modes: the action spaces of the envs and the decoding of actions into wheel duties.

Both envs (the single env and the vector env) decode through :class:`ActionDecoder`, so one
action means the same duties in either.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from .controller import manoeuvre_duties
from .parameters import RobotParams

#: Action mode -> number of manoeuvre levels per side (0: continuous PWM duties).
ACTION_MODES = {"manoeuvre3": 3, "manoeuvre5": 5, "pwm": 0}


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
