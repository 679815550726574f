"""The Gymnasium environment: one robot on the batched simulator (N = 1)."""

from __future__ import annotations

from operator import itemgetter
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from . import state
from .action_modes import ActionDecoder
from .collisions import Footprint, obstacle_hits
from .generator import RouteGeneratorConfig, random_route
from .infos import INFO_FLOAT_COLUMNS, INFO_FLOAT_KEYS, INFO_KEYS, single_info
from .observation_modes import ObservationBuilder
from .parameters import TIME_STEP_S, EpisodeParams, RobotParams, checked_robot, coerce_params
from .randomization import DomainRandomization
from .rendering import VIEWS, Renderer
from .resets import RANDOM_ROUTE, apply_randomization, check_axle_on_route, check_route_config, start_from_options
from .scenario import Scenario, resolve_scenario
from .simulator import BatchSimulator


class LineFollowEnv(gym.Env):
    """A car-like differential-drive robot following a line with an 8-sensor IR array.

    ## Description

    The virtual lab of Bakirci, "Simulation of Autonomous Driving for a Line-Following Robotic
    Vehicle: Determining the Optimal Manoeuvring Mode" (Elektronika ir Elektrotechnika, 2023):
    each wheel is driven through a third-order electric motor model (PWM duty in, wheel speed
    out, exact zero-order-hold discretisation), the body moves by the paper's midpoint-integrated
    kinematics, eq. (7), every 20 ms, and an array of 8 downward IR sensors 0.25 m ahead of the
    axle thresholds the floor brightness into an 8-bit reading. The robot must follow the line
    of a route (the paper's four, or a scenario file) to its end.

    ## Action Space

    Chosen by ``action_mode``:

    | action_mode  | space                          | meaning                                       |
    |--------------|--------------------------------|-----------------------------------------------|
    | "manoeuvre3" | ``Discrete(7)``                | level k-3 of the 3-manoeuvre mode             |
    | "manoeuvre5" | ``Discrete(11)``               | level k-5 of the 5-manoeuvre mode             |
    | "pwm"        | ``Box(-1, 1, (2,), float32)``  | (left, right) wheel PWM duty                  |
    | "steer"      | ``Box(-1, 1, (1,), float32)``  | steering at cruise: duties cruise +- s x d_max |

    A discrete index k is level ``k - N``: negative levels turn left (counter-clockwise),
    positive right (clockwise), ``N`` drives straight. Level j slows the inner wheel by the
    manoeuvre table's ``deltas[|j|-1]`` below the cruise duty and speeds the outer one up as
    much. An action outside the space, or a NaN, raises ``ValueError`` naming it. Only real
    numbers are actions: Python or numpy integers and floats, never bools, strings, complex
    numbers, objects that merely convert to float, or masked arrays. PWM: a list, tuple or (2,)
    array of real dtype; discrete: an integer (Python, numpy, or a 0-d integer array, as
    Gymnasium's ``Discrete.contains``, which also takes ``True``: this env does not), not a float.
    "steer" is the continuous form of the manoeuvre modes, and holds a learned policy to their
    speed by construction: steering s gives the left wheel ``cruise_duty + s * d_max`` and the
    right one ``cruise_duty - s * d_max``, with ``d_max`` the 5-manoeuvre mode's hardest turn, so
    the mean duty is always the cruise duty (s > 0 turns right, as a positive level). It takes a
    real number, a one-element list or tuple, or a (1,) array.
    For a PWM policy whose outputs are unbounded (a Gaussian), wrap the env in
    ``gymnasium.wrappers.ClipAction`` to clip them into [-1, 1] instead (a NaN still raises);
    SB3 clips by itself before ``step``.

    ## Observation Space

    Chosen by ``observation_mode``; the default is the paper's 8-bit reading. Every step returns
    new arrays, never views of the simulator's state.

    | observation_mode | space                                   | what it is                       |
    |------------------|-----------------------------------------|----------------------------------|
    | "reading"        | ``MultiBinary(8)`` (int8)               | IR bits, sensor 0 (left) = MSB   |
    | "index"          | ``Discrete(256)``                       | the reading as one integer       |
    | "reading+speeds" | ``Dict(reading, wheel_speeds=Box(2,))`` | plus wheel speeds (m/s): encoders |
    | "reading_float"  | ``Box(0, 1, (8,), float32)``            | the IR bits as 0.0 / 1.0 floats  |

    ``[0,0,0,1,1,0,0,0]`` is centred; ``[0,...,0,1]`` means the line is under the rightmost
    sensor (the robot is far left of it). Any of the 256 patterns can occur (large heading
    errors, corners). The reading alone hides the heading; stack frames with Gymnasium's
    ``FrameStackObservation`` to give a policy the history.

    ## Rewards

    Per step: ``ds / (v_cruise dt)`` (about +1 per step driven along the line at cruise speed)
    ``- 0.5 (e_y / 1 m)^2 - 0.5 (1 - cos e_psi) / 2``; +10 on completing the route, -10 on
    leaving it. The weights are :class:`~linefollow_env.parameters.EpisodeParams`; its
    ``progress_cap`` (off by default) caps the progress term, e.g. at 1 so that speed above
    cruise earns nothing (the shipped PPO policy trains so).

    ## Starting State

    The route's start (its scenario file): for the paper's routes the array is centred on the
    line at the start and the robot is turned by the route's heading offset about the array's
    centre, wheels already at cruise speed. ``reset(options=...)`` overrides ``progress`` (m),
    ``lateral_offset`` (m, left positive) and ``heading_offset`` (rad, CCW positive): real
    numbers in [0, route length), within the off-route bound (``EpisodeParams.off_route_lateral_m``)
    and in [-pi, pi]; anything else (or options that are not a dict) raises ``ValueError``.
    The dynamics are deterministic: the seed matters only with ``randomize`` (domain
    randomisation: wheel gain spread, sensor noise and threshold drift, ambient light, line
    brightness, start offsets, drawn from ``self.np_random`` at each reset).

    ## Episode End

    Terminated when the axle midpoint reaches the route's end (``info["is_success"]`` True), or
    leaves the route: ``|e_y| > 1 m`` or the line unseen for more than 3 s. Truncated after
    ``3 x`` the route's length at cruise speed plus 10 s of simulated time (and by the
    registry's ``TimeLimit`` of 30 000 steps, 600 s). A ``TimeLimit`` truncates outside the env,
    which never learns of it: wrap :class:`~linefollow_env.wrappers.EpisodeEndInfo` around it
    (``EpisodeEndInfo(gym.make(..., max_episode_steps=N))``) to end such an episode with
    ``is_success`` and ``episode_metrics`` too. ``step()`` before the first ``reset()``, or after
    the env itself ended the episode, raises Gymnasium's ``ResetNeeded``.

    ## Arguments

    ``gym.make("linefollow_env:LineFollow-v0", route="route1", action_mode="manoeuvre5",
    observation_mode="reading", robot=None, episode=None, randomize=None, render_mode=None,
    view="top", backend="auto")``:

    * ``route``: ``"route1"`` .. ``"route4"``, a path to a scenario XML file, or a
      :class:`~linefollow_env.scenario.Scenario`; ``"random"``: a new generated route at every
      reset, drawn with ``route_config`` (a :class:`~linefollow_env.generator.RouteGeneratorConfig`
      or a preset name, ``"paper"`` (default) or ``"competition"``).
    * ``action_mode``, ``observation_mode``: see above.
    * ``robot``: a :class:`~linefollow_env.parameters.RobotParams` (default: the calibrated robot).
    * ``episode``: :class:`~linefollow_env.parameters.EpisodeParams` (reward weights, end rules),
      or a dict of its fields (as config files and rl-zoo3's ``env_kwargs`` give it).
    * ``randomize``: ``None`` or a dict / :class:`~linefollow_env.randomization.DomainRandomization`.
    * ``backend``: ``"auto"`` (the numba kernel when numba is installed), ``"numpy"`` (the
      reference path) or ``"numba"``; the two are bit-identical.
    * ``render_mode``: ``"rgb_array"`` (headless frames) or ``"human"`` (a window at 50 fps);
      ``view``: ``"top"`` (the observer's top view) or ``"driver"`` (turns with the robot).
      Both need the ``[render]`` extra (pygame-ce).

    Registered ids: ``LineFollow-v0`` and ``LineFollowManoeuvre3-v0``, ``LineFollowManoeuvre5-v0``,
    ``LineFollowPWM-v0`` (the action mode fixed).

    ## Info

    Every step: ``x, y, theta`` (m, m, rad), ``v_left, v_right`` (wheel linear speeds, m/s,
    used in this step's kinematic update), ``omega`` (rad/s, CCW positive), ``lateral_error``
    (m), ``heading_error`` (rad), ``progress`` (m), ``distance`` (m travelled), ``reading``
    (0-255), ``line_lost``, ``pwm_left, pwm_right``, ``route_length`` (m); at the episode's end
    also ``is_success`` and ``episode_metrics``.

    ## Vectorized Environment

    ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds
    :class:`~linefollow_env.vector.LineFollowVectorEnv`: all N robots step in one batched call
    on the same simulator, step-for-step identical to a ``SyncVectorEnv`` of this env, with
    ``autoreset_mode`` ``NEXT_STEP`` or ``SAME_STEP`` and one route per env if wanted.
    ``linefollow_agents.sb3.LineFollowSB3VecEnv`` presents it to stable-baselines3.

    ## Version History

    * v0: initial release. Later added without a version bump, as the default rewards are
      unchanged: ``EpisodeParams.progress_cap`` (off by default), the "steer" action mode
      (``LineFollowSteer-v0``).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": round(1.0 / TIME_STEP_S),
    }

    def __init__(
        self,
        route: str | Path | Scenario = "route1",
        action_mode: str = "manoeuvre5",
        robot: RobotParams | None = None,
        episode: EpisodeParams | dict[str, Any] | None = None,
        render_mode: str | None = None,
        observation_mode: str = "reading",
        view: str = "top",
        randomize: DomainRandomization | dict[str, Any] | None = None,
        route_config: RouteGeneratorConfig | dict[str, Any] | str | None = None,
        backend: str = "auto",
    ) -> None:
        # Dicts too (YAML, JSON, rl-zoo3's env_kwargs): EpisodeParams / RouteGeneratorConfig fields.
        episode = coerce_params(EpisodeParams, episode, "episode")
        robot = checked_robot(robot)
        if not isinstance(route_config, str):  # a preset name is resolved by RouteGeneratorConfig.coerce
            route_config = coerce_params(RouteGeneratorConfig, route_config, "route_config")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r} is invalid: expected None or one of {self.metadata['render_modes']}"
            )
        if view not in VIEWS:
            raise ValueError(f"view={view!r} is invalid: expected one of {list(VIEWS)}")
        self.render_mode = render_mode
        self.view = view
        self._renderer: Any = None
        self._trail: list[tuple[float, float]] = []
        self.route_config = route_config
        self.random_routes = isinstance(route, str) and route == RANDOM_ROUTE
        check_route_config(route, route_config)
        if self.random_routes:
            self.route_config = RouteGeneratorConfig.coerce(route_config)
            # A placeholder until reset() draws the first route from the seeded generator.
            self.scenario = random_route(np.random.default_rng(0), self.route_config, robot)
        else:
            self.scenario = resolve_scenario(route)
        self.robot = robot or self.scenario.robots[0].params
        self.action_mode = action_mode
        self._actions = ActionDecoder(action_mode, self.robot)
        self.randomize = DomainRandomization.coerce(randomize)
        spread = self.randomize.motor_gain_spread if self.randomize is not None else 0.0
        self._observations = ObservationBuilder(observation_mode, self.robot, spread)
        self.levels = self._actions.levels
        scenario = self.scenario
        self.sim = BatchSimulator(
            [scenario.route] if self.random_routes else scenario.route,  # a route slot of its own
            self.robot,
            1,
            scenario.floor,
            episode,
            scenario.time_step_s,
            ground=scenario.ground,
            backend=backend,
        )
        self.action_space = self._actions.space
        self.observation_space = self._observations.space
        if not self.random_routes:
            bound, offset = self.sim.episode.off_route_lateral_m, self.robot.sensors.offset_m
            check_axle_on_route(scenario.start, bound, offset, f"scenario {scenario.name!r}'s start")
        # A frame per simulation step: a video plays in real time whatever the scenario's time step.
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / scenario.time_step_s))}
        self._omega = 0.0
        if self.randomize is not None:
            bound = self.sim.episode.off_route_lateral_m
            self.randomize.check(self.robot, self.scenario.floor, self.scenario.start, bound)
        # Obstacles end the episode only when the scenario enables object collisions.
        self._obstacles = self.scenario.objects if self.scenario.collisions.objects else ()
        self._body = self.scenario.robots[0].footprint or Footprint.default(self.robot)
        #: No episode to step: before the first reset, and once the env ended one (a step would
        #: drive on from a zeroed state or past the end, and ``terminated`` would flip back).
        self._episode_over = True

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self.random_routes:
            self.scenario = random_route(self.np_random, self.route_config, self.robot)
            self.sim.set_route(0, self.scenario.route, self.scenario.floor, self.scenario.ground)
            self.close()  # a renderer draws one route: the next render() builds one for the new route
        bound, offset = self.sim.episode.off_route_lateral_m, self.robot.sensors.offset_m
        start = start_from_options(self.scenario.start, options, self.sim.route, bound, offset)
        self.sim.rng = self.np_random
        start = apply_randomization(self.sim, 0, self.randomize, self.np_random, self.scenario.floor, start)
        self.sim.reset(np.array([0]), start)
        self._episode_over = False
        self._omega = 0.0
        self._trail = [(float(self.sim.pose[0, 0]), float(self.sim.pose[0, 1]))]
        if self.render_mode == "human":
            self.render()
        return self._observations.single(self.sim), single_info(self.sim, self._omega)

    def step(self, action: Any):
        if self._episode_over:
            raise ResetNeeded(_RESET_NEEDED[int(self.sim.steps[0] > 0)])
        reward, omega, terminated, truncated = self.sim.step_one(self._actions.decode_one(action))
        self._omega = omega
        info = self._step_info(omega)
        if self._obstacles:
            touching = obstacle_hits(self._body.rectangle(self.sim.pose[0]), self._obstacles)[0]
            info["collision"] = bool(touching.any())
            if info["collision"]:
                info["collided_with"] = self._obstacles[int(np.argmax(touching))].name
                if not terminated:
                    reward -= self.sim.episode.off_route_penalty
                terminated, truncated = True, False
        if terminated or truncated:
            info.update(self.episode_end_info())
            self._episode_over = True
        if self.render_mode is not None:
            self._trail.append((info["x"], info["y"]))
            if self.render_mode == "human":
                self.render()
        return self._observations.single(self.sim), reward, terminated, truncated, info

    def _step_info(self, omega: float) -> dict[str, Any]:
        """:func:`~linefollow_env.infos.single_info`'s values, read from one row of the packed state
        (one C-level pick of the keys' values: the generator and dict reordering it replaces cost
        ~3 us of a ~15 us step)."""
        reading = self.sim.int_state.item(0, state.READING)
        row = self.sim.float_state[0].tolist()
        row += (omega, reading, reading == 0)
        return dict(zip(INFO_KEYS, _PICK_INFO(row), strict=True))

    def episode_end_info(self) -> dict[str, Any]:
        """The end-of-episode infos, ``is_success`` and ``episode_metrics``, of the episode so far.

        The env adds them when it ends an episode; :class:`~linefollow_env.wrappers.EpisodeEndInfo`
        adds them when a ``TimeLimit`` outside the env truncates it."""
        return {"is_success": bool(self.sim.completed[0]), "episode_metrics": self.sim.episode_metrics(0)}

    def render(self) -> np.ndarray | None:
        """An RGB frame (``rgb_array``), or draw the window (``human``); needs pygame-ce."""
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode: pass render_mode="rgb_array" or "human"')
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.scenario, self.robot, self.render_mode, self.view)
        return self._renderer.draw_robot(self.sim, 0, self._actions, self._omega, self._trail)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        # A pygame renderer holds surfaces and a window: not picklable; it is rebuilt on demand.
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


#: Picks the step info's values, in INFO_KEYS' order, from a row of the float state followed by
#: omega, the reading and line_lost (indices len(FLOATS) .. len(FLOATS) + 2).
_EXTRA = {"omega": len(state.FLOATS), "reading": len(state.FLOATS) + 1, "line_lost": len(state.FLOATS) + 2}
_FLOAT_COLUMN = dict(zip(INFO_FLOAT_KEYS, INFO_FLOAT_COLUMNS.tolist(), strict=True))
#: Why a step is refused: (no step yet: before the first reset, some steps: after the episode's end).
_RESET_NEEDED = (
    "step() called before reset(): call reset() to start an episode",
    "step() called after the episode ended (terminated or truncated): call reset() to start the next one",
)
_PICK_INFO = itemgetter(*(_EXTRA[key] if key in _EXTRA else _FLOAT_COLUMN[key] for key in INFO_KEYS))
