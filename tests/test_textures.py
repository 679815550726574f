"""Textured ground (scenario noise and patches) reaches the sensors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from linefollow_env import BatchSimulator, Route, StartPose, Straight, default_robot
from linefollow_env.scenario import Ground, GroundNoise, Shape, example_path, load_scenario
from linefollow_env.simulator import Floor


def sim_on(ground, backend="auto"):
    route = Route([Straight(20.0)], (0.0, 0.0), np.pi / 2)
    sim = BatchSimulator(route, default_robot(), 1, Floor(0.85, ground.brightness), backend=backend, ground=ground)
    sim.reset(np.array([0]), StartPose(progress_m=2.0, pivot="axle"))
    return sim


def test_a_bright_patch_under_the_left_sensors_lights_them():
    # Heading +y, the array 0.25 m ahead of the axle at (0, 2): left is -x, so sensors 0..2 lie at
    # x = -0.35, -0.25, -0.15 (pitch 0.1 m) and a bright patch over x in [-0.5, -0.1] covers them.
    patch = Shape("rectangle", x_m=-0.3, y_m=2.25, length_m=0.4, width_m=0.3, heading_rad=0.0, value=0.9)
    plain, textured = sim_on(Ground(0.15)), sim_on(Ground(0.15, patches=(patch,)))
    assert format(int(plain.reading[0]), "08b") == "00011000"
    assert format(int(textured.reading[0]), "08b") == "11111000"


def test_textured_ground_runs_on_the_numpy_path_with_either_backend():
    ground = Ground(0.15, noise=GroundNoise(amplitude=0.45, cell_m=0.05, seed=3))
    readings = {}
    for backend in ("numpy", "auto"):
        sim = sim_on(ground, backend)
        trace = []
        for _ in range(100):
            sim.step(np.array([[0.6, 0.6]]))
            trace.append(int(sim.reading[0]))
        readings[backend] = trace
    assert readings["numpy"] == readings["auto"]
    assert len(set(readings["numpy"])) > 1, "strong ground noise must fool some sensors"


def test_the_example_scenario_with_texture_loads_and_steps():
    scenario = load_scenario(example_path("textured_ground"))
    assert scenario.ground.textured
    robot = dataclasses.replace(scenario.robots[0].params)
    sim = BatchSimulator(scenario.route, robot, 1, scenario.floor, ground=scenario.ground)
    sim.reset(np.array([0]), scenario.start)
    for _ in range(50):
        sim.step(np.array([[0.6, 0.6]]))
    assert sim.steps[0] == 50


def test_an_obstacle_on_the_route_ends_the_episode_with_info_collision():
    import math

    from linefollow_env import LineFollowEnv, LineFollowVectorEnv, Scenario
    from linefollow_env.scenario import Collisions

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
