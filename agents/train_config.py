"""A training run's configuration: the hyper-parameter files (``agents/hyperparams/*.toml``), read
and checked, and the seeds and folders every run shares.

A file holds the algorithm's keyword arguments, the observation features
(:mod:`linefollow_agents.observations`), the reward weights (``[episode]``,
:class:`~linefollow_env.parameters.EpisodeParams`), the domain randomisation (``[randomize]``), the
route generator's bounds (``[routes]``, :class:`~linefollow_env.generator.RouteGeneratorConfig`), a
curriculum over them (``[curriculum]``, :class:`CurriculumConfig`) and which checkpoint ships
(``[selection]``, :class:`SelectionConfig`). Every field is checked when the file is read, with the
file and the field named: the sections through the env's own parameter classes, ``[algo_kwargs]``
against the SB3 algorithm's constructor (imported only for that check, so importing this module
needs neither stable-baselines3's algorithms nor torch), and every size that becomes memory
(``n_envs``, the observation, the rollout or replay buffer, the network) against a bound.
"""

from __future__ import annotations

import inspect
import itertools
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from linefollow_env.generator import MAX_BATCH_ROUTES, RouteGeneratorConfig
from linefollow_env.parameters import MAX_WEIGHT, EpisodeParams, Range, coerce_params, shown
from linefollow_env.randomization import DomainRandomization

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
#: The largest training seed: SB3 seeds numpy's legacy generator, which takes a 32-bit unsigned integer.
MAX_SEED = 2**32 - 1
#: The most timesteps of a run (a recipe's, --timesteps): ~10 days of this machine's ~12 k steps/s.
MAX_TIMESTEPS = 10**10
#: Training-only reward terms on top of the env's (``[shaping]`` in a hyper-parameter file):
#: ``lateral_abs_weight`` subtracts ``w |e_y| / 1 m`` per step. The env's lateral penalty is
#: quadratic, so it hardly cares about the last centimetre; a linear term does, and the paper's
#: score is the lateral RMS at that scale. ``steer_rate_weight`` subtracts
#: ``w (change of the duty difference left - right in the step / cruise duty)^2``: a charge on
#: dithering (what the comfort metric sees on a straight road) that a held turn pays only once,
#: where the env's comfort term charges a sharp corner's whole, unavoidable turn.
SHAPING_TERMS = ("lateral_abs_weight", "steer_rate_weight")
#: A shaping weight's range: the env's own reward weights' (EpisodeParams).
SHAPING_RANGE = Range(0.0, MAX_WEIGHT)
#: The most envs of a run: each generates and holds its own route, so the route-batch bound applies.
MAX_N_ENVS = MAX_BATCH_ROUTES
#: SB3 constructor arguments the run passes itself, so a recipe's ``[algo_kwargs]`` may not (with
#: where each comes from); ``_init_setup_model`` is SB3's own.
ALGO_ARGS_SET_BY_RUN = {
    "policy": "the recipe's top-level 'policy'",
    "env": "the run (generated routes)",
    "seed": "the recipe's top-level 'seed' or --seed",
    "device": "the run (cpu)",
    "verbose": "the run",
    "tensorboard_log": "--tensorboard",
    "_init_setup_model": "SB3",
}
#: Ranges of the SB3 arguments a recipe or sweep sets as numbers. A value outside failed inside SB3
#: or torch at the first update (a negative learning rate), or trained nothing useful without a
#: word (gamma = 5).
_POSITIVE = Range(0.0, math.inf, low_open=True)
_FRACTION = Range(0.0, 1.0)
_NON_NEGATIVE = Range(0.0, math.inf)
_COUNT = Range(1, math.inf, integer=True)
ALGO_ARG_RANGES: dict[str, Range] = {
    "learning_rate": _POSITIVE,
    "gamma": _FRACTION,
    "gae_lambda": _FRACTION,
    "clip_range": _POSITIVE,
    "clip_range_vf": _POSITIVE,
    "ent_coef": _NON_NEGATIVE,
    "vf_coef": _NON_NEGATIVE,
    "max_grad_norm": _POSITIVE,
    "target_kl": _POSITIVE,
    "tau": _FRACTION,
    "exploration_fraction": _FRACTION,
    "exploration_initial_eps": _FRACTION,
    "exploration_final_eps": _FRACTION,
    "n_epochs": _COUNT,
    "learning_starts": Range(0, math.inf, integer=True),
    "target_update_interval": _COUNT,
    "gradient_steps": Range(-1, math.inf, integer=True),
    "stats_window_size": _COUNT,
    "sde_sample_freq": Range(-1, math.inf, integer=True),
}
#: Per algorithm: PPO splits each rollout into minibatches of at least 2 (SB3 asserts it).
ALGO_ARG_RANGES_OF = {"ppo": {"batch_size": Range(2, math.inf, integer=True)}, "dqn": {"batch_size": _COUNT}}
#: SB3 arguments that are switches.
ALGO_ARG_SWITCHES = ("normalize_advantage", "use_sde", "optimize_memory_usage", "handle_timeout_termination")
#: The most observation floats a rollout buffer (PPO: ``n_steps`` x ``n_envs``) or replay buffer
#: (DQN: ``buffer_size``) may hold: 4 GiB of float32 (a replay buffer keeps the next observations
#: too), ~100x the shipped recipes' largest (500_000 x 27 floats).
MAX_BUFFER_FLOATS = 2**30
#: The most weights one network of ``policy_kwargs.net_arch`` may have (40 MB of float32; the
#: shipped 128 x 128 nets have ~20_000): torch would otherwise abort on the allocation.
MAX_NETWORK_WEIGHTS = 10**7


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
        source = self.source
        if not isinstance(self.algo, str) or self.algo not in ALGOS:
            raise ValueError(f"{source}: algo={shown(self.algo)} is invalid: expected one of {list(ALGOS)}")
        if not isinstance(self.action_mode, str) or self.action_mode not in ALGO_ACTION_MODES[self.algo]:
            raise ValueError(
                f"{source}: {self.algo} cannot drive action_mode={shown(self.action_mode)}: expected one of "
                f"{list(ALGO_ACTION_MODES[self.algo])}"
            )
        for name, low, high in (
            ("total_timesteps", 1, MAX_TIMESTEPS),
            ("seed", 0, MAX_SEED),
            ("n_envs", 1, MAX_N_ENVS),
            ("action_repeat", 1, None),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low or (high and value > high):
                valid = f"{low}..{high}" if high else f">= {low}"
                raise ValueError(f"{source}: {name}={shown(value)} is invalid: expected an integer {valid}")
        for section in ("episode", "randomize", "routes", "shaping", "algo_kwargs"):
            if not isinstance(getattr(self, section), dict):
                raise ValueError(f"{source}: {section}={shown(getattr(self, section))} is invalid: expected a table")
        unknown = sorted(set(self.shaping) - set(SHAPING_TERMS))
        if unknown:
            raise ValueError(f"{source}: unknown shaping term(s) {unknown}: expected any of {list(SHAPING_TERMS)}")
        for name, value in self.shaping.items():
            try:
                SHAPING_RANGE.check(f"shaping.{name}", value)
            except ValueError as exc:
                raise ValueError(f"{source}: {exc}") from None
        if self.observation.pid_residual > 0 and (self.action_mode != "pwm" or self.action_repeat != 1):
            raise ValueError(
                f"{self.source}: observation.pid_residual={self.observation.pid_residual} needs action_mode='pwm' "
                f"and action_repeat=1 (the PID runs every step), got {self.action_mode!r} and {self.action_repeat}"
            )
        # A residual policy's metadata pins the PID it was trained over.
        self.observation = self.observation.resolved()
        start = self.route_seed_start
        if isinstance(start, bool) or not isinstance(start, int) or not 0 <= start < HELDOUT_SEED_START:
            raise ValueError(
                f"{source}: route_seed_start={shown(start)} is invalid: expected an integer in "
                f"[0, {HELDOUT_SEED_START}) (the held-out routes' seeds start there)"
            )
        self._check_sections()
        check_algo_kwargs(self)

    def _check_sections(self) -> None:
        """What training builds from ``[episode]``, ``[randomize]`` and ``[routes]``, built now, so a
        bad key or value fails when the file is read, named, instead of as a TypeError at training."""
        try:
            coerce_params(EpisodeParams, self.episode, "episode")
            DomainRandomization.coerce(self.randomize or None)
            coerce_params(RouteGeneratorConfig, self.routes, "routes")
            # A curriculum puts the given fields over its presets: both of its ends must take them.
            _ = self.route_config_of(0), self.generator_config
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{self.source}: {exc}") from None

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
        try:
            data["observation"] = ObservationConfig.from_dict(data.get("observation"))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from None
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


def _algo_class(algo: str) -> Any:
    from stable_baselines3 import DQN, PPO  # here, not at import: reading a recipe's other fields needs no SB3

    return {"ppo": PPO, "dqn": DQN}[algo]


def algo_arguments(algo: str) -> dict[str, Any]:
    """The SB3 constructor arguments a recipe's ``[algo_kwargs]`` may set for ``algo`` (name ->
    SB3's default): every one except those the run passes itself (:data:`ALGO_ARGS_SET_BY_RUN`)."""
    params = inspect.signature(_algo_class(algo).__init__).parameters
    return {name: p.default for name, p in sorted(params.items()) if name not in ("self", *ALGO_ARGS_SET_BY_RUN)}


def _non_finite(value: Any, path: str) -> tuple[str, Any] | None:
    """(path, value) of the first NaN or infinity in a nested TOML value, else None."""
    if isinstance(value, float) and not math.isfinite(value):
        return path, value
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, item in items:
        found = _non_finite(item, f"{path}[{key}]" if isinstance(key, int) else f"{path}.{key}")
        if found:
            return found
    return None


def _layer_lists(net_arch: Any) -> list[list[Any]] | None:
    """The layer-width lists of an SB3 ``net_arch`` (a list, or a table of lists such as pi / vf), None if neither."""
    if isinstance(net_arch, list):
        return [net_arch]
    if isinstance(net_arch, dict) and all(isinstance(v, list) for v in net_arch.values()):
        return list(net_arch.values())
    return None


def _check_algo_values(where: str, kwargs: dict[str, Any], algo: str) -> None:
    """Each numeric or switch argument of ``kwargs`` in its range (:data:`ALGO_ARG_RANGES`)."""
    ranges = {**ALGO_ARG_RANGES, **ALGO_ARG_RANGES_OF[algo]}
    for key, value in kwargs.items():
        if key == "train_freq":
            _check_train_freq(where, value)
        if key in ALGO_ARG_SWITCHES and not isinstance(value, bool):
            raise ValueError(f"{where} {key}={shown(value)} is invalid: expected true or false")
        if key in ranges and not ranges[key].contains(value):  # ValueError, as the recipe's other checks
            raise ValueError(f"{where} {key}={shown(value)} is invalid: expected {ranges[key]}")


def _check_policy_kwargs(where: str, policy_kwargs: dict[str, Any], policy_class: Any) -> None:
    """``policy_kwargs`` against the SB3 policy class's own arguments: known names, switches as
    switches, numbers as numbers, no classes (a TOML file cannot name one), and the optimizer's
    arguments its own (``net_arch`` is checked by the caller)."""
    params = inspect.signature(policy_class.__init__).parameters
    given_by_sb3 = ("self", "observation_space", "action_space", "lr_schedule", "use_sde")
    known = sorted(name for name in params if name not in given_by_sb3)
    for key, value in policy_kwargs.items():
        if key not in known:
            raise ValueError(
                f"{where} policy_kwargs.{key} is not an argument of {policy_class.__name__}: expected any of {known}"
            )
        default = params[key].default
        if inspect.isclass(default):
            raise ValueError(
                f"{where} policy_kwargs.{key}={shown(value)} is invalid: it takes a Python class "
                f"(default {default.__name__}), which a recipe file cannot name; set it in code"
            )
        if isinstance(default, bool) and not isinstance(value, bool):
            raise ValueError(f"{where} policy_kwargs.{key}={shown(value)} is invalid: expected true or false")
        if isinstance(default, float) and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ValueError(f"{where} policy_kwargs.{key}={shown(value)} is invalid: expected a number")
        if key.endswith("_kwargs") and not isinstance(value, dict):
            raise ValueError(f"{where} policy_kwargs.{key}={shown(value)} is invalid: expected a table")
    # The tables passed on to a class of the policy's: its own arguments (the default class's).
    for table, owner, given in (
        ("optimizer_kwargs", "optimizer_class", {"self", "params"}),
        ("features_extractor_kwargs", "features_extractor_class", {"self", "observation_space"}),
    ):
        cls = params[owner].default if owner in params else None
        if isinstance(policy_kwargs.get(table), dict) and inspect.isclass(cls):
            names = sorted(set(inspect.signature(cls.__init__).parameters) - given)
            unknown = sorted(set(policy_kwargs[table]) - set(names))
            if unknown:
                raise ValueError(
                    f"{where} policy_kwargs.{table} {unknown}: not arguments of {cls.__name__}; expected any of {names}"
                )


def _check_train_freq(where: str, value: Any) -> None:
    """DQN's ``train_freq``: steps between updates, an integer >= 1, or [n, "step" | "episode"]."""
    count = value[0] if isinstance(value, list) and len(value) == 2 and value[1] in ("step", "episode") else value
    if not _COUNT.contains(count):
        raise ValueError(
            f'{where} train_freq={shown(value)} is invalid: expected an integer >= 1 or [n, "step" | "episode"] '
            "with n >= 1"
        )


def check_algo_kwargs(config: TrainConfig) -> None:
    """``[algo_kwargs]`` of a recipe: SB3 arguments of its algorithm, finite, and buffers and
    networks within :data:`MAX_BUFFER_FLOATS` and :data:`MAX_NETWORK_WEIGHTS`; raises ValueError
    naming the file, the key and the value."""
    source, kwargs, algo = config.source, config.algo_kwargs, config.algo
    where = f"{source}: [algo_kwargs]"
    known = algo_arguments(algo)
    for key in kwargs:
        if key in ALGO_ARGS_SET_BY_RUN:
            raise ValueError(f"{where} {key} is set by {ALGO_ARGS_SET_BY_RUN[key]}, not in [algo_kwargs]")
        if key not in known:
            raise ValueError(f"{where} {key} is not a {algo.upper()} argument: expected one of {sorted(known)}")
    found = _non_finite(kwargs, "")
    if found:
        raise ValueError(f"{where} {found[0].lstrip('.')}={found[1]!r} is invalid: expected a finite number")
    _check_algo_values(where, kwargs, algo)
    policies = sorted(_algo_class(algo).policy_aliases)
    if config.policy not in policies:
        raise ValueError(f"{source}: policy={shown(config.policy)} is invalid: expected one of {policies}")
    counts = {key: kwargs.get(key, known[key]) for key in ("n_steps", "buffer_size") if key in known}
    for key, value in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{where} {key}={shown(value)} is invalid: expected an integer >= 1")
    floats = config.observation.size(config.action_mode)
    # PPO's rollout holds n_steps per env; DQN's n_steps is its n-step return, its memory the replay buffer.
    key, per_key = ("buffer_size", 1) if algo == "dqn" else ("n_steps", config.n_envs)
    if counts[key] * per_key * floats > MAX_BUFFER_FLOATS:
        limit = MAX_BUFFER_FLOATS // (per_key * floats)
        per = f" x n_envs={config.n_envs}" if per_key > 1 else ""
        raise ValueError(
            f"{where} {key}={counts[key]}{per} is too large: its buffer of {floats}-float observations would exceed "
            f"{MAX_BUFFER_FLOATS} floats; expected {key} <= {limit}"
        )
    policy_kwargs = kwargs.get("policy_kwargs")
    if policy_kwargs is None:
        return
    if not isinstance(policy_kwargs, dict):
        raise ValueError(f"{where} policy_kwargs={shown(policy_kwargs)} is invalid: expected a table")
    _check_policy_kwargs(where, policy_kwargs, _algo_class(algo).policy_aliases[config.policy])
    if "net_arch" not in policy_kwargs:
        return
    layers = _layer_lists(policy_kwargs["net_arch"])
    widths_ok = layers is not None and all(
        isinstance(w, int) and not isinstance(w, bool) and w >= 1 for widths in layers for w in widths
    )
    if not widths_ok:
        raise ValueError(
            f"{where} policy_kwargs.net_arch={shown(policy_kwargs['net_arch'])} is invalid: expected a list of "
            "layer widths (integers >= 1) or a table of them (pi, vf)"
        )
    for widths in layers:
        sizes = [floats, *widths]
        weights = sum(a * b for a, b in itertools.pairwise(sizes))
        if weights > MAX_NETWORK_WEIGHTS:
            raise ValueError(
                f"{where} policy_kwargs.net_arch={shown(policy_kwargs['net_arch'])} is too large: layers {widths} "
                f"have {weights} weights; expected at most {MAX_NETWORK_WEIGHTS}"
            )


def named_toml(name_or_path: str | Path, folder: Path, kind: str = "hyper-parameter file") -> Path:
    """A ``.toml`` path, or the name of one in ``folder``; raises FileNotFoundError listing the names."""
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.is_file():
        return path
    if path.is_file():
        raise FileNotFoundError(
            f"{str(name_or_path)!r} is not a {kind} (a .toml file): give a .toml path or a name in {folder}"
        )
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
    "ALGO_ARGS_SET_BY_RUN",
    "HELDOUT_SEEDS",
    "HELDOUT_SEED_START",
    "HYPERPARAMS_DIR",
    "MAX_BUFFER_FLOATS",
    "MAX_NETWORK_WEIGHTS",
    "MAX_N_ENVS",
    "MAX_SEED",
    "MAX_TIMESTEPS",
    "POLICIES_DIR",
    "SHAPING_TERMS",
    "CurriculumConfig",
    "SelectionConfig",
    "TrainConfig",
    "algo_arguments",
    "check_algo_kwargs",
    "config_path",
    "load_config",
    "named_toml",
]
