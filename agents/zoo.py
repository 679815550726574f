"""rl-zoo3 support: the wrappers its hyper-parameter files name (``env_wrapper``), one per training option.

``agents/hyperparams/rl_zoo3/ppo.yml`` and ``dqn.yml`` translate the shipped TOML recipes
(``agents/hyperparams/*.toml``) into rl-zoo3's format, keyed by the registered env ids::

    python -m rl_zoo3.train --algo ppo --env LineFollowPWM-v0 --gym-packages linefollow_env \\
        --conf-file agents/hyperparams/rl_zoo3/ppo.yml --seed 0 --num-threads 1

What a TOML recipe says and where it goes in the YAML:

=====================  ==================================================================
TOML                   rl-zoo3 YAML
=====================  ==================================================================
``[algo_kwargs]``      the algorithm's keys (``policy_kwargs`` as a ``dict(...)`` string)
``total_timesteps``    ``n_timesteps``; ``n_envs`` as is; ``seed``: ``--seed``
``[episode]``          ``env_kwargs.episode`` (a dict of EpisodeParams fields)
``[randomize]``        ``env_kwargs.randomize``
``[routes]``           ``env_kwargs.route: random`` and ``env_kwargs.route_config``
``[observation]``      ``env_wrapper`` :class:`Features` (and ``observation_mode``)
``[shaping]``          ``env_wrapper`` :class:`LateralAbsShaping`
``action_repeat``      ``env_wrapper`` :class:`ActionRepeat`
=====================  ==================================================================

What rl-zoo3 cannot express, so a zoo run is the same recipe but not the same run:

* **The route sequence.** ``linefollow train`` hands out generated-route seeds 0, 1, 2, ... in
  env order from one counter (and refuses the held-out seeds from 1_000_000); under rl-zoo3
  each env draws a new route at every reset from its own seeded generator (``route="random"``),
  so the routes differ from the shipped run's (they are still never the paper's four).
* **The vector env.** rl-zoo3 steps a ``DummyVecEnv`` of single envs, not the batched
  :class:`~linefollow_agents.sb3.LineFollowSB3VecEnv` (the same dynamics, slower).
* **The evaluation and metadata.** ``linefollow train`` evaluates on the paper's routes and the
  held-out routes and writes the metadata JSON that ``linefollow evaluate`` needs; rl-zoo3
  saves the model and its own ``config.yml``, and its ``EvalCallback`` scores the training
  env's reward on random routes.
* **Which recipe per id.** rl-zoo3 keys a file by env id, so one recipe per id and algorithm:
  ``dqn_manoeuvre5_reading`` (the same actions as ``dqn_manoeuvre5``) sits under
  ``LineFollow-v0`` with ``action_mode: manoeuvre5``; ``dqn_manoeuvre5_gaps`` is
  ``dqn_manoeuvre5``'s entry with ``hold_when_lost`` and ``straight_when_lost_centred`` true in
  its ``Features`` kwargs and the recipe's ``crossing_probability``, ``gap_probability`` and
  ``gap_length_m`` in ``route_config``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .observations import FeatureObservation, ObservationConfig
from .train_config import HYPERPARAMS_DIR, TrainConfig, load_config

#: rl-zoo3 files (``agents/hyperparams/rl_zoo3/<algo>.yml``): env id -> the TOML recipe translated.
ZOO_DIR = HYPERPARAMS_DIR / "rl_zoo3"
ZOO_RECIPES = {
    "ppo": {
        "LineFollowPWM-v0": "ppo_pwm",
        "LineFollowManoeuvre5-v0": "ppo_manoeuvre5",
        "LineFollowManoeuvre3-v0": "ppo_manoeuvre3",
    },
    "dqn": {
        "LineFollowManoeuvre5-v0": "dqn_manoeuvre5",
        "LineFollowManoeuvre3-v0": "dqn_manoeuvre3",
        "LineFollow-v0": "dqn_manoeuvre5_reading",
    },
}
WRAPPERS = "linefollow_agents.zoo"


class Features(FeatureObservation):
    """The ``[observation]`` table of a recipe as keyword arguments (``stack``, ``previous``,
    ``age``, ``age_max``, ``last_action``, ``wheel_speeds``): see :mod:`linefollow_agents.observations`.
    ``wheel_speeds`` needs the env's ``observation_mode: reading+speeds``."""

    def __init__(self, env: gym.Env, **observation: Any) -> None:
        config = ObservationConfig.from_dict(observation)
        if config.wheel_speeds != isinstance(env.observation_space, spaces.Dict):
            raise ValueError(
                f"Features({observation}) needs the env's observation_mode="
                f"{config.env_observation_mode!r}: set env_kwargs.observation_mode"
            )
        super().__init__(env, config)


class LateralAbsShaping(gym.Wrapper):
    """The ``[shaping]`` term ``lateral_abs_weight``: ``- weight |e_y| / 1 m`` per step (training only),
    except on the step that ends an episode, as ``linefollow train`` does."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        if not (isinstance(weight, (int, float)) and np.isfinite(weight) and weight >= 0):
            raise ValueError(f"LateralAbsShaping weight={weight!r} is invalid: expected a finite number >= 0")
        self.weight = float(weight)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        if not (terminated or truncated):
            reward = float(reward) - self.weight * abs(info["lateral_error"])
        return observation, reward, terminated, truncated, info


class ActionRepeat(gym.Wrapper):
    """``action_repeat``: hold each action ``repeat`` env steps (rewards summed; the episode's
    last step ends the repeat), as ``linefollow train``'s ``ActionRepeatVecEnv`` does."""

    def __init__(self, env: gym.Env, repeat: int) -> None:
        super().__init__(env)
        if not isinstance(repeat, int) or isinstance(repeat, bool) or repeat < 1:
            raise ValueError(f"ActionRepeat repeat={repeat!r} is invalid: expected an integer >= 1")
        self.repeat = repeat

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        total = 0.0
        for _ in range(self.repeat):
            observation, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return observation, total, terminated, truncated, info


def zoo_hyperparams(config: TrainConfig) -> dict[str, Any]:
    """One env id's entry of an rl-zoo3 hyper-parameter file, translated from a TOML recipe."""
    if config.curriculum is not None:
        raise ValueError(
            f"{config.source}: rl-zoo3 cannot express a [curriculum] (the env's routes change with the run)"
        )
    algo_kwargs = dict(config.algo_kwargs)
    policy_kwargs = algo_kwargs.pop("policy_kwargs", None)
    entry: dict[str, Any] = {"n_envs": config.n_envs, "n_timesteps": config.total_timesteps, "policy": config.policy}
    entry.update(algo_kwargs)
    if policy_kwargs:  # rl-zoo3 evaluates this string
        entry["policy_kwargs"] = "dict(" + ", ".join(f"{k}={v!r}" for k, v in policy_kwargs.items()) + ")"
    env_kwargs: dict[str, Any] = {
        "route": "random",
        "action_mode": config.action_mode,
        "observation_mode": config.observation.env_observation_mode,
    }
    for key, section in (("episode", config.episode), ("randomize", config.randomize), ("route_config", config.routes)):
        if section:
            env_kwargs[key] = dict(section)
    entry["env_kwargs"] = env_kwargs
    wrappers: list[dict[str, Any]] = []
    if config.shaping.get("lateral_abs_weight"):
        wrappers.append({f"{WRAPPERS}.LateralAbsShaping": {"weight": config.shaping["lateral_abs_weight"]}})
    if config.action_repeat > 1:
        wrappers.append({f"{WRAPPERS}.ActionRepeat": {"repeat": config.action_repeat}})
    default = ObservationConfig().to_dict()
    features = {k: v for k, v in config.observation.to_dict().items() if v != default[k]}
    wrappers.append({f"{WRAPPERS}.Features": features})
    entry["env_wrapper"] = wrappers
    entry["monitor_kwargs"] = "dict(info_keywords=('is_success',))"
    return entry


def zoo_file_text(algo: str) -> str:
    """The text of ``agents/hyperparams/rl_zoo3/<algo>.yml``."""
    import yaml

    header = [
        f"# rl-zoo3 hyper-parameters for {algo.upper()}, keyed by env id. Generated from the TOML recipes by",
        "# `python -m linefollow_agents.zoo` (do not edit by hand: tests hold this file to the recipes).",
        "# Train: python -m rl_zoo3.train --algo " + algo + " --env ENV_ID --gym-packages linefollow_env \\",
        f"#            --conf-file agents/hyperparams/rl_zoo3/{algo}.yml --seed 0 --num-threads 1",
        "# What rl-zoo3 cannot express (the route seed sequence, the batched vector env, the evaluation):",
        "# see the docstring of linefollow_agents.zoo (agents/zoo.py).",
        "",
    ]
    parts = []
    for env_id, recipe in ZOO_RECIPES[algo].items():
        body = yaml.safe_dump({env_id: zoo_hyperparams(load_config(recipe))}, sort_keys=False, width=100)
        parts.append(f"# from agents/hyperparams/{recipe}.toml\n{body}")
    return "\n".join(header) + "\n".join(parts)


def write_zoo_files(out_dir: str | Path = ZOO_DIR) -> list[Path]:
    """Write ``ppo.yml`` and ``dqn.yml`` (the rl-zoo3 translations of the TOML recipes)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for algo in ZOO_RECIPES:
        path = out / f"{algo}.yml"
        path.write_text(zoo_file_text(algo))
        paths.append(path)
    return paths


__all__ = ["ZOO_RECIPES", "ActionRepeat", "Features", "LateralAbsShaping", "write_zoo_files", "zoo_hyperparams"]


def main(argv: list[str] | None = None) -> int:
    """``python -m linefollow_agents.zoo [--out DIR]``: write the rl-zoo3 files (default: the package's)."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m linefollow_agents.zoo", description="write rl-zoo3's ppo.yml and dqn.yml from the TOML recipes"
    )
    parser.add_argument("--out", default=str(ZOO_DIR), help=f"folder to write them into (default: {ZOO_DIR})")
    args = parser.parse_args(argv)
    for written in write_zoo_files(args.out):
        print(f"wrote {written}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
