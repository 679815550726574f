"""Training learned line followers with stable-baselines3 (needs the ``[train]`` extra).

Why it is built this way:

* **Hyper-parameters are data.** Each algorithm x action mode has one TOML file in
  ``agents/hyperparams/`` (rl-zoo3 style: ``ppo_pwm.toml``, ``dqn_manoeuvre5.toml``, ...): the
  algorithm's keyword arguments, the observation features (:mod:`linefollow_agents.observations`),
  the reward weights (``[episode]``, :class:`~linefollow_env.parameters.EpisodeParams`), the
  domain randomisation (``[randomize]``), the route generator's bounds (``[routes]``,
  :class:`~linefollow_env.generator.RouteGeneratorConfig`), a curriculum over them
  (``[curriculum]``) and which checkpoint ships (``[selection]``, :mod:`linefollow_agents.selection`),
  read by :mod:`linefollow_agents.train_config`. Code holds no tuned numbers.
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env import accelerated
from linefollow_env.jsonio import write_json
from linefollow_env.parameters import default_robot

from . import train_config as _train_config
from . import training_env as _training_env
from .policy_files import sha256_of

# The configuration and the training envs have modules of their own; their names stay importable
# from here, where they lived before (hyper-parameter files and users' scripts name them so).
from .train_config import *  # noqa: F403
from .train_config import HELDOUT_SEEDS, MAX_TIMESTEPS, TrainConfig
from .training_env import *  # noqa: F403
from .training_env import RandomRouteVecEnv, make_training_env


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
    if (
        isinstance(requested, bool)
        or not isinstance(requested, (int, np.integer))
        or not 1 <= requested <= MAX_TIMESTEPS
    ):
        raise ValueError(f"total_timesteps={requested!r} is invalid: expected an integer 1..{MAX_TIMESTEPS}")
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
    *_train_config.__all__,
    *_training_env.__all__,
    "TrainResult",
    "rollout_timesteps",
    "rounded_timesteps",
    "save_with_metadata",
    "sha256_of",
    "train",
    "update_metadata",
]
