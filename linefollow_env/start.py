"""Where a robot starts: a start specification relative to the route, and the pose it gives.

One implementation: :meth:`linefollow_env.simulator.BatchSimulator.reset` places robots with
:func:`start_pose_on_route`, and the scenario loader checks starts (overlaps with obstacles and
other robots) with the same function, without building a simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .parameters import RobotParams, is_finite_real, shown
from .route import Route

PIVOTS = ("axle", "sensors")


@dataclass(frozen=True)
class StartPose:
    """Where a robot starts, relative to the route.

    The robot's reference point is placed ``lateral_offset_m`` (left positive) off the route at
    arc length ``progress_m``, aligned with the tangent; it is then turned by
    ``heading_offset_rad`` (CCW positive) about a pivot: ``"axle"`` (its axle midpoint) or
    ``"sensors"`` (the centre of its sensor array, so that the line stays centred under the
    array whatever the heading offset: the paper's starts, first reading ``00011000``).
    """

    progress_m: float = 0.0
    lateral_offset_m: float = 0.0
    heading_offset_rad: float = 0.0
    pivot: str = "sensors"

    def __post_init__(self) -> None:
        for name in ("progress_m", "lateral_offset_m", "heading_offset_rad"):
            value = getattr(self, name)
            if not is_finite_real(value):
                raise ValueError(f"start {name}={shown(value)} is invalid: expected a finite real number")
        if self.pivot not in PIVOTS:
            raise ValueError(f"start pivot={self.pivot!r} is invalid: expected 'axle' or 'sensors'")


def start_pose_on_route(route: Route, start: StartPose, robot: RobotParams) -> tuple[float, float, float]:
    """Axle-midpoint pose ``(x_m, y_m, theta_rad)`` of ``robot`` placed at ``start`` on ``route``."""
    x, y, tangent = (float(a) for a in route.point_at(start.progress_m))
    x -= start.lateral_offset_m * math.sin(tangent)
    y += start.lateral_offset_m * math.cos(tangent)
    theta = tangent + start.heading_offset_rad
    if start.pivot == "axle":
        return x, y, theta
    # Turn about the array centre of the aligned robot (straight ahead of the axle).
    offset = robot.sensors.offset_m
    cx, cy = x + offset * math.cos(tangent), y + offset * math.sin(tangent)
    return cx - offset * math.cos(theta), cy - offset * math.sin(theta), theta


def placement_arrays(
    placed: dict[tuple[int, StartPose], tuple[np.ndarray, float, int]], slots: list[int], starts: list[StartPose]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The placements ``placed`` as the kernels take them: each robot's (``slots``, ``starts``) row,
    then the poses, progresses and segments of the rows."""
    if len(placed) == 1:
        place = np.zeros(len(slots), dtype=np.int64)
    else:
        order = {key: k for k, key in enumerate(placed)}
        place = np.array([order[key] for key in zip(slots, starts, strict=True)], dtype=np.int64)
    poses = np.array([pose for pose, _, _ in placed.values()], dtype=float).reshape(-1, 3)
    progresses = np.array([progress for _, progress, _ in placed.values()], dtype=float)
    segments = np.array([segment for _, _, segment in placed.values()], dtype=np.int64)
    return place, poses, progresses, segments
