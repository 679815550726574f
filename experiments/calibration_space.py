"""The calibration's parameter space: the unit cube the search moves in and the robot it maps to.

``linefollow calibrate`` (calibrate.py, whose docstring gives every bound and why) searches the
unit cube; :func:`physical_from_unit`, :func:`cruise_from_unit` and :func:`deltas_from_unit` map a
point to a robot, :func:`unit_of_robot` maps a robot back (to start a search from the shipped one).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from linefollow_env.parameters import ManoeuvreTable, MotorParams, RobotParams, SensorParams

#: The parameters the fit leaves as they are (the wheel radius, the sensors' count, threshold, ...).
BASE_ROBOT = RobotParams()
MIN_CRUISE_SPEED_M_S = 0.5
CRUISE_BOUNDS = (0.3, 0.9)
MIN_TOP_DELTA = 0.05
RATIO_BOUNDS = (0.25, 0.95)
#: Physical parameters: name, low, high, log-scaled.
PHYSICAL_BOUNDS: tuple[tuple[str, float, float, bool], ...] = (
    ("gain", MIN_CRUISE_SPEED_M_S / (BASE_ROBOT.wheel_radius_m * CRUISE_BOUNDS[1]), 40.0, True),
    ("tau_m", 0.03, 0.5, True),
    ("tau_d", 0.01, 0.1, True),
    ("tau_e", 0.005, 0.05, True),
    ("track_width", 0.15, 0.8, False),
    ("pitch", 0.05, 0.15, False),
    ("offset", 0.1, 0.5, False),
    ("width_ratio", 1.0, 1.98, False),
)
PHYS_DIM = len(PHYSICAL_BOUNDS)
#: Manoeuvre-table unit vector: cruise, 3-mode (top, 2 ratios), 5-mode (top, 4 ratios).
TABLE3_DIM = 3
TABLE5_DIM = 5


def _bounds(name: str) -> tuple[float, float]:
    """``(low, high)`` of the physical parameter ``name`` in :data:`PHYSICAL_BOUNDS`."""
    return next((lo, hi) for key, lo, hi, _ in PHYSICAL_BOUNDS if key == name)


def pitch_bounds(fixed_width: float) -> tuple[float, float]:
    """The sensor pitch's range on a line ``fixed_width`` wide: the pitch's bounds, and the line
    ``width_ratio`` pitches wide (``p <= w <= 1.98 p``: at most two sensors on the line)."""
    lo, hi = _bounds("pitch")
    ratio_lo, ratio_hi = _bounds("width_ratio")
    return max(lo, fixed_width / ratio_hi), min(hi, fixed_width / ratio_lo)


def line_width_bounds(pitch: float | None = None) -> tuple[float, float]:
    """The line widths a fit may fix (``--line-width``), closed: those that some pitch within the
    bounds fits (a non-empty :func:`pitch_bounds`), or with ``pitch`` those that this pitch fits."""
    lo, hi = _bounds("pitch") if pitch is None else (pitch, pitch)
    ratio_lo, ratio_hi = _bounds("width_ratio")
    return lo * ratio_lo, hi * ratio_hi


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Physical:
    """The physical parameters shared by all robots of one batched simulation."""

    gain: float
    tau_m: float
    tau_d: float
    tau_e: float
    track_width: float
    pitch: float
    offset: float
    line_width: float

    @property
    def min_cruise(self) -> float:
        """Lowest cruise duty allowed by the cruise-speed floor."""
        return max(CRUISE_BOUNDS[0], MIN_CRUISE_SPEED_M_S / (BASE_ROBOT.wheel_radius_m * self.gain))


def physical_from_unit(u: np.ndarray, fixed_width: float | None = None) -> Physical:
    """Map a point of the unit cube ``[0, 1]^8`` to physical parameters.

    With ``fixed_width`` the line width is that (m), the pitch ranges over
    ``[max(0.05, w / 1.98), min(0.15, w)]`` and the unit cube's width coordinate is unused.
    """
    values = {}
    for x, (name, lo, hi, log) in zip(np.clip(u, 0.0, 1.0), PHYSICAL_BOUNDS, strict=True):
        if name == "pitch" and fixed_width is not None:
            lo, hi = pitch_bounds(fixed_width)
        values[name] = float(math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo))) if log else lo + x * (hi - lo))
    ratio = values.pop("width_ratio")
    width = values["pitch"] * ratio if fixed_width is None else float(fixed_width)
    return Physical(**values, line_width=width)


@dataclass(frozen=True)
class Tables:
    """Manoeuvre tables of a batch of robots of one mode: cruise duty and deltas per robot."""

    cruise: np.ndarray  # (M,)
    deltas: np.ndarray  # (M, levels)


def cruise_from_unit(u: np.ndarray, phys: Physical) -> np.ndarray:
    lo = phys.min_cruise
    return lo + np.clip(u, 0.0, 1.0) * (CRUISE_BOUNDS[1] - lo)


def deltas_from_unit(u: np.ndarray, cruise: np.ndarray) -> np.ndarray:
    """Deltas ``(M, levels)`` from unit rows ``(M, levels)``: [top, ratio_{L-1}, ..., ratio_1]."""
    u = np.clip(u, 0.0, 1.0)
    top_hi = np.log(0.999 * (1.0 - cruise))
    top = np.exp(np.log(MIN_TOP_DELTA) + u[:, 0] * (top_hi - np.log(MIN_TOP_DELTA)))
    levels = u.shape[1]
    deltas = np.empty_like(u)
    deltas[:, levels - 1] = top
    for k in range(levels - 2, -1, -1):
        ratio = RATIO_BOUNDS[0] + u[:, levels - 1 - k] * (RATIO_BOUNDS[1] - RATIO_BOUNDS[0])
        deltas[:, k] = deltas[:, k + 1] * ratio
    return deltas


def robot_params(phys: Physical, cruise: float, deltas_3: Sequence[float], deltas_5: Sequence[float]) -> RobotParams:
    """The :class:`RobotParams` of a physical candidate and one manoeuvre table."""
    return dataclasses.replace(
        BASE_ROBOT,
        track_width_m=float(phys.track_width),
        motor=MotorParams(
            gain_rad_s_per_duty=float(phys.gain),
            time_constants_s=(float(phys.tau_m), float(phys.tau_d), float(phys.tau_e)),
        ),
        sensors=dataclasses.replace(SensorParams(), pitch_m=float(phys.pitch), offset_m=float(phys.offset)),
        manoeuvres=ManoeuvreTable(
            cruise_duty=float(cruise),
            deltas_3=tuple(float(d) for d in deltas_3),
            deltas_5=tuple(float(d) for d in deltas_5),
        ),
    )


def _unit(value: float, lo: float, hi: float, log: bool) -> float:
    return (math.log(value / lo) / math.log(hi / lo)) if log else (value - lo) / (hi - lo)


def unit_of_robot(
    robot: RobotParams, line_width: float, fixed_width: float | None
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """The unit-cube point of ``robot`` on a line ``line_width`` wide: ``(phys_u, cruise_u, t3_u, t5_u)``.

    The inverse of the maps above (within rounding); a robot outside the bounds raises ValueError.
    """
    values = {
        "gain": robot.motor.gain_rad_s_per_duty,
        "tau_m": robot.motor.time_constants_s[0],
        "tau_d": robot.motor.time_constants_s[1],
        "tau_e": robot.motor.time_constants_s[2],
        "track_width": robot.track_width_m,
        "pitch": robot.sensors.pitch_m,
        "offset": robot.sensors.offset_m,
        "width_ratio": line_width / robot.sensors.pitch_m,
    }
    phys_u = []
    for name, lo, hi, log in PHYSICAL_BOUNDS:
        if name == "pitch" and fixed_width is not None:
            lo, hi = pitch_bounds(fixed_width)
        phys_u.append(0.5 if name == "width_ratio" and fixed_width is not None else _unit(values[name], lo, hi, log))
    phys = physical_from_unit(np.array(phys_u), fixed_width)
    table = robot.manoeuvres
    cruise_u = _unit(table.cruise_duty, phys.min_cruise, CRUISE_BOUNDS[1], False)

    def deltas_unit(deltas: Sequence[float]) -> np.ndarray:
        top_hi = 0.999 * (1.0 - table.cruise_duty)
        u = [_unit(deltas[-1], MIN_TOP_DELTA, top_hi, True)]
        u += [_unit(deltas[k] / deltas[k + 1], *RATIO_BOUNDS, False) for k in range(len(deltas) - 2, -1, -1)]
        return np.array(u)

    point = (np.array(phys_u), cruise_u, deltas_unit(table.deltas_3), deltas_unit(table.deltas_5))
    flat = np.concatenate([point[0], [cruise_u], point[2], point[3]])
    if np.any(flat < -1e-9) or np.any(flat > 1 + 1e-9):
        raise ValueError(f"robot {robot.to_dict()} lies outside the calibration's bounds (unit point {flat})")
    return point
