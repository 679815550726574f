"""pygame drawing of a robot on its route: the observer's top view and the driver's view.

pygame (the ``[render]`` extra, pygame-ce) is imported only when a :class:`Renderer` is built,
so it is needed only to render. ``rgb_array`` draws on an off-screen surface: no display, no window.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from .action_modes import ActionDecoder
from .controller import level_name
from .parameters import RobotParams
from .scenario import Scenario
from .sensors import format_reading, sensor_positions
from .simulator import BatchSimulator

#: The camera views of ``view=``: the observer's top view, the driver's (turning with the robot).
VIEWS = ("top", "driver")
SCREEN_SIZE_PX = (640, 480)
#: Pixels per metre of each view; the driver's view is closer.
SCALE_PX_PER_M = {"top": 60.0, "driver": 140.0}
#: Where the robot sits on screen in the driver's view (fraction of width, height).
DRIVER_ANCHOR = (0.5, 0.8)
POLYLINE_SPACING_M = 0.05
#: A turn between two polyline segments sharper than this is a corner: the line is drawn in
#: pieces that meet there with a round join (offsetting across a corner would fold the outline).
CORNER_TURN_RAD = 0.2
MINIMAP_SIZE_PX = 150
#: The HUD's backing panel: opacity (0-255) and padding around the text.
HUD_ALPHA = 170
HUD_PADDING_PX = 5
COLOURS = {
    "ground": (38, 38, 42),
    "line": (235, 235, 225),
    "body": (40, 110, 200),
    "wheel": (20, 20, 20),
    "sensor_off": (90, 90, 90),
    "sensor_on": (255, 70, 60),
    "trail": (250, 170, 40),
    "hud": (255, 255, 255),
    "hud_panel": (0, 0, 0),
    "minimap": (0, 0, 0),
}


def _pygame() -> Any:
    try:
        import pygame
    except ImportError as exc:
        raise DependencyNotInstalled(
            'pygame is not installed: run `pip install "linefollow-env[render]"` (pygame-ce)'
        ) from exc
    return pygame


class Renderer:
    """Draws one robot of a :class:`BatchSimulator` on its scenario's route."""

    def __init__(self, scenario: Scenario, robot: RobotParams, render_mode: str, view: str = "top") -> None:
        if view not in VIEWS:
            raise ValueError(f"view={view!r} is invalid: expected one of {list(VIEWS)}")
        self.pygame = _pygame()
        self.scenario = scenario
        self.robot = robot
        self.render_mode = render_mode
        self.view = view
        self.polyline = scenario.route.polyline(POLYLINE_SPACING_M)
        #: The painted line only (gaps left out); crossings are drawn as the two passes over each other.
        self.stretches = [points for points, _ in scenario.route.painted_stretches(POLYLINE_SPACING_M)]
        width = scenario.route.line_width_m
        self._pieces = [piece for stretch in self.stretches for piece in line_pieces(stretch, width)]
        self.window = None
        self.clock = None
        self.font = None
        self._minimap = None

    # ------------------------------------------------------------------ drawing
    def _transform(self, x: float, y: float, theta: float) -> Any:
        width, height = SCREEN_SIZE_PX
        scale = SCALE_PX_PER_M[self.view]
        if self.view == "top":
            centre = np.array([width / 2, height / 2])

            def to_screen(points: np.ndarray) -> np.ndarray:
                rel = (points - np.array([x, y])) * scale
                return np.stack([centre[0] + rel[..., 0], centre[1] - rel[..., 1]], axis=-1)

            return to_screen
        anchor = np.array([width * DRIVER_ANCHOR[0], height * DRIVER_ANCHOR[1]])
        # Rotate the world so the robot's heading points up the screen.
        angle = math.pi / 2 - theta
        cos_a, sin_a = math.cos(angle), math.sin(angle)

        def to_screen(points: np.ndarray) -> np.ndarray:
            rel = points - np.array([x, y])
            rx = cos_a * rel[..., 0] - sin_a * rel[..., 1]
            ry = sin_a * rel[..., 0] + cos_a * rel[..., 1]
            return np.stack([anchor[0] + rx * scale, anchor[1] - ry * scale], axis=-1)

        return to_screen

    def draw_robot(
        self,
        sim: BatchSimulator,
        index: int,
        actions: ActionDecoder,
        omega: float,
        trail: list[tuple[float, float]] | None = None,
    ) -> np.ndarray | None:
        """Draw robot ``index`` and its ``trail`` (positions so far); returns an RGB array
        (``rgb_array``) or shows the frame in a window (``human``)."""
        pg = self.pygame
        if self.font is None:
            pg.font.init()
            self.font = pg.font.Font(None, 20)
        if self.render_mode == "human" and self.window is None:
            pg.display.init()
            pg.display.set_caption(f"linefollow-env: {self.scenario.name}")
            self.window = pg.display.set_mode(SCREEN_SIZE_PX)
            self.clock = pg.time.Clock()
        surface = pg.Surface(SCREEN_SIZE_PX)
        surface.fill(COLOURS["ground"])
        x, y, theta = (float(v) for v in sim.pose[index])
        to_screen = self._transform(x, y, theta)
        scale = SCALE_PX_PER_M[self.view]
        view_radius = math.hypot(*SCREEN_SIZE_PX) / scale
        self._draw_line(surface, to_screen, np.array([x, y]), view_radius, scale)
        if trail is not None and len(trail) > 1:
            pg.draw.lines(surface, COLOURS["trail"], False, to_screen(np.array(trail)).tolist(), 2)
        self._draw_body(surface, to_screen, x, y, theta, sim.bits[index])
        self._draw_minimap(surface, x, y)
        self._draw_hud(surface, sim, index, actions, omega)
        if self.render_mode == "human":
            self.window.blit(surface, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(round(1.0 / sim.dt_s))
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surface)), axes=(1, 0, 2)).copy()

    def _draw_line(self, surface: Any, to_screen: Any, centre: np.ndarray, radius_m: float, scale: float) -> None:
        """The line at its width as filled outlines with anti-aliased edges, round joins at corners."""
        pg = self.pygame
        colour = COLOURS["line"]
        half_px = self.scenario.route.line_width_m / 2 * scale
        for left, right in self._pieces:
            near = np.hypot(*(0.5 * (left + right) - centre).T) < radius_m
            for run in _runs(np.flatnonzero(near)):
                if len(run) < 2:
                    continue
                edge_l, edge_r = to_screen(left[run]), to_screen(right[run])
                pg.draw.polygon(surface, colour, np.concatenate([edge_l, edge_r[::-1]]).tolist())
                pg.draw.aalines(surface, colour, False, edge_l.tolist())
                pg.draw.aalines(surface, colour, False, edge_r.tolist())
                for end in (run[0], run[-1]):  # round ends: the joins at corners (and the route's ends)
                    point = to_screen(0.5 * (left[end] + right[end]))
                    pg.draw.aacircle(surface, colour, point.tolist(), half_px)
                    pg.draw.circle(surface, colour, point.tolist(), half_px)

    def _draw_body(self, surface: Any, to_screen: Any, x: float, y: float, theta: float, bits: np.ndarray) -> None:
        pg = self.pygame
        robot = self.robot
        forward = np.array([math.cos(theta), math.sin(theta)])
        left = np.array([-math.sin(theta), math.cos(theta)])
        centre = np.array([x, y])
        half_track = robot.track_width_m / 2
        rear, front = -2 * robot.wheel_radius_m, robot.sensors.offset_m
        corners = ((rear, 0.8), (front, 0.8), (front, -0.8), (rear, -0.8))
        body = [centre + forward * a + left * b * half_track for a, b in corners]
        pg.draw.polygon(surface, COLOURS["body"], to_screen(np.array(body)).tolist())
        for side in (1, -1):
            hub = centre + left * side * half_track
            wheel = [
                hub + forward * a + left * b
                for a, b in (
                    (-robot.wheel_radius_m, 0.02),
                    (robot.wheel_radius_m, 0.02),
                    (robot.wheel_radius_m, -0.02),
                    (-robot.wheel_radius_m, -0.02),
                )
            ]
            pg.draw.polygon(surface, COLOURS["wheel"], to_screen(np.array(wheel)).tolist())
        sensors = sensor_positions(np.array([[x, y, theta]]), robot.sensors)[0]
        radius = max(2, round(0.02 * SCALE_PX_PER_M[self.view]))
        for point, lit in zip(to_screen(sensors), bits, strict=True):
            pg.draw.circle(surface, COLOURS["sensor_on" if lit else "sensor_off"], point.tolist(), radius)

    def _draw_minimap(self, surface: Any, x: float, y: float) -> None:
        pg = self.pygame
        size = MINIMAP_SIZE_PX
        if self._minimap is None:
            lo, hi = self.polyline.min(axis=0), self.polyline.max(axis=0)
            self._map_scale = (size - 10) / max(float(np.max(hi - lo)), 1e-6)
            self._map_origin = lo
            self._minimap = pg.Surface((size, size))
            self._minimap.fill(COLOURS["minimap"])
            for stretch in self.stretches:
                pg.draw.lines(self._minimap, COLOURS["line"], False, self._map_points(stretch).tolist(), 2)
        surface.blit(self._minimap, (SCREEN_SIZE_PX[0] - size - 5, 5))
        dot = self._map_points(np.array([[x, y]]))[0] + np.array([SCREEN_SIZE_PX[0] - size - 5, 5])
        pg.draw.circle(surface, COLOURS["sensor_on"], dot.tolist(), 4)

    def _map_points(self, points: np.ndarray) -> np.ndarray:
        rel = (points - self._map_origin) * self._map_scale
        return np.stack([5 + rel[:, 0], MINIMAP_SIZE_PX - 5 - rel[:, 1]], axis=-1)

    def _draw_hud(self, surface: Any, sim: BatchSimulator, index: int, actions: ActionDecoder, omega: float) -> None:
        speed = float(np.mean(sim.wheel_speed_m_s[index]))
        duty = sim.duty[index]
        if actions.levels:
            matches = np.flatnonzero(np.all(actions.duties == duty, axis=1))
            command = (
                level_name(self.robot.manoeuvres, actions.levels, int(matches[0]) - actions.levels)
                if matches.size
                else "-"
            )
        else:
            command = f"PWM L {duty[0]:+.2f} R {duty[1]:+.2f}"
        lines = [
            f"distance {sim.distance_m[index]:7.2f} m   progress {sim.progress_m[index]:7.2f} / "
            f"{sim.route_length_m[index]:.1f} m",
            f"speed {speed:5.2f} m/s   omega {omega:+5.2f} rad/s   t {sim.steps[index] * sim.dt_s:6.2f} s",
            f"reading {format_reading(int(sim.reading[index]))}   manoeuvre {command}",
            f"e_y {sim.lateral_error_m[index]:+.3f} m   e_psi {math.degrees(sim.heading_error_rad[index]):+.1f} deg"
            f"   view {self.view}",
        ]
        rendered = [self.font.render(text, True, COLOURS["hud"]) for text in lines]
        width = max(text.get_width() for text in rendered) + 2 * HUD_PADDING_PX
        height = 18 * len(rendered) + 2 * HUD_PADDING_PX - 4
        panel = self.pygame.Surface((width, height), self.pygame.SRCALPHA)
        panel.fill((*COLOURS["hud_panel"], HUD_ALPHA))  # the line and trail never run through the text
        surface.blit(panel, (8 - HUD_PADDING_PX, 8 - HUD_PADDING_PX))
        for row, text in enumerate(rendered):
            surface.blit(text, (8, 8 + 18 * row))

    def close(self) -> None:
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None


def line_pieces(polyline: np.ndarray, width_m: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The line's outline as (left edge, right edge) point arrays, one pair per piece between corners.

    Each vertex is offset by half the width along the normal of its piece's tangent (central
    differences; one-sided at a piece's ends), so a rotated line is a smooth band, not a stack of
    thick segments with gaps at their joins."""
    keep = np.concatenate([[True], np.hypot(*np.diff(polyline, axis=0).T) > 1e-12])
    points = polyline[keep]
    if len(points) < 2:
        return []
    direction = np.diff(points, axis=0)
    heading = np.arctan2(direction[:, 1], direction[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
    corners = np.flatnonzero(turn > CORNER_TURN_RAD) + 1  # vertex indices where a piece ends and the next starts
    bounds = [0, *corners.tolist(), len(points) - 1]
    pieces = []
    for start, stop in itertools.pairwise(bounds):
        piece = points[start : stop + 1]
        tangent = np.gradient(piece, axis=0)
        tangent /= np.hypot(*tangent.T)[:, None]
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) * (width_m / 2)
        pieces.append((piece + normal, piece - normal))
    return pieces


def _runs(indices: np.ndarray) -> list[np.ndarray]:
    """Split sorted indices into runs of consecutive values (visible stretches of the route)."""
    if indices.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(indices) > 1) + 1
    return np.split(indices, breaks)
