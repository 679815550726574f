"""Several robots in one scene: lockstep simulators, per-robot results, collisions."""

from __future__ import annotations

import numpy as np
import pytest

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_env import LineFollowEnv
from linefollow_env.controller import BatchManoeuvreController, drive, manoeuvre_duties
from linefollow_env.parameters import ParameterError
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


def _readings_alone_and_in_scene(tmp_path, robots: str, others: str, ground: str = "") -> tuple:
    """Robot 0's readings over 200 straight steps: in a single env, in a scene of it alone, and in a
    scene beside ``others`` (seed 0 everywhere)."""
    from linefollow_env import LineFollowEnv

    def write(name: str, body: str) -> str:
        text = scene_text(body, collisions='robots="false" objects="false"').replace("</route>", f"</route>{ground}")
        (tmp_path / name).write_text(text)
        return str(tmp_path / name)

    alone, crowd = write("alone.xml", robots), write("crowd.xml", robots + others)
    env = LineFollowEnv(route=alone, action_mode="pwm")
    single = [env.reset(seed=0)[1]["reading"]]
    single += [env.step(np.array([0.58, 0.58], dtype=np.float32))[4]["reading"] for _ in range(200)]
    runs = []
    for path in (alone, crowd):
        scene = Scene(path)
        scene.reset(seed=0)
        count = scene.num_robots
        run = [int(scene.readings[0])]
        run += [int(scene.step(np.full((count, 2), 0.58))["reading"][0]) for _ in range(200)]
        runs.append(run)
    return single, *runs


def test_scene_robots_read_textured_ground_and_their_own_noise_like_single_envs(tmp_path):
    noisy = '<robot name="a"><sensors noise_std="0.3"/><start progress_m="0"/></robot>'
    others = "".join(
        f'<robot name="b{i}"><sensors noise_std="0.3"/><start progress_m="{5 * i}"/></robot>' for i in (1, 2)
    )
    single, alone, crowd = _readings_alone_and_in_scene(tmp_path, noisy, others)
    assert len(set(single)) > 3, "the noise must change the readings"
    assert single == alone == crowd, "each robot's noise is its own (seed + index), whoever is beside it"
    # A bright patch across the line 3-5 m on: every sensor over it reads 'line' (255), as the single env reads it.
    patch = '<ground><rectangle x_m="4" y_m="0" length_m="2" width_m="4" brightness="0.9"/></ground>'
    plain = '<robot name="a"><start progress_m="0"/></robot>'
    single, alone, crowd = _readings_alone_and_in_scene(tmp_path, plain, "", ground=patch)
    assert 255 in single and single == alone


def test_a_scene_steps_only_after_its_reset_and_checks_its_seed():
    from gymnasium.error import ResetNeeded

    scene = Scene(str(example_path("two_robots")))
    with pytest.raises(ResetNeeded, match="before reset"):
        scene.step(np.full((2, 2), 0.5))
    for bad in ("abc", 1.5, -1, True):
        with pytest.raises(ValueError, match=r"seed=.* is invalid: expected None or an integer >= 0"):
            scene.reset(seed=bad)
    with pytest.raises(ParameterError, match="episode"):
        Scene(str(example_path("two_robots")), episode="route1")
