"""Several robots of one scenario as a PettingZoo ``ParallelEnv`` (needs the ``[multi]`` extra).

A scenario with k robots (``<robot>`` elements, e.g. ``routes/two_robots.xml``) becomes agents
``robot_0 .. robot_{k-1}`` in file order, all acting at once every 20 ms. Each agent has the
single env's spaces for its own robot (``action_mode`` / ``observation_mode`` as in
:class:`~linefollow_env.env.LineFollowEnv`; a robot with another manoeuvre table decodes the same
indices into its own duties), its own reward, termination, truncation and info. The engine is
:class:`~linefollow_env.scene.Scene`: robots of equal parameters share one batched simulator,
and each robot behaves exactly as it would alone in a single env on the same route from the same
start, until it touches something.

Infos carry the single env's per-step keys, the robot's ``name`` from the file and
``collision`` (bool); on a collision also ``collided_with`` (an obstacle's or another robot's
name); at the agent's last step ``is_success`` and ``episode_metrics`` (with ``collision`` and
``collided_with``; a metric without a value, ``time_to_complete_s`` of an episode that did not
complete, is None where the single env has NaN). An agent whose episode ended leaves ``agents``
(PettingZoo's convention); with collisions on, it stays where it stopped as an obstacle to the
others unless it completed the route. There is no rendering (``render_mode=None`` only).

This module is not imported by ``linefollow_env/__init__``: PettingZoo is an optional extra.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

try:
    from pettingzoo import ParallelEnv
except ModuleNotFoundError as error:  # pragma: no cover - exercised without the extra only
    raise ModuleNotFoundError(
        "linefollow_env.multiagent needs PettingZoo (the [multi] extra): pip install 'linefollow-env[multi]'",
        name="pettingzoo",
    ) from error

from .action_modes import ActionDecoder
from .infos import info_arrays
from .observation_modes import ObservationBuilder
from .parameters import EpisodeParams, coerce_params
from .scenario import Scenario, resolve_scenario
from .scene import Scene

#: The shipped example with several robots, the default scenario.
DEFAULT_SCENARIO = "two_robots"
AGENT_PREFIX = "robot_"


def agent_name(index: int) -> str:
    """The PettingZoo agent id of the scenario's robot ``index`` (file order)."""
    return f"{AGENT_PREFIX}{index}"


class LineFollowParallelEnv(ParallelEnv):
    """All robots of a scenario stepped together; see the module docstring.

    ``LineFollowParallelEnv(scenario="two_robots", action_mode="manoeuvre5",
    observation_mode="reading", episode=None, render_mode=None)``: ``scenario`` is a shipped
    example's name (``"two_robots"``, ``"route1"`` ..), a path to a scenario file or a
    :class:`~linefollow_env.scenario.Scenario`. ``reset(seed=...)`` seeds the sensor noise (the
    only randomness: the dynamics are deterministic): agent i's is its single env's with seed
    ``seed + i``; later resets without a seed continue from those generators.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "linefollow_parallel_v0",
        "render_modes": [],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | Path | Scenario = DEFAULT_SCENARIO,
        action_mode: str = "manoeuvre5",
        observation_mode: str = "reading",
        episode: EpisodeParams | dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r} is invalid: the parallel env does not render (use None)")
        self.render_mode = render_mode
        self.scene = Scene(resolve_scenario(scenario), coerce_params(EpisodeParams, episode, "episode"))
        robots = self.scene.scenario.robots
        self.possible_agents = [agent_name(i) for i in range(len(robots))]
        self.agents: list[str] = []
        self.action_mode = action_mode
        self.observation_mode = observation_mode
        pairs = list(zip(self.possible_agents, robots, strict=True))
        self._decoders = {a: ActionDecoder(action_mode, r.params) for a, r in pairs}
        self._observers = {a: ObservationBuilder(observation_mode, r.params) for a, r in pairs}
        self.observation_spaces = {a: builder.space for a, builder in self._observers.items()}
        self.action_spaces = {a: decoder.space for a, decoder in self._decoders.items()}
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._omega = np.zeros(len(robots))

    # PettingZoo requires the very same space object on every call: the dicts hold one per agent.
    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"agent {agent!r} is unknown: expected one of {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Every robot to its start (``options`` are accepted and ignored: starts come from the file;
        PettingZoo's API test asks that any be accepted)."""
        self.scene.reset(seed)  # robot i's noise seeded seed + i, as its single env; unseeded: it goes on
        self.agents = list(self.possible_agents)
        self._omega[:] = 0.0
        collision = np.zeros(len(self.possible_agents), dtype=bool)
        return self._observations(self.agents), self._infos(self.agents, collision)

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]:
        """One step of every live agent; ``actions`` must name each live agent exactly once."""
        if not self.agents and not self.scene.started:
            raise ResetNeeded("step() called before reset(): call reset() to place the agents")
        unknown = sorted(set(actions) - set(self.agents))
        if unknown:
            raise ValueError(f"actions for {unknown}, which are not live agents: live agents are {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {missing}: every live agent acts every step")
        duties = np.zeros((len(self.possible_agents), 2))
        for agent in self.agents:
            try:
                duties[self._index[agent]] = self._decoders[agent].decode_one(actions[agent])[0]
            except ValueError as exc:  # the decoder knows one action, not whose it is
                raise ValueError(f"{agent}: {exc}") from None
        result = self.scene.step(duties)
        self._omega = result["omega"]
        live = self.agents
        rewards = {a: float(result["reward"][self._index[a]]) for a in live}
        terminations = {a: bool(result["terminated"][self._index[a]]) for a in live}
        truncations = {a: bool(result["truncated"][self._index[a]]) for a in live}
        observations = self._observations(live)
        infos = self._infos(live, result["collision"])
        for agent in live:
            if terminations[agent] or truncations[agent]:
                index = self._index[agent]
                infos[agent]["is_success"] = bool(result["completed"][index])
                metrics = self.scene.episode_metrics(index)
                metrics.pop("name")
                infos[agent]["episode_metrics"] = {k: _none_if_nan(v) for k, v in metrics.items()}
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        return observations, rewards, terminations, truncations, infos

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None

    # ------------------------------------------------------------------ helpers
    def _observations(self, agents: list[str]) -> dict[str, Any]:
        out = {}
        for agent in agents:
            sim, row = self.scene.simulator_of(self._index[agent])
            batch = self._observers[agent].batch(sim)
            out[agent] = {k: v[row] for k, v in batch.items()} if isinstance(batch, dict) else _item(batch[row])
        return out

    def _infos(self, agents: list[str], collision: np.ndarray) -> dict[str, dict[str, Any]]:
        out = {}
        for agent in agents:
            index = self._index[agent]
            sim, row = self.scene.simulator_of(index)
            omega = np.zeros(sim.num_robots)
            omega[row] = self._omega[index]
            info = {key: value[row].item() for key, value in info_arrays(sim, omega).items()}
            info["name"] = self.scene.names[index]
            info["collision"] = bool(collision[index])
            if info["collision"]:
                info["collided_with"] = self.scene.collided_with[index]
            out[agent] = info
        return out


def _none_if_nan(value: Any) -> Any:
    """A metric without a value (``time_to_complete_s`` of an episode that did not complete is NaN
    in the single env) as None: NaN != NaN would make two identical episodes' infos differ."""
    return None if isinstance(value, float) and value != value else value


def _item(value: Any) -> Any:
    """A scalar observation (``"index"`` mode) as a Python int, as the single env gives it."""
    return value.item() if np.ndim(value) == 0 else value


def parallel_env(**kwargs: Any) -> LineFollowParallelEnv:
    """PettingZoo's conventional constructor: ``parallel_env(scenario="two_robots", ...)``."""
    return LineFollowParallelEnv(**kwargs)


__all__ = ["AGENT_PREFIX", "DEFAULT_SCENARIO", "LineFollowParallelEnv", "agent_name", "parallel_env"]
