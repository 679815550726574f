"""Gymnasium's own tools: ``check_environments_match`` between the single env and one sub-env of the
batched vector env, which steps two other robots (other routes, other actions) beside it."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_match import check_environments_match
from gymnasium.vector import AutoresetMode

import linefollow_env

ROUTES = ["route1", "route3", "route4"]
RANDOMIZE = {"start_heading_rad": 0.5, "start_lateral_m": 0.05, "motor_gain_spread": 0.05}


def _none_for_nan(value: Any) -> Any:
    """NaN != NaN: ``time_to_complete_s`` of an episode that did not complete is NaN in both envs."""
    if isinstance(value, dict):
        return {k: _none_for_nan(v) for k, v in value.items()}
    return None if isinstance(value, float) and math.isnan(value) else value


class NanAsNone(gym.Wrapper):
    """Applied to both envs alike, so that data_equivalence can compare infos holding a NaN."""

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return obs, _none_for_nan(info)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, _none_for_nan(info)


class SubEnv(gym.Env):
    """Env ``index`` of a ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` vector env,
    seen as a single env; the other envs get their own random actions every step."""

    def __init__(self, env_id: str, index: int, **kwargs: Any) -> None:
        self.venv = gym.make_vec(
            env_id,
            num_envs=len(ROUTES),
            vectorization_mode="vector_entry_point",
            route=ROUTES,
            autoreset_mode=AutoresetMode.SAME_STEP,
            **kwargs,
        )
        self.index = index
        self.action_space = self.venv.single_action_space
        self.observation_space = self.venv.single_observation_space
        self.render_mode = None
        self._others = self.venv.action_space
        self._others.seed(99)
        self._started = False

    def _obs(self, observations: Any) -> Any:
        if isinstance(observations, dict):
            return {k: v[self.index] for k, v in observations.items()}
        value = observations[self.index]
        return value.item() if np.ndim(value) == 0 else value

    def _info(self, infos: dict[str, Any]) -> dict[str, Any]:
        i = self.index
        scalars = {k: v for k, v in infos.items() if isinstance(v, np.ndarray) and v.dtype != object}
        info = {k: v[i].item() for k, v in scalars.items() if not k.startswith("_") and infos[f"_{k}"][i]}
        if infos.get("_episode_metrics", np.zeros(i + 1, bool))[i]:
            metrics = infos["episode_metrics"]
            info["episode_metrics"] = {k: v[i].item() for k, v in metrics.items() if not k.startswith("_")}
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seeds = [None] * len(ROUTES)
        seeds[self.index] = seed
        mask = np.zeros(len(ROUTES), dtype=bool)
        mask[self.index] = True
        if self._started:  # later resets: env `index` only, the others run on
            options = {**(options or {}), "reset_mask": mask}
        self._started = True
        observations, infos = self.venv.reset(seed=seeds, options=options)
        return self._obs(observations), self._info(infos)

    def step(self, action: Any):
        actions = self._others.sample()
        actions[self.index] = action
        observations, rewards, terminated, truncated, infos = self.venv.step(actions)
        i = self.index
        ended = bool(terminated[i] or truncated[i])  # SAME_STEP: env i's final observation and info
        obs = infos["final_obs"][i] if ended else self._obs(observations)
        info = self._info(infos["final_info"] if ended else infos)
        return obs, float(rewards[i]), bool(terminated[i]), bool(truncated[i]), info


@pytest.mark.parametrize(
    ("env_id", "observation_mode"),
    [
        ("LineFollowPWM-v0", "reading"),
        ("LineFollowManoeuvre5-v0", "reading+speeds"),
        ("LineFollowManoeuvre3-v0", "index"),
        ("LineFollowPWM-v0", "reading_float"),
        ("LineFollowSteer-v0", "reading+speeds"),
    ],
)
def test_check_environments_match_single_env_and_vector_sub_env(env_id, observation_mode):
    kwargs = {"observation_mode": observation_mode, "randomize": RANDOMIZE}
    single = NanAsNone(gym.make(env_id, route=ROUTES[1], **kwargs))
    sub = NanAsNone(SubEnv(env_id, 1, **kwargs))
    # Random actions leave the line within seconds: many episodes, each reset with the seed.
    check_environments_match(single, sub, num_steps=3000, seed=7, info_comparison="equivalence")


def test_the_sub_env_adapter_is_not_trivially_equal():
    """The check can fail: another route's sub-env differs from the single env."""
    single = NanAsNone(gym.make("LineFollowPWM-v0", route=ROUTES[1]))
    sub = NanAsNone(SubEnv("LineFollowPWM-v0", 0))
    with pytest.raises(AssertionError):
        check_environments_match(single, sub, num_steps=50, seed=7)


def test_benchmark_reports_gymnasium_performance_figures():
    """The benchmark's gymnasium.utils.performance figures (a smoke run: no speed is asserted)."""
    from linefollow_experiments.benchmark import SINGLE_IDS, format_results, gymnasium_figures

    figures = gymnasium_figures(0.05)
    assert set(figures) == {"CartPole-v1", *SINGLE_IDS}
    for env_id in SINGLE_IDS:
        value = figures[env_id]
        assert value["benchmark_step_per_s"] > 0 and value["benchmark_init_per_s"] > 0
        ratio = value["benchmark_step_per_s"] / figures["CartPole-v1"]["benchmark_step_per_s"]
        assert value["benchmark_step_ratio"] == pytest.approx(ratio)
    text = format_results(
        {
            "single": {},
            "reset_ms": {},
            "vector": {},
            "bytes_per_robot_16384": 1.0,
            "route_length": {
                "50m": {"robot_steps_per_s": {"median": 1.0}},
                "cost_ratio": 1.0,
                "10km": {"route_length_m": 1e4, "robot_steps_per_s": {"median": 1.0}},
            },
            "gymnasium_performance": {"seconds": 0.05, **figures},
        }
    )
    assert "benchmark_step" in text and "benchmark_init" in text and "LineFollowPWM-v0" in text


def test_episode_and_route_config_take_dicts_from_config_files():
    """YAML/JSON/rl-zoo3 env_kwargs: plain dicts of EpisodeParams / RouteGeneratorConfig fields."""
    from linefollow_env import EpisodeParams, RouteGeneratorConfig
    from linefollow_env.parameters import ParameterError

    env = gym.make(
        "LineFollow-v0",
        route="random",
        episode={"lateral_weight": 200.0, "progress_cap": 1.0},
        route_config={"corner_probability": 0.4, "corner_angle_deg": [45.0, 90.0]},
    )
    assert env.unwrapped.sim.episode == EpisodeParams(lateral_weight=200.0, progress_cap=1.0)
    assert env.unwrapped.route_config == RouteGeneratorConfig(corner_probability=0.4, corner_angle_deg=(45.0, 90.0))
    with pytest.raises(ParameterError, match=r"unknown episode key\(s\) 'lateral_weigth'"):
        gym.make("LineFollow-v0", episode={"lateral_weigth": 1.0})
    with pytest.raises(ParameterError, match="route_config=3 is invalid"):
        gym.make("LineFollow-v0", route="random", route_config=3)
    with pytest.raises(ParameterError, match=r"episode\.lateral_weight"):
        linefollow_env.LineFollowVectorEnv(2, episode={"lateral_weight": -1.0})
