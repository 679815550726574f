"""Several robots in one scenario, stepped in lockstep on the batched simulator.

The paper's configuration file can "create numerous virtual robots to act as testbeds to simulate
more complex transportation scenarios". A :class:`Scene` runs every robot of a
:class:`~linefollow_env.scenario.Scenario`: robots with identical parameters share one
:class:`~linefollow_env.simulator.BatchSimulator` (one numpy call for all of them), robots with
different parameters get one simulator each, and all simulators advance together, step for step.

Robots only see the floor (the line), never each other. With ``<collisions robots="true">`` and/or
``objects="true"`` a robot whose footprint rectangle touches another robot's, or an obstacle,
ends its episode (``terminated`` and ``collision`` True, the off-route penalty). A robot whose
episode has ended stays where it stopped and, with collisions on, is an obstacle to the others,
unless it completed the route: then it has left the scene at the route's end.

Each robot behaves exactly as it would alone in a :class:`~linefollow_env.env.LineFollowEnv` on
the same route with the same start (no collisions): the simulators are the same code.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding

from .collisions import obstacle_hits, rectangles_overlap
from .controller import BatchManoeuvreController, drive, manoeuvre_duties
from .parameters import EpisodeParams, RobotParams, coerce_params, is_natural, shown
from .scenario import Scenario, resolve_scenario
from .simulator import BatchSimulator


class Scene:
    """All robots of a scenario. ``step(duties)`` takes ``(k, 2)`` wheel duties, robot order as in
    the file; per-robot results are arrays of length k.
    """

    def __init__(self, scenario: Scenario | str, episode: EpisodeParams | None = None) -> None:
        self.scenario = resolve_scenario(scenario)
        self.episode = coerce_params(EpisodeParams, episode, "episode") or EpisodeParams()
        robots = self.scenario.robots
        self.num_robots = len(robots)
        self.names = tuple(r.name for r in robots)
        # Group robots of equal parameters: one simulator per group.
        groups: dict[RobotParams, list[int]] = {}
        for index, robot in enumerate(robots):
            groups.setdefault(robot.params, []).append(index)
        self.groups: list[tuple[BatchSimulator, np.ndarray]] = []
        #: For robot i: (group number, row in that group's simulator).
        self.slot = np.zeros((self.num_robots, 2), dtype=np.int64)
        for g, (params, members) in enumerate(groups.items()):
            sim = BatchSimulator(
                self.scenario.route,
                params,
                len(members),
                self.scenario.floor,
                self.episode,
                self.scenario.time_step_s,
                ground=self.scenario.ground,
            )
            self.groups.append((sim, np.array(members)))
            for row, index in enumerate(members):
                self.slot[index] = (g, row)
        self._bodies = [robot.body for robot in robots]
        self.done = np.zeros(self.num_robots, dtype=bool)
        self.collision = np.zeros(self.num_robots, dtype=bool)
        self.completed = np.zeros(self.num_robots, dtype=bool)
        #: What each robot hit ("" when nothing): an obstacle's or another robot's name.
        self.collided_with = [""] * self.num_robots
        self._frozen_pose = np.zeros((self.num_robots, 3))
        self._frozen_reading = np.zeros(self.num_robots, dtype=np.int64)
        self._final_metrics: list[dict[str, Any] | None] = [None] * self.num_robots
        #: Robot i's generator (its sensor noise), made at the first reset: None before it.
        self._rngs: list[np.random.Generator] | None = None

    # ------------------------------------------------------------------ state
    @property
    def started(self) -> bool:
        """Whether the scene was reset (a step before that is refused)."""
        return self._rngs is not None

    def simulator_of(self, index: int) -> tuple[BatchSimulator, int]:
        """Robot ``index``'s simulator and its row there."""
        g, row = self.slot[index]
        return self.groups[int(g)][0], int(row)

    def _gather(self, name: str) -> np.ndarray:
        first = getattr(self.groups[0][0], name)
        out = np.zeros((self.num_robots, *first.shape[1:]), dtype=first.dtype)
        for sim, members in self.groups:
            out[members] = getattr(sim, name)
        return out

    @property
    def poses(self) -> np.ndarray:
        """Axle-midpoint poses ``(k, 3)`` (x, y, theta); robots whose episode ended stay put."""
        pose = self._gather("pose")
        pose[self.done] = self._frozen_pose[self.done]
        return pose

    @property
    def readings(self) -> np.ndarray:
        """Each robot's 8-bit reading ``(k,)`` (sensor 0 = most significant bit)."""
        reading = self._gather("reading")
        reading[self.done] = self._frozen_reading[self.done]
        return reading

    @property
    def reading(self) -> np.ndarray:
        """:attr:`readings` under the name :class:`BatchSimulator` uses (so that
        :func:`~linefollow_env.controller.drive` steps either)."""
        return self.readings

    @property
    def progress_m(self) -> np.ndarray:
        return self._gather("progress_m")

    @property
    def lateral_error_m(self) -> np.ndarray:
        """Signed lateral error (m, left positive) of each robot's axle midpoint."""
        return self._gather("lateral_error_m")

    @property
    def max_steps(self) -> int:
        """The longest time limit (steps) of any robot."""
        return max(sim.max_steps for sim, _ in self.groups)

    def footprints(self, poses: np.ndarray | None = None) -> np.ndarray:
        """Oriented body rectangles ``(k, 5)`` (see :mod:`linefollow_env.geometry`)."""
        poses = self.poses if poses is None else poses
        return np.concatenate([body.rectangle(poses[i]) for i, body in enumerate(self._bodies)])

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Every robot to its start. ``seed`` seeds the sensor noise: robot i draws from its own
        generator, seeded ``seed + i`` as Gymnasium seeds a single env (so robot i's noise is what its
        single env reset with that seed draws, whoever else is in the file); without a seed the
        generators go on (fresh ones at the first reset)."""
        if seed is not None and not is_natural(seed):
            raise ValueError(f"seed={shown(seed)} is invalid: expected None or an integer >= 0")
        if seed is not None or self._rngs is None:
            self._rngs = [seeding.np_random(None if seed is None else int(seed) + i)[0] for i in range(self.num_robots)]
        for sim, members in self.groups:
            sim.noise_rngs = [self._rngs[i] for i in members]
            sim.reset(np.arange(len(members)), [self.scenario.robots[i].start for i in members])
        self.done[:] = False
        self.collision[:] = False
        self.completed[:] = False
        self.collided_with = [""] * self.num_robots
        self._final_metrics = [None] * self.num_robots
        return {"reading": self.readings, "pose": self.poses}

    def step(self, duties: np.ndarray) -> dict[str, np.ndarray]:
        """Advance every robot one step under wheel duties ``(k, 2)`` in [-1, 1].

        Returns per-robot arrays ``reward``, ``terminated``, ``truncated``, ``collision``,
        ``completed``, ``off_route``, ``active`` (still running before this step), ``omega`` (this
        step's yaw rate, rad/s) and ``reading``, ``pose``. Robots whose episode already ended are
        not moved and report zeros/False, except ``terminated``/``truncated`` which stay as they ended.
        """
        if self._rngs is None:
            raise ResetNeeded("step() called before reset(): call reset() to place the robots")
        duties = np.asarray(duties, dtype=float)
        if duties.shape != (self.num_robots, 2) or not np.all(np.isfinite(duties)) or np.any(np.abs(duties) > 1):
            raise ValueError(f"duties must be finite, in [-1, 1], of shape ({self.num_robots}, 2); got {duties!r}")
        active = ~self.done
        out = {
            key: np.zeros(self.num_robots, dtype=bool)
            for key in ("terminated", "truncated", "collision", "completed", "off_route")
        }
        reward = np.zeros(self.num_robots)
        omega = np.zeros(self.num_robots)
        for sim, members in self.groups:
            result = sim.step(duties[members])
            reward[members] = result["reward"]
            omega[members] = result["omega"]
            for key in ("terminated", "truncated", "completed", "off_route"):
                out[key][members] = result[key]
        hit = self._collisions(active)
        reward = np.where(hit & ~out["terminated"], reward - self.episode.off_route_penalty, reward)
        out["collision"] = hit
        out["terminated"] |= hit
        out["truncated"] &= ~out["terminated"]
        for key in out:
            out[key] &= active
        reward = np.where(active, reward, 0.0)
        ended = active & (out["terminated"] | out["truncated"])
        for i in np.flatnonzero(ended):
            sim, row = self.simulator_of(int(i))
            self._frozen_pose[i] = sim.pose[row]
            self._frozen_reading[i] = sim.reading[row]
            metrics = sim.episode_metrics(row)
            metrics["collision"] = bool(hit[i])
            metrics["collided_with"] = self.collided_with[i]
            self._final_metrics[i] = metrics
        self.collision |= hit
        self.completed |= out["completed"]
        self.done |= ended
        out_all: dict[str, np.ndarray] = {"reward": reward, **out, "active": active}
        out_all["omega"] = np.where(active, omega, 0.0)
        out_all["reading"] = self.readings
        out_all["pose"] = self.poses
        return out_all

    def _collisions(self, active: np.ndarray) -> np.ndarray:
        """Which active robots touch an obstacle or another robot (when the scenario says so)."""
        hit = np.zeros(self.num_robots, dtype=bool)
        rules = self.scenario.collisions
        if not (rules.objects or rules.robots):
            return hit
        pose = self._gather("pose")
        pose[self.done] = self._frozen_pose[self.done]
        rects = self.footprints(pose)
        if rules.objects and self.scenario.objects:
            touching = obstacle_hits(rects, self.scenario.objects)
            for i in np.flatnonzero(active & touching.any(axis=1)):
                hit[i] = True
                self.collided_with[i] = self.scenario.objects[int(np.argmax(touching[i]))].name
        if rules.robots and self.num_robots > 1:
            touching = rectangles_overlap(rects, rects)
            np.fill_diagonal(touching, False)
            touching[:, self.completed] = False  # finished robots have left the scene
            for i in np.flatnonzero(active & touching.any(axis=1)):
                if not hit[i]:
                    hit[i] = True
                    self.collided_with[i] = self.names[int(np.argmax(touching[i]))]
        return hit

    def episode_metrics(self, index: int) -> dict[str, Any]:
        """Robot ``index``'s episode metrics (as the env reports them) plus ``collision``,
        ``collided_with`` and ``name``; frozen at the step its episode ended."""
        metrics = self._final_metrics[index]
        if metrics is None:
            sim, row = self.simulator_of(index)
            metrics = sim.episode_metrics(row)
            metrics["collision"] = False
            metrics["collided_with"] = ""
        return {"name": self.names[index], **metrics}

    # ------------------------------------------------------------------ controllers
    def run_controllers(self, levels: int = 5, max_steps: int | None = None, seed: int | None = None) -> list[dict]:
        """Reset and drive every robot with the paper's ``levels``-manoeuvre line follower (its
        own manoeuvre table) until all episodes end; returns each robot's :meth:`episode_metrics`."""
        duty_tables = [manoeuvre_duties(r.params.manoeuvres, levels) for r in self.scenario.robots]
        controller = BatchManoeuvreController(self.num_robots, levels, duty_tables)
        self.reset(seed)
        drive(self, controller, max_steps or None)
        return [self.episode_metrics(i) for i in range(self.num_robots)]
