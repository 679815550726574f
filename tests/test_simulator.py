"""The batched simulator's episode rules that do not belong to one physics module."""

from __future__ import annotations

import math

import numpy as np
import pytest

from linefollow_env import BatchSimulator, EpisodeParams, default_robot
from linefollow_env.controller import BatchManoeuvreController, drive, manoeuvre_duties
from linefollow_env.metrics import time_limit_steps
from linefollow_env.scenario import resolve_scenario


@pytest.mark.parametrize(
    ("length_m", "speed_m_s", "factor", "margin_s", "steps"),
    [
        (60.0, 0.7, 3.0, 10.0, 13358),  # 3 * 85.714 s + 10 s = 267.14 s -> 13357.1 steps, rounded up
        (10.0, 1.0, 1.0, 0.0, 500),  # exactly 10 s: no extra step
        (30.0, 0.25, 0.5, 1.01, 3051),  # 60 s + 1.01 s
    ],
)
def test_time_limit_is_factor_times_cruise_time_plus_margin_in_whole_steps(
    length_m, speed_m_s, factor, margin_s, steps
):
    episode = EpisodeParams(time_limit_factor=factor, time_limit_margin_s=margin_s)
    assert time_limit_steps(length_m, speed_m_s, episode, 0.02) == steps


def test_an_episode_is_truncated_at_its_time_limit():
    scenario = resolve_scenario("route1")
    robot = default_robot()
    episode = EpisodeParams(time_limit_factor=0.01, time_limit_margin_s=0.5)
    sim = BatchSimulator(scenario.route, robot, 1, scenario.floor, episode)
    sim.reset(np.arange(1), scenario.start)
    run = drive(sim, BatchManoeuvreController(1, 5, manoeuvre_duties(robot.manoeuvres, 5)))
    expected = math.ceil((0.01 * scenario.route.total_length_m / robot.cruise_speed_m_s + 0.5) / sim.dt_s)
    assert run.cause.tolist() == ["time_limit"]
    assert run.steps.tolist() == [expected] == [sim.max_steps]
