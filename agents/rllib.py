"""The env in Ray's registry, for RLlib users (needs the ``[sweep]`` extra).

RLlib builds its envs by name from an ``env_config`` dict, on every worker of a cluster::

    from ray.rllib.algorithms.ppo import PPOConfig
    from linefollow_agents.rllib import register

    register()                                  # "LineFollow-v0" in ray.tune.registry
    config = PPOConfig().environment("LineFollow-v0", env_config={"route": "random", "action_mode": "pwm"})
    algo = config.build_algo()
    algo.train()

``env_config`` holds the keyword arguments of ``gym.make("LineFollow-v0", ...)``, as plain data
(what crosses a cluster): ``episode`` and ``robot`` may be dicts (:class:`EpisodeParams` fields,
:meth:`RobotParams.from_dict`). The observation is handed to RLlib as a float32 ``Box`` (RLlib's
default models take boxes; the 8-bit reading is 0/1 either way). The core never imports Ray:
this module is the only place the env meets Ray's registry.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from linefollow_env.env import LineFollowEnv
from linefollow_env.parameters import RobotParams, shown

ENV_ID = "LineFollow-v0"


class FloatObservation(gym.ObservationWrapper):
    """The reading (``MultiBinary(8)``) or any flat box observation as a float32 ``Box`` of the same shape."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if isinstance(space, gym.spaces.MultiBinary):
            low, high = np.zeros(space.shape, np.float32), np.ones(space.shape, np.float32)
        elif isinstance(space, gym.spaces.Box):
            low, high = space.low.astype(np.float32), space.high.astype(np.float32)
        else:
            raise ValueError(f"observation space {space} is not supported for RLlib: use observation_mode='reading'")
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32)


def make_env(env_config: Mapping[str, Any] | None = None) -> gym.Env:
    """The env of an ``env_config`` dict (RLlib's ``EnvContext`` is one): ``gym.make`` keyword arguments."""
    if env_config is not None and not isinstance(env_config, Mapping):
        raise ValueError(f"env_config={shown(env_config)} is invalid: expected a dict of gym.make keyword arguments")
    kwargs = dict(env_config or {})
    own = set(inspect.signature(gym.make).parameters) - {"id", "kwargs"}  # max_episode_steps, ...
    known = sorted((set(inspect.signature(LineFollowEnv.__init__).parameters) | own) - {"self"})
    unknown = sorted(str(key) for key in set(kwargs) - set(known))
    if unknown:
        raise ValueError(f"unknown env_config key(s) {unknown}: expected any of {known}")
    # ``episode`` stays a dict: the env coerces it and names a bad key with the valid ones.
    if isinstance(kwargs.get("robot"), Mapping):
        kwargs["robot"] = RobotParams.from_dict(dict(kwargs["robot"]))
    return FloatObservation(gym.make(f"linefollow_env:{ENV_ID}", **kwargs))


def register(name: str = ENV_ID) -> str:
    """Register :func:`make_env` under ``name`` in ``ray.tune.registry`` (RLlib finds envs there); returns ``name``."""
    from ray.tune.registry import register_env

    register_env(name, make_env)
    return name


__all__ = ["ENV_ID", "FloatObservation", "make_env", "register"]
