"""observation_mode="reading_float" (Box(0, 1, (8,), float32)) for float-only tools such as SB3's
VecNormalize, and ClipAction for PWM policies with unbounded outputs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import ClipAction

import linefollow_env  # noqa: F401  (registers the ids)


def test_reading_float_is_the_reading_as_floats_step_for_step():
    ints = gym.make("LineFollowManoeuvre5-v0", route="route3")
    floats = gym.make("LineFollowManoeuvre5-v0", route="route3", observation_mode="reading_float")
    assert floats.observation_space == gym.spaces.Box(0.0, 1.0, (8,), np.float32)
    a, _ = ints.reset(seed=0)
    b, _ = floats.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(500):
        assert b.dtype == np.float32 and b in floats.observation_space
        np.testing.assert_array_equal(b, a.astype(np.float32))
        action = int(rng.integers(11))
        a, ra, ta, tra, _ = ints.step(action)
        b, rb, tb, trb, _ = floats.step(action)
        assert (ra, ta, tra) == (rb, tb, trb)
        if ta or tra:
            a, _ = ints.reset()
            b, _ = floats.reset()


def test_vec_normalize_needs_the_float_mode_and_tracks_the_readings():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from linefollow_agents.sb3 import LineFollowSB3VecEnv

    with pytest.raises(ValueError, match="only supports"):  # MultiBinary refused: why the float mode exists
        VecNormalize(LineFollowSB3VecEnv(2, action_mode="pwm"))
    env = VecNormalize(LineFollowSB3VecEnv(4, route="route1", action_mode="pwm", observation_mode="reading_float"))
    obs = env.reset()
    raw = [env.get_original_obs().copy()]
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, *_ = env.step(rng.uniform(0.4, 0.7, size=(4, 2)).astype(np.float32))
        raw.append(env.get_original_obs().copy())
    raw = np.concatenate(raw)
    # VecNormalize's running mean over every observation it saw: the share of steps each sensor was lit.
    np.testing.assert_allclose(env.obs_rms.mean, raw.mean(axis=0), atol=1e-6)
    expected = np.clip((raw[-4:] - env.obs_rms.mean) / np.sqrt(env.obs_rms.var + env.epsilon), -10, 10)
    np.testing.assert_allclose(obs, expected, rtol=1e-5, atol=1e-5)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(512)
    assert model.num_timesteps >= 512


def test_clip_action_clips_pwm_instead_of_raising():
    env = gym.make("LineFollowPWM-v0", route="route1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside the duty range"):
        env.step(np.array([1.5, 0.5], dtype=np.float32))
    clipped = ClipAction(gym.make("LineFollowPWM-v0", route="route1"))
    clipped.reset(seed=0)
    *_, info = clipped.step(np.array([1.5, -7.0], dtype=np.float32))
    assert (info["pwm_left"], info["pwm_right"]) == (1.0, -1.0)
    with pytest.raises(ValueError, match="finite"):
        clipped.step(np.array([np.nan, 0.0], dtype=np.float32))
