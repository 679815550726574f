"""The "steer" action mode: continuous steering at the hand-coded modes' cruise duty."""

from __future__ import annotations

import json
from importlib import resources

import gymnasium as gym
import numpy as np
import pytest

import linefollow_env  # noqa: F401  (registers the ids)
from linefollow_env import LineFollowEnv, LineFollowVectorEnv
from linefollow_env.action_modes import ActionDecoder
from linefollow_env.parameters import default_robot


def robot_file() -> dict:
    """The calibrated robot as its JSON file states it (not through RobotParams)."""
    text = resources.files("linefollow_env").joinpath("data/robot_default.json").read_text()
    return json.loads(text)["robot"]


def test_steering_duties_keep_the_cruise_duty_and_span_the_hardest_turn():
    data = robot_file()["manoeuvres"]
    cruise, hardest = data["cruise_duty"], data["deltas_5"][-1]
    decoder = ActionDecoder("steer", default_robot())
    steer = np.linspace(-1.0, 1.0, 41)
    duties = decoder.decode_batch(steer.reshape(-1, 1), len(steer))
    np.testing.assert_allclose(duties[:, 0], cruise + steer * hardest, rtol=0, atol=1e-15)
    np.testing.assert_allclose(duties[:, 1], cruise - steer * hardest, rtol=0, atol=1e-15)
    np.testing.assert_allclose(duties.mean(axis=1), cruise, rtol=0, atol=1e-15)
    # A batch of scalars is the same batch.
    np.testing.assert_array_equal(decoder.decode_batch(steer, len(steer)), duties)


def test_full_steering_drives_exactly_as_the_5_modes_hardest_turns():
    """s = -1, 0, +1 are the 5-manoeuvre mode's levels -5, 0, +5: the same trajectory bit for bit."""
    rng = np.random.default_rng(3)
    choices = rng.integers(0, 3, size=400)
    steer = LineFollowEnv(route="route3", action_mode="steer")
    levels = LineFollowEnv(route="route3", action_mode="manoeuvre5")
    steer.reset(seed=2)
    levels.reset(seed=2)
    for choice in choices:
        a = steer.step(np.array([float(choice) - 1.0], dtype=np.float32))
        b = levels.step(int(choice) * 5)
        assert a[1] == b[1]
        assert (a[4]["x"], a[4]["y"], a[4]["theta"]) == (b[4]["x"], b[4]["y"], b[4]["theta"])
        if a[2] or a[3]:
            assert (a[2], a[3]) == (b[2], b[3])
            break


def test_constant_steering_settles_at_the_cruise_speed():
    """Whatever the steering, the wheels' mean speed settles at wheel radius x motor gain x cruise duty."""
    data = robot_file()
    cruise_speed = data["wheel_radius_m"] * data["motor"]["gain_rad_s_per_duty"] * data["manoeuvres"]["cruise_duty"]
    for value in (-0.8, 0.0, 0.3):
        # Off the route is 10 m away: no steering ends the episode within the 2 s.
        far = {"off_route_lateral_m": 10.0}
        env = LineFollowEnv(route="route1", action_mode="steer", observation_mode="reading+speeds", episode=far)
        env.reset(seed=0)
        for _ in range(100):  # 2 s: ten times the motor's slowest time constant
            observation, _, terminated, truncated, _ = env.step([value])
            assert not (terminated or truncated)
        assert float(np.mean(observation["wheel_speeds"])) == pytest.approx(cruise_speed, rel=1e-6)


def test_gym_make_and_vector_env_share_the_mode():
    env = gym.make("LineFollowSteer-v0", route="route1")
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    env.reset(seed=0)
    vec = LineFollowVectorEnv(2, route="route1", action_mode="steer")
    vec.reset(seed=0)
    single = env.step(np.array([0.25], dtype=np.float32))
    batch = vec.step(np.array([[0.25], [0.25]], dtype=np.float32))
    assert single[4]["x"] == batch[4]["x"][0] == batch[4]["x"][1]


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (1.5, "outside the steering range \\[-1, 1\\] of action_mode='steer'"),
        ([float("nan")], "must be finite"),
        ([0.1, 0.2], "a list of shape \\(2,\\)"),
        (True, "got a bool"),
        ("0.5", "got a str"),
        (np.array([[0.1]]), "got shape \\(1, 1\\)"),
        (np.array([1 + 1j]), "dtype complex128"),
    ],
)
def test_invalid_single_steering_names_the_value(action, message):
    env = LineFollowEnv(route="route1", action_mode="steer")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.array([[0.1], [-1.2]]), "env 1\\) is outside the steering range"),
        (np.array([[0.1], [np.inf]]), "env 1\\) is invalid: a steering value must be finite"),
        (np.array([[0.1, 0.1], [0.2, 0.2]]), "shape \\(2, 1\\)"),
        (np.array([0.1, 0.2, 0.3]), "shape \\(2, 1\\)"),
        (np.array([True, False]), "real dtype"),
    ],
)
def test_invalid_batched_steering_names_the_env(actions, message):
    vec = LineFollowVectorEnv(2, route="route1", action_mode="steer")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        vec.step(actions)


def test_keyboard_steering_steps_and_stops_at_full_scale():
    from linefollow_experiments.play import STEER_STEP, initial_action, next_action

    action = initial_action("steer", 0, 0.58)
    assert action.tolist() == [0.0]
    for _ in range(15):
        action = next_action(action, "right", "steer", 0, 0.58)
    assert action.tolist() == [1.0]  # ten steps reach full scale; no further
    action = next_action(action, "left", "steer", 0, 0.58)
    assert action[0] == pytest.approx(1.0 - STEER_STEP)
    assert next_action(action, "up", "steer", 0, 0.58).tolist() == action.tolist()
    assert next_action(action, "down", "steer", 0, 0.58).tolist() == [0.0]


def test_hold_when_lost_repeats_the_executed_command_only_while_the_reading_is_0():
    from linefollow_agents.observations import FeatureBuilder, FeatureObservation, ObservationConfig

    held = ObservationConfig(last_action=True, hold_when_lost=True)
    builder = FeatureBuilder(held, "steer", 3)
    seen = np.zeros((3, 8), dtype=np.int8)
    seen[0, 3] = seen[2, 4] = 1  # robot 1 sees nothing
    builder.reset(seen)
    builder.step(np.array([[0.5], [0.25], [-0.5]], dtype=np.float32), seen)
    out = builder.executed(np.array([[1.0], [-1.0], [0.0]], dtype=np.float32))
    assert out.ravel().tolist() == [1.0, 0.25, 0.0]
    plain = FeatureBuilder(ObservationConfig(last_action=True), "steer", 3)
    actions = np.zeros((3, 1), dtype=np.float32)
    assert plain.executed(actions) is actions
    discrete = FeatureBuilder(held, "manoeuvre5", 3)
    discrete.reset(seen)
    discrete.step(np.array([2, 9, 5]), seen)
    assert discrete.executed(np.array([0, 0, 0])).tolist() == [0, 9, 0]

    # Through a single env: turn off the line, then ask for the opposite turn while it is lost.
    env = FeatureObservation(LineFollowEnv(route="route1", action_mode="steer"), held)
    env.reset(seed=0)
    hard_right = env.unwrapped.sim.duty.copy()
    for _ in range(300):
        features, *_ = env.step(np.array([1.0], dtype=np.float32))
        if not features[:8].any():
            hard_right = env.unwrapped.sim.duty.copy()
            break
    assert not features[:8].any(), "the robot never lost the line"
    env.step(np.array([-1.0], dtype=np.float32))
    np.testing.assert_array_equal(env.unwrapped.sim.duty, hard_right)


def test_snap_at_edge_turns_hardest_toward_an_outermost_sensor_as_the_5_mode_does():
    from linefollow_agents.manoeuvre import ManoeuvreController
    from linefollow_agents.observations import FeatureBuilder, ObservationConfig

    rules = ObservationConfig(snap_at_edge=True)
    readings = np.zeros((4, 8), dtype=np.int8)
    readings[0, 0] = readings[1, 7] = 1  # the leftmost alone; the rightmost alone
    readings[2, 6:] = 1  # two sensors at the edge: the network decides
    for mode, network, expected in (
        ("steer", np.full((4, 1), 0.25, dtype=np.float32), [-1.0, 1.0, 0.25, 0.25]),
        ("manoeuvre5", np.full(4, 6), [0, 10, 6, 6]),
        ("pwm", np.full((4, 2), 0.5, dtype=np.float32), [[0.5, 0.5]] * 4),
    ):
        builder = FeatureBuilder(rules, mode, 4)
        builder.reset(readings)
        assert np.asarray(builder.executed(network)).reshape(4, -1).squeeze().tolist() == expected
    five = ManoeuvreController(5)
    assert [five.act(readings[k]) for k in (0, 1)] == [0, 10]  # the hand-coded mode's hardest turns


def test_the_single_env_wrapper_applies_snap_at_edge_without_hold_when_lost():
    from linefollow_agents.observations import FeatureObservation, ObservationConfig

    env = FeatureObservation(LineFollowEnv(route="route1", action_mode="steer"), ObservationConfig(snap_at_edge=True))
    env.reset(seed=0)
    env.builder.history[0, 0] = 0
    env.builder.history[0, 0, 0] = 1  # the line at the leftmost sensor alone: the hardest left turn
    env.step(np.array([0.25], dtype=np.float32))
    decoder = ActionDecoder("steer", default_robot())
    np.testing.assert_array_equal(env.unwrapped.sim.duty, decoder.steer_duties(np.array([-1.0])))


def test_centred_readings_are_one_run_around_the_middle_pair():
    """By hand: the middle pair (sensors 3, 4), either alone, or a run around them (mean 3..4);
    off-centre runs, two runs and reading 0 are not centred."""
    from linefollow_agents.observations import centred_readings
    from linefollow_env.sensors import unpack_reading

    centred = [0b00011000, 0b00010000, 0b00001000, 0b00111000, 0b00011100, 0b00111100, 0b11111111, 0b01111100]
    not_centred = [0, 0b00110000, 0b00001100, 0b00100000, 0b10000000, 0b01110000, 0b10011001, 0b00100100]
    flags = centred_readings(unpack_reading(np.array(centred + not_centred)))
    assert flags.tolist() == [True] * len(centred) + [False] * len(not_centred)


def test_straight_when_lost_centred_drives_straight_across_a_gap_and_holds_a_corners_turn():
    """Reading 0 after a centred reading: the straight command (steering 0, the middle level), over
    hold_when_lost; after an off-centre one the held command; with the line seen, the network's.
    PWM has no straight command: its output stands."""
    from linefollow_agents.observations import FeatureBuilder, ObservationConfig

    rules = ObservationConfig(last_action=True, hold_when_lost=True, straight_when_lost_centred=True)
    before = np.zeros((3, 8), dtype=np.int8)
    before[0, 3:5] = 1  # centred: then lost (a gap)
    before[1, 0] = 1  # at the left edge: then lost (a corner)
    before[2, 3:5] = 1  # centred, and still seen
    after = before.copy()
    after[:2] = 0
    for mode, sent, network, expected in (
        ("manoeuvre5", np.array([2, 1, 3]), np.array([9, 9, 9]), [5, 1, 9]),
        ("steer", np.full((3, 1), -0.5, dtype=np.float32), np.full((3, 1), 0.75, dtype=np.float32), [0.0, -0.5, 0.75]),
    ):
        builder = FeatureBuilder(rules, mode, 3)
        builder.reset(before)
        builder.step(sent, after)
        assert np.asarray(builder.executed(network)).ravel().tolist() == expected, mode
    without_hold = FeatureBuilder(ObservationConfig(last_action=True, straight_when_lost_centred=True), "manoeuvre5", 3)
    without_hold.reset(before)
    without_hold.step(np.array([2, 1, 3]), after)
    assert without_hold.executed(np.array([9, 9, 9])).tolist() == [5, 9, 9]  # off-centre loss: the network's
    pwm = FeatureBuilder(rules, "pwm", 3)
    pwm.reset(before)
    pwm.step(np.full((3, 2), 0.25, dtype=np.float32), after)
    out = pwm.executed(np.full((3, 2), 0.75, dtype=np.float32))
    assert out.tolist() == [[0.25, 0.25], [0.25, 0.25], [0.75, 0.75]]  # hold only; no straight command in PWM
