"""Start poses (linefollow_env.start): a start specification on the route, to the axle's pose,
against positions worked out by hand on a straight line and a circle."""

from __future__ import annotations

import math

import pytest

from linefollow_env import Arc, Route, StartPose, Straight, default_robot
from linefollow_env.start import start_pose_on_route

NORTH = Route([Straight(10.0)], (0.0, 0.0), math.pi / 2)


def test_axle_pivot_on_a_straight_line_heading_north():
    # Left of +y is -x: 0.1 m left of (0, 2) is (-0.1, 2); the heading offset turns about the axle.
    pose = start_pose_on_route(NORTH, StartPose(2.0, 0.1, 0.2, "axle"), default_robot())
    assert pose == pytest.approx((-0.1, 2.0, math.pi / 2 + 0.2), abs=1e-12)


def test_sensors_pivot_keeps_the_array_centre_where_the_aligned_robot_has_it():
    robot = default_robot()
    d = robot.sensors.offset_m
    x, y, theta = start_pose_on_route(NORTH, StartPose(2.0, 0.1, 0.2, "sensors"), robot)
    # The aligned robot's array centre is d ahead (+y) of (-0.1, 2); turned by 0.2 rad about it,
    # the axle is d behind it along the new heading pi/2 + 0.2: cos = -sin 0.2, sin = cos 0.2.
    assert (x, y, theta) == pytest.approx(
        (-0.1 + d * math.sin(0.2), 2.0 + d - d * math.cos(0.2), math.pi / 2 + 0.2), abs=1e-12
    )
    assert (x + d * math.cos(theta), y + d * math.sin(theta)) == pytest.approx((-0.1, 2.0 + d), abs=1e-12)


def test_on_a_left_circle_a_left_offset_moves_towards_the_centre():
    # Radius 5 left turn from (0, 0) heading +x: centre (0, 5). Half way (45 deg, s = 5 pi / 4),
    # 0.5 m to the left is on the circle of radius 4.5, the heading is the tangent (45 deg).
    route = Route([Arc(5.0, math.pi / 2)], (0.0, 0.0), 0.0)
    pose = start_pose_on_route(route, StartPose(5.0 * math.pi / 4, 0.5, 0.0, "axle"), default_robot())
    c = math.cos(math.pi / 4)
    assert pose == pytest.approx((4.5 * c, 5.0 - 4.5 * c, math.pi / 4), abs=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "named"), [({"pivot": "wheel"}, "pivot='wheel'"), ({"progress_m": math.nan}, "progress_m=nan")]
)
def test_a_bad_start_is_rejected_naming_the_value(kwargs, named):
    with pytest.raises(ValueError, match=named):
        StartPose(**kwargs)
