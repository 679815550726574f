"""The Gymnasium environment: API conformance, spaces, info, determinism, validation, episodes."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.rollout import rollout
from linefollow_env import PAPER_ROUTES

INFO_KEYS = {
    "x",
    "y",
    "theta",
    "v_left",
    "v_right",
    "omega",
    "lateral_error",
    "heading_error",
    "progress",
    "distance",
    "reading",
    "line_lost",
    "pwm_left",
    "pwm_right",
    "route_length",
}
ENV_ID = "linefollow_env:LineFollow-v0"


@pytest.mark.parametrize("mode", ["manoeuvre3", "manoeuvre5", "pwm"])
def test_check_env_passes(mode):
    env = gym.make(ENV_ID, route="route1", action_mode=mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # Allowed explicitly: the checker's note that it cannot test other render modes.
    unexpected = [str(w.message) for w in caught if "render" not in str(w.message).lower()]
    assert unexpected == []
    env.close()


@pytest.mark.parametrize(
    ("mode", "space"),
    [
        ("manoeuvre3", spaces.Discrete(7)),
        ("manoeuvre5", spaces.Discrete(11)),
        ("pwm", spaces.Box(-1.0, 1.0, (2,), np.float32)),
    ],
)
def test_spaces(make_env, mode, space):
    env = make_env(action_mode=mode)
    assert env.action_space == space
    assert env.observation_space == spaces.MultiBinary(8)


def test_invalid_action_mode_is_rejected(make_env):
    with pytest.raises(ValueError, match="manoeuvre7"):
        make_env(action_mode="manoeuvre7")


@pytest.mark.parametrize("route", PAPER_ROUTES)
def test_first_reading_on_each_paper_route_is_centred(make_env, route):
    env = make_env(route=route)
    observation, info = env.reset(seed=0)
    np.testing.assert_array_equal(observation, [0, 0, 0, 1, 1, 0, 0, 0])
    assert observation.dtype == np.int8
    assert env.observation_space.contains(observation)
    assert info["reading"] == 0b00011000
    assert set(info) >= INFO_KEYS


def test_paper_start_headings(make_env):
    # Route-1 starts at 125 deg, Route-3 at 40 deg, Route-4 at 45 deg, Route-2 aligned at 90 deg.
    for route, degrees in (("route1", 125.0), ("route2", 90.0), ("route3", 40.0), ("route4", 45.0)):
        _, info = make_env(route=route).reset()
        assert math.degrees(info["theta"]) == pytest.approx(degrees, abs=1e-9)


def test_observation_is_a_new_array_each_step(make_env):
    env_a, env_b = make_env(), make_env()
    obs_a, _ = env_a.reset(seed=1)
    env_b.reset(seed=1)
    obs_a[:] = 1  # mutate the returned reset observation
    for action in (5, 5, 0, 0, 10):
        obs_a_next, *_ = env_a.step(action)
        obs_b_next, *_ = env_b.step(action)
        np.testing.assert_array_equal(obs_a_next, obs_b_next)
        assert obs_a_next is not obs_a
        obs_a = obs_a_next
        obs_a[:] = 0
    again, *_ = env_a.step(5)
    also, *_ = env_a.step(5)
    assert again is not also


def test_info_keys_every_step_and_is_success_at_the_end(make_env):
    env = make_env(route="route1", action_mode="manoeuvre5")
    _, info = env.reset()
    assert set(info) >= INFO_KEYS
    assert "is_success" not in info
    for _ in range(5):
        _, _, terminated, truncated, info = env.step(5)
        assert set(info) >= INFO_KEYS
        assert not (terminated or truncated)
        assert "is_success" not in info
    assert info["route_length"] == pytest.approx(60.0)
    assert info["line_lost"] == (info["reading"] == 0)


def test_five_manoeuvre_controller_completes_route1(make_env, reference_robot):
    env = make_env(route="route1", action_mode="manoeuvre5", robot=reference_robot)
    controller = ManoeuvreController(5)
    observation, info = env.reset(seed=0)
    controller.reset()
    progress = [info["progress"]]
    terminated = truncated = False
    while not (terminated or truncated):
        observation, _, terminated, truncated, info = env.step(controller.act(observation))
        progress.append(info["progress"])
    assert terminated and not truncated
    assert info["is_success"] is True
    assert info["progress"] == pytest.approx(60.0, abs=1e-6)
    assert info["episode_metrics"]["completed"] is True
    assert info["episode_metrics"]["share_within_0_2m"] == 1.0
    assert np.all(np.diff(progress) > -1e-9)  # progress never runs backwards


def test_rollout_records_the_episode(make_env):
    env = make_env(route="route1", action_mode="manoeuvre3")
    trajectory = rollout(env, ManoeuvreController(3), seed=0, options={"progress": 55.0, "heading_offset": 0.0})
    assert trajectory.metrics["completed"] is True
    assert len(trajectory.trace["x"]) == len(trajectory.actions) + 1 == len(trajectory.rewards) + 1
    assert trajectory.trace["progress"][0] == pytest.approx(55.0)


def test_terminal_info_has_is_success(make_env):
    env = make_env(route="route1", action_mode="manoeuvre5")
    observation, _ = env.reset(options={"progress": 59.0, "heading_offset": 0.0})
    controller = ManoeuvreController(5)
    for _ in range(200):
        observation, reward, terminated, truncated, info = env.step(controller.act(observation))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["is_success"] is True
    assert set(info) >= INFO_KEYS | {"is_success", "episode_metrics"}
    assert reward > 10.0  # completion bonus


@pytest.mark.parametrize(
    ("mode", "action", "left", "right"),
    [
        ("manoeuvre5", 0, 0.2, 1.0),
        ("manoeuvre5", 10, 1.0, 0.2),
        ("manoeuvre3", 0, 0.28, 0.92),
        ("manoeuvre3", 4, 0.68, 0.52),
    ],
)
def test_discrete_actions_reach_their_wheel_speeds_and_turn_rate(make_env, reference_robot, mode, action, left, right):
    """Level -N (action 0) turns left: steady omega = r K (u_r - u_l) / d > 0 (counter-clockwise)."""
    robot = reference_robot
    env = make_env(route="route1", action_mode=mode, robot=robot)
    env.reset()
    for _ in range(150):
        _, _, _, _, info = env.step(action)
    r, k, d = robot.wheel_radius_m, robot.motor.gain_rad_s_per_duty, robot.track_width_m
    assert (info["pwm_left"], info["pwm_right"]) == pytest.approx((left, right), abs=1e-12)
    assert info["v_left"] == pytest.approx(r * k * left, abs=1e-6)
    assert info["v_right"] == pytest.approx(r * k * right, abs=1e-6)
    assert info["omega"] == pytest.approx(r * k * (right - left) / d, abs=1e-5)


def test_determinism_same_seed_same_actions(make_env):
    rng = np.random.default_rng(7)
    actions = rng.integers(0, 11, size=300)
    runs = []
    for _ in range(2):
        env = make_env(route="route3", action_mode="manoeuvre5")
        observation, info = env.reset(seed=123)
        record = [(observation.tobytes(), repr(sorted(info.items())))]
        for action in actions:
            observation, reward, terminated, truncated, info = env.step(int(action))
            record.append((observation.tobytes(), repr(sorted(info.items())), reward, terminated, truncated))
            if terminated or truncated:
                observation, info = env.reset()
                record.append((observation.tobytes(), repr(sorted(info.items()))))
        runs.append(record)
    assert runs[0] == runs[1]


def test_gym_make_in_a_fresh_subprocess():
    code = (
        "import gymnasium as gym; "
        "env = gym.make('linefollow_env:LineFollow-v0', route='route3', action_mode='manoeuvre5'); "
        "obs, info = env.reset(seed=0); print(env.action_space, ''.join(map(str, obs)))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["Discrete(11)", "00011000"]


@pytest.mark.parametrize(
    ("mode", "action", "named"),
    [
        ("manoeuvre5", 11, "11"),
        ("manoeuvre5", -1, "-1"),
        ("manoeuvre3", 7, "7"),
        ("manoeuvre5", 2.0, "2.0"),
        ("manoeuvre5", 2.5, "2.5"),
        ("manoeuvre5", "3", "'3'"),
        ("manoeuvre5", True, "True"),
        ("pwm", np.array([np.nan, 0.5]), "nan"),
        ("pwm", np.array([0.2, np.inf]), "inf"),
        ("pwm", [1.5, 0.0], "1.5"),
        ("pwm", [0.0, -1.01], "-1.01"),
        ("pwm", [0.1, 0.2, 0.3], "(3,)"),
        ("pwm", 0.5, "0.5"),
    ],
)
def test_invalid_actions_raise_value_error_naming_the_value(make_env, mode, action, named):
    env = make_env(action_mode=mode)
    env.reset()
    with pytest.raises(ValueError) as info:
        env.step(action)
    assert named in str(info.value)


def test_boundary_actions_are_accepted(make_env, reference_robot):
    """The extreme actions of each space are taken, and applied as the duties they stand for:
    PWM as given; manoeuvre k as level k - 5 of the reference robot's table (cruise 0.6, deltas
    0.04, 0.10, 0.18, 0.28, 0.40): level -5 is (0.6 - 0.40, 0.6 + 0.40), level -2 (0.6 - 0.10, 0.6 + 0.10)."""
    env = make_env(action_mode="pwm")
    env.reset()
    for action, duties in ((np.array([-1.0, 1.0], dtype=np.float32), (-1.0, 1.0)), ([1.0, -1.0], (1.0, -1.0))):
        info = env.step(action)[4]
        assert (info["pwm_left"], info["pwm_right"]) == duties
    env5 = make_env(action_mode="manoeuvre5", robot=reference_robot)
    env5.reset()
    for action, duties in ((0, (0.2, 1.0)), (np.int64(10), (1.0, 0.2)), (np.array(3), (0.5, 0.7))):
        info = env5.step(action)[4]
        assert (info["pwm_left"], info["pwm_right"]) == pytest.approx(duties, abs=1e-12)


def test_reset_lateral_offset_gives_the_derived_reading(make_env):
    """Array centre 0.1 m left of the line: sensors 4 and 5 (0.05 and 0.15 m right of the centre)
    are 0.05 m either side of it -> 00001100. Pivot "sensors", heading 0: the axle is 0.1 m left too."""
    env = make_env(route="route1")
    observation, info = env.reset(options={"lateral_offset": 0.1, "heading_offset": 0.0})
    np.testing.assert_array_equal(observation, [0, 0, 0, 0, 1, 1, 0, 0])
    assert info["lateral_error"] == pytest.approx(0.1, abs=1e-12)
    assert (info["x"], info["y"]) == pytest.approx((-0.1, 0.0), abs=1e-12)  # left of +y is -x
    observation, info = env.reset(options={"lateral_offset": -0.3, "heading_offset": 0.0})
    np.testing.assert_array_equal(observation, [1, 1, 0, 0, 0, 0, 0, 0])


def test_reset_progress_and_heading_offset(make_env, reference_robot):
    env = make_env(route="route1", robot=reference_robot)
    observation, info = env.reset(options={"progress": 10.0, "heading_offset": 0.0})
    assert info["progress"] == pytest.approx(10.0, abs=1e-12)
    assert (info["x"], info["y"], info["theta"]) == pytest.approx((0.0, 10.0, math.pi / 2), abs=1e-12)
    observation, info = env.reset(options={"progress": 10.0, "heading_offset": 0.2})
    assert info["heading_error"] == pytest.approx(0.2, abs=1e-12)
    np.testing.assert_array_equal(observation, [0, 0, 0, 1, 1, 0, 0, 0])  # centred under the array
    # The array centre stays at y = 10.25; the axle is 0.25 m behind it along the heading.
    assert info["y"] == pytest.approx(10.25 - 0.25 * math.cos(0.2), abs=1e-12)
    # Without options the scenario's start comes back.
    _, info = env.reset()
    assert math.degrees(info["theta"]) == pytest.approx(125.0)


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"progress": -1.0}, "progress"),
        ({"progress": 60.0}, "progress"),
        ({"progress": math.nan}, "progress"),
        ({"lateral_offset": math.inf}, "lateral_offset"),
        ({"heading_offset": "0.1"}, "heading_offset"),
        ({"lateral_offset": None}, "lateral_offset"),
        ({"speed": 1.0}, "speed"),
    ],
)
def test_bad_reset_options_raise(make_env, options, named):
    env = make_env(route="route1")
    with pytest.raises(ValueError, match=named):
        env.reset(options=options)


def test_unknown_render_mode_is_rejected(make_env):
    with pytest.raises(ValueError, match="render_mode='hologram'"):
        make_env(render_mode="hologram")


@pytest.mark.parametrize(("route", "progress"), [("route1", 59.9), ("route3", 19.9), ("route2", 30.0)])
def test_reset_progress_with_zero_heading_offset_is_aligned_at_that_progress(make_env, route, progress):
    """StartPose: the robot is "placed ... at arc length progress_m, aligned with the tangent; it is
    then turned by heading_offset_rad about a pivot". Turning by 0 about any pivot changes nothing,
    so with heading_offset=0 the axle must be on the line at the requested progress, aligned."""
    env = make_env(route=route)
    _, info = env.reset(options={"progress": progress, "lateral_offset": 0.0, "heading_offset": 0.0})
    assert info["progress"] == pytest.approx(progress, abs=1e-9)
    assert info["lateral_error"] == pytest.approx(0.0, abs=1e-9)
    assert info["heading_error"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("spread", [0.0, 0.3, 0.9])
def test_wheel_speeds_stay_inside_the_space_with_randomised_wheel_gains(spread):
    # The motor is a cascade of first-order lags (a positive impulse response), so a wheel's
    # speed never exceeds r K x (its gain factor) x the largest |duty|, 1; the randomisation draws
    # a gain factor up to 1 + spread: the Box bound must hold that (plus its float32 margin).
    from linefollow_env import LineFollowEnv, default_robot

    robot = default_robot()
    motor = robot.motor
    top = robot.wheel_radius_m * motor.gain_rad_s_per_duty * max(motor.gain_left_scale, motor.gain_right_scale)
    randomize = {"motor_gain_spread": spread} if spread else None
    env = LineFollowEnv(action_mode="pwm", observation_mode="reading+speeds", randomize=randomize)
    box = env.observation_space["wheel_speeds"]
    assert box.high[0] == pytest.approx(top * (1.0 + spread) * 1.01)
    fastest = 0.0
    for seed in range(8):
        env.reset(seed=seed)
        for _ in range(100):
            observation, *_ = env.step(np.array([1.0, -1.0], dtype=np.float32))
            assert env.observation_space.contains(observation), (seed, observation["wheel_speeds"])
            fastest = max(fastest, float(np.abs(observation["wheel_speeds"]).max()))
    assert fastest > 0.99 * top * (1.0 + 0.5 * spread), "a draw must drive a wheel near its randomised top speed"


def test_step_needs_a_reset_first_and_after_the_episode_ended():
    from gymnasium.error import ResetNeeded

    from linefollow_env import LineFollowEnv

    env = LineFollowEnv(route="route1")
    with pytest.raises(ResetNeeded, match=r"before reset\(\)"):
        env.step(5)
    env.reset(seed=0)
    steps = 0
    while True:  # hard left: off the route within seconds
        steps += 1
        _, _, terminated, truncated, _ = env.step(0)
        if terminated or truncated:
            break
    assert terminated and steps < 500
    with pytest.raises(ResetNeeded, match="after the episode ended"):
        env.step(5)
    env.reset(seed=0)
    assert env.step(5)[2] is False  # a new episode steps again


def test_vector_env_step_needs_every_env_reset_first():
    from gymnasium.error import ResetNeeded

    from linefollow_env import LineFollowVectorEnv

    vec = LineFollowVectorEnv(3, route="route1")
    with pytest.raises(ResetNeeded, match=r"env\(s\) \[0, 1, 2\]"):
        vec.step(np.full(3, 5))
    vec.reset(seed=0, options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ResetNeeded, match=r"env\(s\) \[1\]"):
        vec.step(np.full(3, 5))
    vec.reset(seed=0, options={"reset_mask": np.array([False, True, False])})
    vec.step(np.full(3, 5))


def test_starts_that_put_the_axle_off_the_route_are_refused():
    # The paper's start turns the robot 35 deg about its array, 0.2 m ahead of the axle: the axle
    # sits 0.2 sin(35 deg) = 0.115 m to the right of the array's lateral offset. An option offset
    # of -0.9 m is inside the 1 m bound, its axle (-1.015 m) is not.
    from linefollow_env import LineFollowEnv
    from linefollow_env.parameters import ParameterError

    env = LineFollowEnv(route="route1")
    offset, heading = env.robot.sensors.offset_m, env.scenario.start.heading_offset_rad
    axle = -0.9 - offset * math.sin(heading)
    assert axle < -1.0
    with pytest.raises(ValueError, match=rf"lateral_offset=-0.9 m .* puts the axle {axle:+.3f} m off the route: exp"):
        env.reset(seed=0, options={"lateral_offset": -0.9})
    _, info = env.reset(seed=0, options={"lateral_offset": -0.8})  # axle -0.915 m: accepted, and on the route
    assert info["lateral_error"] == pytest.approx(-0.8 - offset * math.sin(heading), abs=0.01)
    assert env.step(5)[2] is False
    # A randomised start that can reach beyond the bound is refused when the env is built.
    with pytest.raises(ParameterError, match=r"start_lateral_m=5.0 .* 5\.\d+ m off the route"):
        LineFollowEnv(route="route1", randomize={"start_lateral_m": 5.0})
    # 0.85 m + 0.2 sin(35 deg) = 0.965 m: inside; a heading spread reaching 90 deg swings the axle 0.2 m: 1.05 m.
    LineFollowEnv(route="route1", randomize={"start_lateral_m": 0.85})
    with pytest.raises(ParameterError, match=r"start_heading_rad=1.0 can start the axle 1\.05\d m off"):
        LineFollowEnv(route="route1", randomize={"start_lateral_m": 0.85, "start_heading_rad": 1.0})


@pytest.mark.parametrize("robot", ["x", 5, {}, {"wheel_radius_m": 0.05}, []])
def test_a_robot_that_is_not_robot_params_is_named(robot):
    from linefollow_env import LineFollowEnv, LineFollowVectorEnv
    from linefollow_env.parameters import ParameterError

    for make in (lambda: LineFollowEnv(robot=robot), lambda: LineFollowVectorEnv(2, robot=robot)):
        with pytest.raises(ParameterError, match=r"robot=.* is invalid: expected None .* or a RobotParams"):
            make()


def test_every_shipped_scenario_resolves_by_name_and_an_empty_name_is_refused():
    from linefollow_env.scenario import ScenarioError
    from linefollow_env.scenario.lookup import shipped_scenarios

    names = shipped_scenarios()
    assert {"two_robots", "textured_ground", "route2_gentle"} <= set(names)
    for name in names:
        env = gym.make("LineFollowManoeuvre5-v0", route=name)
        assert env.unwrapped.scenario.name, name
    with pytest.raises(ScenarioError, match=r"'': neither a shipped scenario .*'two_robots'"):
        gym.make("LineFollowManoeuvre5-v0", route="")
    with pytest.raises(ScenarioError, match="is a directory"):
        gym.make("LineFollowManoeuvre5-v0", route=".")


def test_render_fps_is_one_frame_per_step_of_the_scenario(tmp_path):
    from linefollow_env import LineFollowEnv, LineFollowVectorEnv

    path = tmp_path / "fine.xml"
    path.write_text(
        '<scenario name="fine" format_version="2"><simulation time_step_s="0.005"/>'
        '<route><start x_m="0" y_m="0" heading_deg="90"/><straight length_m="20"/></route></scenario>'
    )
    assert LineFollowEnv(route="route1").metadata["render_fps"] == 50
    assert LineFollowEnv(route=str(path)).metadata["render_fps"] == 200
    assert LineFollowVectorEnv(2, route=str(path)).metadata["render_fps"] == 200


def test_a_scenario_start_with_the_axle_off_the_route_is_refused_when_the_env_is_built(tmp_path):
    from linefollow_env import LineFollowEnv, LineFollowVectorEnv

    def scenario(lateral: float, heading_deg: float) -> str:
        path = tmp_path / f"start_{lateral}_{heading_deg}.xml"
        path.write_text(
            '<scenario name="s" format_version="2"><route><start x_m="0" y_m="0" heading_deg="90"/>'
            f'<straight length_m="30"/></route><robot><start lateral_offset_m="{lateral}" '
            f'heading_offset_deg="{heading_deg}"/></robot></scenario>'
        )
        return str(path)

    # 0.95 m beside the line, turned 80 deg right about the array 0.2 m ahead: the axle is 1.15 m off.
    for make in (
        lambda r, e=None: LineFollowEnv(route=r, episode=e),
        lambda r, e=None: LineFollowVectorEnv(2, route=r, episode=e),
    ):
        with pytest.raises(ValueError, match=r"scenario 's''s start lateral_offset=0.95 m .* puts the axle \+1\.1"):
            make(scenario(0.95, -80.0))
        # Inside the 1 m bound, but not a tighter one the env is given.
        make(scenario(0.5, 0.0))
        with pytest.raises(ValueError, match=r"off-route bound \+-0.3 m"):
            make(scenario(0.5, 0.0), {"off_route_lateral_m": 0.3})
