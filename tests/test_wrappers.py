"""Travel logs, observation options, frame stacking, pickling mid-episode, domain randomisation."""

from __future__ import annotations

import csv
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import linefollow_env  # noqa: F401
from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_env import LineFollowEnv
from linefollow_env.infos import INFO_KEYS
from linefollow_env.jsonio import loads_strict
from linefollow_env.parameters import ParameterError
from linefollow_env.wrappers import EpisodeEndInfo, TravelLog, read_travel_log


def drive(env, steps, controller=None, observation=None):
    controller = controller or ManoeuvreController(5)
    infos = []
    for _ in range(steps):
        observation, _, terminated, truncated, info = env.step(controller.act(observation))
        infos.append(info)
        if terminated or truncated:
            break
    return observation, infos


@pytest.mark.parametrize("file_format", ["csv", "parquet"])
def test_travel_log_writes_one_file_per_episode_with_its_metadata(tmp_path, file_format):
    if file_format == "parquet":
        pytest.importorskip("pyarrow")
    env = TravelLog(gym.make("LineFollow-v0", route="route1", max_episode_steps=50), tmp_path, file_format=file_format)
    for seed in (3, 4):
        observation, _ = env.reset(seed=seed)
        _, infos = drive(env, 100, observation=observation)
    env.close()
    assert [p.suffix for p in env.paths] == [f".{file_format}"] * 2
    meta, columns = read_travel_log(env.paths[1])
    assert meta["seed"] == 4 and meta["route"] == "route1" and meta["action_mode"] == "manoeuvre5"
    assert meta["robot"]["track_width_m"] == env.unwrapped.robot.track_width_m
    assert len(columns["x"]) == 51  # the reset row and 50 steps
    # Numbers come back as numbers, in both formats, equal to what the env reported.
    assert columns["x"][-1] == infos[-1]["x"] and type(columns["x"][-1]) is float
    assert columns["reading"][-1] == infos[-1]["reading"] and type(columns["reading"][-1]) is int
    assert columns["line_lost"][-1] is infos[-1]["line_lost"]
    assert columns["action"][0] is None and type(columns["action"][1]) is int
    assert columns["t"][50] == pytest.approx(50 * 0.02, abs=1e-12)


def test_travel_log_csv_is_plain_csv_with_a_sidecar_json(tmp_path):
    env = TravelLog(gym.make("LineFollowPWM-v0", route="route1", max_episode_steps=20), tmp_path)
    assert env.file_format == "csv"  # the default, with or without pyarrow
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.5, 0.4], dtype=np.float32))
    env.close()
    (path,) = env.paths
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "action_left", "action_right", "reward", *INFO_KEYS]  # the header is the first row
    assert len(rows) == 22 and all(len(row) == len(rows[0]) for row in rows)
    assert rows[1][1:3] == ["", ""]  # the reset row: no action yet
    assert float(rows[2][1]) == 0.5 and float(rows[2][2]) == pytest.approx(0.4)
    meta = loads_strict(path.with_suffix(".json").read_text())
    assert meta["action_mode"] == "pwm" and meta["columns"] == rows[0]
    _, columns = read_travel_log(path)
    assert columns["action_left"][1:] == [0.5] * 20 and columns["action_left"][0] is None


def test_time_limit_truncation_still_ends_with_the_episode_infos():
    steps = 37
    bare = gym.make("LineFollow-v0", route="route1", max_episode_steps=steps)
    bare.reset(seed=0)
    for _ in range(steps):
        *_, truncated, info = bare.step(5)
    assert truncated and "episode_metrics" not in info  # what gymnasium's TimeLimit alone gives
    env = EpisodeEndInfo(gym.make("LineFollow-v0", route="route1", max_episode_steps=steps))
    env.reset(seed=0)
    for k in range(1, steps + 1):
        _, _, terminated, truncated, info = env.step(5)
        assert not terminated and truncated == (k == steps)
        assert ("episode_metrics" in info) == (k == steps)
    assert info["is_success"] is False
    assert info["episode_metrics"]["steps"] == steps
    assert info["episode_metrics"]["time_s"] == pytest.approx(steps * 0.02)
    # The same metrics as the env's own record of the episode: nothing recomputed outside it.
    np.testing.assert_equal(info["episode_metrics"], env.unwrapped.sim.episode_metrics(0))  # NaN time_to_complete
    assert not info["episode_metrics"]["completed"]


def test_observation_index_and_dict_modes():
    index_env = LineFollowEnv(route="route1", observation_mode="index")
    observation, _ = index_env.reset(seed=0)
    assert index_env.observation_space == spaces.Discrete(256) and observation == 0b00011000
    dict_env = LineFollowEnv(route="route1", observation_mode="reading+speeds")
    observation, info = dict_env.reset(seed=0)
    assert set(observation) == {"reading", "wheel_speeds"}
    np.testing.assert_array_equal(observation["reading"], [0, 0, 0, 1, 1, 0, 0, 0])
    np.testing.assert_allclose(observation["wheel_speeds"], [info["v_left"], info["v_right"]], rtol=1e-6)
    assert dict_env.observation_space.contains(observation)
    with pytest.raises(ValueError, match="observation_mode='pixels'"):
        LineFollowEnv(observation_mode="pixels")


def test_frame_stacking_with_gymnasiums_wrapper():
    env = gym.wrappers.FrameStackObservation(gym.make("LineFollow-v0", route="route1"), stack_size=4)
    observation, _ = env.reset(seed=0)
    assert observation.shape == (4, 8)
    observation, *_ = env.step(5)
    assert env.observation_space.contains(observation)


def test_env_pickles_mid_episode_and_continues_identically():
    env = LineFollowEnv(route="route3", action_mode="manoeuvre5")
    observation, _ = env.reset(seed=0)
    controller = ManoeuvreController(5)
    observation, _ = drive(env, 500, controller, observation)
    clone = pickle.loads(pickle.dumps(env))
    twin = pickle.loads(pickle.dumps(controller))
    _, original = drive(env, 300, controller, observation)
    _, copied = drive(clone, 300, twin, observation)
    assert original == copied


def test_randomization_is_off_by_default_and_seeded_when_on():
    nominal = LineFollowEnv(route="route1")
    _, base_info = nominal.reset(seed=0)
    spread = {"motor_gain_spread": 0.1, "threshold_drift": 0.05, "start_lateral_m": 0.05, "sensor_noise_std_max": 0.02}
    a, b = LineFollowEnv(route="route1", randomize=spread), LineFollowEnv(route="route1", randomize=spread)
    _, info_a = a.reset(seed=7)
    _, info_b = b.reset(seed=7)
    assert info_a == info_b and info_a["x"] != base_info["x"]
    np.testing.assert_array_equal(a.sim.wheel_gain_scale, b.sim.wheel_gain_scale)
    assert not np.allclose(a.sim.wheel_gain_scale, 1.0)
    assert np.all(np.abs(a.sim.wheel_gain_scale - 1.0) <= 0.1)
    _, info_c = a.reset(seed=8)
    assert info_c["x"] != info_a["x"]
    np.testing.assert_array_equal(nominal.sim.wheel_gain_scale, [[1.0, 1.0]])


@pytest.mark.parametrize(
    ("randomize", "message"),
    [
        ({"ambient_light": 0.3}, "outside brightness"),
        ({"threshold_drift": 0.4}, "could not tell"),
        ({"motor_gain_spread": 1.5}, "motor_gain_spread"),
        ({"start_lateral_m": -0.1}, "start_lateral_m"),
        ({"wind": 1.0}, "unknown randomize"),
    ],
)
def test_invalid_randomization_is_rejected(randomize, message):
    with pytest.raises(ParameterError, match=message):
        LineFollowEnv(randomize=randomize)


@pytest.mark.parametrize("field", ["lateral_weight", "progress_weight", "off_route_penalty", "time_limit_margin_s"])
def test_episode_parameters_reject_nan_and_negative_values(field):
    from linefollow_env import EpisodeParams

    for bad in (float("nan"), -1.0):
        with pytest.raises(ParameterError, match=f"episode.{field}"):
            EpisodeParams(**{field: bad})


def test_the_wrappers_name_an_env_that_is_not_a_line_follower(tmp_path):
    from linefollow_env.wrappers import EpisodeEndInfo, TravelLog

    for wrap in (lambda env: TravelLog(env, tmp_path), EpisodeEndInfo):
        with pytest.raises(TypeError, match="wraps a LineFollowEnv"):
            wrap(gym.make("CartPole-v1"))
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    with pytest.raises(ValueError, match="is a file: expected a folder"):
        TravelLog(gym.make("LineFollow-v0", route="route1"), a_file)
