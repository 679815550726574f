"""The native vector env: N robots stepped in one batched call on the same core as the single env."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import vector_kernel
from .accelerated import OUT_OMEGA, OUT_REWARD, OUT_TERMINATED, OUT_TRUNCATED, metrics_by_key
from .action_modes import ActionDecoder
from .generator import RouteGeneratorConfig, random_route
from .infos import INFO_FLOAT_KEYS, INFO_KEYS, info_arrays
from .observation_modes import ObservationBuilder
from .parameters import TIME_STEP_S, EpisodeParams, RobotParams, checked_robot, coerce_params, is_natural, shown
from .randomization import DomainRandomization
from .rendering import VIEWS, Renderer
from .resets import (
    RANDOM_ROUTE,
    apply_randomization,
    check_axle_on_route,
    check_options,
    check_route_config,
    start_from_options,
)
from .scenario import Scenario, resolve_scenario
from .simulator import BatchSimulator

RouteSpec = str | Path | Scenario


class LineFollowVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~linefollow_env.env.LineFollowEnv` as one batched simulation.

    Step for step identical to a ``SyncVectorEnv`` of single envs with the same arguments (the
    tests hold it so), but every robot moves in one numpy call. ``route`` is one route for all
    envs or a sequence of ``num_envs`` routes (each env its own). ``autoreset_mode`` is
    Gymnasium's ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP`` (``final_obs`` and
    ``final_info`` in the infos). Infos are dicts of arrays with ``_key`` masks. Env ``i`` is
    seeded with ``seed + i``, as ``SyncVectorEnv`` seeds its envs. ``max_episode_steps`` (set by
    ``gym.make_vec`` from the registry) truncates as Gymnasium's ``TimeLimit`` does. With
    ``randomize``, env i draws its variations and its sensor noise from its own generator, as a
    single env would, so a robot's trajectory never depends on the batch it is in.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": round(1.0 / TIME_STEP_S),
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        route: RouteSpec | Sequence[RouteSpec] = "route1",
        action_mode: str = "manoeuvre5",
        robot: RobotParams | None = None,
        episode: EpisodeParams | dict[str, Any] | None = None,
        render_mode: str | None = None,
        observation_mode: str = "reading",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        view: str = "top",
        max_episode_steps: int | None = None,
        randomize: DomainRandomization | dict[str, Any] | None = None,
        route_config: RouteGeneratorConfig | dict[str, Any] | str | None = None,
        backend: str = "auto",
    ) -> None:
        # Dicts too (YAML, JSON, rl-zoo3's env_kwargs): EpisodeParams / RouteGeneratorConfig fields.
        episode = coerce_params(EpisodeParams, episode, "episode")
        robot = checked_robot(robot)
        if not isinstance(route_config, str):  # a preset name is resolved by RouteGeneratorConfig.coerce
            route_config = coerce_params(RouteGeneratorConfig, route_config, "route_config")
        autoreset_mode = AutoresetMode(autoreset_mode)
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode={autoreset_mode!r} is invalid: expected NEXT_STEP or SAME_STEP")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is invalid: expected None or 'rgb_array'")
        if view not in VIEWS:
            raise ValueError(f"view={view!r} is invalid: expected one of {list(VIEWS)}")
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode}
        self.autoreset_mode = autoreset_mode
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: expected an integer >= 1")
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.view = view
        if max_episode_steps is not None and (not is_natural(max_episode_steps) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps={max_episode_steps!r} is invalid: expected None or an integer >= 1")
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.random_routes = isinstance(route, str) and route == RANDOM_ROUTE
        check_route_config(route, route_config)
        self.route_config = RouteGeneratorConfig.coerce(route_config) if self.random_routes else route_config
        per_env = isinstance(route, (list, tuple)) or self.random_routes
        if isinstance(route, (list, tuple)) and len(route) != self.num_envs:
            raise ValueError(f"got {len(route)} routes for num_envs={self.num_envs}: expected one or one per env")
        if self.random_routes:
            # Placeholders until reset() draws each env's route from its own seeded generator.
            placeholder = random_route(np.random.default_rng(0), self.route_config, robot)
            self.scenarios = [placeholder] * self.num_envs
        elif per_env:
            self.scenarios = [resolve_scenario(spec) for spec in route]
        else:
            self.scenarios = [resolve_scenario(route)]
        if any(s.collisions.objects and s.objects for s in self.scenarios):
            raise ValueError(
                "scenarios with object collisions are not supported by the vector env yet: use LineFollowEnv "
                "(or linefollow_env.Scene for several robots)"
            )
        _check_one_robot_and_time_step(self.scenarios, robot)
        self.robot = robot or self.scenarios[0].robots[0].params
        self.action_mode = action_mode
        self._actions = ActionDecoder(action_mode, self.robot)
        if not self.random_routes:
            for scenario in self.scenarios:
                bound, offset = (episode or EpisodeParams()).off_route_lateral_m, self.robot.sensors.offset_m
                check_axle_on_route(scenario.start, bound, offset, f"scenario {scenario.name!r}'s start")
        self.randomize = DomainRandomization.coerce(randomize)
        spread = self.randomize.motor_gain_spread if self.randomize is not None else 0.0
        self._observations = ObservationBuilder(observation_mode, self.robot, spread)
        first = self.scenarios[0]
        self.sim = BatchSimulator(
            [s.route for s in self.scenarios] if per_env else first.route,
            self.robot,
            self.num_envs,
            [s.floor for s in self.scenarios] if per_env else first.floor,
            episode,
            first.time_step_s,
            ground=[s.ground for s in self.scenarios] if per_env else first.ground,
            backend=backend,
        )
        if self.randomize is not None:
            for scenario in self.scenarios:
                self.randomize.check(self.robot, scenario.floor, scenario.start, self.sim.episode.off_route_lateral_m)
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / first.time_step_s))}
        self.single_action_space = self._actions.space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = self._observations.space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._omega = np.zeros(self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        # Per-env generators are made on first use (randomisation, random routes): most runs need
        # none, and a Generator per env would cost more memory than the robot's whole state.
        self._env_seeds: list[int | None] = [None] * self.num_envs
        self._env_rngs: dict[int, np.random.Generator] = {}
        # Each robot's sensor noise from its env's generator: what its single env draws, in any batch.
        self.sim.noise_rngs = _EnvGenerators(self)
        self._renderers: list[Any] | None = None
        #: The one-call step's reset placements (sim.reset_plan) and the route layout they are of.
        self._plan: tuple[int, tuple[np.ndarray, ...]] | None = None
        #: Envs never reset: a step would drive their zeroed robots.
        self._never_reset = np.ones(self.num_envs, dtype=bool)

    def scenario_of(self, index: int) -> Scenario:
        return self.scenarios[index if len(self.scenarios) > 1 else 0]

    # ------------------------------------------------------------------ resets
    def _reset_envs(self, indices: np.ndarray, options: dict[str, Any] | None = None) -> None:
        randomized = self.randomize is not None and self.randomize.enabled
        if not (self.random_routes or randomized or options):  # the scenarios' own starts: no per-env work
            shared = len(self.scenarios) == 1
            self.sim.reset(indices, self.scenarios[0].start if shared else [self.scenarios[i].start for i in indices])
            self._omega[indices] = 0.0
            self._autoreset[indices] = False
            return
        starts = []
        for i in indices:
            if self.random_routes:  # drawn first, as the single env draws its route first
                scenario = random_route(self.env_rng(i), self.route_config, self.robot)
                self.scenarios[i] = scenario
                self.sim.set_route(int(i), scenario.route, scenario.floor, scenario.ground)
                if self._renderers is not None:
                    self._renderers[i] = None
            scenario = self.scenario_of(i)
            bound = self.sim.episode.off_route_lateral_m
            start = start_from_options(
                scenario.start, options, self.sim.route_of(i), bound, self.robot.sensors.offset_m
            )
            if self.randomize is not None and self.randomize.enabled:
                start = apply_randomization(self.sim, i, self.randomize, self.env_rng(i), scenario.floor, start)
            starts.append(start)
        self.sim.reset(indices, starts)
        self._omega[indices] = 0.0
        self._autoreset[indices] = False

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        seeds = _checked_seeds(seed, self.num_envs)
        super().reset(seed=int(seed) if isinstance(seed, (int, np.integer)) else None)
        options = dict(check_options(options, extra=("reset_mask",)))
        mask = options.pop("reset_mask", None)
        if mask is None:
            indices = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) "
                    f"with at least one True, got {mask!r}"
                )
            indices = np.flatnonzero(mask)
        for i in indices:
            if seeds[i] is not None:
                self._env_seeds[i] = seeds[i]
                self._env_rngs.pop(int(i), None)
        self.sim.rng = self.np_random
        self._reset_envs(indices, options)
        self._never_reset[indices] = False
        infos = _with_masks(info_arrays(self.sim, self._omega), indices, self.num_envs)
        return self._observations.batch(self.sim), infos

    # ------------------------------------------------------------------ step
    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._never_reset.any():
            envs = np.flatnonzero(self._never_reset)
            raise ResetNeeded(
                f"step() called before reset() of env(s) {shown(envs.tolist())}: call reset() to start every "
                "env's episode"
            )
        randomized = self.randomize is not None and self.randomize.enabled
        plain = not (self.random_routes or randomized)  # resets at the scenarios' own starts
        if plain and self.autoreset_mode == AutoresetMode.NEXT_STEP and self.sim.can_step_autoreset:
            return self._step_in_one_call(actions)
        duties = self._actions.decode_batch(actions, self.num_envs)
        sim = self.sim
        pending = np.flatnonzero(self._autoreset)  # NEXT_STEP: reset instead of stepping these
        result = sim.step(duties, quiet=self._autoreset if pending.size else None)
        self._omega[:] = result["omega"]
        # The step's outputs are fresh arrays (the simulator never reuses them): returned as they are.
        rewards, terminated, truncated = result["reward"], result["terminated"], result["truncated"]
        # The env's own episode end (not the time limit) reports is_success, as the single env does.
        ended_by_env = terminated | truncated
        if self.max_episode_steps is not None:
            # As gymnasium's TimeLimit wrapper does for the single env.
            truncated |= sim.steps >= self.max_episode_steps
        infos: dict[str, Any] = {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            over = terminated | truncated
            if pending.size:
                over[pending] = False
            done = np.flatnonzero(over)
            if pending.size:
                self._reset_envs(pending)
                rewards[pending] = 0.0
                terminated[pending] = False
                truncated[pending] = False
            infos = info_arrays(self.sim, self._omega)
            ended = done[ended_by_env[done]]
            if ended.size:
                infos.update(self._episode_ends(result, ended))
            observations = self._observations.batch(sim)
            self._autoreset = terminated | truncated
        else:
            done = np.flatnonzero(terminated | truncated)
            if done.size:
                final_obs = self._observations.batch(sim)
                finals = np.full(self.num_envs, None, dtype=object)
                for i in done:
                    finals[i] = _take(final_obs, i)
                final_info = _masked(info_arrays(self.sim, self._omega), done, self.num_envs)
                ended = done[ended_by_env[done]]
                if ended.size:
                    final_info.update(self._episode_ends(result, ended))
                mask = _mask(done, self.num_envs)
                infos = {"final_obs": finals, "_final_obs": mask, "final_info": final_info, "_final_info": mask.copy()}
                self._reset_envs(done)
            infos.update(info_arrays(self.sim, self._omega))
            observations = self._observations.batch(sim)
        infos.update(zip(_INFO_MASK_KEYS, np.ones((len(INFO_KEYS), self.num_envs), dtype=bool), strict=True))
        return observations, rewards, terminated, truncated, infos

    def _step_in_one_call(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """:meth:`step` (``NEXT_STEP``, resets at the scenarios' starts) as one kernel call: the
        resets, the step and the episode metrics of the envs that ended (vector_kernel.py), then the
        infos from one copy of the state. The same outputs as the general path (tests/test_vector.py)."""
        sim, n = self.sim, self.num_envs
        duty, rows = self._actions.decode_rows(actions, n)
        if self._plan is None or self._plan[0] != sim.layout_version:
            starts = self.scenarios[0].start if len(self.scenarios) == 1 else [s.start for s in self.scenarios]
            self._plan = (sim.layout_version, sim.reset_plan(starts))
        ended, floats, flags, (info, readings), (metric_floats, counts, end_flags) = sim.step_autoreset(
            duty, rows, self._autoreset, self._plan[1], self.max_episode_steps or 0
        )
        if ended < 0:  # an action out of range (nothing was done): decode_batch names it
            self._actions.decode_batch(actions, n)
            raise RuntimeError(f"actions {shown(actions)}: a duty row out of range that decode_batch accepted")
        np.copyto(self._omega, floats[OUT_OMEGA])
        rows = dict(zip(INFO_FLOAT_KEYS, info.T, strict=True))  # written by the kernel (vector_kernel.py)
        rows.update(omega=floats[OUT_OMEGA], reading=readings, line_lost=flags[vector_kernel.B_LINE_LOST])
        infos: dict[str, Any] = {key: rows[key] for key in INFO_KEYS}
        if ended:
            spread = metrics_by_key(metric_floats, counts, end_flags[vector_kernel.E_COMPLETED])
            infos.update(_end_infos(end_flags[vector_kernel.E_SUCCESS], spread, end_flags[vector_kernel.E_ENDED]))
        infos.update(zip(_INFO_MASK_KEYS, np.ones((len(INFO_KEYS), n), dtype=bool), strict=True))
        self._autoreset = flags[vector_kernel.B_OVER]
        observations = self._observations.batch(sim)
        return observations, floats[OUT_REWARD], flags[OUT_TERMINATED], flags[OUT_TRUNCATED], infos

    def _episode_ends(self, result: dict[str, np.ndarray], ended: np.ndarray) -> dict[str, Any]:
        """``is_success`` and ``episode_metrics`` of the envs ``ended``, as Gymnasium's info
        batching lays out what single envs report (arrays over all envs with ``_key`` masks)."""
        success = np.zeros(self.num_envs, dtype=bool)
        success[ended] = result["completed"][ended]
        return _end_infos(success, self.sim.episode_metrics_spread(ended), _mask(ended, self.num_envs))

    # ------------------------------------------------------------------ render
    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        if self._renderers is None:
            self._renderers = [
                Renderer(self.scenario_of(i), self.robot, "rgb_array", self.view) for i in range(self.num_envs)
            ]
        for i, renderer in enumerate(self._renderers):
            if renderer is None:  # its env got a new random route
                self._renderers[i] = Renderer(self.scenario_of(i), self.robot, "rgb_array", self.view)
        return tuple(
            renderer.draw_robot(self.sim, i, self._actions, float(self._omega[i]))
            for i, renderer in enumerate(self._renderers)
        )

    def close(self, **kwargs: Any) -> None:
        if self._renderers is not None:
            for renderer in self._renderers:
                if renderer is not None:
                    renderer.close()
            self._renderers = None
        super().close(**kwargs)

    def env_rng(self, index: int) -> np.random.Generator:
        """Env ``index``'s own generator (seeded ``seed + index``), as a single env's ``np_random``."""
        index = int(index)
        if index not in self._env_rngs:
            self._env_rngs[index] = seeding.np_random(self._env_seeds[index])[0]
        return self._env_rngs[index]


_INFO_MASK_KEYS = tuple(f"_{key}" for key in INFO_KEYS)


class _EnvGenerators:
    """The vector env's per-env generators by robot index (``BatchSimulator.noise_rngs``), made on
    first use (:meth:`LineFollowVectorEnv.env_rng`)."""

    def __init__(self, env: LineFollowVectorEnv) -> None:
        self.env = env

    def __getitem__(self, index: int) -> np.random.Generator:
        return self.env.env_rng(index)


def _checked_seeds(seed: Any, num_envs: int) -> list[int | None]:
    """Each env's seed: ``seed + i`` for an int, a list's entries (None: unseeded), or all None."""
    if seed is None:
        return [None] * num_envs
    if is_natural(seed):
        return [int(seed) + i for i in range(num_envs)]
    if not isinstance(seed, (list, tuple, np.ndarray)):
        raise ValueError(f"seed={shown(seed)} is invalid: expected None, an integer >= 0 or one per env")
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"got {len(seeds)} seeds for num_envs={num_envs}: expected one per env")
    for index, value in enumerate(seeds):
        if value is not None and not is_natural(value):
            raise ValueError(f"seed[{index}]={shown(value)} is invalid: expected None or an integer >= 0")
    return [None if value is None else int(value) for value in seeds]


def _check_one_robot_and_time_step(scenarios: Sequence[Scenario], robot: RobotParams | None) -> None:
    """One batched simulator steps every robot with one time step and one robot model: per-env
    scenarios that differ in either (without ``robot=``, which drives that robot on all) are
    refused by env index and field, rather than run with env 0's."""
    first = scenarios[0]
    for index, scenario in enumerate(scenarios[1:], start=1):
        if scenario.time_step_s != first.time_step_s:
            raise ValueError(
                f"route[{index}] ({scenario.name!r}) has time_step_s={scenario.time_step_s:g} but route[0] "
                f"({first.name!r}) has {first.time_step_s:g}: the vector env steps all envs with one time step "
                "(use routes of one time step, or a SyncVectorEnv of LineFollowEnv)"
            )
        if robot is None and scenario.robots[0].params != first.robots[0].params:
            fields = _differing_fields(first.robots[0].params.to_dict(), scenario.robots[0].params.to_dict())
            raise ValueError(
                f"route[{index}] ({scenario.name!r}) describes another robot than route[0] ({first.name!r}) "
                f"(differing: {', '.join(fields)}): the vector env drives one robot model; pass robot=... to "
                "drive one on all routes, or use a SyncVectorEnv of LineFollowEnv"
            )


def _differing_fields(a: dict[str, Any], b: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted names of the leaves where the nested dicts ``a`` and ``b`` differ."""
    names: list[str] = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            names += _differing_fields(x, y, f"{prefix}{key}.")
        elif x != y:
            names.append(f"{prefix}{key}")
    return names


def _take(observations: Any, index: int) -> Any:
    if isinstance(observations, dict):
        return {key: value[index].copy() for key, value in observations.items()}
    return observations[index].copy() if isinstance(observations[index], np.ndarray) else observations[index].item()


def _end_infos(success: np.ndarray, spread: dict[str, np.ndarray], ended: np.ndarray) -> dict[str, Any]:
    """``is_success`` and ``episode_metrics`` as Gymnasium's info batching lays out what single
    envs report: ``success`` and each metric of ``spread`` as arrays over all envs, with the mask
    ``ended`` (bool, one per env) as ``_is_success`` and copies of it as the other ``_key`` masks."""
    masks = np.repeat(ended[None], len(spread) + 1, axis=0)  # one block: a row per metric, one for the dict
    metrics: dict[str, np.ndarray] = {}
    for (key, values), key_mask in zip(spread.items(), masks, strict=False):
        metrics[key], metrics[f"_{key}"] = values, key_mask
    return {"is_success": success, "_is_success": ended, "episode_metrics": metrics, "_episode_metrics": masks[-1]}


def _mask(indices: np.ndarray, num_envs: int) -> np.ndarray:
    mask = np.zeros(num_envs, dtype=bool)
    mask[indices] = True
    return mask


def _masked(arrays: dict[str, np.ndarray], indices: np.ndarray, num_envs: int) -> dict[str, np.ndarray]:
    """Arrays over all envs holding ``arrays``' values (one per env) at ``indices`` (zeros elsewhere) with masks."""
    out: dict[str, np.ndarray] = {}
    masks = np.zeros((len(arrays), num_envs), dtype=bool)  # one block: a row per key
    masks[:, indices] = True
    for (key, values), mask in zip(arrays.items(), masks, strict=True):
        full = np.zeros(num_envs, dtype=values.dtype)
        full[indices] = values[indices]
        out[key] = full
        out[f"_{key}"] = mask
    return out


def _with_masks(infos: dict[str, Any], indices: np.ndarray | None, num_envs: int) -> dict[str, Any]:
    """Add ``_key`` masks to array infos that lack them (True for ``indices``, default all)."""
    mask = np.zeros(num_envs, dtype=bool)
    mask[slice(None) if indices is None else indices] = True
    for key in [k for k in infos if not k.startswith("_")]:
        if f"_{key}" not in infos:
            infos[f"_{key}"] = mask.copy()
    return infos


__all__ = ["LineFollowVectorEnv"]
