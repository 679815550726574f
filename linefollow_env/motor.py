"""Third-order electric motor model of one wheel: PWM duty in, wheel angular speed out.

The paper's motor is ``G(s) = K / ((tau_m s + 1)(tau_d s + 1)(tau_e s + 1))``. We realise it as a
cascade of three first-order lags (state ``z = [z1, z2, z3]``, output ``z3`` in rad/s)::

    tau_m z1' = K u - z1,    tau_d z2' = z1 - z2,    tau_e z3' = z2 - z3

and discretise it exactly under a zero-order hold on the duty over each step (the duty is held
for the 20 ms step, as a microcontroller's PWM register is). Forward Euler would be unstable for
``dt > 2 tau_e``; the matrix exponential is exact for any ``dt``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .parameters import MotorParams


def expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (numpy only).

    Accurate to rounding for the small, well-conditioned matrices of this module; the tests
    compare it with ``scipy.linalg.expm``.
    """
    norm = float(np.max(np.sum(np.abs(matrix), axis=1)))
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = matrix / (2.0**squarings)
    result = np.eye(matrix.shape[0])
    term = np.eye(matrix.shape[0])
    for k in range(1, 30):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def continuous_state_space(time_constants_s: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the unit-gain cascade; multiply the input by K (per wheel) outside."""
    tau_m, tau_d, tau_e = time_constants_s
    a = np.array(
        [
            [-1.0 / tau_m, 0.0, 0.0],
            [1.0 / tau_d, -1.0 / tau_d, 0.0],
            [0.0, 1.0 / tau_e, -1.0 / tau_e],
        ]
    )
    b = np.array([1.0 / tau_m, 0.0, 0.0])
    return a, b


def zoh_discretise(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``z[k+1] = Ad z[k] + Bd u[k]``."""
    n = a.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = a
    augmented[:n, n] = b
    phi = expm(augmented * dt_s)
    return phi[:n, :n], phi[:n, n]


@dataclass(frozen=True)
class DiscreteMotor:
    """The discretised motor of both wheels of a robot.

    ``transition`` (3x3) and ``input_gain`` (3,) are for unit gain; ``wheel_gains_rad_s`` holds
    ``(K_left, K_right)``, applied to the effective duty.
    """

    transition: np.ndarray
    input_gain: np.ndarray
    wheel_gains_rad_s: np.ndarray
    dead_band: float
    saturation: float | None

    @classmethod
    def from_params(cls, params: MotorParams, dt_s: float) -> DiscreteMotor:
        a, b = continuous_state_space(params.time_constants_s)
        transition, input_gain = zoh_discretise(a, b, dt_s)
        gains = params.gain_rad_s_per_duty * np.array([params.gain_left_scale, params.gain_right_scale])
        return cls(transition, input_gain, gains, float(params.dead_band), params.saturation)

    def effective_duty(self, duty: np.ndarray) -> np.ndarray:
        """Duty after the drive's dead band and saturation (both off by default)."""
        if self.saturation is not None:
            duty = np.clip(duty, -self.saturation, self.saturation)
        if self.dead_band > 0.0:
            duty = np.where(np.abs(duty) < self.dead_band, 0.0, duty)
        return duty

    def steady_state(self, duty: np.ndarray, gain_scale: np.ndarray | float = 1.0) -> np.ndarray:
        """Motor states ``(N, 2, 3)`` at rest under constant duties ``(N, 2)``.

        ``gain_scale`` (N, 2) scales each wheel's gain (domain randomisation; 1 = nominal)."""
        drive = self.effective_duty(np.asarray(duty, dtype=float)) * self.wheel_gains_rad_s * gain_scale
        return np.repeat(drive[..., None], 3, axis=-1)

    def step(
        self,
        state: np.ndarray,
        duty: np.ndarray,
        out: np.ndarray | None = None,
        gain_scale: np.ndarray | float = 1.0,
    ) -> np.ndarray:
        """Advance motor states ``(N, 2, 3)`` by one step under duties ``(N, 2)``.

        Written as explicit element-wise products in a fixed order, not a matrix product, so that
        a robot's result is bit-identical whatever the batch size (BLAS kernels are not).
        """
        drive = self.effective_duty(duty) * self.wheel_gains_rad_s * gain_scale
        a, b = self.transition, self.input_gain
        z1, z2, z3 = state[..., 0], state[..., 1], state[..., 2]
        n1 = a[0, 0] * z1 + a[0, 1] * z2 + a[0, 2] * z3 + b[0] * drive
        n2 = a[1, 0] * z1 + a[1, 1] * z2 + a[1, 2] * z3 + b[1] * drive
        n3 = a[2, 0] * z1 + a[2, 1] * z2 + a[2, 2] * z3 + b[2] * drive
        result = np.empty_like(state) if out is None else out
        result[..., 0], result[..., 1], result[..., 2] = n1, n2, n3
        return result


def wheel_speeds_rad_s(state: np.ndarray) -> np.ndarray:
    """Wheel angular speeds ``(N, 2)`` (left, right) from motor states ``(N, 2, 3)``."""
    return state[..., 2]
