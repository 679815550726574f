"""Training learned line followers with stable-baselines3 (needs the ``[train]`` extra).

Why it is built this way:

* **Hyper-parameters are data.** Each algorithm x action mode has one TOML file in
  ``agents/hyperparams/`` (rl-zoo3 style: ``ppo_pwm.toml``, ``dqn_manoeuvre5.toml``, ...): the
  algorithm's keyword arguments, the observation features (:mod:`linefollow_agents.observations`),
  the reward weights (``[episode]``, :class:`~linefollow_env.parameters.EpisodeParams`), the
  domain randomisation (``[randomize]``), the route generator's bounds (``[routes]``,
  :class:`~linefollow_env.generator.RouteGeneratorConfig`), a curriculum over them
  (``[curriculum]``, :class:`CurriculumConfig`) and which checkpoint ships (``[selection]``,
  :mod:`linefollow_agents.selection`). Code holds no tuned numbers.
* **Never the paper's routes.** Training routes are procedurally generated; env ``i``'s
  ``k``-th episode drives the route of seed ``route_seed_start + (k-th new route overall)``,
  always below :data:`HELDOUT_SEED_START`. The paper's four routes and the 100 held-out seeds
  :data:`HELDOUT_SEEDS` (1_000_000 .. 1_000_099) are only ever evaluated on.
* **Repeatable.** ``seed`` seeds the algorithm (torch, numpy, the action noise), the env's
  start offsets and domain randomisation; route seeds follow a fixed sequence. With one torch
  thread on CPU the same seed gives the same model, bit for bit (the tests hold it so).
* **Fast.** All robots step in one batched simulator (:class:`~linefollow_agents.sb3.LineFollowSB3VecEnv`);
  an env that ends an episode gets a fresh generated route and is reset at once.

Model files are SB3 zip archives, which unpickle on load: never load a model file from a
source you do not trust (see :mod:`linefollow_agents.evaluate`, which checks shipped files'
SHA-256).
"""

from __future__ import annotations

import hashlib
import json
import shlex
import tempfile
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from linefollow_env import accelerated
from linefollow_env.generator import RouteGeneratorConfig, random_route
from linefollow_env.jsonio import write_json
from linefollow_env.parameters import EpisodeParams, RobotParams, default_robot
from linefollow_env.scenario import Scenario

from .observations import FeatureVecEnv, ObservationConfig
from .sb3 import LineFollowSB3VecEnv

PACKAGE_DIR = Path(__file__).resolve().parent
HYPERPARAMS_DIR = PACKAGE_DIR / "hyperparams"
POLICIES_DIR = PACKAGE_DIR / "policies"
ALGOS = ("ppo", "dqn")
#: Which action modes each algorithm supports (DQN needs a discrete action space).
ALGO_ACTION_MODES = {"ppo": ("pwm", "steer", "manoeuvre5", "manoeuvre3"), "dqn": ("manoeuvre5", "manoeuvre3")}
#: Training route seeds lie in [0, HELDOUT_SEED_START); held-out evaluation uses HELDOUT_SEEDS.
HELDOUT_SEED_START = 1_000_000
HELDOUT_SEEDS = range(HELDOUT_SEED_START, HELDOUT_SEED_START + 100)
#: Training-only reward terms on top of the env's (``[shaping]`` in a hyper-parameter file):
#: ``lateral_abs_weight`` subtracts ``w |e_y| / 1 m`` per step. The env's lateral penalty is
#: quadratic, so it hardly cares about the last centimetre; a linear term does, and the paper's
#: score is the lateral RMS at that scale. ``steer_rate_weight`` subtracts
#: ``w (change of the duty difference left - right in the step / cruise duty)^2``: a charge on
#: dithering (what the comfort metric sees on a straight road) that a held turn pays only once,
#: where the env's comfort term charges a sharp corner's whole, unavoidable turn.
SHAPING_TERMS = ("lateral_abs_weight", "steer_rate_weight")


#: The most validation routes a run's ``[selection]`` may ask for (each candidate drives them all).
MAX_VALIDATION_ROUTES = 1000


@dataclass(frozen=True)
class SelectionConfig:
    """``[selection]`` of a hyper-parameter file: a candidate every ``every`` timesteps, scored on ``routes``."""

    every: int
    routes: int = 40

    def __post_init__(self) -> None:
        for name, low, high in (("every", 1, None), ("routes", 1, MAX_VALIDATION_ROUTES)):
            value = getattr(self, name)
            valid = isinstance(value, int) and not isinstance(value, bool) and value >= low
            if not valid or (high is not None and value > high):
                bound = f"{low}..{high}" if high is not None else f">= {low}"
                raise ValueError(f"[selection] {name}={value!r} is invalid: expected an integer {bound}")

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None, source: str = "<memory>") -> SelectionConfig | None:
        if data is None or isinstance(data, SelectionConfig):
            return data
        if not isinstance(data, dict):
            raise ValueError(f"{source}: selection={data!r} is invalid: expected a [selection] table")
        unknown = sorted(set(data) - {"every", "routes"})
        if unknown:
            raise ValueError(f"{source}: unknown [selection] key(s) {unknown}: expected any of ['every', 'routes']")
        if "every" not in data:
            raise ValueError(f"{source}: [selection] needs 'every' (timesteps between candidates)")
        return cls(**data)

    def to_dict(self) -> dict[str, int]:
        return {"every": self.every, "routes": self.routes}


@dataclass(frozen=True)
class CurriculumConfig:
    """``[curriculum]`` of a hyper-parameter file: the run's ``k``-th route is generated with
    ``RouteGeneratorConfig.competition(d_k)`` (the ``[routes]`` fields over it), ``d_k`` moving
    linearly from ``difficulty[0]`` to ``difficulty[1]`` over the first ``routes`` routes and
    staying there: corner sharpness, crossings, gaps and tight arcs grow with the run."""

    difficulty: tuple[float, float] = (0.0, 1.0)
    routes: int = 500

    def __post_init__(self) -> None:
        d = self.difficulty
        if (
            not isinstance(d, (list, tuple))
            or len(d) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 <= v <= 1.0 for v in d)
        ):
            raise ValueError(f"[curriculum] difficulty={d!r} is invalid: expected [start, end], each in [0, 1]")
        if isinstance(self.routes, bool) or not isinstance(self.routes, int) or self.routes < 1:
            raise ValueError(f"[curriculum] routes={self.routes!r} is invalid: expected an integer >= 1")
        object.__setattr__(self, "difficulty", (float(d[0]), float(d[1])))

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None, source: str = "<memory>") -> CurriculumConfig | None:
        if not data:
            return None
        unknown = sorted(set(data) - {"difficulty", "routes"})
        if unknown:
            raise ValueError(
                f"{source}: unknown [curriculum] key(s) {unknown}: expected any of ['difficulty', 'routes']"
            )
        return cls(**data)

    def difficulty_of(self, index: int) -> float:
        """``d_k`` of the run's route ``index`` (0: its first)."""
        start, end = self.difficulty
        return start + (end - start) * min(1.0, index / self.routes)

    def to_dict(self) -> dict[str, Any]:
        return {"difficulty": list(self.difficulty), "routes": self.routes}


@dataclass
class TrainConfig:
    """One training run, as read from a hyper-parameter file (see the module docstring)."""

    name: str
    algo: str
    action_mode: str
    total_timesteps: int
    seed: int = 0
    n_envs: int = 16
    policy: str = "MlpPolicy"
    action_repeat: int = 1
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    episode: dict[str, Any] = field(default_factory=dict)
    randomize: dict[str, Any] = field(default_factory=dict)
    routes: dict[str, Any] = field(default_factory=dict)
    shaping: dict[str, float] = field(default_factory=dict)
    route_seed_start: int = 0
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    selection: SelectionConfig | None = None
    curriculum: CurriculumConfig | None = None
    source: str = "<memory>"

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo={self.algo!r} is invalid: expected one of {list(ALGOS)}")
        if self.action_mode not in ALGO_ACTION_MODES[self.algo]:
            raise ValueError(
                f"{self.algo} cannot drive action_mode={self.action_mode!r}: expected one of "
                f"{list(ALGO_ACTION_MODES[self.algo])}"
            )
        for name, low in (("total_timesteps", 1), ("seed", 0), ("n_envs", 1), ("action_repeat", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{self.source}: {name}={value!r} is invalid: expected an integer >= {low}")
        unknown = sorted(set(self.shaping) - set(SHAPING_TERMS))
        if unknown:
            raise ValueError(f"unknown shaping term(s) {unknown}: expected any of {list(SHAPING_TERMS)}")
        if self.observation.pid_residual > 0 and (self.action_mode != "pwm" or self.action_repeat != 1):
            raise ValueError(
                f"{self.source}: observation.pid_residual={self.observation.pid_residual} needs action_mode='pwm' "
                f"and action_repeat=1 (the PID runs every step), got {self.action_mode!r} and {self.action_repeat}"
            )
        # A residual policy's metadata pins the PID it was trained over.
        self.observation = self.observation.resolved()
        if not 0 <= self.route_seed_start < HELDOUT_SEED_START:
            raise ValueError(f"route_seed_start={self.route_seed_start} must lie in [0, {HELDOUT_SEED_START})")

    @property
    def episode_params(self) -> EpisodeParams:
        return EpisodeParams(**self.episode)

    @property
    def generator_config(self) -> RouteGeneratorConfig:
        """The route generator's config (with a curriculum: its last routes')."""
        return self.route_config_of(self.curriculum.routes if self.curriculum else 0)

    def route_config_of(self, index: int) -> RouteGeneratorConfig:
        """The generator config of the run's route ``index`` (0: its first; see :class:`CurriculumConfig`)."""
        given = {k: tuple(v) if isinstance(v, list) else v for k, v in self.routes.items()}
        if self.curriculum is None:
            return RouteGeneratorConfig(**given)
        return replace(RouteGeneratorConfig.competition(self.curriculum.difficulty_of(index)), **given)

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the env (without route), as in training; evaluation uses them too."""
        return {
            "action_mode": self.action_mode,
            "observation_mode": self.observation.env_observation_mode,
            "episode": self.episode_params,
            "randomize": self.randomize or None,
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "algo": self.algo,
            "action_mode": self.action_mode,
            "total_timesteps": self.total_timesteps,
            "seed": self.seed,
            "n_envs": self.n_envs,
            "policy": self.policy,
            "action_repeat": self.action_repeat,
            "observation": self.observation.to_dict(),
            "episode": self.episode,
            "randomize": self.randomize,
            "routes": self.routes,
            "shaping": self.shaping,
            "route_seed_start": self.route_seed_start,
            "algo_kwargs": self.algo_kwargs,
            **({"selection": self.selection.to_dict()} if self.selection else {}),
            **({"curriculum": self.curriculum.to_dict()} if self.curriculum else {}),
            "source": self.source,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<memory>") -> TrainConfig:
        data = dict(data)
        data["observation"] = ObservationConfig.from_dict(data.get("observation"))
        data["selection"] = SelectionConfig.from_dict(data.get("selection"), source)
        data["curriculum"] = CurriculumConfig.from_dict(data.get("curriculum"), source)
        data.setdefault("source", source)
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}: expected any of {sorted(known)}")
        missing = sorted(k for k in ("name", "algo", "action_mode", "total_timesteps") if k not in data)
        if missing:
            raise ValueError(f"{source}: missing key(s) {missing}")
        return cls(**data)


def named_toml(name_or_path: str | Path, folder: Path, kind: str = "hyper-parameter file") -> Path:
    """A ``.toml`` path, or the name of one in ``folder``; raises FileNotFoundError listing the names."""
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.is_file():
        return path
    candidate = folder / f"{name_or_path}.toml"
    if candidate.is_file():
        return candidate
    known = sorted(p.stem for p in folder.glob("*.toml"))
    raise FileNotFoundError(f"no {kind} {str(name_or_path)!r}: expected a .toml path or one of {known}")


def config_path(name_or_path: str | Path) -> Path:
    """A hyper-parameter file: a path, or a name in ``agents/hyperparams`` (``ppo_pwm``)."""
    return named_toml(name_or_path, HYPERPARAMS_DIR)


def load_config(name_or_path: str | Path) -> TrainConfig:
    """Read a hyper-parameter file (see :func:`config_path`)."""
    path = config_path(name_or_path)
    try:
        with path.open("rb") as handle:
            data = tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not a valid TOML file ({exc})") from None
    data.setdefault("name", path.stem)
    return TrainConfig.from_dict(data, source=path.name)


# ---------------------------------------------------------------------- routes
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


# ---------------------------------------------------------------------- steps
def rollout_timesteps(config: TrainConfig) -> int:
    """Timesteps (decisions, summed over the envs) of one of the algorithm's collection rounds.

    SB3 trains in whole rounds: PPO collects ``n_steps`` decisions per env before each update,
    DQN ``train_freq`` per env between its gradient steps, and ``learn`` stops at the first
    round's end at or past the asked total.
    """
    defaults = {"ppo": ("n_steps", 2048), "dqn": ("train_freq", 4)}
    key, default = defaults[config.algo]
    per_env = config.algo_kwargs.get(key, default)
    if isinstance(per_env, (list, tuple)):  # DQN's (frequency, unit)
        if len(per_env) != 2 or per_env[1] != "step":
            raise ValueError(
                f"{config.source}: {key}={per_env!r}: only a frequency in steps rounds "
                '--timesteps predictably (an int, or [n, "step"])'
            )
        per_env = per_env[0]
    return int(per_env) * config.n_envs


def rounded_timesteps(config: TrainConfig, requested: int) -> int:
    """The timesteps a run of ``requested`` steps trains: rounded up to whole collection rounds
    (:func:`rollout_timesteps`; e.g. PPO with 16 envs x 256 steps trains 4096-step multiples)."""
    if isinstance(requested, bool) or not isinstance(requested, (int, np.integer)) or requested < 1:
        raise ValueError(f"total_timesteps={requested!r} is invalid: expected an integer >= 1")
    per_round = rollout_timesteps(config)
    return -(-int(requested) // per_round) * per_round


# ---------------------------------------------------------------------- callbacks
def _checkpoints(config: TrainConfig, every: int, folder: Path, record: Any) -> Any:
    """A callback that saves ``<folder>/<name>_<steps>_steps.zip`` and, beside it, the metadata
    JSON :func:`linefollow_agents.evaluate.load_policy` needs, every ``every`` timesteps."""
    from stable_baselines3.common.callbacks import BaseCallback

    class EvaluableCheckpoint(BaseCallback):
        def _on_training_start(self) -> None:
            self.next_at = every

        def _on_step(self) -> bool:
            if self.model.num_timesteps >= self.next_at:
                steps = int(self.model.num_timesteps)
                path = folder / f"{config.name}_{steps}_steps.zip"
                path.parent.mkdir(parents=True, exist_ok=True)
                record(self.model, path, checkpoint=True)
                self.next_at = (steps // every + 1) * every
            return True

    return EvaluableCheckpoint()


def _callbacks(
    config: TrainConfig,
    total: int,
    progress: bool,
    checkpoint_every: int | None,
    out_dir: Path,
    record: Any,
    selection_dir: Path | None = None,
) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback

    callbacks: list[Any] = []
    if progress:

        class TqdmCallback(BaseCallback):
            """A tqdm bar over timesteps (SB3's own bar needs rich; tqdm is enough)."""

            def _on_training_start(self) -> None:
                from tqdm import tqdm

                self.bar = tqdm(total=total, unit="step", unit_scale=True, desc=config.name, dynamic_ncols=True)

            def _on_step(self) -> bool:
                self.bar.update(self.model.num_timesteps - self.bar.n)
                return True

            def _on_training_end(self) -> None:
                self.bar.update(self.model.num_timesteps - self.bar.n)
                self.bar.close()

        callbacks.append(TqdmCallback())
    if checkpoint_every:
        if isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, int) or checkpoint_every < 1:
            raise ValueError(f"checkpoint_every={checkpoint_every!r} is invalid: expected an integer >= 1 (steps)")
        callbacks.append(_checkpoints(config, checkpoint_every, out_dir / "checkpoints", record))
    if selection_dir is not None and config.selection is not None:
        callbacks.append(_checkpoints(config, config.selection.every, selection_dir, record))
    return callbacks


# ---------------------------------------------------------------------- train
@dataclass
class TrainResult:
    """What a run produced: the model file, its metadata file and the metadata itself."""

    model_path: Path
    metadata_path: Path
    metadata: dict[str, Any]
    model: Any = None


def build_model(config: TrainConfig, env: Any, tensorboard: str | Path | None = None) -> Any:
    from stable_baselines3 import DQN, PPO

    algo = {"ppo": PPO, "dqn": DQN}[config.algo]
    kwargs = dict(config.algo_kwargs)
    return algo(
        config.policy,
        env,
        seed=config.seed,
        device="cpu",
        verbose=0,
        tensorboard_log=None if tensorboard is None else str(tensorboard),
        **kwargs,
    )


def sha256_of(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def robot_record() -> dict[str, Any]:
    """The robot a policy is trained for: its parameters and whether the calibration had landed."""
    from importlib import resources

    text = resources.files("linefollow_env").joinpath("data/robot_default.json").read_text()
    data = json.loads(text)
    return {
        "robot": default_robot().to_dict(),
        "calibrated": data.get("calibration") is not None,
        "robot_file_sha256": hashlib.sha256(text.encode()).hexdigest(),
    }


def default_command(config: TrainConfig, requested: int) -> str:
    """The ``linefollow train`` line that repeats a run started from Python with a file's config."""
    source = config.source if config.source.endswith(".toml") else f"{config.name}"
    return shlex.join(["linefollow", "train", source, "--seed", str(config.seed), "--timesteps", str(requested)])


def save_with_metadata(
    model: Any,
    model_path: Path,
    config: TrainConfig,
    *,
    requested: int,
    wall_s: float,
    routes_used: int,
    threads: int,
    command: str,
    checkpoint: bool = False,
) -> dict[str, Any]:
    """Save ``model`` as ``model_path`` and write its metadata JSON beside it (``.json``): what the
    policy sees and how it acts (all :func:`~linefollow_agents.evaluate.load_policy` needs), the
    full config, steps, wall time, route seeds, robot and the model's SHA-256. Returns the metadata."""
    import stable_baselines3
    import torch

    model.save(model_path, exclude=["tensorboard_log"])
    metadata = {
        "name": model_path.stem if checkpoint else config.name,
        "algo": config.algo,
        "action_mode": config.action_mode,
        "action_repeat": config.action_repeat,
        "observation": {
            **config.observation.to_dict(),
            "env_observation_mode": config.observation.env_observation_mode,
            "size": config.observation.size(config.action_mode),
            "description": config.observation.describe(config.action_mode),
            "reading_only": config.observation.reading_only,
        },
        "config": config.to_dict(),
        "training": {
            "timesteps": int(model.num_timesteps),
            "requested_timesteps": int(requested),
            "action_repeat": config.action_repeat,
            "env_steps": int(model.num_timesteps) * config.action_repeat,
            "wall_time_s": round(wall_s, 1),
            "threads": threads,
            "route_seeds": [config.route_seed_start, config.route_seed_start + routes_used - 1],
            "heldout_seeds": [HELDOUT_SEEDS.start, HELDOUT_SEEDS.stop - 1],
            "command": command,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
        **({"checkpoint_of": config.name} if checkpoint else {}),
        **robot_record(),
        "model_file": model_path.name,
        "sha256": sha256_of(model_path),
        "warning": "SB3 model files unpickle when loaded: load only files from a source you trust.",
    }
    write_json(model_path.with_suffix(".json"), metadata)
    return metadata


def train(
    config: TrainConfig,
    out_dir: str | Path,
    *,
    total_timesteps: int | None = None,
    seed: int | None = None,
    progress: bool = True,
    tensorboard: str | Path | None = None,
    checkpoint_every: int | None = None,
    threads: int = 1,
    command: str | None = None,
) -> TrainResult:
    """Train ``config`` and save ``<out_dir>/<name>.zip`` with ``<name>.json`` (its metadata:
    the full config, what the policy sees, steps, wall time, robot, SHA-256 of the model).

    ``total_timesteps`` (default: the file's) is rounded up to whole collection rounds
    (:func:`rounded_timesteps`): the run trains exactly that many, and the metadata records
    both. ``checkpoint_every`` saves an evaluable checkpoint (model + metadata) every that many
    timesteps under ``<out_dir>/checkpoints``. ``command``: the command line to record (the CLI
    passes its own; by default the equivalent ``linefollow train`` line)."""
    import torch

    # numba's OpenMP layer, when the env's kernel first runs, sets the process's OpenMP thread count
    # to all cores, and torch shares that OpenMP: its updates then ran on two threads, 10x slower
    # with another job on the second core. Start numba's threads first, then set torch's.
    accelerated.get_num_threads()
    torch.set_num_threads(threads)  # small MLPs: one thread is fastest, and makes runs repeatable
    if total_timesteps is not None:
        config.total_timesteps = int(total_timesteps)
    if seed is not None:
        config.seed = int(seed)
    requested = config.total_timesteps
    total = rounded_timesteps(config, requested)
    command = command or default_command(config, requested)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = make_training_env(config)
    model = build_model(config, env, tensorboard)
    start = time.perf_counter()

    def record(model: Any, path: Path, checkpoint: bool = False) -> dict[str, Any]:
        return save_with_metadata(
            model,
            path,
            config,
            requested=requested,
            wall_s=time.perf_counter() - start,
            routes_used=_route_env(env).routes_used,
            threads=threads,
            command=command,
            checkpoint=checkpoint,
        )

    model_path = out_dir / f"{config.name}.zip"
    with tempfile.TemporaryDirectory(prefix=f"{config.name}-candidates-") as scratch:
        candidates = Path(scratch) if config.selection is not None else None
        model.learn(
            total_timesteps=total,
            tb_log_name=config.name,
            callback=_callbacks(config, total, progress, checkpoint_every, out_dir, record, candidates),
        )
        env.close()
        if candidates is None:
            metadata = record(model, model_path)
        else:
            # selection -> evaluate -> this module: imported here, when this module is complete.
            from .selection import keep_best

            model, metadata = keep_best(config, model, model_path, candidates, record, progress)
    return TrainResult(model_path, model_path.with_suffix(".json"), metadata, model)


def _route_env(env: Any) -> RandomRouteVecEnv:
    while not isinstance(env, RandomRouteVecEnv):
        env = env.venv
    return env


def update_metadata(metadata_path: str | Path, **sections: Any) -> dict[str, Any]:
    """Add or replace top-level sections (e.g. ``evaluation``) of a metadata file."""
    path = Path(metadata_path)
    data = json.loads(path.read_text())
    data.update(sections)
    write_json(path, data)
    return data


__all__ = [
    "HELDOUT_SEEDS",
    "HYPERPARAMS_DIR",
    "POLICIES_DIR",
    "RandomRouteVecEnv",
    "TrainConfig",
    "TrainResult",
    "generated_route",
    "load_config",
    "make_training_env",
    "train",
]
