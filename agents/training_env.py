"""The vector envs a training run drives (needs the ``[train]`` extra): a new generated route for
every episode, never a paper route or a held-out one (:class:`RandomRouteVecEnv`), actions held
for a control period (:class:`ActionRepeatVecEnv`), and the whole stack of a run
(:func:`make_training_env`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from linefollow_env.generator import RouteGeneratorConfig, random_route
from linefollow_env.parameters import RobotParams, default_robot
from linefollow_env.scenario import Scenario

from .observations import FeatureVecEnv
from .sb3 import LineFollowSB3VecEnv
from .train_config import HELDOUT_SEED_START, TrainConfig


def generated_route(
    seed: int, config: RouteGeneratorConfig | None = None, robot: RobotParams | None = None
) -> Scenario:
    """The procedurally generated route of ``seed`` (``random:SEED``): same seed, same route."""
    return random_route(np.random.default_rng(int(seed)), config, robot, name=f"random:{int(seed)}")


class RandomRouteVecEnv(LineFollowSB3VecEnv):
    """The SB3 adapter with a new generated route for every episode.

    The route seeds come from one counter starting at ``route_seed_start``, handed out in env
    order at each step's episode ends, so a run's route sequence depends only on its start.
    """

    def __init__(
        self,
        num_envs: int,
        route_config: RouteGeneratorConfig | Callable[[int], RouteGeneratorConfig] | None = None,
        route_seed_start: int = 0,
        robot: RobotParams | None = None,
        lateral_abs_weight: float = 0.0,
        steer_rate_weight: float = 0.0,
        **env_kwargs: Any,
    ) -> None:
        # A callable maps the run's route index (0: its first) to its config: a curriculum.
        self.route_config = route_config
        self.route_seed_start = int(route_seed_start)
        self.lateral_abs_weight = float(lateral_abs_weight)
        self.steer_rate_weight = float(steer_rate_weight)
        self.route_robot = robot or default_robot()
        self.next_route_seed = int(route_seed_start)
        first = [self._new_route() for _ in range(num_envs)]
        # Episode statistics come from the VecMonitor outside (after shaping and action repeat).
        super().__init__(num_envs, route=first, robot=robot, monitor=False, **env_kwargs)
        self.routes_used = num_envs

    def _new_route(self) -> Scenario:
        seed = self.next_route_seed
        if seed >= HELDOUT_SEED_START:
            raise RuntimeError(f"training used every route seed below {HELDOUT_SEED_START}: the held-out seeds begin")
        self.next_route_seed += 1
        config = self.route_config(seed - self.route_seed_start) if callable(self.route_config) else self.route_config
        return generated_route(seed, config, self.route_robot)

    def step_wait(self) -> Any:
        duty_before = self.venv.sim.duty.copy() if self.steer_rate_weight else None
        observations, rewards, dones, infos = super().step_wait()
        # Envs that just ended were reset in this step: their state is the next start's; keep their reward.
        shaped = np.zeros(self.num_envs)
        if self.lateral_abs_weight:
            shaped += self.lateral_abs_weight * np.abs(self.venv.sim.lateral_error_m)
        if duty_before is not None:
            turn_before = duty_before[:, 0] - duty_before[:, 1]
            turn_now = self.venv.sim.duty[:, 0] - self.venv.sim.duty[:, 1]
            shaped += self.steer_rate_weight * ((turn_now - turn_before) / self.route_robot.manoeuvres.cruise_duty) ** 2
        if self.lateral_abs_weight or duty_before is not None:
            rewards = np.where(dones, rewards, rewards - shaped.astype(np.float32)).astype(np.float32)
        done = np.flatnonzero(dones)
        if done.size:
            venv = self.venv
            for i in done:
                scenario = self._new_route()
                venv.scenarios[i] = scenario
                venv.sim.set_route(int(i), scenario.route, scenario.floor)
            self.routes_used += done.size
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[done] = True
            fresh, _ = venv.reset(options={"reset_mask": mask})
            observations = _set_rows(observations, done, fresh)
        return observations, rewards, dones, infos


def _set_rows(observations: Any, rows: np.ndarray, source: Any) -> Any:
    if isinstance(observations, dict):
        for key in observations:
            observations[key][rows] = source[key][rows]
        return observations
    observations[rows] = source[rows]
    return observations


class ActionRepeatVecEnv(VecEnvWrapper):
    """Hold each action for ``repeat`` env steps (a control loop ``repeat`` x 20 ms long).

    Why: at 20 ms one command changes the return so little that a Q-network's error can swamp
    the difference between commands (the "action gap"); holding it a few steps, as Atari agents
    skip frames, makes the choices distinguishable, at the price of coarser control (the shipped
    DQN instead decides every 20 ms and learns from 8-step returns, DQN's ``n_steps``, which
    Route-2's centimetres need). Rewards are summed until an env's episode
    ends; that env's info (terminal observation) is the one of its end. Evaluation holds the
    actions the same way (:class:`linefollow_agents.evaluate.LearnedPolicy`).
    """

    def __init__(self, venv: Any, repeat: int) -> None:
        super().__init__(venv)
        self.repeat = int(repeat)
        self._actions: np.ndarray | None = None

    def reset(self) -> Any:
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> Any:
        n = self.num_envs
        total = np.zeros(n, dtype=np.float32)
        ended = np.zeros(n, dtype=bool)
        out_infos: list[dict[str, Any]] = [{} for _ in range(n)]
        observations: Any = None
        for _ in range(self.repeat):
            self.venv.step_async(self._actions)
            observations, rewards, dones, infos = self.venv.step_wait()
            total += np.where(ended, 0.0, rewards).astype(np.float32)
            for i in np.flatnonzero(dones & ~ended):
                out_infos[i] = infos[i]
            ended |= dones
        return observations, total, ended, out_infos


def make_training_env(config: TrainConfig, robot: RobotParams | None = None) -> Any:
    """The vector env of a training run: generated routes, actions held ``action_repeat`` steps,
    features of ``config.observation``, episode statistics (``VecMonitor``) for the logs."""
    from stable_baselines3.common.vec_env import VecMonitor

    routes = config.route_config_of if config.curriculum is not None else config.generator_config
    venv: Any = RandomRouteVecEnv(
        config.n_envs, routes, config.route_seed_start, robot, **config.shaping, **config.env_kwargs()
    )
    if config.action_repeat > 1:
        venv = ActionRepeatVecEnv(venv, config.action_repeat)
    return VecMonitor(FeatureVecEnv(venv, config.observation, config.action_mode, robot), info_keywords=("is_success",))


__all__ = ["ActionRepeatVecEnv", "RandomRouteVecEnv", "generated_route", "make_training_env"]
