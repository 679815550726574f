"""Collisions (linefollow_env.collisions): the overlap tests against hand-worked cases, and obstacles
ending an episode when the scenario turns them on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from linefollow_env import LineFollowEnv, LineFollowVectorEnv, Route, Scenario, Straight
from linefollow_env.collisions import (
    Collisions,
    Footprint,
    Shape,
    obstacle_hits,
    rectangles_overlap,
    rectangles_overlap_circles,
)


def test_an_obstacle_on_the_route_ends_the_episode_with_info_collision():
    route = Route([Straight(20.0)], (0.0, 0.0), math.pi / 2, name="coned")
    cone = Shape("circle", x_m=0.0, y_m=5.0, radius_m=0.2, name="cone")
    scenario = Scenario("coned", route, objects=(cone,), collisions=Collisions(objects=True))
    env = LineFollowEnv(route=scenario, action_mode="pwm")
    _, info = env.reset(seed=0)
    assert info.get("collision") is None  # reported from the first step on
    body = env._body.rectangle(env.sim.pose[0])[0]  # (cx, cy, heading, half_length, half_width)
    front_y = body[1] + body[3]
    terminated, steps = False, 0
    while not terminated:
        _, reward, terminated, _, info = env.step(np.array([0.6, 0.6], dtype=np.float32))
        steps += 1
    assert info["collision"] is True and info["collided_with"] == "cone" and info["is_success"] is False
    # The front of the body reaches the cone's near edge (y = 4.8): it has driven about 4.8 - front_y.
    assert info["y"] - env.sim.start_xy[0, 1] == pytest.approx(4.8 - front_y, abs=0.03)
    assert reward < -env.sim.episode.off_route_penalty + 2.0
    with pytest.raises(ValueError, match="object collisions"):
        LineFollowVectorEnv(2, route=scenario)
    plain = LineFollowEnv(route=Scenario("coned", route, objects=(cone,)), action_mode="pwm")
    plain.reset(seed=0)
    for _ in range(steps + 5):
        _, _, terminated, _, info = plain.step(np.array([0.6, 0.6], dtype=np.float32))
    assert not terminated and "collision" not in info, "without collisions on, obstacles are ghosts"


# ------------------------------------------------------------------ the overlap tests, by hand
SQUARE = (0.0, 0.0, 0.0, 1.0, 1.0)  # 2 m x 2 m at the origin


@pytest.mark.parametrize(("gap", "touching"), [(-0.01, True), (0.01, False)])
def test_a_square_turned_45_deg_touches_with_its_corner(gap, touching):
    # Turned by 45 deg, a square of half side 1 reaches sqrt(2) from its centre along x; the
    # other square's edge is at x = 1.
    diamond = (1.0 + math.sqrt(2.0) + gap, 0.0, math.pi / 4, 1.0, 1.0)
    assert rectangles_overlap(np.array([SQUARE]), np.array([diamond]))[0, 0] == touching


@pytest.mark.parametrize("heading", [0.0, math.pi / 2])
@pytest.mark.parametrize(("radius", "touching"), [(0.49, False), (0.51, True)])
def test_a_circle_near_a_corner_touches_within_its_radius(heading, radius, touching):
    # Corner at (along, across) = (1, 0.5) of a 2 x 1 rectangle; the circle's centre is 0.3 further
    # along and 0.4 further across: 0.5 from the corner (3-4-5), nearer than any edge point.
    along, across = 1.3, 0.9
    c, s = math.cos(heading), math.sin(heading)
    centre = (along * c - across * s, along * s + across * c)
    hit = rectangles_overlap_circles(np.array([(0.0, 0.0, heading, 1.0, 0.5)]), np.array([(*centre, radius)]))
    assert hit[0, 0] == touching


def test_footprint_rectangle_reaches_rear_m_behind_the_axle():
    # 0.4 m long, 0.05 m of it behind the axle: the centre is 0.15 m ahead along the heading (+y).
    rect = Footprint(length_m=0.4, width_m=0.3, rear_m=0.05).rectangle(np.array([1.0, 2.0, math.pi / 2]))
    assert rect.shape == (1, 5)
    assert tuple(rect[0]) == pytest.approx((1.0, 2.15, math.pi / 2, 0.2, 0.15), abs=1e-12)


def test_obstacle_hits_keeps_the_obstacles_order():
    body = np.array([SQUARE])
    objects = (
        Shape("rectangle", 5.0, 0.0, length_m=1.0, width_m=1.0, name="far box"),
        Shape("circle", 0.0, 1.5, radius_m=0.6, name="near post"),
        Shape("rectangle", -1.4, 0.0, length_m=1.0, width_m=1.0, name="near box"),
    )
    assert obstacle_hits(body, objects).tolist() == [[False, True, True]]
