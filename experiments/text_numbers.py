"""Our readings of the numbers the paper's text gives beside its tables (docs/calibration.md).

- **maximum lateral deviation** of the 3-mode, "up to 0.37 metres": the largest ``|e_y|`` of any
  3-mode run, over the four routes (``max_abs_lateral_m``);
- the 5-mode's "up to 65 % less lateral deviation": the largest reduction of that maximum over the
  routes, ``max_r (1 - max5_r / max3_r)``; compared through the fraction that remains
  (``min_r max5_r / max3_r`` against 0.35), the quantity a factor tolerance suits;
- **distance to reach the line** (Fig. 8's prose, Route-1 and Route-3): the distance travelled
  (odometer) at the first step from which the axle midpoint stays over the painted line
  (``|e_y| <= w / 2``) for :data:`~linefollow_experiments.paper.REACH_HOLD_M` of travel.

Every function is pure and batched, shared by ``linefollow calibrate`` (the fit) and
``linefollow reproduce`` (the checklist), so both read the paper the same way.
"""

from __future__ import annotations

import numpy as np

from . import paper

#: The routes and modes whose approach distance the text gives, in a fixed order.
REACH_KEYS = tuple(paper.REACH_DISTANCE_M)
#: What a run that never reaches the line counts as in the fit (m): far beyond any paper value.
NEVER_REACHED_M = 1e3


def reach_distance_m(
    lateral_m: np.ndarray, distance_m: np.ndarray, tolerance_m: float, hold_m: float = paper.REACH_HOLD_M
) -> np.ndarray:
    """Distance travelled when each robot reaches the line (NaN if it never does).

    ``lateral_m`` and ``distance_m`` are ``(T, N)`` step-major traces (step 0 = the reset state);
    the result ``(N,)`` is ``distance_m[i]`` of the first step ``i`` that starts a run of steps
    with ``|lateral_m| <= tolerance_m`` lasting at least ``hold_m`` of travel.
    """
    lateral_m, distance_m = np.atleast_2d(lateral_m.T).T, np.atleast_2d(distance_m.T).T
    if lateral_m.shape != distance_m.shape:
        raise ValueError(f"lateral {lateral_m.shape} and distance {distance_m.shape} traces differ in shape")
    inside = np.abs(lateral_m) <= tolerance_m
    steps = np.arange(len(inside))[:, None]
    starts = inside & ~np.vstack([np.zeros_like(inside[:1]), inside[:-1]])
    run_start = np.maximum.accumulate(np.where(starts, steps, -1), axis=0)
    start_distance = np.take_along_axis(distance_m, np.maximum(run_start, 0), axis=0)
    held = inside & (distance_m - start_distance >= hold_m)
    first = np.argmax(held, axis=0)
    found = held[first, np.arange(held.shape[1])]
    return np.where(found, start_distance[first, np.arange(held.shape[1])], np.nan)


def max_deviation(max3: np.ndarray, max5: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """From per-route maxima ``(..., 4)``: the 3-mode's largest and the smallest 5-/3-mode fraction."""
    return np.max(max3, axis=-1), np.min(max5 / np.maximum(max3, 1e-12), axis=-1)


def text_targets() -> dict[str, float]:
    """The paper's text numbers in the order of :func:`text_values`."""
    targets = {
        "max_lateral_3mode_m": paper.MAX_LATERAL_3MODE_M,
        "max_lateral_fraction_5mode": 1.0 - paper.MAX_LATERAL_REDUCTION,
    }
    targets.update({f"reach_{route}_{mode}_m": d for (route, mode), d in paper.REACH_DISTANCE_M.items()})
    return targets


def text_values(max3: np.ndarray, max5: np.ndarray, reach: dict[tuple[str, str], np.ndarray]) -> dict[str, np.ndarray]:
    """Our values of the text's numbers (keys of :func:`text_targets`), broadcast over any batch."""
    largest, fraction = max_deviation(max3, max5)
    values = {"max_lateral_3mode_m": largest, "max_lateral_fraction_5mode": fraction}
    values.update({f"reach_{route}_{mode}_m": reach[route, mode] for route, mode in REACH_KEYS})
    return values


def text_misfit(values: dict[str, np.ndarray]) -> np.ndarray:
    """Sum over the text's numbers of ``log(ours / paper)^2`` (a run that never reaches the line
    counts as :data:`NEVER_REACHED_M`)."""
    total: np.ndarray | float = 0.0
    for key, target in text_targets().items():
        ours = np.nan_to_num(np.asarray(values[key], dtype=float), nan=NEVER_REACHED_M)
        total = total + np.log(np.maximum(ours, 1e-6) / target) ** 2
    return np.asarray(total)


def within(ours: float, target: float, factor: float) -> bool:
    """``ours`` within ``factor`` of ``target`` either way (False for NaN)."""
    return bool(target / factor <= ours <= target * factor)
