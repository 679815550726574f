"""rl-zoo3 out of the box: its hyper-parameter files translate the TOML recipes, its wrappers do
what ``linefollow train`` does, and the documented command trains for a few thousand steps."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("rl_zoo3")
import yaml
from rl_zoo3.utils import get_wrapper_class
from stable_baselines3 import DQN, PPO

import linefollow_env
from linefollow_agents.observations import FeatureObservation, ObservationConfig
from linefollow_agents.train_config import load_config
from linefollow_agents.zoo import ZOO_DIR, ZOO_RECIPES, ActionRepeat, LateralAbsShaping, zoo_file_text


@pytest.mark.parametrize("algo", list(ZOO_RECIPES))
def test_zoo_files_are_the_toml_recipes_translated(algo):
    path = ZOO_DIR / f"{algo}.yml"
    assert path.read_text() == zoo_file_text(algo), f"regenerate with: python -m linefollow_agents.zoo ({path})"
    data = yaml.safe_load(path.read_text())
    assert set(data) <= set(linefollow_env.REGISTERED_IDS)
    for env_id, entry in data.items():
        config = load_config(ZOO_RECIPES[algo][env_id])
        assert config.algo == algo
        assert entry["n_envs"] == config.n_envs and entry["n_timesteps"] == config.total_timesteps
        for key, value in config.algo_kwargs.items():
            if key != "policy_kwargs":
                assert entry[key] == value, key
        assert eval(entry["policy_kwargs"]) == config.algo_kwargs["policy_kwargs"]  # what rl-zoo3 does with it
        assert entry["env_kwargs"]["episode"] == config.episode
        assert entry["env_kwargs"]["randomize"] == config.randomize


@pytest.mark.parametrize(("algo", "env_id"), [(a, e) for a, ids in ZOO_RECIPES.items() for e in ids])
def test_zoo_entries_build_the_recipes_env(algo, env_id):
    """rl-zoo3's own wrapper loading on gym.make(env_id, **env_kwargs): the policy sees the recipe's features."""
    entry = yaml.safe_load((ZOO_DIR / f"{algo}.yml").read_text())[env_id]
    config = load_config(ZOO_RECIPES[algo][env_id])
    env = gym.make(env_id, **entry["env_kwargs"])
    assert env.unwrapped.action_mode == config.action_mode
    assert env.unwrapped.sim.episode == config.episode_params
    wrapped = get_wrapper_class(entry)(env)
    assert wrapped.observation_space.shape == (config.observation.size(config.action_mode),)
    obs, _ = wrapped.reset(seed=0)
    assert obs.shape == wrapped.observation_space.shape and obs.dtype == np.float32
    first_route = env.unwrapped.scenario.route.total_length_m
    wrapped.reset(seed=1)
    assert env.unwrapped.scenario.route.total_length_m != first_route  # route="random": a generated route


def test_action_repeat_and_shaping_wrappers_match_hand_sums():
    def make():
        return gym.make("LineFollowManoeuvre5-v0", route="route3")

    base, wrapped = make(), LateralAbsShaping(ActionRepeat(make(), 3), 50.0)
    base.reset(seed=0)
    wrapped.reset(seed=0)
    actions = [0, 10, 5, 3, 7] * 60
    for action in actions:
        total = 0.0
        for _ in range(3):
            _, reward, terminated, truncated, info = base.step(action)
            total += reward
            if terminated or truncated:
                break
        _, shaped, w_terminated, w_truncated, w_info = wrapped.step(action)
        assert w_info["x"] == info["x"] and (w_terminated, w_truncated) == (terminated, truncated)
        expected = total if terminated or truncated else total - 50.0 * abs(info["lateral_error"])
        assert shaped == pytest.approx(expected, rel=1e-12, abs=1e-12)
        if terminated or truncated:
            break
    with pytest.raises(ValueError, match="repeat"):
        ActionRepeat(make(), 0)
    with pytest.raises(ValueError, match="observation_mode"):
        from linefollow_agents.zoo import Features

        Features(make(), wheel_speeds=True)


def test_features_wrapper_is_the_feature_observation():
    from linefollow_agents.zoo import Features

    kwargs = {"stack": 4, "previous": True, "age": True, "last_action": True}
    ours = Features(gym.make("LineFollowManoeuvre5-v0", route="route3"), **kwargs)
    ref = FeatureObservation(gym.make("LineFollowManoeuvre5-v0", route="route3"), ObservationConfig(**kwargs))
    np.testing.assert_array_equal(ours.reset(seed=0)[0], ref.reset(seed=0)[0])
    for action in [5, 0, 10, 6] * 30:
        mine, theirs = ours.step(action), ref.step(action)
        np.testing.assert_array_equal(mine[0], theirs[0])
        if mine[2] or mine[3]:  # through an episode's end: both start the next alike
            np.testing.assert_array_equal(ours.reset()[0], ref.reset()[0])


@pytest.mark.filterwarnings(r"ignore:`n_steps=\d+` is ignored")  # loading an n-step DQN (as evaluate.py does)
@pytest.mark.parametrize(
    ("algo", "env_id", "extra"),
    [
        ("ppo", "LineFollowPWM-v0", []),
        ("dqn", "LineFollowManoeuvre5-v0", ["-params", "learning_starts:1000"]),  # so that it also trains
    ],
)
def test_the_documented_rl_zoo3_command_trains(tmp_path, algo, env_id, extra):
    """README: python -m rl_zoo3.train --algo ppo --env LineFollowPWM-v0 --gym-packages linefollow_env
    --conf-file agents/hyperparams/rl_zoo3/ppo.yml (a few thousand steps here)."""
    command = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        algo,
        "--env",
        env_id,
        "--gym-packages",
        "linefollow_env",
        "--conf-file",
        str(ZOO_DIR / f"{algo}.yml"),
        "-n",
        "4096",
        "--seed",
        "0",
        "--num-threads",
        "1",
        "--eval-freq",
        "-1",
        "-f",
        str(tmp_path),
        *extra,
    ]
    run = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    run_dir = tmp_path / algo / f"{env_id}_1"
    model = {"ppo": PPO, "dqn": DQN}[algo].load(run_dir / f"{env_id}.zip", device="cpu")
    config = load_config(ZOO_RECIPES[algo][env_id])
    assert model.observation_space.shape == (config.observation.size(config.action_mode),)
    assert model.num_timesteps >= 4096
    # rl-zoo3 records the hyper-parameters it used (an OrderedDict it dumped itself, in this test's folder).
    used = dict(yaml.unsafe_load((run_dir / env_id / "config.yml").read_text()))
    entry = yaml.safe_load((ZOO_DIR / f"{algo}.yml").read_text())[env_id]
    assert used["env_kwargs"] == entry["env_kwargs"] and used["env_wrapper"] == entry["env_wrapper"]
    monitor = (run_dir / "0.monitor.csv").read_text().splitlines()
    assert monitor[1] == "r,l,t,is_success"  # rl-zoo3's Monitor logs the success flag too


def test_the_zoo_module_writes_only_where_it_is_told(tmp_path, capsys):
    from linefollow_agents import zoo

    with pytest.raises(SystemExit) as info:
        zoo.main(["--help"])
    assert info.value.code == 0 and "--out" in capsys.readouterr().out
    assert zoo.main(["--out", str(tmp_path)]) == 0
    for algo in ("ppo", "dqn"):
        assert (tmp_path / f"{algo}.yml").read_text() == (zoo.ZOO_DIR / f"{algo}.yml").read_text()
