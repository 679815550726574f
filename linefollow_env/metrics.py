"""Episode bookkeeping of the simulator: running totals, reward, episode-end rules, episode metrics.

Every function here is batched (one array element per robot) and pure but for
:func:`accumulate_step`, which adds one step to the running totals in place (they are views of
the simulator's packed state). :class:`~linefollow_env.simulator.BatchSimulator`'s numpy path
calls them each step; the numba kernel (``accelerated._step``) keeps a compiled per-robot twin
of :func:`accumulate_step`, :func:`episode_end` and :func:`step_reward`, operation for
operation, and ``tests/test_backends.py`` holds the two to identical trajectories.

The metrics are the paper's (MSE of the lateral and heading errors, Tables I and II) and a few
more, all derived by :func:`episode_metrics_from_totals` from the totals an episode leaves, so
a caller running its own loop on the simulator (e.g. a calibration) derives them the same way.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .parameters import HEADING_TOLERANCE_RAD, LATERAL_TOLERANCE_M, EpisodeParams

#: Tolerance (m) on reaching the route's end: projection clamps at the end, so a robot past it
#: has progress equal to the length up to rounding.
END_TOLERANCE_M = 1e-9

#: Per-robot counters of an episode, zeroed at reset (names of ``BatchSimulator`` attributes):
#: steps taken, odometry, the current line-lost streak, the sums and extrema the metrics average,
#: and whether the route's end was reached.
RUNNING_TOTALS = (
    "distance_m",
    "steps",
    "line_lost_steps",
    "sum_lateral_sq",
    "sum_heading_sq",
    "max_abs_lateral_m",
    "steps_within_lateral",
    "steps_within_heading",
    "steps_line_lost",
    "sum_speed_difference_sq",
    "manoeuvre_changes",
    "completed",
)
#: What :func:`episode_metrics_from_totals` reads: the running totals and where the robot is.
METRIC_INPUTS = (*RUNNING_TOTALS, "progress_m", "route_length_m")
#: Keys of the episode metrics, in the order :func:`episode_metrics_from_totals` returns them.
METRIC_KEYS = (
    "steps",
    "time_s",
    "completed",
    "time_to_complete_s",
    "progress_m",
    "route_length_m",
    "distance_m",
    "lateral_mse_m2",
    "lateral_rmse_m",
    "heading_mse_rad2",
    "heading_rmse_rad",
    "max_abs_lateral_m",
    "share_within_0_2m",
    "share_within_1_5deg",
    "line_lost_s",
    "rms_wheel_speed_difference_m_s",
    "manoeuvre_changes",
)


# ---------------------------------------------------------------------------- limits
def time_limit_steps(
    route_length_m: float | np.ndarray, cruise_speed_m_s: float | np.ndarray, episode: EpisodeParams, dt_s: float
) -> np.ndarray:
    """Steps after which an episode is truncated: ``time_limit_factor`` x the route's cruise time
    plus ``time_limit_margin_s``, rounded up to whole steps (int64, one per robot or a scalar)."""
    cruise_time_s = np.divide(route_length_m, cruise_speed_m_s)
    limit_s = episode.time_limit_factor * cruise_time_s + episode.time_limit_margin_s
    return np.ceil(np.divide(limit_s, dt_s)).astype(np.int64)


def line_lost_limit_steps(episode: EpisodeParams, dt_s: float) -> int:
    """Steps of unseen line after which the robot counts as off the route (more than this ends it)."""
    return round(episode.line_lost_timeout_s / dt_s)


# ---------------------------------------------------------------------------- one step
def accumulate_step(
    totals: Mapping[str, np.ndarray],
    speed_m_s: np.ndarray,
    dt_s: float,
    lateral_error_m: np.ndarray,
    heading_error_rad: np.ndarray,
    reading: np.ndarray,
    wheel_speed_m_s: np.ndarray,
    duty_changed: np.ndarray,
) -> None:
    """Add one step to the running totals (in place; every array one element per robot).

    ``speed_m_s``: the body speed of the step (odometry); ``wheel_speed_m_s`` ``(N, 2)``: the
    (left, right) wheel speeds; ``reading == 0`` is a step with the line unseen;
    ``duty_changed``: whether the step's duties differ from the previous step's (a manoeuvre change).
    """
    totals["distance_m"] += np.abs(speed_m_s) * dt_s
    totals["steps"] += 1
    lost = reading == 0
    totals["line_lost_steps"][:] = np.where(lost, totals["line_lost_steps"] + 1, 0)
    abs_lateral = np.abs(lateral_error_m)
    totals["sum_lateral_sq"] += lateral_error_m**2
    totals["sum_heading_sq"] += heading_error_rad**2
    np.maximum(totals["max_abs_lateral_m"], abs_lateral, out=totals["max_abs_lateral_m"])
    totals["steps_within_lateral"] += abs_lateral <= LATERAL_TOLERANCE_M
    totals["steps_within_heading"] += np.abs(heading_error_rad) <= HEADING_TOLERANCE_RAD
    totals["steps_line_lost"] += lost
    totals["sum_speed_difference_sq"] += (wheel_speed_m_s[:, 1] - wheel_speed_m_s[:, 0]) ** 2
    totals["manoeuvre_changes"] += duty_changed


def episode_end(
    progress_m: np.ndarray,
    route_length_m: np.ndarray,
    lateral_error_m: np.ndarray,
    line_lost_steps: np.ndarray,
    steps: np.ndarray,
    max_steps: np.ndarray,
    episode: EpisodeParams,
    line_lost_limit: int,
) -> dict[str, np.ndarray]:
    """The episode-end flags of a step (bool arrays, one per robot).

    ``completed``: the axle reached the route's end. ``off_route``: not completed and either
    ``|e_y|`` beyond ``episode.off_route_lateral_m`` or the line unseen for more than
    ``line_lost_limit`` steps. ``terminated``: either of those. ``truncated``: not terminated
    and ``steps`` at the time limit ``max_steps``.
    """
    completed = progress_m >= route_length_m - END_TOLERANCE_M
    off_route = (np.abs(lateral_error_m) > episode.off_route_lateral_m) | (line_lost_steps > line_lost_limit)
    terminated = completed | off_route
    return {
        "completed": completed,
        "off_route": off_route & ~completed,
        "terminated": terminated,
        "truncated": ~terminated & (steps >= max_steps),
    }


def step_reward(
    progress_gain_m: np.ndarray,
    lateral_error_m: np.ndarray,
    heading_error_rad: np.ndarray,
    completed: np.ndarray,
    off_route: np.ndarray,
    episode: EpisodeParams,
    cruise_speed_m_s: float,
    dt_s: float,
    wheel_speed_m_s: np.ndarray,
) -> np.ndarray:
    """The reward of a step (see :class:`~linefollow_env.parameters.EpisodeParams`).

    ``progress_gain_m``: arc length gained along the route this step; ``completed`` and
    ``off_route`` as :func:`episode_end` returns them (``off_route`` excludes completed robots);
    ``wheel_speed_m_s`` ``(N, 2)``: the (left, right) wheel speeds at the step's end.
    """
    ep = episode
    progress_step = np.minimum(progress_gain_m / (cruise_speed_m_s * dt_s), ep.progress_cap)
    v_left, v_right = wheel_speed_m_s[:, 0], wheel_speed_m_s[:, 1]
    speed_m_s = 0.5 * (v_left + v_right)
    return (
        ep.progress_weight * progress_step
        - ep.lateral_weight * np.minimum(np.abs(lateral_error_m) / ep.off_route_lateral_m, 1.0) ** 2
        - ep.heading_weight * 0.5 * (1.0 - np.cos(heading_error_rad))
        + ep.completion_bonus * completed
        - ep.off_route_penalty * off_route
        - ep.speed_tracking_weight * np.abs(speed_m_s - cruise_speed_m_s) / cruise_speed_m_s
        - ep.overspeed_weight * np.maximum(speed_m_s - cruise_speed_m_s, 0.0) / cruise_speed_m_s
        - ep.comfort_weight * ((v_right - v_left) / cruise_speed_m_s) ** 2
    )


# ---------------------------------------------------------------------------- episode metrics
def episode_metrics_from_totals(totals: Mapping[str, np.ndarray], dt_s: float) -> dict[str, np.ndarray]:
    """The episode metrics (:data:`METRIC_KEYS`) of robots whose totals are ``totals``.

    ``totals`` maps each of :data:`METRIC_INPUTS` to one value per robot (e.g. the simulator's
    arrays at the episode's end). Means are over the steps taken (at least one); ``time_s`` is
    ``steps x dt_s``; ``time_to_complete_s`` is NaN for an episode that did not complete.
    Returns new arrays (float64, int64 or bool), never views of ``totals``.
    """
    missing = [key for key in METRIC_INPUTS if key not in totals]
    if missing:
        raise ValueError(f"totals lack {missing}: expected every key of {list(METRIC_INPUTS)}")
    raw_steps = np.array(totals["steps"])
    steps = np.maximum(raw_steps, 1)
    time_s = raw_steps * dt_s
    completed = np.asarray(totals["completed"]) != 0
    lateral_mse = totals["sum_lateral_sq"] / steps
    heading_mse = totals["sum_heading_sq"] / steps
    return {
        "steps": raw_steps,
        "time_s": time_s,
        "completed": completed,
        "time_to_complete_s": np.where(completed, time_s, np.nan),
        "progress_m": np.array(totals["progress_m"]),
        "route_length_m": np.array(totals["route_length_m"]),
        "distance_m": np.array(totals["distance_m"]),
        "lateral_mse_m2": lateral_mse,
        "lateral_rmse_m": np.sqrt(lateral_mse),
        "heading_mse_rad2": heading_mse,
        "heading_rmse_rad": np.sqrt(heading_mse),
        "max_abs_lateral_m": np.array(totals["max_abs_lateral_m"]),
        "share_within_0_2m": totals["steps_within_lateral"] / steps,
        "share_within_1_5deg": totals["steps_within_heading"] / steps,
        "line_lost_s": totals["steps_line_lost"] * dt_s,
        "rms_wheel_speed_difference_m_s": np.sqrt(totals["sum_speed_difference_sq"] / steps),
        "manoeuvre_changes": np.array(totals["manoeuvre_changes"]),
    }
