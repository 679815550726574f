"""A controller on robots that differ from the nominal one: episodes under domain randomisation,
beside the 5-manoeuvre mode on the very same robots.

A real line follower's wheels do not match, its sensors are noisy and late, its floor is not
the simulator's: :func:`evaluate_randomized` drives each route ``episodes`` times, the variation
of episode ``k`` drawn by the env's domain randomisation
(:class:`~linefollow_env.randomization.DomainRandomization`) from seed ``first_seed + k``, so the
5-manoeuvre mode, driven with the same seeds, meets the same robots, floors and starts (the
draws do not depend on the controller). Per route it reports how many episodes each completed,
the medians of the errors, and the medians over the episodes both completed of the ratios to
the 5-mode (the comparison tables' ratios, episode by episode).

``linefollow evaluate --policy observer --route route2 --randomize motor_gain_spread=0.05
--episodes 10`` prints it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.parameters import RobotParams, default_robot
from linefollow_env.randomization import DomainRandomization
from linefollow_env.scenario import Scenario

#: The most episodes a route of one call, and in all (every episode of every route is one robot of
#: one batch, and the env's and the policy's memory grow with the batch).
MAX_EPISODES = 1000
MAX_EPISODES_TOTAL = 10_000
#: The errors summarised per route (medians over its episodes), as the comparison tables show them.
SUMMARY_METRICS = ("lateral_rmse_m", "heading_mse_rad2", "rms_wheel_speed_difference_m_s", "mean_speed_m_s")


def randomization_keys() -> dict[str, type]:
    """The domain randomisation's spreads and their types (int for the latency maxima)."""
    return {f.name: int if f.type in (int, "int") else float for f in fields(DomainRandomization)}


def checked_randomization(randomize: Mapping[str, Any]) -> DomainRandomization:
    """``randomize`` as the env's domain randomisation, checked by its own rules, with at least one
    spread > 0 (ValueError naming the problem otherwise)."""
    variation = DomainRandomization.coerce(dict(randomize))
    if variation is None or not variation.enabled:
        raise ValueError(
            f"randomize={dict(randomize)!r} sets no spread (every spread is 0): expected at least one of them > 0"
        )
    return variation


def evaluate_randomized(
    policy: Any,
    routes: Sequence[str | Path | Scenario],
    randomize: Mapping[str, Any],
    episodes: int = 10,
    robot: RobotParams | None = None,
    first_seed: int = 0,
) -> list[dict[str, Any]]:
    """``episodes`` randomised episodes of ``policy`` and of the 5-manoeuvre mode on each route
    (module docstring). ``randomize``: the env's domain randomisation, at least one spread > 0.

    One row per route: ``route``, ``episodes``, ``completed`` and ``manoeuvre5_completed``
    (counts), ``failed_seeds``, ``median_<metric>`` over the completed episodes for each of
    :data:`SUMMARY_METRICS` (None if none), ``<ratio>_ratio_to_manoeuvre5_median`` /
    ``_min`` / ``_max`` over the episodes both completed (None if none), ``compared`` (how many)."""
    from .evaluate import HandCodedPolicy, evaluate_batch, route_label  # torch: only when evaluating

    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or not 1 <= episodes <= MAX_EPISODES:
        raise ValueError(f"episodes={episodes!r} is invalid: expected an integer 1..{MAX_EPISODES}")
    if isinstance(first_seed, bool) or not isinstance(first_seed, (int, np.integer)) or first_seed < 0:
        raise ValueError(f"first_seed={first_seed!r} is invalid: expected an integer >= 0")
    checked_randomization(randomize)
    robot = robot or default_robot()
    routes = list(routes)
    if not routes:
        raise ValueError("no routes given: expected at least one")
    if len(routes) * int(episodes) > MAX_EPISODES_TOTAL:
        raise ValueError(
            f"{len(routes)} routes x {episodes} episodes = {len(routes) * int(episodes)} episodes in one batch: "
            f"expected at most {MAX_EPISODES_TOTAL} (fewer routes or episodes)"
        )
    seeds = [int(first_seed) + k for k in range(int(episodes))]
    batch_routes = [route for route in routes for _ in seeds]
    batch_seeds = seeds * len(routes)
    spreads = dict(randomize)
    rows = evaluate_batch(policy, batch_routes, robot, randomize=spreads, seeds=batch_seeds)
    reference = evaluate_batch(HandCodedPolicy(5), batch_routes, robot, randomize=spreads, seeds=batch_seeds)
    out = []
    for index, route in enumerate(routes):
        mine = rows[index * len(seeds) : (index + 1) * len(seeds)]
        theirs = reference[index * len(seeds) : (index + 1) * len(seeds)]
        out.append(_summary(route_label(route), seeds, mine, theirs))
    return out


def _summary(
    label: str, seeds: list[int], rows: Sequence[dict[str, Any]], reference: Sequence[dict[str, Any]]
) -> dict[str, Any]:
    from .evaluate import RATIO_KEYS

    done = [r for r in rows if r["completed"]]
    both = [(r, f) for r, f in zip(rows, reference, strict=True) if r["completed"] and f["completed"]]
    summary: dict[str, Any] = {
        "route": label,
        "episodes": len(rows),
        "seeds": [seeds[0], seeds[-1]],
        "completed": len(done),
        "manoeuvre5_completed": sum(bool(f["completed"]) for f in reference),
        "failed_seeds": [s for s, r in zip(seeds, rows, strict=True) if not r["completed"]],
        "compared": len(both),
    }
    for key in SUMMARY_METRICS:
        summary[f"median_{key}"] = float(np.median([r[key] for r in done])) if done else None
    for key, label_ in RATIO_KEYS.items():
        ratios = [r[key] / f[key] for r, f in both if f[key]]
        for name, value in (("median", np.median), ("min", np.min), ("max", np.max)):
            summary[f"{label_}_ratio_to_manoeuvre5_{name}"] = float(value(ratios)) if ratios else None
    return summary


__all__ = [
    "MAX_EPISODES",
    "MAX_EPISODES_TOTAL",
    "SUMMARY_METRICS",
    "checked_randomization",
    "evaluate_randomized",
    "randomization_keys",
]
