"""Learning curves: a training run's checkpoints evaluated on one fixed set of held-out routes.

``linefollow train ... --checkpoint-every STEPS`` writes ``checkpoints/<name>_<steps>_steps.zip``
(each with its metadata JSON); :func:`learning_curve` evaluates every one of them, and the final
model if given, with the same deterministic evaluation as ``linefollow evaluate``
(:func:`linefollow_agents.evaluate.evaluate_batch`: the env's own reward and end conditions, so
points of runs trained with different reward weights compare) on :data:`CURVE_SEEDS`, generated
routes no training run ever sees. Each point: the mean episode return, the completion rate and
the mean lateral RMSE over the completed routes.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.parameters import RobotParams

from .evaluate import evaluate_batch, load_policy
from .train_config import HELDOUT_SEEDS

#: The fixed evaluation set: the first 20 held-out routes (seeds 1_000_000 ..), never trained on.
CURVE_SEEDS = range(HELDOUT_SEEDS.start, HELDOUT_SEEDS.start + 20)
_CHECKPOINT = re.compile(r"^(?P<name>.+)_(?P<steps>\d+)_steps\.zip$")


class NoCheckpointsError(ValueError):
    """A folder holds no ``<name>_<steps>_steps.zip`` checkpoint."""


def checkpoint_files(folder: str | Path) -> list[tuple[int, Path]]:
    """``(steps, path)`` of each checkpoint in ``folder`` (or its ``checkpoints`` sub-folder), by steps."""
    folder = Path(folder)
    if not folder.is_dir():
        raise NoCheckpointsError(f"{folder}: no such folder (expected a training run's checkpoints folder)")
    if (folder / "checkpoints").is_dir():
        folder = folder / "checkpoints"
    found = sorted(
        (int(m["steps"]), path) for path in folder.iterdir() if (m := _CHECKPOINT.match(path.name)) is not None
    )
    if not found:
        raise NoCheckpointsError(
            f"{folder}: no checkpoint files <name>_<steps>_steps.zip (train with --checkpoint-every STEPS)"
        )
    return found


def curve_point(steps: int, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One point of the curve from the per-route metrics ``rows`` of a model at ``steps``."""
    done = [r for r in rows if r["completed"]]
    return {
        "steps": int(steps),
        "mean_return": float(np.mean([r["episode_return"] for r in rows])),
        "completion_rate": len(done) / len(rows),
        "lateral_rmse_m_mean": float(np.mean([r["lateral_rmse_m"] for r in done])) if done else math.nan,
    }


def learning_curve(
    folder: str | Path,
    seeds: Sequence[int] = CURVE_SEEDS,
    robot: RobotParams | None = None,
    final: str | Path | None = None,
    trust: bool = False,
    on_point: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Evaluate each checkpoint of ``folder`` (and the ``final`` model, at its recorded timesteps)
    on the generated routes of ``seeds``. ``trust``: as :func:`~linefollow_agents.evaluate.load_policy`
    (checkpoints are pickles; only a run you made yourself should be trusted)."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty: expected at least one evaluation route seed")
    models = checkpoint_files(folder)
    if final is not None:
        policy = load_policy(final, trust=trust)
        steps = int(policy.metadata.get("training", {}).get("timesteps", models[-1][0]))
        if steps not in dict(models):  # a run that kept a checkpoint ([selection]) ships that one
            models = sorted([*models, (steps, Path(final))])
    routes = [f"random:{s}" for s in seeds]
    points, name = [], None
    for steps, path in models:
        policy = load_policy(path, trust=trust)
        name = name or policy.metadata.get("checkpoint_of", policy.name)
        point = curve_point(steps, evaluate_batch(policy, routes, robot))
        points.append(point)
        if on_point is not None:
            on_point(point)
    return {"policy": name, "seeds": [seeds[0], seeds[-1]], "routes": len(seeds), "points": points}


__all__ = ["CURVE_SEEDS", "NoCheckpointsError", "checkpoint_files", "curve_point", "learning_curve"]
