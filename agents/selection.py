"""Model selection: keep the training checkpoint that is best on validation routes.

PPO's last updates can undo what earlier ones learnt (the first shipped ``ppo_steer`` run: its
4 M-step checkpoint drove Route-3 at 0.73x the 5-mode's lateral error, the update after it at
2.31x). A hyper-parameter file's ``[selection]`` table makes a run save a candidate every
``every`` timesteps (and its final model) and ship the candidate with the best validation
objective instead of the last one.

The validation routes are generated routes of their own seeds, :data:`VALIDATION_SEED_START`
upward: disjoint from every training route (below 1_000_000), from the held-out routes
(1_000_000 .. 1_000_199) and from the table search's (700_000 ..), and never the paper's four
routes or the competition tracks, which stay test data. They mix the presets as the table
search does (:data:`linefollow_agents.table_search.ROUTE_MIX`: paper-like routes and the
competition preset at two difficulties). The objective is the table search's
(:func:`linefollow_agents.table_search.score`): the mean lateral-RMSE ratio to the 5-manoeuvre
mode over the routes both complete, plus penalties for heading, comfort and speed worse than
the 5-mode's and for every route not completed — the dominance bar written as one number. The
ratios (pooled ones too) are over the routes both complete (``both_completed``): a route a
candidate fails costs the failure penalty, not also its errors while it circles off the line
(which once outweighed everything: a run kept its 0.5 M-step candidate, 18 of 40 completed).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from linefollow_env.parameters import RobotParams
from linefollow_env.scenario import Scenario

from .evaluate import HandCodedPolicy, evaluate_batch, load_policy
from .learning_curve import checkpoint_files
from .table_search import make_route, route_preset, score
from .train import update_metadata
from .train_config import SelectionConfig, TrainConfig

#: First seed of the validation routes (route i: seed VALIDATION_SEED_START + i).
VALIDATION_SEED_START = 2_000_000
#: How the candidates are scored (recorded in a run's metadata). Runs selected before the ratios
#: were pooled over the routes both complete record "linefollow_agents.table_search.score".
OBJECTIVE = "linefollow_agents.table_search.score(both_completed=True)"
#: The score keys a candidate's record keeps (see :func:`linefollow_agents.table_search.score`).
CANDIDATE_KEYS = (
    "objective",
    "completed",
    "routes",
    "lateral_ratio_route_mean",
    "comfort_ratio_route_mean",
    "heading_ratio_route_max",
    "route_violation",
)


def validation_routes(count: int, robot: RobotParams | None = None) -> list[Scenario]:
    """The first ``count`` validation routes (the module docstring)."""
    SelectionConfig(every=1, routes=count)  # the same bounds as a file's
    return [make_route(VALIDATION_SEED_START + i, route_preset(i, count), robot) for i in range(count)]


def select_checkpoint(
    candidates: Sequence[tuple[int, Path]],
    routes: int,
    robot: RobotParams | None = None,
    on_candidate: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Score each ``(steps, model file)`` of ``candidates`` on ``routes`` validation routes;
    return the record: the routes' seeds, every candidate's score and the chosen one (the lowest
    objective; of equals the one completing most routes, then the earliest). The files are
    loaded as trusted: only pass a run's own."""
    if not candidates:
        raise ValueError("candidates is empty: expected at least one (steps, model file)")
    scenarios = validation_routes(routes, robot)
    reference = evaluate_batch(HandCodedPolicy(5), scenarios, robot)
    scored = []
    for steps, path in candidates:
        rows = evaluate_batch(load_policy(path, trust=True), scenarios, robot)
        result = score(rows, reference, both_completed=True)
        # JSON has no inf: a candidate without a ratio (it completed no route the 5-mode does) scores None.
        entry = {"steps": int(steps), **{k: _json_number(result[k]) for k in CANDIDATE_KEYS}}
        scored.append(entry)
        if on_candidate is not None:
            on_candidate(entry)
    # Lowest objective; of equals (e.g. none scored) the one completing most, then the earliest.
    best = min(range(len(scored)), key=lambda k: (_finite(scored[k]["objective"]), -scored[k]["completed"], k))
    return {
        "validation_seeds": [VALIDATION_SEED_START, VALIDATION_SEED_START + routes - 1],
        "routes": routes,
        "manoeuvre5_completed": sum(bool(r["completed"]) for r in reference),
        "objective": OBJECTIVE,
        "candidates": scored,
        "chosen_steps": scored[best]["steps"],
    }


def keep_best(
    config: TrainConfig, model: Any, model_path: Path, folder: Path, record: Callable[..., Any], progress: bool
) -> tuple[Any, dict[str, Any]]:
    """Save the candidate of ``folder`` (and the final ``model``) best on the validation routes
    as ``model_path`` and its metadata with the ``selection`` record (every candidate's score);
    ``record(model, path, checkpoint=False)`` saves a model with its metadata (as in
    :func:`linefollow_agents.train.train`). Returns the chosen model and its metadata."""
    assert config.selection is not None
    trained = int(model.num_timesteps)
    final = folder / f"{config.name}_{trained}_steps.zip"
    if not final.exists():
        record(model, final, checkpoint=True)
    candidates = checkpoint_files(folder)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(candidates), unit="model", desc=f"{config.name} selection", dynamic_ncols=True)
    try:
        result = select_checkpoint(
            candidates, config.selection.routes, on_candidate=None if bar is None else lambda _: bar.update()
        )
    finally:
        if bar is not None:
            bar.close()
    chosen = dict(candidates)[result["chosen_steps"]]
    model = type(model).load(chosen, device="cpu")
    record(model, model_path)
    metadata = update_metadata(model_path.with_suffix(".json"), selection={**result, "trained_timesteps": trained})
    return model, metadata


def _finite(value: float | None) -> float:
    return value if value is not None and math.isfinite(value) else math.inf


def _json_number(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


__all__ = [
    "OBJECTIVE",
    "VALIDATION_SEED_START",
    "keep_best",
    "select_checkpoint",
    "validation_routes",
]
