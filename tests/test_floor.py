"""The floor (linefollow_env.floor): textured ground (noise, patches) as the model defines it and as it
reaches the sensors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from linefollow_env import BatchSimulator, Route, StartPose, Straight, default_robot
from linefollow_env.collisions import Shape
from linefollow_env.floor import Floor, Ground, GroundNoise
from linefollow_env.scenario import example_path, load_scenario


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


def test_ground_texture_reference():
    ground = load_scenario(example_path("textured_ground")).ground
    values = ground.brightness_at(np.array([[5.0, 10.0], [-3.0, 20.0], [30.0, 30.0]]))
    assert values[0] == pytest.approx(0.35) and values[1] == pytest.approx(0.05)
    assert abs(values[2] - 0.2) <= 0.05 + 1e-12
