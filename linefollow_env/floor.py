"""What the floor looks like: the line's and the ground's brightness, and the ground's texture.

:class:`Floor` is what the simulator's sensors see: a line of one brightness on a plain ground
of another (:func:`floor_brightness`); :func:`check_floor` is the rule that a robot's sensors
must be able to tell them apart. :class:`Ground` is a scenario's full ground: its brightness,
optional static noise and painted patches; :meth:`Ground.brightness_at` is what it looks like
(the simulator reads it on its numpy path when the ground is textured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collisions import Shape, rectangles_overlap_circles
from .parameters import GROUND_BRIGHTNESS, LINE_BRIGHTNESS, SensorParams


@dataclass(frozen=True)
class Floor:
    """Brightness (0 black .. 1 white) of the line and of the ground around it."""

    line_brightness: float = LINE_BRIGHTNESS
    ground_brightness: float = GROUND_BRIGHTNESS


def check_floor(floor: Floor, sensors: SensorParams, threshold: float | None = None) -> None:
    """Raise ``ValueError`` unless ``sensors`` (at ``threshold``, default theirs) see ``floor``'s
    line on one side of the threshold and its ground on the other, as their polarity expects."""
    threshold = sensors.threshold if threshold is None else threshold
    line, ground = floor.line_brightness, floor.ground_brightness
    for name, value in (("line_brightness", line), ("ground_brightness", ground)):
        if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
            raise ValueError(f"floor {name}={value!r} is invalid: expected a brightness in [0, 1]")
    seen = (line > threshold, ground > threshold)
    wanted = (True, False) if sensors.polarity == "bright" else (False, True)
    if seen != wanted:
        raise ValueError(
            f"sensors polarity={sensors.polarity!r} with threshold {threshold} cannot tell the "
            f"line (brightness {line}) from the ground ({ground}): the line must be on the "
            f"{'bright' if sensors.polarity == 'bright' else 'dark'} side of the threshold, the ground on the other"
        )


def floor_brightness(
    distance_to_centreline_m: np.ndarray,
    line_width_m: float,
    line_brightness: float,
    ground_brightness: float,
) -> np.ndarray:
    """Brightness under each sensor: the line's within half a line width of the centreline."""
    on_line = distance_to_centreline_m <= 0.5 * line_width_m
    return np.where(on_line, line_brightness, ground_brightness)


@dataclass(frozen=True)
class GroundNoise:
    """Static value noise: brightness ``+- amplitude`` interpolated on a ``cell_m`` grid."""

    amplitude: float
    cell_m: float = 0.5
    seed: int = 0


@dataclass(frozen=True)
class Ground:
    """The floor around the line: base brightness, optional noise and patches.

    Plain ground reaches the simulator as :attr:`Floor.ground_brightness`; a textured one is read
    through :meth:`brightness_at`, the reference of what it looks like.
    """

    brightness: float = GROUND_BRIGHTNESS
    noise: GroundNoise | None = None
    patches: tuple[Shape, ...] = ()

    @property
    def textured(self) -> bool:
        return self.noise is not None or bool(self.patches)

    def brightness_at(self, points_xy: np.ndarray) -> np.ndarray:
        """Ground brightness (without the line) at points ``(..., 2)``; later patches on top."""
        points = np.asarray(points_xy, dtype=float)
        value = np.full(points.shape[:-1], self.brightness)
        if self.noise is not None:
            value = value + self.noise.amplitude * _value_noise(points, self.noise)
        flat = points.reshape(-1, 2)
        for patch in self.patches:
            if patch.kind == "circle":
                inside = np.hypot(flat[:, 0] - patch.x_m, flat[:, 1] - patch.y_m) <= patch.radius_m
            else:
                dots = np.column_stack([flat, np.zeros(len(flat))])
                inside = rectangles_overlap_circles(np.array([patch.as_rectangle()]), dots)[0]
            value = np.where(inside.reshape(value.shape), patch.value, value)
        return np.clip(value, 0.0, 1.0)


def _value_noise(points: np.ndarray, noise: GroundNoise) -> np.ndarray:
    """Smooth noise in [-1, 1]: hashed lattice values, bilinearly interpolated (fixed in space)."""
    grid = points / noise.cell_m
    base = np.floor(grid)
    frac = grid - base
    ix, iy = base[..., 0].astype(np.int64), base[..., 1].astype(np.int64)

    def lattice(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        h = (a * 73856093) ^ (b * 19349663) ^ (noise.seed * 83492791)
        h = (h ^ (h >> 13)) * 1274126177
        return ((h & 0xFFFF) / 32767.5) - 1.0

    fx, fy = frac[..., 0], frac[..., 1]
    top = lattice(ix, iy) * (1 - fx) + lattice(ix + 1, iy) * fx
    bottom = lattice(ix, iy + 1) * (1 - fx) + lattice(ix + 1, iy + 1) * fx
    return top * (1 - fy) + bottom * fy
