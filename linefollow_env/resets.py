"""What the single env and the vector env do alike at reset: options, random routes, randomisation.

``reset(options=...)`` overrides of the scenario's start (:data:`RESET_OPTIONS`), the
``route="random"`` marker, and drawing a robot's domain-randomisation variation for its coming
episode, written once so that a vector env's robot starts as the single env's would.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .parameters import is_real, shown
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


def check_options(options: Any, extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """``reset(options=...)`` as a dict, its form checked: ``None`` or a dict whose keys are among
    :data:`RESET_OPTIONS` (and ``extra``, e.g. the vector env's ``reset_mask``)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(
            f"reset options={shown(options)} are invalid: expected None or a dict with any of {sorted(RESET_OPTIONS)}"
        )
    valid = RESET_OPTIONS | set(extra)
    unknown = [key for key in options if not (isinstance(key, str) and key in valid)]
    if unknown:
        names = ", ".join(sorted(shown(key) for key in unknown))
        raise ValueError(f"unknown reset option(s) {names}: expected any of {sorted(valid)}")
    return options


def _option(key: str, value: Any, low: float, high: float, high_open: bool, unit: str) -> float:
    """A reset option's value: a real number (not a bool) in range, compared before any conversion."""
    inside = is_real(value) and low <= value and (value < high if high_open else value <= high)
    if not inside:
        finite = is_real(value) and (not isinstance(value, (float, np.floating)) or math.isfinite(value))
        what = "a real number" if not is_real(value) else ("a finite number" if not finite else "a value")
        end = ")" if high_open else "]"
        valid = f"{what} in [{low:g}, {high:g}{end} {unit}"
        raise ValueError(f"reset option {key}={shown(value)} is invalid: expected {valid}")
    return float(value)


def start_from_options(
    start: StartPose, options: Any, route: Route, off_route_m: float, sensor_offset_m: float = 0.0
) -> StartPose:
    """The scenario's start with ``reset(options=...)`` overrides, validated.

    ``progress`` in [0, route length) m; ``lateral_offset`` within the env's off-route bound
    ``off_route_m`` (as the scenario loader bounds a file's start: a start beyond it would end the
    episode at once); ``heading_offset`` in [-pi, pi] rad. Each a real number (Python or numpy,
    not a bool); anything else raises ``ValueError`` naming the option, its value and the range.
    A start turned about its sensors (``sensor_offset_m`` ahead of the axle) moves the axle by
    ``-sensor_offset_m sin(heading_offset)`` sideways: options that put the axle itself beyond the
    bound are refused too.
    """
    options = check_options(options)
    if not options:
        return start
    values = {
        "progress_m": _option(
            "progress",
            options.get("progress", start.progress_m),
            0.0,
            route.total_length_m,
            True,
            "m (the route's length)",
        ),
        "lateral_offset_m": _option(
            "lateral_offset",
            options.get("lateral_offset", start.lateral_offset_m),
            -off_route_m,
            off_route_m,
            False,
            "m (the off-route bound)",
        ),
        "heading_offset_rad": _option(
            "heading_offset", options.get("heading_offset", start.heading_offset_rad), -math.pi, math.pi, False, "rad"
        ),
    }
    if "lateral_offset" in options or "heading_offset" in options:
        check_axle_on_route(StartPose(pivot=start.pivot, **values), off_route_m, sensor_offset_m, "options")
    return StartPose(pivot=start.pivot, **values)


def check_axle_on_route(start: StartPose, off_route_m: float, sensor_offset_m: float, what: str) -> None:
    """``ValueError`` naming ``what`` (``"options"``, a scenario) if ``start`` puts the axle beyond the
    off-route bound: the episode would end at its first step. A start turned about its sensors
    (``sensor_offset_m`` ahead of the axle) moves the axle ``-sensor_offset_m sin(heading_offset)``
    sideways (on a straight; the bound's check is that of the start's straight-line geometry)."""
    lateral, heading = start.lateral_offset_m, start.heading_offset_rad
    axle = lateral - sensor_offset_m * math.sin(heading) if start.pivot == "sensors" else lateral
    if abs(axle) > off_route_m:
        about = f" (turned about the sensor array, {sensor_offset_m:g} m ahead of the axle)"
        turned = about if start.pivot == "sensors" else ""
        raise ValueError(
            f"{what} lateral_offset={lateral:g} m with heading_offset={heading:.4g} rad{turned} puts the axle "
            f"{axle:+.3f} m off the route: expected the axle within the off-route bound +-{off_route_m:g} m "
            "(the episode would end at once)"
        )


def check_route_config(route: Any, route_config: Any) -> None:
    """``route_config`` shapes generated routes only: beside another route it would be ignored."""
    if route_config is not None and not (isinstance(route, str) and route == RANDOM_ROUTE):
        raise ValueError(
            f"route_config is for generated routes (route='random'), got route={shown(route)}: "
            "drop route_config or drive route='random'"
        )
