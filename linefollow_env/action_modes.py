"""Action modes: the action spaces of the envs and the decoding of actions into wheel duties.

Both envs (the single env and the vector env) decode through :class:`ActionDecoder`, so one
action means the same duties in either.
"""

from __future__ import annotations

import math
from typing import Any, NoReturn

import numpy as np
from gymnasium import spaces

from .controller import manoeuvre_duties
from .parameters import RobotParams, is_real, shown

#: Action mode -> number of manoeuvre levels per side (0: continuous, "pwm" duties or "steer").
ACTION_MODES = {"manoeuvre3": 3, "manoeuvre5": 5, "pwm": 0, "steer": 0}
#: Continuous action modes -> the width of one action (two duties; one steering value).
CONTINUOUS_WIDTHS = {"pwm": 2, "steer": 1}
#: numpy dtype kinds of real numbers (signed, unsigned integers and floats): PWM duties' dtypes.
REAL_KINDS = "iuf"


class ActionDecoder:
    """Validates a batch of actions of one action mode and turns it into wheel duties."""

    def __init__(self, action_mode: str, robot: RobotParams) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r} is invalid: expected one of {list(ACTION_MODES)}")
        self.action_mode = action_mode
        self.levels = ACTION_MODES[action_mode]
        self.cruise_duty = robot.manoeuvres.cruise_duty
        #: "steer": the duty difference of a full-scale steering action, the 5-manoeuvre mode's hardest turn.
        self.max_steer_duty = float(robot.manoeuvres.deltas(5)[-1])
        self.width = CONTINUOUS_WIDTHS.get(action_mode, 1)
        self._identity_rows: dict[int, np.ndarray] = {}  # decode_rows' rows of a decoded batch, by size
        if self.levels:
            self.duties = manoeuvre_duties(robot.manoeuvres, self.levels)
            # One (1, 2) row per action, so a single env's step needs no array building.
            self._rows = [self.duties[k : k + 1].copy() for k in range(len(self.duties))]
            self.space: spaces.Space = spaces.Discrete(2 * self.levels + 1)
        else:
            self.space = spaces.Box(-1.0, 1.0, shape=(self.width,), dtype=np.float32)

    def steer_duties(self, steer: np.ndarray) -> np.ndarray:
        """Duties ``(N, 2)`` of steering values ``(N,)`` in [-1, 1]: cruise duty -+ the steering.

        Positive steers right (clockwise) as a positive manoeuvre level does: the left wheel
        speeds up and the right one slows down by as much, so the mean duty, and with it the
        speed, stay the hand-coded modes' cruise whatever the policy does.
        """
        delta = steer * self.max_steer_duty
        return np.stack([self.cruise_duty + delta, self.cruise_duty - delta], axis=-1)

    def decode_one(self, action: Any) -> np.ndarray:
        """Duties ``(1, 2)`` of a single env's action.

        Discrete modes take a Python or numpy integer, or a 0-d integer array (as Gymnasium's
        ``Discrete.contains``), never a bool or a float (not even 5.0). PWM takes a list or tuple
        of two real numbers or a ``(2,)`` array of real dtype (integer or float: never bool,
        complex, strings or objects, nor a masked array); steer the same with one number (also a
        bare real number or a 0-d array). Anything else raises ``ValueError`` naming the value.
        """
        if self.levels:
            index = action
            if type(action) is np.ndarray and action.shape == () and action.dtype.kind in "iu":
                index = action.item()
            if not isinstance(index, (int, np.integer)) or isinstance(index, bool):
                raise ValueError(
                    f"action {shown(action)} is invalid for action_mode={self.action_mode!r}: expected an integer "
                    f"in [0, {self.space.n - 1}] (a Python or numpy integer, not a bool or a float)"
                )
            if not 0 <= index < self.space.n:
                raise ValueError(
                    f"action {shown(action)} is outside Discrete({self.space.n}) of action_mode={self.action_mode!r}"
                )
            return self._rows[index]
        values = self._continuous_one(action)
        if self.action_mode == "steer":  # steer_duties' operations on one float (np.stack alone cost ~10 us)
            delta = float(values[0]) * self.max_steer_duty
            return np.array([[self.cruise_duty + delta, self.cruise_duty - delta]])
        return np.array([values], dtype=np.float64)

    def _continuous_one(self, action: Any) -> list[Any]:
        """The values of one continuous action, checked as plain numbers (a single step is too
        short for array-wide checks)."""
        width, what = self.width, self._what()
        if type(action) is np.ndarray:  # exactly an ndarray: a masked array's hidden values are not actions
            if action.shape == () and width == 1 and action.dtype.kind in REAL_KINDS:
                action = action.reshape(1)
            if action.shape != (width,) or action.dtype.kind not in REAL_KINDS:
                raise ValueError(
                    f"action {shown(action)} is invalid: expected {what}, a ({width},) array of real numbers; "
                    f"got shape {action.shape}, dtype {action.dtype}"
                )
            values = action.tolist()
        elif isinstance(action, (list, tuple)) and len(action) == width and all(is_real(v) for v in action):
            values = list(action)
        elif width == 1 and is_real(action):
            values = [action]
        else:
            got = f"a {type(action).__name__}"
            if isinstance(action, (list, tuple)):
                got += f" of shape ({len(action)},)" if len(action) != width else " holding something else"
            raise ValueError(
                f"action {shown(action)} is invalid: expected {what}, a list, tuple or ({width},) array of "
                f"{width} real number(s) in [-1, 1]; got {got}"
            )
        # Compared before any float conversion, so a huge integer is out of range rather than an OverflowError
        # (a loop: a generator's frame cost more than the comparisons).
        for value in values:
            if not -1.0 <= value <= 1.0:
                self._refuse(action, values)
        return values

    def _refuse(self, action: Any, values: list[Any]) -> NoReturn:
        """Raise the error of a continuous action ``values`` not all in [-1, 1]: a NaN or inf, or out of range."""
        if not all(math.isfinite(float(v)) for v in values if isinstance(v, (float, np.floating))):
            raise ValueError(f"action {shown(action)} is invalid: {self._what()} must be finite (got NaN or inf)")
        raise ValueError(f"action {shown(action)} is outside the {self._range()} of action_mode={self.action_mode!r}")

    def _range(self) -> str:
        return "duty range [-1, 1]" if self.action_mode == "pwm" else "steering range [-1, 1]"

    def _what(self) -> str:
        return "(left, right) duties" if self.action_mode == "pwm" else "a steering value"

    def decode_rows(self, actions: Any, num_envs: int) -> tuple[np.ndarray, np.ndarray]:
        """A batch's duties as a table and each env's row of it (``table[rows]``: :meth:`decode_batch`'s
        duties), for the vector kernel, which reads the rows itself.

        A batch of integer indices of a discrete mode is its own rows of the manoeuvre table, taken
        as int64 and *not* range-checked here: the kernel checks every row before it steps (and the
        caller then calls :meth:`decode_batch` for the error). Anything else goes through
        :meth:`decode_batch` (every check) and is its own table, row i for env i."""
        if self.levels and type(actions) is np.ndarray and actions.shape == (num_envs,) and actions.dtype.kind in "iu":
            return self.duties, actions.astype(np.int64, copy=False)
        duties = self.decode_batch(actions, num_envs)
        rows = self._identity_rows.get(num_envs)
        if rows is None:
            rows = self._identity_rows[num_envs] = np.arange(num_envs, dtype=np.int64)
        return duties, rows

    def decode_batch(self, actions: Any, num_envs: int) -> np.ndarray:
        """Duties ``(num_envs, 2)`` of a batch: ``num_envs`` indices, ``(num_envs, 2)`` duties, or
        ``(num_envs, 1)`` (or ``(num_envs,)``) steering values.

        The shape and dtype are checked before anything reads the batch (the compiled kernel reads
        one row per robot): a shorter or longer batch, bools, complex numbers, strings, objects or
        a masked array raise ``ValueError`` naming the batch; nothing is truncated or converted.
        """
        if (  # the common case first: a valid batch of indices, one table look-up (range by two reductions)
            self.levels
            and type(actions) is np.ndarray
            and actions.shape == (num_envs,)
            and actions.size
            and actions.dtype.kind in "iu"
            and actions.min() >= 0
            and actions.max() < self.space.n
        ):
            return self.duties.take(actions, axis=0)
        if isinstance(actions, np.ma.MaskedArray):
            raise ValueError(f"actions {shown(actions)} are invalid: a masked array (expected a plain array)")
        try:
            actions = np.asarray(actions)
        except (ValueError, TypeError) as exc:  # ragged nested lists, objects numpy cannot read
            raise ValueError(f"actions {shown(actions)} are invalid: not an array of numbers ({exc})") from None
        if self.levels:
            if actions.shape != (num_envs,) or actions.dtype.kind not in "iu":
                raise ValueError(
                    f"actions {shown(actions)} are invalid for action_mode={self.action_mode!r}: expected an array of "
                    f"integers of shape ({num_envs},) with values in [0, {self.space.n - 1}]; got shape "
                    f"{actions.shape}, dtype {actions.dtype}"
                )
            bad = (actions < 0) | (actions >= self.space.n)
            if bad.any():
                raise ValueError(
                    f"action {actions[bad][0]} (env {int(np.flatnonzero(bad)[0])}) is outside "
                    f"Discrete({self.space.n}) of action_mode={self.action_mode!r}"
                )
            return self.duties[actions]
        width, what = self.width, self._what()
        if width == 1 and actions.shape == (num_envs,):  # a batch of scalars: Box((1,)) batches are (N, 1)
            actions = actions.reshape(num_envs, 1)
        if actions.shape != (num_envs, width) or actions.dtype.kind not in REAL_KINDS:
            raise ValueError(
                f"actions {shown(actions)} are invalid: expected {what} of shape ({num_envs}, {width}) and a "
                f"real dtype (integer or float); got shape {actions.shape}, dtype {actions.dtype}"
            )
        values = actions.astype(np.float64, copy=False)
        finite = np.isfinite(values)
        if not finite.all():
            env = int(np.flatnonzero(~finite.all(axis=1))[0])
            raise ValueError(f"action {values[env]!r} (env {env}) is invalid: {what} must be finite (got NaN or inf)")
        outside = np.abs(values) > 1.0
        if outside.any():
            env = int(np.flatnonzero(outside.any(axis=1))[0])
            raise ValueError(
                f"action {values[env]!r} (env {env}) is outside the {self._range()} of action_mode={self.action_mode!r}"
            )
        return self.steer_duties(values[:, 0]) if self.action_mode == "steer" else values
