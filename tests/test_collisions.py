"""Collisions (linefollow_env.collisions): obstacles end an episode when the scenario turns them on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from linefollow_env import LineFollowEnv, LineFollowVectorEnv, Route, Scenario, Straight
from linefollow_env.collisions import Collisions, Shape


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
