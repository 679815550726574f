"""Collisions: the shapes of obstacles and robot bodies, and which of them touch.

Shapes are oriented rectangles ``(cx, cy, heading_rad, half_length, half_width)`` (half_length
along the heading) and circles ``(cx, cy, radius)``, as arrays; :class:`Shape` is the scenario's
named form of one (an obstacle, or a ground patch of :mod:`linefollow_env.floor`), a
:class:`Footprint` a robot body's rectangle in its own frame. The tests are vectorised numpy: a
:class:`~linefollow_env.scene.Scene` tests every robot footprint against every obstacle each step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .parameters import RobotParams


# ---------------------------------------------------------------------- overlap tests
def rectangle_corners(rect: np.ndarray) -> np.ndarray:
    """Corners ``(..., 4, 2)`` of oriented rectangles ``(..., 5)``, counter-clockwise."""
    rect = np.asarray(rect, dtype=float)
    cx, cy, heading, hl, hw = np.moveaxis(rect, -1, 0)
    c, s = np.cos(heading), np.sin(heading)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    lx = local[:, 0] * hl[..., None]
    ly = local[:, 1] * hw[..., None]
    x = cx[..., None] + lx * c[..., None] - ly * s[..., None]
    y = cy[..., None] + lx * s[..., None] + ly * c[..., None]
    return np.stack([x, y], axis=-1)


def rectangles_overlap_circles(rects: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """``(N, M)`` bool: does oriented rectangle n overlap circle m (touching counts)."""
    rects = np.asarray(rects, dtype=float).reshape(-1, 5)
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    dx = circles[None, :, 0] - rects[:, None, 0]
    dy = circles[None, :, 1] - rects[:, None, 1]
    c, s = np.cos(rects[:, None, 2]), np.sin(rects[:, None, 2])
    along = dx * c + dy * s
    across = -dx * s + dy * c
    nearest_along = np.clip(along, -rects[:, None, 3], rects[:, None, 3])
    nearest_across = np.clip(across, -rects[:, None, 4], rects[:, None, 4])
    return np.hypot(along - nearest_along, across - nearest_across) <= circles[None, :, 2]


def rectangles_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(N, M)`` bool: do oriented rectangles overlap (separating-axis test; touching counts)."""
    a = np.asarray(a, dtype=float).reshape(-1, 5)
    b = np.asarray(b, dtype=float).reshape(-1, 5)
    corners_a = rectangle_corners(a)[:, None]  # (N, 1, 4, 2)
    corners_b = rectangle_corners(b)[None, :]  # (1, M, 4, 2)
    separated = np.zeros((len(a), len(b)), dtype=bool)
    for rects, first in ((a, True), (b, False)):
        for angle_offset in (0.0, math.pi / 2):
            heading = rects[:, 2] + angle_offset
            axis = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
            axis = axis[:, None, None, :] if first else axis[None, :, None, :]
            pa = np.sum(corners_a * axis, axis=-1)
            pb = np.sum(corners_b * axis, axis=-1)
            separated |= (pa.max(axis=-1) < pb.min(axis=-1)) | (pb.max(axis=-1) < pa.min(axis=-1))
    return ~separated


# ---------------------------------------------------------------------- shapes
@dataclass(frozen=True)
class Shape:
    """A rectangle (centre, ``length_m`` along ``heading_rad``, ``width_m``) or a circle (centre,
    ``radius_m``): ground patches and obstacles. ``value`` is a patch's brightness (obstacles: 0)."""

    kind: str
    x_m: float
    y_m: float
    length_m: float = 0.0
    width_m: float = 0.0
    heading_rad: float = 0.0
    radius_m: float = 0.0
    name: str = ""
    value: float = 0.0

    def as_rectangle(self) -> tuple[float, float, float, float, float]:
        """``(cx, cy, heading, half_length, half_width)``, the rectangle form of the tests above."""
        return (self.x_m, self.y_m, self.heading_rad, self.length_m / 2.0, self.width_m / 2.0)


@dataclass(frozen=True)
class Footprint:
    """A robot body's rectangle in its own frame: from ``rear_m`` behind the axle midpoint to
    ``length_m - rear_m`` ahead of it, ``width_m`` wide (collisions only)."""

    length_m: float
    width_m: float
    rear_m: float

    @classmethod
    def default(cls, robot: RobotParams) -> Footprint:
        """Covers the wheels and the sensor array."""
        span = (robot.sensors.count - 1) * robot.sensors.pitch_m
        return cls(
            length_m=max(robot.sensors.offset_m, 0.0) + 2.0 * robot.wheel_radius_m,
            width_m=max(robot.track_width_m, span) + 0.05,
            rear_m=robot.wheel_radius_m,
        )

    def rectangle(self, pose: np.ndarray) -> np.ndarray:
        """Oriented rectangles ``(N, 5)`` of poses ``(N, 3)``."""
        pose = np.asarray(pose, dtype=float).reshape(-1, 3)
        ahead = self.length_m / 2.0 - self.rear_m
        cx = pose[:, 0] + ahead * np.cos(pose[:, 2])
        cy = pose[:, 1] + ahead * np.sin(pose[:, 2])
        half = np.full(len(pose), self.length_m / 2.0)
        return np.column_stack([cx, cy, pose[:, 2], half, np.full(len(pose), self.width_m / 2.0)])


@dataclass(frozen=True)
class Collisions:
    """Which contacts end an episode (both off: robots and objects are ghosts)."""

    robots: bool = False
    objects: bool = False


# ---------------------------------------------------------------------- obstacle hits
def obstacle_hits(rects: np.ndarray, objects: Sequence[Shape]) -> np.ndarray:
    """``(N, M)`` bool: robot rectangles ``(N, 5)`` against obstacles."""
    hits = np.zeros((len(rects), len(objects)), dtype=bool)
    circles = [i for i, o in enumerate(objects) if o.kind == "circle"]
    boxes = [i for i, o in enumerate(objects) if o.kind == "rectangle"]
    if circles:
        hits[:, circles] = rectangles_overlap_circles(
            rects, np.array([(objects[i].x_m, objects[i].y_m, objects[i].radius_m) for i in circles])
        )
    if boxes:
        hits[:, boxes] = rectangles_overlap(rects, np.array([objects[i].as_rectangle() for i in boxes]))
    return hits
