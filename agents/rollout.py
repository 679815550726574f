"""Run a controller through an env and keep what it did, step by step."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from linefollow_env.infos import INFO_KEYS
from linefollow_env.parameters import TIME_STEP_S

#: Per-step info keys kept in a trajectory: all of them.
TRACE_KEYS = INFO_KEYS


class Policy(Protocol):
    def reset(self) -> None: ...

    def act(self, observation: Any) -> Any: ...


@dataclass
class Trajectory:
    """Arrays of per-step info (step 0 = the reset state) and the episode's metrics."""

    trace: dict[str, np.ndarray]
    actions: np.ndarray
    metrics: dict[str, Any]
    rewards: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dt_s: float = TIME_STEP_S

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(len(self.trace["x"])) * self.dt_s


def rollout(env: Any, policy: Policy, seed: int | None = 0, options: dict[str, Any] | None = None) -> Trajectory:
    """Run one episode of ``policy`` in ``env`` (a gymnasium env, unwrapped or not)."""
    observation, info = env.reset(seed=seed, options=options)
    policy.reset()
    rows = [info]
    actions, rewards = [], []
    while True:
        action = policy.act(observation)
        observation, reward, terminated, truncated, info = env.step(action)
        rows.append(info)
        actions.append(action)
        rewards.append(reward)
        if terminated or truncated:
            break
    trace = {key: np.array([row[key] for row in rows]) for key in TRACE_KEYS}
    dt_s = env.unwrapped.sim.dt_s
    return Trajectory(trace, np.array(actions), dict(info["episode_metrics"]), np.array(rewards), dt_s)
