"""stable-baselines3: its env checker, the VecEnv adapter (== DummyVecEnv) and a PPO smoke run."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import linefollow_env
from linefollow_agents.sb3 import LineFollowSB3VecEnv
from linefollow_env import LineFollowEnv
from linefollow_env.parameters import EpisodeParams

SHORT = EpisodeParams(time_limit_factor=0.02, time_limit_margin_s=0.5, line_lost_timeout_s=0.4)


@pytest.mark.parametrize("env_id", list(linefollow_env.REGISTERED_IDS))
@pytest.mark.parametrize("observation_mode", linefollow_env.OBSERVATION_MODES)
def test_sb3_check_env_passes_without_warnings(env_id, observation_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id, observation_mode=observation_mode), warn=True)


@pytest.mark.parametrize("action_mode", ["pwm", "manoeuvre3"])
def test_adapter_equals_dummy_vec_env(action_mode):
    routes = ["route1", "route3", "route4"]
    ours = LineFollowSB3VecEnv(3, full_info=True, route=routes, action_mode=action_mode, episode=SHORT)
    ref = DummyVecEnv([lambda r=r: LineFollowEnv(route=r, action_mode=action_mode, episode=SHORT) for r in routes])
    ours.seed(5)
    ref.seed(5)
    np.testing.assert_equal(ours.reset(), ref.reset())
    assert ours.reset_infos == ref.reset_infos
    rng = np.random.default_rng(1)
    dones = 0
    for _ in range(300):
        if action_mode == "pwm":
            actions = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        else:
            actions = rng.integers(0, 7, size=3)
        ours_step, ref_step = ours.step(actions), ref.step(actions)
        for a, b in zip(ours_step[:3], ref_step[:3], strict=True):
            np.testing.assert_equal(a, b)
            assert a.dtype == b.dtype
        for mine, theirs in zip(ours_step[3], ref_step[3], strict=True):
            assert set(mine) == set(theirs)
            for key in mine:
                np.testing.assert_equal(mine[key], theirs[key], err_msg=key)
        dones += int(ours_step[2].sum())
    assert dones >= 3


def test_fast_adapter_reports_episode_ends():
    env = LineFollowSB3VecEnv(2, route="route1", episode=SHORT)
    env.reset()
    for _ in range(200):
        _, _, dones, infos = env.step(np.array([5, 10]))
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            assert infos[i]["terminal_observation"].shape == (8,)
            assert "TimeLimit.truncated" in infos[i] and "is_success" in infos[i]
            return
    pytest.fail("no episode ended")


def test_ppo_trains_through_the_adapter():
    env = LineFollowSB3VecEnv(4, route="route1", action_mode="pwm")
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=128, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    action, _ = model.predict(np.zeros((4, 8), dtype=np.int8), deterministic=True)
    assert action.shape == (4, 2)
