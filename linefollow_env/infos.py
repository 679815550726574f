"""The per-step info of the envs: its keys, as arrays for a batch or as scalars for one robot."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import state
from .simulator import BatchSimulator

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


def info_arrays(sim: BatchSimulator, omega: np.ndarray) -> dict[str, np.ndarray]:
    """The per-step info of every robot, as arrays of shape (N,) (the vector env's one-call step has
    the kernel write them: vector_kernel.py).

    The float ones are columns of one copy of the whole packed state (:data:`INFO_FLOAT_COLUMNS`):
    one contiguous copy costs half of gathering the twelve columns into rows (a strided read of
    each), and the views are arrays of the env's own, as the gathered rows were."""
    snapshot = sim.float_state.copy()
    infos: dict[str, np.ndarray] = {key: snapshot[:, column] for key, column in _INFO_FLOATS}
    infos["omega"] = np.array(omega, dtype=np.float64)
    infos["reading"] = sim.reading.copy()
    infos["line_lost"] = infos["reading"] == 0
    return {key: infos[key] for key in INFO_KEYS}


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


#: Infos that are columns of the simulator's float state, and those columns (both envs' step infos).
INFO_FLOAT_KEYS = (
    "x",
    "y",
    "theta",
    "v_left",
    "v_right",
    "lateral_error",
    "heading_error",
    "progress",
    "distance",
    "pwm_left",
    "pwm_right",
    "route_length",
)
INFO_FLOAT_COLUMNS = np.array(state.INFO_COLUMNS)
_INFO_FLOATS = tuple(zip(INFO_FLOAT_KEYS, INFO_FLOAT_COLUMNS.tolist(), strict=True))
