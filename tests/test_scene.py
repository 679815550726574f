"""Several robots in one scene: lockstep simulators, per-robot results, collisions."""

from __future__ import annotations

import numpy as np
import pytest

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_env import LineFollowEnv
from linefollow_env.controller import BatchManoeuvreController, drive, manoeuvre_duties
from linefollow_env.scenario import example_path, load_scenario, parse_scenario
from linefollow_env.scene import Scene


def scene_text(robots: str, objects: str = "", collisions: str = 'robots="true" objects="true"') -> str:
    return f"""<?xml version="1.0"?>
<scenario name="scene" format_version="2">
  <route line_width_m="0.15">
    <start x_m="0" y_m="0" heading_deg="0"/>
    <straight length_m="30"/>
  </route>
  {robots}
  <objects>{objects}</objects>
  <collisions {collisions}/>
</scenario>
"""


def test_two_robots_both_move_and_are_reported():
    scene = Scene(str(example_path("two_robots")))
    assert scene.names == ("lead", "slow")
    assert len(scene.groups) == 2  # different parameters: one simulator each
    start = scene.reset(seed=0)["pose"].copy()
    results = scene.run_controllers(5, max_steps=400)
    assert [m["name"] for m in results] == ["lead", "slow"]
    moved = np.hypot(*(scene.poses[:, :2] - start[:, :2]).T)
    assert np.all(moved > 2.0)
    # Each at its own cruise speed r K u (from the file's or the default robot's data), for 8 s.
    for result, robot in zip(results, load_scenario(example_path("two_robots")).robots, strict=True):
        p = robot.params
        speed = p.wheel_radius_m * p.motor.gain_rad_s_per_duty * p.manoeuvres.cruise_duty
        assert result["distance_m"] == pytest.approx(speed * 8.0, rel=0.05)
    assert results[0]["distance_m"] != pytest.approx(results[1]["distance_m"], rel=0.05)
    assert not any(m["collision"] for m in results)


def test_a_robot_in_a_scene_drives_as_it_would_alone():
    scenario = parse_scenario(example_path("two_robots").read_bytes(), "two_robots.xml")
    scene = Scene(scenario)
    scene.reset(seed=0)
    env = LineFollowEnv(route=scenario, action_mode="manoeuvre5")  # the first robot, "lead"
    obs, _ = env.reset(seed=0)
    controller = ManoeuvreController(5)
    duties = env._actions.duties
    for _ in range(300):
        action = controller.act(obs)
        obs, *_ = env.step(action)
        other = scene.scenario.robots[1].params.manoeuvres.cruise_duty
        scene.step(np.array([duties[action], [other, other]]))
        assert np.array_equal(scene.poses[0], env.sim.pose[0])


def test_identical_robots_share_one_simulator():
    text = scene_text('<robot name="a"><start progress_m="10"/></robot><robot name="b"><start progress_m="0"/></robot>')
    scene = Scene(parse_scenario(text))
    assert len(scene.groups) == 1 and scene.groups[0][0].num_robots == 2


def test_obstacle_on_the_route_ends_the_episode_with_a_collision():
    cone = '<circle name="cone" x_m="4" y_m="0" radius_m="0.3"/>'
    text = scene_text('<robot name="a"><start progress_m="0"/></robot>', cone)
    scene = Scene(parse_scenario(text))
    results = scene.run_controllers(5)
    metrics = results[0]
    assert metrics["collision"] and metrics["collided_with"] == "cone" and not metrics["completed"]
    # The front of the body (offset + wheel radius ahead of the axle) met the cone's edge at x = 3.7.
    front = scene.poses[0, 0] + scene.scenario.robots[0].body.length_m - scene.scenario.robots[0].body.rear_m
    assert 3.7 <= front <= 3.7 + 0.6 * 0.02 + 1e-9
    assert scene.done[0] and scene.collision[0]


def test_robot_collision_and_ghost_mode():
    robots = '<robot name="ahead"><start progress_m="5"/></robot><robot name="behind"><start progress_m="0"/></robot>'
    for collisions, expect in (('robots="true"', True), ('robots="false"', False)):
        scene = Scene(parse_scenario(scene_text(robots, collisions=collisions)))
        scene.reset()
        hit = np.zeros(2, dtype=bool)
        for _ in range(1000):
            step = scene.step(np.array([[0.0, 0.0], [0.6, 0.6]]))  # "ahead" stops; "behind" drives on
            hit |= step["collision"]
            if step["terminated"].all() or scene.done.all():
                break
        assert hit.all() == expect
        if expect:
            assert scene.collided_with == ["behind", "ahead"]
            assert scene.episode_metrics(1)["collision"]


def test_drive_reports_a_collision_as_how_the_episode_ended():
    """The core's drive loop steps a Scene like a simulator; a cone ends "a", the other completes."""
    cone = '<circle name="cone" x_m="4" y_m="0" radius_m="0.3"/>'
    robots = '<robot name="a"><start progress_m="0"/></robot><robot name="b"><start progress_m="20"/></robot>'
    scene = Scene(parse_scenario(scene_text(robots, cone)))
    scene.reset()
    duties = manoeuvre_duties(scene.scenario.robots[0].params.manoeuvres, 5)
    run = drive(scene, BatchManoeuvreController(2, 5, duties), record=("progress_m",))
    assert run.cause.tolist() == ["collision", "completed"]
    assert scene.collided_with == ["cone", ""]
    assert run.recorded["progress_m"][1] == pytest.approx(30.0)
    assert run.steps[0] == scene.episode_metrics(0)["steps"] and run.steps[1] == scene.episode_metrics(1)["steps"]


def test_step_validates_duties():
    scene = Scene(str(example_path("two_robots")))
    scene.reset()
    with pytest.raises(ValueError, match="shape"):
        scene.step(np.zeros((3, 2)))
    with pytest.raises(ValueError):
        scene.step(np.array([[np.nan, 0.0], [0.0, 0.0]]))


def test_view_scenario_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    from linefollow_experiments.view_scenario import main

    out = tmp_path / "two.png"
    assert main(["two_robots", "--out", str(out), "--dpi", "40"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
