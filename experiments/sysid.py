"""System identification of the wheel motor from a log of PWM duty and wheel speed.

The model is the simulator's own (:mod:`linefollow_env.motor`): per wheel
``G(s) = K / ((tau_1 s + 1)(tau_2 s + 1)(tau_3 s + 1))`` behind the drive's saturation and dead
band, discretised exactly under a zero-order hold on the duty with
:func:`~linefollow_env.motor.continuous_state_space` and :func:`~linefollow_env.motor.zoh_discretise`
(the same matrices the simulator steps with). Its speed output is a linear filter of the
effective drive ``K * effective_duty(u)``; the filter's coefficients come from the discretised
state space, so simulating a log costs one :func:`scipy.signal.lfilter` call.

A log here is :class:`WheelLog`: ``duty[k]`` is held over ``[t_k, t_k + dt)`` and ``speed[k]``
(rad/s) is measured at ``t_k``, before ``duty[k]`` acts — what a microcontroller sees when it
reads its encoder and then sets the PWM register. The log is assumed to start at steady state
(at rest, or at a constant speed); that speed is fitted as a nuisance parameter.

Fit: nonlinear least squares (:func:`scipy.optimize.least_squares`, trust-region reflective,
bounds keep every parameter positive) on the speed residuals, from a few starting time
constants; K, the three time constants, the initial speed and optionally the saturation are
smooth parameters with 95 % confidence intervals from the Jacobian at the optimum
(``s^2 (J^T J)^-1``, Student's t). The dead band is not: the output jumps when the dead band
passes one of the log's |duty| values, so the residual is piecewise constant in it. It is
found by a profile search over the gaps between the log's distinct |duty| values (the smooth
fit redone for each); its uncertainty is the gap it lies in, reported as its interval.

The time constants are symmetric in ``G(s)`` (any order gives the same speed), so they are
reported in decreasing order (``tau_m >= tau_d >= tau_e``, the shipped robot's order).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal, stats

from linefollow_env.motor import continuous_state_space, zoh_discretise
from linefollow_env.parameters import MotorParams

#: Fewest samples a log may have: a few time constants of the slowest plausible motor at 20 ms.
MIN_SAMPLES = 100
#: Fewest duty changes: each parameter needs the speed to respond to something.
MIN_DUTY_CHANGES = 10
#: A duty range below this is "constant" (no excitation).
MIN_DUTY_SPAN = 1e-3
#: Starting time constants (s) of the multi-start search, spread over what a small robot's motor has.
START_TIME_CONSTANTS_S = ((0.1, 0.03, 0.01), (0.3, 0.05, 0.005), (0.05, 0.02, 0.008), (0.2, 0.1, 0.02))
#: Lower bound of a time constant in the fit (s): far below any 20 ms-sampled motor's.
MIN_TIME_CONSTANT_S = 1e-4
#: A parameter whose relative standard error exceeds this is "not identified" from the log.
MAX_RELATIVE_STD = 0.5
#: Two-sided confidence level of the reported intervals.
CONFIDENCE = 0.95
#: Relative tolerance of the dead band's profile fits (the final fit uses 1e-12).
PROFILE_TOLERANCE = 1e-8
#: Quantile of the log's |duty| the saturation's fit starts from.
SATURATION_START_QUANTILE = 0.8
#: The most dead-band candidates tried (distinct |duty| gaps, thinned evenly beyond it).
MAX_DEAD_BAND_CANDIDATES = 60


class IdentificationError(ValueError):
    """The log cannot identify the model; the message names the problem and what would do."""


@dataclass(frozen=True)
class WheelLog:
    """One wheel's log: duty held over each step, speed (rad/s) at each step's start."""

    name: str
    duty: np.ndarray
    speed_rad_s: np.ndarray
    dt_s: float

    def __post_init__(self) -> None:
        duty = np.asarray(self.duty, dtype=float)
        speed = np.asarray(self.speed_rad_s, dtype=float)
        object.__setattr__(self, "duty", duty)
        object.__setattr__(self, "speed_rad_s", speed)
        if duty.shape != speed.shape or duty.ndim != 1:
            raise IdentificationError(
                f"wheel {self.name!r}: duty {duty.shape} and speed {speed.shape} must be 1-D of the same length"
            )
        if not (math.isfinite(self.dt_s) and self.dt_s > 0):
            raise IdentificationError(f"wheel {self.name!r}: dt_s={self.dt_s!r} is invalid: expected a step > 0 s")
        for label, values in (("duty", duty), ("speed", speed)):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise IdentificationError(
                    f"wheel {self.name!r}: {label} of sample {bad[0]} is {values[bad[0]]}: expected finite numbers"
                )
        bad = np.flatnonzero(np.abs(duty) > 1.0)
        if bad.size:
            raise IdentificationError(
                f"wheel {self.name!r}: duty of sample {bad[0]} is {duty[bad[0]]}: expected a PWM duty in [-1, 1]"
            )


@dataclass(frozen=True)
class Estimate:
    """A fitted value and its confidence interval (``low``, ``high``)."""

    value: float
    low: float
    high: float

    @property
    def relative_half_width(self) -> float:
        return (self.high - self.low) / (2.0 * abs(self.value)) if self.value else math.inf

    def to_dict(self) -> dict[str, float]:
        return {"value": self.value, "low": self.low, "high": self.high}


@dataclass(frozen=True)
class MotorFit:
    """The identified motor of one wheel (or of several sharing their time constants)."""

    wheels: tuple[str, ...]
    gains_rad_s_per_duty: tuple[Estimate, ...]
    time_constants_s: tuple[Estimate, Estimate, Estimate]
    initial_speeds_rad_s: tuple[float, ...]
    dead_band: Estimate | None
    saturation: Estimate | None
    residual_rms_rad_s: float
    samples: int
    dt_s: float
    notes: tuple[str, ...] = field(default=())

    def motor_params(self, base: MotorParams | None = None) -> MotorParams:
        """:class:`MotorParams` of the fit: K is the wheels' mean gain, each wheel's scale its ratio to it."""
        base = base or MotorParams()
        gains = [g.value for g in self.gains_rad_s_per_duty]
        mean = float(np.mean(gains))
        left, right = (gains[0] / mean, gains[-1] / mean) if len(gains) == 2 else (1.0, 1.0)
        return MotorParams(
            gain_rad_s_per_duty=mean,
            time_constants_s=tuple(t.value for t in self.time_constants_s),
            gain_left_scale=left,
            gain_right_scale=right,
            dead_band=self.dead_band.value if self.dead_band else base.dead_band,
            saturation=self.saturation.value if self.saturation else base.saturation,
        )

    def to_dict(self) -> dict[str, object]:
        return {
            "wheels": list(self.wheels),
            "gain_rad_s_per_duty": [g.to_dict() for g in self.gains_rad_s_per_duty],
            "time_constants_s": [t.to_dict() for t in self.time_constants_s],
            "dead_band": self.dead_band.to_dict() if self.dead_band else None,
            "saturation": self.saturation.to_dict() if self.saturation else None,
            "initial_speed_rad_s": list(self.initial_speeds_rad_s),
            "residual_rms_rad_s": self.residual_rms_rad_s,
            "samples": self.samples,
            "dt_s": self.dt_s,
            "confidence": CONFIDENCE,
            "notes": list(self.notes),
        }


# ---------------------------------------------------------------------- the model
def effective_duty(duty: np.ndarray, dead_band: float, saturation: float | None) -> np.ndarray:
    """The drive's saturation then dead band, as :meth:`DiscreteMotor.effective_duty` applies them."""
    if saturation is not None:
        duty = np.clip(duty, -saturation, saturation)
    if dead_band > 0.0:
        duty = np.where(np.abs(duty) < dead_band, 0.0, duty)
    return duty


def speed_filter(time_constants_s: Sequence[float], dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``(b, a)`` of the ZOH-discretised unit-gain motor, drive -> speed, from the simulator's matrices.

    The filter is strictly proper (``b[0] = 0``): the speed at ``t_k`` depends on the drive up to
    ``k - 1``, as the simulator's speed after a step depends on the duty held during it.
    """
    a_c, b_c = continuous_state_space(tuple(time_constants_s))  # type: ignore[arg-type]
    a_d, b_d = zoh_discretise(a_c, b_c, dt_s)
    c = np.array([[0.0, 0.0, 1.0]])
    num, den = signal.ss2tf(a_d, b_d[:, None], c, np.zeros((1, 1)))
    return num[0], den


def simulate_speed(
    duty: np.ndarray,
    gain: float,
    time_constants_s: Sequence[float],
    dt_s: float,
    initial_speed: float = 0.0,
    dead_band: float = 0.0,
    saturation: float | None = None,
) -> np.ndarray:
    """Wheel speeds (rad/s) at each step's start of a motor at steady ``initial_speed`` before sample 0."""
    drive = gain * effective_duty(np.asarray(duty, dtype=float), dead_band, saturation)
    b, a = speed_filter(time_constants_s, dt_s)
    # Steady state at initial_speed = the response to a constant drive of initial_speed for ever;
    # the rest is the zero-state response to the drive's deviation from it (superposition).
    return initial_speed + signal.lfilter(b, a, drive - initial_speed)


# ---------------------------------------------------------------------- checks
def check_excitation(log: WheelLog) -> None:
    """Raise :class:`IdentificationError` if ``log`` is too short or its duty does not excite the motor."""
    n = len(log.duty)
    if n < MIN_SAMPLES:
        raise IdentificationError(
            f"wheel {log.name!r}: the log is too short: {n} samples ({n * log.dt_s:.3g} s); "
            f"expected at least {MIN_SAMPLES} samples at dt={log.dt_s:g} s"
        )
    span = float(np.ptp(log.duty))
    if span < MIN_DUTY_SPAN:
        raise IdentificationError(
            f"wheel {log.name!r}: the duty is constant ({log.duty[0]:g} throughout): no "
            "excitation to identify the motor from; log a PRBS or a sequence of steps"
        )
    changes = int(np.count_nonzero(np.diff(log.duty)))
    if changes < MIN_DUTY_CHANGES:
        raise IdentificationError(
            f"wheel {log.name!r}: the duty changes only {changes} times: too little "
            f"excitation; expected at least {MIN_DUTY_CHANGES} changes (a PRBS or steps)"
        )


# ---------------------------------------------------------------------- the fit
@dataclass
class _Layout:
    """Where each parameter sits in the optimiser's vector: gains, 3 taus, initial speeds, [saturation]."""

    wheels: int
    fit_saturation: bool

    @property
    def size(self) -> int:
        return 2 * self.wheels + 3 + int(self.fit_saturation)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None]:
        w = self.wheels
        gains, taus, initial = x[:w], x[w : w + 3], x[w + 3 : 2 * w + 3]
        saturation = float(x[-1]) if self.fit_saturation else None
        return gains, taus, initial, saturation


def _residuals(x: np.ndarray, layout: _Layout, logs: Sequence[WheelLog], dead_band: float) -> np.ndarray:
    gains, taus, initial, sat = layout.unpack(x)
    return np.concatenate(
        [
            simulate_speed(log.duty, gains[i], taus, log.dt_s, initial[i], dead_band, sat) - log.speed_rad_s
            for i, log in enumerate(logs)
        ]
    )


def _initial_gain(log: WheelLog) -> float:
    """Static gain guess: speed ~ K * duty (dynamics ignored), positive."""
    denominator = float(log.duty @ log.duty)
    guess = abs(float(log.speed_rad_s @ log.duty) / denominator) if denominator else 1.0
    return max(guess, 1e-3)


def _fit_smooth(
    logs: Sequence[WheelLog],
    dead_band: float,
    fit_saturation: bool,
    starts: Sequence[np.ndarray] | None = None,
    tolerance: float = 1e-12,
) -> tuple[optimize.OptimizeResult, _Layout]:
    """Best least-squares fit over the starting points (default: the multi-start time constants), dead band fixed."""
    layout = _Layout(len(logs), fit_saturation)
    gains = [_initial_gain(log) for log in logs]
    initial = [float(log.speed_rad_s[0]) for log in logs]
    # Start the saturation where some samples are clipped: above every |duty| its gradient is zero.
    clipped = float(np.quantile(np.concatenate([np.abs(log.duty) for log in logs]), SATURATION_START_QUANTILE))
    lower = np.array(
        [1e-6] * len(logs)
        + [MIN_TIME_CONSTANT_S] * 3
        + [-np.inf] * len(logs)
        + ([max(dead_band, 1e-3)] if fit_saturation else [])
    )
    upper = np.array([np.inf] * (2 * len(logs) + 3) + ([1.0] if fit_saturation else []))
    if starts is None:
        starts = [
            np.array([*gains, *taus, *initial] + ([clipped] if fit_saturation else []))
            for taus in START_TIME_CONSTANTS_S
        ]
    best = None
    for x0 in starts:
        x0 = np.clip(x0, lower + 1e-9, upper)
        result = optimize.least_squares(
            _residuals,
            x0,
            bounds=(lower, upper),
            x_scale="jac",
            method="trf",
            tr_solver="lsmr",
            args=(layout, logs, dead_band),
            xtol=tolerance,
            ftol=tolerance,
            gtol=tolerance,
            max_nfev=2000,
        )
        if best is None or result.cost < best.cost:
            best = result
    assert best is not None
    return best, layout


def _thin(values: np.ndarray) -> np.ndarray:
    if len(values) <= MAX_DEAD_BAND_CANDIDATES:
        return values
    return values[np.unique(np.linspace(0, len(values) - 1, MAX_DEAD_BAND_CANDIDATES).astype(int))]


def _profile_dead_band(
    logs: Sequence[WheelLog], fit_saturation: bool, start: np.ndarray
) -> tuple[float, tuple[float, float]]:
    """The dead band minimising the residual, and the gap of |duty| values it lies in.

    The residual changes only where the dead band passes one of the logs' distinct |duty|
    values, so the candidates are 0 and the midpoints between neighbouring values; when there
    are many, a coarse pass over a thinned set is refined between the best one's neighbours.
    """
    levels = np.unique(np.concatenate([np.abs(log.duty) for log in logs]))
    mids = np.concatenate([[0.0], (levels[:-1] + levels[1:]) / 2.0])
    cost: dict[float, float] = {}
    lo, hi = 0, len(mids) - 1
    while True:
        candidates = _thin(mids[lo : hi + 1])
        for c in candidates:
            if float(c) not in cost:  # each fit starts from the previous one's optimum (a neighbour's)
                result = _fit_smooth(logs, float(c), fit_saturation, [start], PROFILE_TOLERANCE)[0]
                cost[float(c)], start = result.cost, result.x
        best = min((float(c) for c in candidates), key=cost.__getitem__)
        if len(candidates) == hi - lo + 1:
            break
        position = int(np.searchsorted(candidates, best))
        lo = int(np.searchsorted(mids, candidates[max(position - 1, 0)]))
        hi = int(np.searchsorted(mids, candidates[min(position + 1, len(candidates) - 1)]))
    below, above = levels[levels < best], levels[levels >= best]
    return best, (float(below[-1]) if below.size else 0.0, float(above[0]) if above.size else 1.0)


def identify_motor(logs: Sequence[WheelLog], fit_dead_band: bool = False, fit_saturation: bool = False) -> MotorFit:
    """Fit one motor model to one wheel's log, or one shared set of time constants to several.

    Each log gets its own gain K (and initial speed); the time constants, dead band and
    saturation are shared. Raises :class:`IdentificationError` if a log is too short, not
    excited, or the fit leaves a parameter unidentified.
    """
    if not logs:
        raise IdentificationError("no wheel log given")
    for log in logs:
        check_excitation(log)
    dts = {log.dt_s for log in logs}
    if len(dts) != 1:
        raise IdentificationError(f"the wheels' logs have different steps {sorted(dts)}: expected one dt")
    dead_band, band_interval = 0.0, None
    if fit_dead_band:
        first, _ = _fit_smooth(logs, 0.0, fit_saturation)
        dead_band, band_interval = _profile_dead_band(logs, fit_saturation, first.x)
        result, layout = _fit_smooth(logs, dead_band, fit_saturation, [first.x])
    else:
        result, layout = _fit_smooth(logs, dead_band, fit_saturation)
    return _summarise(result, layout, logs, dead_band, band_interval)


def _standard_errors(jac: np.ndarray, residual_variance: float) -> np.ndarray:
    """Each parameter's standard error: the square root of ``s^2 (J^T J)^-1``'s diagonal, from J's SVD.

    Inverting ``J^T J`` squares J's condition number: when two parameters are interchangeable (two
    time constants pinned together at the lower bound) it passes 1/eps, and the inverse's diagonal
    is rounding noise whose sign flips with the last bits of the data or of dt; a negative variance
    clipped to zero then passed as a zero-width interval. ``sum_j (V_ij / s_j)^2`` is never negative.
    """
    _, singular, vt = np.linalg.svd(jac, full_matrices=False)
    if not singular[0] > 0.0:
        raise IdentificationError(
            "the fit's Jacobian is singular: the log does not identify every parameter "
            "(more varied excitation, e.g. a PRBS with steps of several lengths)"
        )
    # Below J's rounding (numpy.linalg.matrix_rank's tolerance) a singular value carries no information:
    # flooring it there keeps the parameters along it unidentified without dividing by rounding, whose
    # direction would otherwise leak an unbounded error into the parameters the log does identify.
    floor = singular[0] * max(jac.shape) * np.finfo(float).eps
    return np.sqrt(residual_variance * ((vt / np.maximum(singular, floor)[:, None]) ** 2).sum(axis=0))


def _summarise(
    result: optimize.OptimizeResult,
    layout: _Layout,
    logs: Sequence[WheelLog],
    dead_band: float,
    band_interval: tuple[float, float] | None,
) -> MotorFit:
    n, p = len(result.fun), layout.size
    residual_sq = float(result.fun @ result.fun)
    notes: list[str] = []
    std = _standard_errors(result.jac, residual_sq / max(n - p, 1))
    quantile = float(stats.t.ppf(0.5 + CONFIDENCE / 2.0, max(n - p, 1)))
    estimates = [
        Estimate(float(v), float(v - quantile * s), float(v + quantile * s)) for v, s in zip(result.x, std, strict=True)
    ]
    gains, taus, initial, _ = layout.unpack(np.arange(p))
    names = [f"gain of {log.name!r}" for log in logs] + ["tau_1", "tau_2", "tau_3"]
    for index, name in zip([*gains, *taus], names, strict=True):
        value = result.x[index]
        if not std[index] <= MAX_RELATIVE_STD * abs(value):
            raise IdentificationError(
                f"the log does not identify {name}: {value:.4g} +- {std[index]:.3g} (standard "
                "error); expected more varied excitation (a PRBS with steps of several "
                "lengths, reaching the motor's time scales)"
            )
    order = sorted((int(i) for i in taus), key=lambda i: -result.x[i])
    if any(result.x[i] <= MIN_TIME_CONSTANT_S * 1.01 for i in order):
        notes.append("a time constant sits at the fit's lower bound: the motor may be of lower order than three")
    band = Estimate(dead_band, *band_interval) if band_interval is not None else None
    return MotorFit(
        wheels=tuple(log.name for log in logs),
        gains_rad_s_per_duty=tuple(estimates[int(i)] for i in gains),
        time_constants_s=tuple(estimates[i] for i in order),  # type: ignore[arg-type]
        initial_speeds_rad_s=tuple(float(result.x[int(i)]) for i in initial),
        dead_band=band,
        saturation=estimates[-1] if layout.fit_saturation else None,
        residual_rms_rad_s=math.sqrt(residual_sq / n),
        samples=n,
        dt_s=logs[0].dt_s,
        notes=tuple(notes),
    )


def fitted_speed(fit: MotorFit, log: WheelLog) -> np.ndarray:
    """The fitted model's speed over ``log`` (for residuals and plots)."""
    i = fit.wheels.index(log.name)
    return simulate_speed(
        log.duty,
        fit.gains_rad_s_per_duty[i].value,
        [t.value for t in fit.time_constants_s],
        log.dt_s,
        fit.initial_speeds_rad_s[i],
        fit.dead_band.value if fit.dead_band else 0.0,
        fit.saturation.value if fit.saturation else None,
    )


def prbs_duty(rng: np.random.Generator, samples: int, low: float, high: float, max_hold_steps: int) -> np.ndarray:
    """A PRBS-like excitation: random levels in ``[low, high]`` held 1..``max_hold_steps`` steps each."""
    duty = np.empty(samples)
    k = 0
    while k < samples:
        hold = int(rng.integers(1, max_hold_steps + 1))
        duty[k : k + hold] = rng.uniform(low, high)
        k += hold
    return duty
