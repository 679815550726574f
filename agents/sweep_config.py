"""Sweep files: which recipe, what to vary, how many CPUs a trial takes, what to report.

A sweep file is TOML, like the hyper-parameter files (``agents/sweeps/*.toml``)::

    name = "ppo_pwm_seeds"          # results/sweeps/<name>/ (default: the file's stem)
    recipe = "ppo_pwm"              # one of agents/hyperparams/*.toml (a name or a path)
    search = "grid"                 # "grid": every combination; "random": `samples` draws
    # samples = 8                   # random search: number of trials
    # seed = 0                      # random search: the draws' seed (same seed, same trials)
    # timesteps = 200_000           # override the recipe's total_timesteps (also --timesteps)
    heldout = 100                   # held-out generated routes each trial is evaluated on

    [vary]                          # parameter path = values
    seed = [0, 1, 2, 3, 4]
    # "episode.lateral_weight" = [50.0, 200.0]              grid: a list
    # "algo_kwargs.learning_rate" = { loguniform = [1e-4, 1e-3] }   random: a distribution or a list
    # (uniform / loguniform draw floats in [low, high]; randint integers, both bounds included)

    [resources]
    cpus = 1                        # per trial (default 1: one core each)

    [report]
    metrics = ["lateral_rmse_ratio_mean", "heldout_completion"]   # table columns (default: all)
    best = "lateral_rmse_ratio_mean"                             # which trial's model is kept
    mode = "min"
    figure = "seeds"                # "seeds" (per-trial bars), "pareto" (precision vs comfort) or "none"

A parameter path is a field of the recipe (``seed``, ``total_timesteps``, ``n_envs``,
``action_repeat``, ``route_seed_start``, ``policy``) or ``<section>.<key>`` with the section one
of ``episode`` (:class:`~linefollow_env.parameters.EpisodeParams`: reward weights), ``shaping``,
``randomize``, ``routes``, ``observation`` or ``algo_kwargs`` (the SB3 algorithm's arguments).
Every value is checked against the recipe before anything starts: a fault raises
:class:`SweepError` naming the file and the field.
"""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from linefollow_env.generator import MAX_BATCH_ROUTES, RouteGeneratorConfig
from linefollow_env.parameters import EpisodeParams
from linefollow_env.randomization import DomainRandomization

from .observations import ObservationConfig
from .train_config import (
    MAX_TIMESTEPS,
    SHAPING_TERMS,
    TrainConfig,
    algo_arguments,
    config_path,
    load_config,
    named_toml,
)

PACKAGE_DIR = Path(__file__).resolve().parent
SWEEPS_DIR = PACKAGE_DIR / "sweeps"
SEARCHES = ("grid", "random")
#: Random-search distributions: name -> number of arguments ([low, high] or the list of choices).
DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")
FIGURES = ("seeds", "pareto", "none")
#: What a trial reports (the issue's metrics); ``lateral_rmse_ratio_<route>`` per paper route too.
METRICS = {
    "lateral_rmse_ratio_mean": "lateral RMSE / the 5-manoeuvre mode's, mean over Route-1..4",
    "lateral_rmse_ratio_max": "the same ratio, worst paper route",
    "paper_completed": "paper routes completed (of 4)",
    "heldout_completion": "share of the held-out generated routes completed",
    "heldout_lateral_rmse_m": "lateral RMSE (m) on the completed held-out routes, mean",
    "rms_wheel_speed_difference_m_s": "comfort: RMS wheel-speed difference (m/s), mean over Route-1..4",
    "mean_speed_m_s": "route progress per second (m/s), mean over Route-1..4",
}
PAPER_ROUTE_METRICS = tuple(f"lateral_rmse_ratio_route{i}" for i in range(1, 5))
ALL_METRICS = (*METRICS, *PAPER_ROUTE_METRICS)
TOP_LEVEL = ("seed", "total_timesteps", "n_envs", "action_repeat", "route_seed_start", "policy")
FILE_KEYS = ("name", "recipe", "search", "samples", "seed", "timesteps", "heldout", "vary", "resources", "report")
REPORT_KEYS = ("metrics", "best", "mode", "figure")
RESOURCE_KEYS = ("cpus",)
#: The most trials of one sweep: Tune holds every trial's state in the driver (a 100_000-trial grid
#: took 0.8 GB and 90 s before its first trial started).
MAX_TRIALS = 10_000
#: A sweep's name is its results folder under ``--out``: one plain folder name, never a path.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
#: Metrics that need the held-out evaluation (``heldout`` > 0).
HELDOUT_METRICS = ("heldout_completion", "heldout_lateral_rmse_m")


class SweepError(ValueError):
    """A sweep file that cannot run: the message names the file and the field."""


def _section_names(section: str, algo: str) -> list[str]:
    if section == "episode":
        return [f.name for f in fields(EpisodeParams)]
    if section == "routes":
        return [f.name for f in fields(RouteGeneratorConfig)]
    if section == "randomize":
        return [f.name for f in fields(DomainRandomization)]
    if section == "observation":
        return [f.name for f in fields(ObservationConfig)]
    if section == "shaping":
        return list(SHAPING_TERMS)
    return list(algo_arguments(algo))  # algo_kwargs: the algorithm's own keyword arguments, as a recipe's


SECTIONS = ("episode", "shaping", "randomize", "routes", "observation", "algo_kwargs")


@dataclass(frozen=True)
class Sweep:
    """A parsed, checked sweep file (see the module docstring)."""

    name: str
    recipe: str
    search: str
    vary: dict[str, Any]
    samples: int = 1
    seed: int = 0
    timesteps: int | None = None
    heldout: int = 100
    cpus: float = 1.0
    metrics: tuple[str, ...] = ALL_METRICS
    best: str = "lateral_rmse_ratio_mean"
    mode: str = "min"
    figure: str = "seeds"
    source: str = "<memory>"

    @property
    def recipe_config(self) -> TrainConfig:
        return load_config(self.recipe)

    def grid(self) -> list[dict[str, Any]]:
        """Grid search: every combination, the first parameter varying slowest (file order)."""
        keys = list(self.vary)
        return [dict(zip(keys, values, strict=True)) for values in itertools.product(*self.vary.values())]

    @property
    def n_trials(self) -> int:
        return len(self.grid()) if self.search == "grid" else self.samples

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "recipe": self.recipe,
            "search": self.search,
            "vary": self.vary,
            "samples": self.samples,
            "seed": self.seed,
            "timesteps": self.timesteps,
            "heldout": self.heldout,
            "cpus": self.cpus,
            "metrics": list(self.metrics),
            "best": self.best,
            "mode": self.mode,
            "figure": self.figure,
            "source": self.source,
        }


def trial_config(
    recipe: TrainConfig, params: dict[str, Any], timesteps: int | None = None, source: str = "<sweep>"
) -> TrainConfig:
    """The recipe with ``params`` (parameter path -> value) applied, as a checked :class:`TrainConfig`."""
    data = recipe.to_dict()
    data["observation"] = dict(data["observation"])
    for key in SECTIONS:
        data[key] = dict(data.get(key) or {})
    if timesteps is not None:
        data["total_timesteps"] = int(timesteps)
    for path, value in params.items():
        if "." in path:
            section, key = path.split(".", 1)
            data[section][key] = value
        else:
            data[path] = value
    config = TrainConfig.from_dict(data, source=source)
    # What training builds from the sections, built now so a bad value fails before Ray starts.
    _ = config.episode_params, config.generator_config, DomainRandomization.coerce(config.randomize or None)
    return config


def _fail(source: str, field: str, message: str) -> SweepError:
    return SweepError(f"{source}: {field}: {message}")


def _check_path(source: str, path: str, algo: str) -> None:
    if "." not in path:
        if path not in TOP_LEVEL:
            raise _fail(
                source,
                f"vary.{path}",
                f"unknown parameter: expected one of {list(TOP_LEVEL)} or "
                f"<section>.<key> with a section in {list(SECTIONS)}",
            )
        return
    section, key = path.split(".", 1)
    if section not in SECTIONS:
        raise _fail(source, f"vary.{path}", f"unknown section {section!r}: expected one of {list(SECTIONS)}")
    names = _section_names(section, algo)
    if key not in names:
        raise _fail(source, f"vary.{path}", f"unknown parameter {key!r} of {section}: expected one of {names}")


def _values_to_check(source: str, field: str, spec: Any, search: str) -> list[Any]:
    """The values of one parameter's spec that must each make a valid trial (a distribution: its bounds)."""
    if isinstance(spec, list):
        if not spec:
            raise _fail(source, field, "empty list of values: give at least one")
        return spec
    if search == "grid":
        raise _fail(source, field, f"grid search takes a list of values, got {spec!r}")
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
        raise _fail(source, field, f"expected a list or one of {{{' | '.join(DISTRIBUTIONS)} = [...]}}, got {spec!r}")
    kind, args = next(iter(spec.items()))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise _fail(source, field, "choice takes a non-empty list of values")
        return args
    if not (
        isinstance(args, list)
        and len(args) == 2
        and all(isinstance(a, (int, float)) for a in args)
        and all(math.isfinite(a) for a in args)
        and args[0] < args[1]
    ):
        raise _fail(source, field, f"{kind} takes [low, high] with low < high, got {args!r}")
    if kind == "loguniform" and args[0] <= 0:
        raise _fail(source, field, f"loguniform needs low > 0, got {args!r}")
    if kind == "randint" and not all(isinstance(a, int) for a in args):
        raise _fail(source, field, f"randint takes integer bounds, got {args!r}")
    if kind == "randint":
        return list(args)
    # uniform / loguniform draw floats between the bounds: a value inside, as a float, is checked too
    # (an integer field refuses it: randint is the distribution for integers).
    inside = math.sqrt(args[0] * args[1]) if kind == "loguniform" else (args[0] + args[1]) / 2
    return [*args, float(inside)]


def _positive_int(source: str, field: str, value: Any, minimum: int = 1, maximum: int | None = None) -> int:
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if not is_int or value < minimum or (maximum is not None and value > maximum):
        valid = f">= {minimum}" if maximum is None else f"{minimum}..{maximum}"
        raise _fail(source, field, f"{value!r} is invalid: expected an integer {valid}")
    return value


def parse_sweep(data: dict[str, Any], source: str = "<memory>", default_name: str = "sweep") -> Sweep:
    """Check a sweep file's content (see the module docstring); raises :class:`SweepError`."""
    unknown = sorted(set(data) - set(FILE_KEYS))
    if unknown:
        raise _fail(source, ", ".join(unknown), f"unknown key(s): expected any of {list(FILE_KEYS)}")
    if "recipe" not in data:
        raise _fail(source, "recipe", "missing: name a hyper-parameter file (agents/hyperparams/*.toml)")
    recipe = data["recipe"]
    try:
        recipe_config = load_config(str(recipe))
        recipe_name = str(config_path(str(recipe)))
    except (FileNotFoundError, ValueError) as exc:
        raise _fail(source, "recipe", str(exc)) from None
    search = data.get("search", "grid")
    if search not in SEARCHES:
        raise _fail(source, "search", f"{search!r} is invalid: expected one of {list(SEARCHES)}")
    vary = data.get("vary")
    if vary is not None and not isinstance(vary, dict):
        raise _fail(source, "vary", f"{vary!r} is invalid: expected a table [vary] of parameter = values")
    if not vary:
        raise _fail(source, "vary", "empty search space: give at least one parameter with its values")
    samples = _positive_int(source, "samples", data.get("samples", 1))
    if search == "grid" and "samples" in data:
        raise _fail(source, "samples", "only for search = 'random' (a grid runs every combination once)")
    if search == "grid" and "seed" in data:
        raise _fail(source, "seed", "only for search = 'random' (the draws' seed; a trial's own seed is vary.seed)")
    lists = all(isinstance(spec, list) for spec in vary.values())
    n_trials = samples if search == "random" else math.prod(len(spec) for spec in vary.values()) if lists else 0
    if n_trials > MAX_TRIALS:  # before each value's check: a huge grid would take minutes to check
        field = "vary" if search == "grid" else "samples"
        raise _fail(source, field, f"{n_trials} trials: expected at most {MAX_TRIALS}")
    for path, spec in vary.items():
        if path in SECTIONS and isinstance(spec, dict) and not set(spec) & set(DISTRIBUTIONS):
            key = next(iter(spec), "key")
            raise _fail(
                source,
                f"vary.{path}",
                f'a table: TOML reads {path}.{key} = ... as one; quote the path: "{path}.{key}" = [...]',
            )
        _check_path(source, path, recipe_config.algo)
        for value in _values_to_check(source, f"vary.{path}", spec, search):
            try:
                trial_config(recipe_config, {path: value}, source=source)
            except (TypeError, ValueError) as exc:
                drawn = isinstance(spec, dict) and value not in next(iter(spec.values()))
                what = "a value drawn between the bounds" if drawn else "value"
                raise _fail(source, f"vary.{path}", f"{what} {value!r} is invalid: {exc}") from None
    timesteps = data.get("timesteps")
    if timesteps is not None:
        _positive_int(source, "timesteps", timesteps, maximum=MAX_TIMESTEPS)
        if "total_timesteps" in vary:
            raise _fail(source, "timesteps", "vary.total_timesteps is given too: use one of them")
    heldout = _positive_int(source, "heldout", data.get("heldout", 100), minimum=0, maximum=MAX_BATCH_ROUTES)
    resources = data.get("resources", {})
    if not isinstance(resources, dict) or set(resources) - set(RESOURCE_KEYS):
        raise _fail(source, "resources", f"expected a table with the key(s) {list(RESOURCE_KEYS)}")
    cpus = resources.get("cpus", 1)
    if not isinstance(cpus, (int, float)) or isinstance(cpus, bool) or not math.isfinite(cpus) or cpus <= 0:
        raise _fail(source, "resources.cpus", f"{cpus!r} is invalid: expected a number > 0 (CPUs per trial)")
    report = data.get("report", {})
    if not isinstance(report, dict) or set(report) - set(REPORT_KEYS):
        raise _fail(source, "report", f"expected a table with any of the keys {list(REPORT_KEYS)}")
    metrics = report.get("metrics", list(ALL_METRICS))
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise _fail(source, "report.metrics", f"{metrics!r} is invalid: expected a list of metric names")
    twice = sorted({m for m in metrics if metrics.count(m) > 1})
    if twice:
        raise _fail(source, "report.metrics", f"{twice} named more than once: each column once")
    metrics = tuple(metrics)
    best = report.get("best", "lateral_rmse_ratio_mean")
    bad = [m for m in (*metrics, best) if not isinstance(m, str) or m not in ALL_METRICS]
    if bad or not metrics:
        raise _fail(
            source,
            "report.metrics" if not bad or bad[0] in metrics else "report.best",
            f"unknown or no metric {bad}: expected any of {list(ALL_METRICS)}",
        )
    mode = report.get("mode", "min")
    if mode not in ("min", "max"):
        raise _fail(source, "report.mode", f"{mode!r} is invalid: expected 'min' or 'max'")
    figure = report.get("figure", "seeds")
    if figure not in FIGURES:
        raise _fail(source, "report.figure", f"{figure!r} is invalid: expected one of {list(FIGURES)}")
    if best in HELDOUT_METRICS and heldout == 0:
        raise _fail(source, "report.best", f"{best!r} needs the held-out evaluation: heldout = 0 gives none")
    seed = _positive_int(source, "seed", data.get("seed", 0), minimum=0)
    name = data.get("name", default_name)
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise _fail(
            source,
            "name",
            f"{name!r} is invalid: expected a folder name (letters, digits, '_', '-', '.'; "
            "not starting with '.' or '-', no '/' or '..')",
        )
    return Sweep(
        name=name,
        recipe=recipe_name,
        search=search,
        vary=dict(vary),
        samples=samples,
        seed=seed,
        timesteps=timesteps,
        heldout=heldout,
        cpus=float(cpus),
        metrics=metrics,
        best=best,
        mode=mode,
        figure=figure,
        source=source,
    )


def sweep_path(name_or_path: str | Path) -> Path:
    """A sweep file: a path, or a name in ``agents/sweeps`` (``ppo_pwm_seeds``)."""
    try:
        return named_toml(name_or_path, SWEEPS_DIR, "sweep file")
    except FileNotFoundError as exc:
        raise SweepError(str(exc)) from None


def load_sweep(name_or_path: str | Path, **overrides: Any) -> Sweep:
    """Read and check a sweep file; ``overrides`` (``timesteps``, ``heldout``) replace its keys."""
    path = sweep_path(name_or_path)
    try:
        with path.open("rb") as handle:
            data = tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: not valid TOML: {exc}") from None
    data.update({k: v for k, v in overrides.items() if v is not None})
    return parse_sweep(data, source=str(path), default_name=path.stem)


__all__ = ["ALL_METRICS", "METRICS", "SWEEPS_DIR", "Sweep", "SweepError", "load_sweep", "parse_sweep", "trial_config"]
