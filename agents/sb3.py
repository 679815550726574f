"""stable-baselines3 adapter: the native vector env as an SB3 ``VecEnv`` (needs the ``[train]`` extra).

SB3 expects auto-reset in the same step with the final observation in
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` on time-outs, which is
Gymnasium's ``AutoresetMode.SAME_STEP``; the adapter builds its vector env in that mode.

Episode statistics: by default the adapter reports each finished episode as SB3's ``VecMonitor``
does (``infos[i]["episode"] = {"r": return, "l": length, "t": seconds since the adapter was
built}``, the return summed in float32 as ``VecMonitor`` sums it), so ``PPO(..., verbose=1)`` logs
``ep_rew_mean`` / ``ep_len_mean`` and ``evaluate_policy`` reads the true episode returns without
a warning. ``monitor=False`` turns this off (to wrap the adapter in a ``VecMonitor`` of your own,
e.g. one writing a CSV, or after reward shaping as training does).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from linefollow_env.infos import INFO_KEYS
from linefollow_env.vector import LineFollowVectorEnv


class LineFollowSB3VecEnv(VecEnv):
    """N robots stepped in one batched call, seen by SB3 as a ``VecEnv``.

    ``full_info=False`` (the default, fast) gives each env's info only what SB3 reads at an
    episode's end (``terminal_observation``, ``TimeLimit.truncated``, ``is_success``,
    ``episode_metrics``); ``full_info=True`` gives every step's full info, exactly as a
    ``DummyVecEnv`` of single envs would (the tests hold it so). ``monitor=True`` (the default)
    adds ``VecMonitor``'s ``episode`` statistics at each episode's end (see the module docstring).
    """

    def __init__(self, num_envs: int = 1, full_info: bool = False, monitor: bool = True, **env_kwargs: Any) -> None:
        env_kwargs = {**env_kwargs, "autoreset_mode": AutoresetMode.SAME_STEP}
        self.venv = LineFollowVectorEnv(num_envs=num_envs, **env_kwargs)
        self.full_info = full_info
        self.monitor = monitor
        self.render_mode = self.venv.render_mode
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.t_start = time.time()
        self.episode_returns = np.zeros(num_envs, dtype=np.float32)
        self.episode_lengths = np.zeros(num_envs, dtype=np.int32)

    def reset(self) -> Any:
        self.episode_returns[:] = 0
        self.episode_lengths[:] = 0
        seeds = list(self._seeds)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        # ``set_options`` may give each env its own: one reset per distinct options, of their envs.
        groups: dict[str, list[int]] = {}
        for i, options in enumerate(self._options):
            groups.setdefault(repr(sorted((options or {}).items())), []).append(i)
        for envs in groups.values():
            options = dict(self._options[envs[0]] or {})
            if len(groups) > 1:
                mask = np.zeros(self.num_envs, dtype=bool)
                mask[envs] = True
                options["reset_mask"] = mask
            observations, infos = self.venv.reset(seed=seeds, options=options or None)
            if self.full_info:
                for i in envs:
                    self.reset_infos[i] = self._env_info(infos, i)
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called before step_async()")
        observations, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        rewards = rewards.astype(np.float32)
        dones = terminated | truncated
        if self.monitor:
            self.episode_returns += rewards
            self.episode_lengths += 1
        env_infos: list[dict[str, Any]] = []
        final = infos.get("final_info", {})
        for i in range(self.num_envs):
            if dones[i]:
                info = self._env_info(final, i) if self.full_info else self._episode_end(final, i)
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                info["terminal_observation"] = infos["final_obs"][i]
                if self.full_info:
                    self.reset_infos[i] = self._env_info(infos, i)
                if self.monitor:
                    info["episode"] = {
                        "r": self.episode_returns[i],
                        "l": self.episode_lengths[i],
                        "t": round(time.time() - self.t_start, 6),
                    }
                    self.episode_returns[i] = 0
                    self.episode_lengths[i] = 0
            elif self.full_info:
                info = self._env_info(infos, i)
                info["TimeLimit.truncated"] = False
            else:
                info = {}
            env_infos.append(info)
        return observations, rewards, dones, env_infos

    @staticmethod
    def _env_info(infos: dict[str, Any], index: int) -> dict[str, Any]:
        info = {key: infos[key][index].item() for key in INFO_KEYS if key in infos}
        info.update(LineFollowSB3VecEnv._episode_end(infos, index))
        return info

    @staticmethod
    def _episode_end(infos: dict[str, Any], index: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if infos.get("_is_success", np.zeros(index + 1, dtype=bool))[index]:
            out["is_success"] = bool(infos["is_success"][index])
            metrics = infos["episode_metrics"]
            out["episode_metrics"] = {k: v[index].item() for k, v in metrics.items() if not k.startswith("_")}
        return out

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        # The envs are rows of one vector env, not objects of their own: the method runs once on
        # it (N calls of a method that changes state would apply it N times), its result per index.
        indices = list(self._get_indices(indices))
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in indices]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        # With ``monitor`` each env reports its episodes as a Monitor-wrapped env would
        # (``evaluate_policy`` then reads ``info["episode"]``).
        wrapped = self.monitor and issubclass(wrapper_class, Monitor)
        return [wrapped for _ in self._get_indices(indices)]
