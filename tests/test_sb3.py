"""stable-baselines3: its env checker, the VecEnv adapter (== DummyVecEnv) and a PPO smoke run."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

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


@pytest.mark.parametrize(
    "options",
    [[{"progress": 10.0}, {"progress": 50.0}, None], [{"lateral_offset": 0.05}] * 3],
    ids=["per_env", "shared"],
)
def test_set_options_gives_each_env_its_own_like_dummy_vec_env(options):
    kwargs = {"route": "route3", "randomize": {"sensor_noise_std_max": 0.4}}
    ours = LineFollowSB3VecEnv(3, full_info=True, monitor=False, **kwargs)
    ref = DummyVecEnv([lambda: LineFollowEnv(**kwargs) for _ in range(3)])
    for env in (ours, ref):
        env.seed(2)
        env.set_options(options)
    np.testing.assert_equal(ours.reset(), ref.reset())
    assert ours.reset_infos == ref.reset_infos
    progress = [info["progress"] for info in ours.reset_infos]
    assert len(set(progress)) == (3 if options[0] != options[1] else 1)
    for _ in range(50):  # and the noisy steps after them (each env's noise its own generator's)
        for a, b in zip(ours.step(np.full(3, 5))[:3], ref.step(np.full(3, 5))[:3], strict=True):
            np.testing.assert_equal(a, b)


@pytest.mark.parametrize(("action_mode", "monitor"), [("pwm", False), ("manoeuvre3", False), ("pwm", True)])
def test_adapter_equals_dummy_vec_env(action_mode, monitor):
    """Step for step a DummyVecEnv of single envs; with ``monitor`` (the default) also its VecMonitor's
    episode statistics (all but the wall-clock ``t``)."""
    routes = ["route1", "route3", "route4"]
    ours = LineFollowSB3VecEnv(3, full_info=True, monitor=monitor, route=routes, action_mode=action_mode, episode=SHORT)
    ref = DummyVecEnv([lambda r=r: LineFollowEnv(route=r, action_mode=action_mode, episode=SHORT) for r in routes])
    if monitor:
        ref = VecMonitor(ref)
    ours.seed(5)
    ref.seed(5)
    np.testing.assert_equal(ours.reset(), ref.reset())
    assert ours.reset_infos == (ref.venv if monitor else ref).reset_infos  # VecMonitor does not pass them on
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
                if key == "episode":
                    assert mine[key].pop("t") >= 0 and theirs[key].pop("t") >= 0
                    assert type(mine[key]["r"]) is type(theirs[key]["r"])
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


def test_ppo_verbose_logs_episode_statistics(capsys):
    """With the default ``monitor=True`` SB3's log shows ep_rew_mean / ep_len_mean, from episodes
    whose returns and lengths are the env's own."""
    env = LineFollowSB3VecEnv(4, route="route1", action_mode="pwm", episode=SHORT)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=128, n_epochs=1, seed=0, device="cpu", verbose=1)
    model.learn(total_timesteps=1024)
    out = capsys.readouterr().out
    assert "ep_rew_mean" in out and "ep_len_mean" in out
    episodes = list(model.ep_info_buffer)
    assert episodes
    # SHORT ends Route-1's episodes after 0.02 x its cruise time + 0.5 s at most: a bound on "l".
    limit = LineFollowEnv(route="route1", episode=SHORT).sim.max_steps
    assert all(1 <= e["l"] <= limit for e in episodes)


def test_evaluate_policy_reads_true_returns_without_a_warning():
    env = LineFollowSB3VecEnv(2, route=["route1", "route3"], action_mode="manoeuvre5", episode=SHORT)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rewards, lengths = evaluate_policy(
            model, env, n_eval_episodes=2, deterministic=True, return_episode_rewards=True
        )
    # The same deterministic policy, one single env per route, returns summed by hand.
    expected = []
    for route in ("route1", "route3"):
        single = LineFollowEnv(route=route, action_mode="manoeuvre5", episode=SHORT)
        obs, _ = single.reset()
        total, steps, done = 0.0, 0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = single.step(int(action))
            total, steps, done = total + reward, steps + 1, terminated or truncated
        expected.append((total, steps))
    assert sorted(lengths) == sorted(n for _, n in expected)
    assert sorted(rewards) == pytest.approx(sorted(r for r, _ in expected), rel=1e-5)


def test_monitor_off_for_a_vec_monitor_of_ones_own():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        VecMonitor(LineFollowSB3VecEnv(2, monitor=False))
    with pytest.warns(UserWarning, match="already wrapped with a `Monitor`"):
        VecMonitor(LineFollowSB3VecEnv(2))


def test_env_method_runs_once_on_the_shared_vector_env():
    # The adapter's envs are rows of one vector env: a method that changes state must not run once
    # per index (N calls of env_method("f") on the shared env would apply it N times).
    venv = LineFollowSB3VecEnv(num_envs=3)
    calls = []
    venv.venv.count_call = lambda value: calls.append(value) or value * 2
    assert venv.env_method("count_call", 5) == [10, 10, 10]
    assert calls == [5]
    assert venv.env_method("count_call", 1, indices=[0, 2]) == [2, 2]
    assert calls == [5, 1]
    venv.close()
