"""A training run's configuration: the hyper-parameter files (``agents/hyperparams/*.toml``), read
and checked, and the seeds and folders every run shares.

A file holds the algorithm's keyword arguments, the observation features
(:mod:`linefollow_agents.observations`), the reward weights (``[episode]``,
:class:`~linefollow_env.parameters.EpisodeParams`), the domain randomisation (``[randomize]``), the
route generator's bounds (``[routes]``, :class:`~linefollow_env.generator.RouteGeneratorConfig`), a
curriculum over them (``[curriculum]``, :class:`CurriculumConfig`) and which checkpoint ships
(``[selection]``, :class:`SelectionConfig`). Every field is checked when the file is read, with the
file and the field named; nothing here needs stable-baselines3 or torch.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from linefollow_env.generator import RouteGeneratorConfig
from linefollow_env.parameters import EpisodeParams

from .observations import ObservationConfig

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


__all__ = [
    "ALGOS",
    "ALGO_ACTION_MODES",
    "HELDOUT_SEEDS",
    "HELDOUT_SEED_START",
    "HYPERPARAMS_DIR",
    "POLICIES_DIR",
    "SHAPING_TERMS",
    "CurriculumConfig",
    "SelectionConfig",
    "TrainConfig",
    "config_path",
    "load_config",
    "named_toml",
]
