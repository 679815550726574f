"""Mass evaluation on Ray: many generated routes split into Ray tasks, merged in seed order.

``linefollow evaluate --policy P --heldout N`` uses this when ``N`` is at least
:data:`RAY_MIN_ROUTES` (and Ray is installed) or when ``--address`` is given. Each task loads the
policy by its spec (``manoeuvre5``, a shipped name, a model path the workers can read) and runs
:func:`~linefollow_agents.evaluate.evaluate_batch` on its share of the seeds; the rows come back
in seed order and are summarised by :func:`~linefollow_agents.evaluate.heldout_summary`, so the
result is the single-process one bit for bit (a route's metrics do not depend on the routes
evaluated beside it: :meth:`~linefollow_agents.evaluate.LearnedPolicy.predict_features`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from importlib.util import find_spec
from typing import Any

from .evaluate import HandCodedPolicy, LearnedPolicy, evaluate_batch, evaluate_heldout, heldout_summary, resolve_policy
from .ray_session import cluster_cpus, ray_session
from .train_config import HELDOUT_SEED_START

#: From this many held-out routes on, ``linefollow evaluate --heldout N`` spreads them over Ray
#: (below it one batched process takes seconds and Ray's start-up would dominate).
RAY_MIN_ROUTES = 2000
#: Routes per task at most: a task's batch stays small enough to leave every worker busy.
MAX_ROUTES_PER_TASK = 500


def heldout_seeds(n: int) -> range:
    """The first ``n`` held-out route seeds: :data:`~linefollow_agents.train.HELDOUT_SEEDS` and, past its
    100, the seeds after it (all at or above ``HELDOUT_SEED_START``, so never a training route)."""
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ValueError(f"--heldout {n!r} is invalid: expected a number of routes >= 1")
    return range(HELDOUT_SEED_START, HELDOUT_SEED_START + n)


def _evaluate_chunk(policy_spec: str, seeds: list[int], trust: bool = False) -> list[dict[str, Any]]:
    return evaluate_batch(resolve_policy(policy_spec, trust=trust), [f"random:{s}" for s in seeds])


def split(seeds: Sequence[int], parts: int) -> list[list[int]]:
    """``seeds`` in ``parts`` contiguous chunks of near-equal size (order kept, none empty)."""
    seeds = list(seeds)
    parts = max(1, min(parts, len(seeds)))
    size = math.ceil(len(seeds) / parts)
    return [seeds[i : i + size] for i in range(0, len(seeds), size)]


def evaluate_routes_ray(
    policy_spec: str, seeds: Sequence[int], address: str | None = None, tasks: int | None = None, trust: bool = False
) -> list[dict[str, Any]]:
    """Per-route metrics of ``policy_spec`` on the generated routes of ``seeds``, as Ray tasks (seed order).

    ``trust``: as :func:`~linefollow_agents.evaluate.load_policy`, for every worker that loads the model.
    ``tasks`` defaults to two per cluster CPU, more if a task would exceed :data:`MAX_ROUTES_PER_TASK` routes.
    """
    with ray_session(address):
        import ray

        if tasks is None:
            tasks = max(2 * int(cluster_cpus()), math.ceil(len(seeds) / MAX_ROUTES_PER_TASK))
        remote = ray.remote(num_cpus=1)(_evaluate_chunk)
        futures = [remote.remote(str(policy_spec), chunk, trust) for chunk in split(seeds, tasks)]
        return [row for rows in ray.get(futures) for row in rows]


def evaluate_heldout_ray(
    policy_spec: str, seeds: Sequence[int], address: str | None = None, tasks: int | None = None, trust: bool = False
) -> dict[str, Any]:
    """:func:`~linefollow_agents.evaluate.evaluate_heldout` of ``policy_spec`` over Ray: the same summary."""
    name = resolve_policy(policy_spec, trust=trust).name  # fails here, before Ray starts, on a bad spec
    seeds = list(seeds)
    return heldout_summary(name, seeds, evaluate_routes_ray(policy_spec, seeds, address, tasks, trust))


def evaluate_heldout_auto(
    policy_spec: str,
    seeds: Sequence[int],
    address: str | None = None,
    policy: HandCodedPolicy | LearnedPolicy | None = None,
    trust: bool = False,
) -> dict[str, Any]:
    """Over Ray when ``address`` is given or there are :data:`RAY_MIN_ROUTES` routes or more and Ray is
    installed; else in this process (with ``policy``, already loaded, when given)."""
    if address is not None or (len(seeds) >= RAY_MIN_ROUTES and find_spec("ray") is not None):
        return evaluate_heldout_ray(policy_spec, seeds, address, trust=trust)
    return evaluate_heldout(policy or resolve_policy(policy_spec, trust=trust), seeds)


__all__ = [
    "MAX_ROUTES_PER_TASK",
    "RAY_MIN_ROUTES",
    "evaluate_heldout_auto",
    "evaluate_heldout_ray",
    "evaluate_routes_ray",
    "split",
]
