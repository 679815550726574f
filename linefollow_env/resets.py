"""What the single env and the vector env do alike at reset: options, random routes, randomisation.

``reset(options=...)`` overrides of the scenario's start (:data:`RESET_OPTIONS`), the
``route="random"`` marker, and drawing a robot's domain-randomisation variation for its coming
episode, written once so that a vector env's robot starts as the single env's would.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .randomization import DomainRandomization
from .route import Route
from .simulator import BatchSimulator, Floor, StartPose

#: The ``reset(options=...)`` keys: overrides of the scenario's start.
RESET_OPTIONS = {"progress", "lateral_offset", "heading_offset"}
#: ``route="random"``: a new procedurally generated route at every reset, from the env's seed.
RANDOM_ROUTE = "random"


def apply_randomization(
    sim: BatchSimulator,
    index: int,
    randomize: DomainRandomization | None,
    rng: np.random.Generator,
    floor: Floor,
    start: StartPose,
) -> StartPose:
    """Draw robot ``index``'s variation for the coming episode; returns its (varied) start."""
    if randomize is None or not randomize.enabled:
        return start
    variation = randomize.sample(rng, sim.robot, floor, start)
    start = variation.pop("start")
    sim.set_variation(index, **variation)
    return start


def start_from_options(start: StartPose, options: dict[str, Any] | None, route: Route) -> StartPose:
    """The scenario's start with ``reset(options=...)`` overrides, validated."""
    if not options:
        return start
    unknown = sorted(set(options) - RESET_OPTIONS)
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}: expected any of {sorted(RESET_OPTIONS)}")
    values = {}
    for key, field_name in (
        ("progress", "progress_m"),
        ("lateral_offset", "lateral_offset_m"),
        ("heading_offset", "heading_offset_rad"),
    ):
        value = options.get(key, getattr(start, field_name))
        if isinstance(value, (bool, np.bool_)) or not (
            isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)
        ):
            raise ValueError(f"reset option {key}={value!r} is invalid: expected a finite number")
        values[field_name] = float(value)
    if not 0.0 <= values["progress_m"] < route.total_length_m:
        raise ValueError(
            f"reset option progress={values['progress_m']} is off the route: expected [0, {route.total_length_m:g}) m"
        )
    return StartPose(pivot=start.pivot, **values)
