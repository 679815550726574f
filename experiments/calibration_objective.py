"""The calibration's objective: the table cells, the text's numbers and the orderings as penalties.

``linefollow calibrate`` (calibrate.py) scores every pairing of a 3-mode and a 5-mode table with
:func:`objective_parts`; docs/calibration.md gives the weights and the reading of each number.

- **tables**: ``sum over the 16 cells of log(ours / paper)^2``;
- **text**: ``sum over the text's six numbers of log(ours / paper)^2`` (text_numbers.py: the
  3-mode's maximum lateral deviation, the 5-mode's remaining fraction of it, the four approach
  distances), weighted by ``--text-weight`` in the joint objective;
- **penalty**: hinge penalties (log units, :data:`PENALTY_WEIGHT` each) for the paper's
  orderings; a candidate with a run that does not complete gets :data:`INFEASIBLE` on top.
"""

from __future__ import annotations

import numpy as np

from . import paper as published
from .text_numbers import text_misfit, text_values

MODES = (3, 5)
#: Tables I and II (experiments/paper.py), keyed by the number of manoeuvre levels.
PAPER_HEADING = {levels: published.HEADING_TABLE[f"manoeuvre{levels}"] for levels in MODES}
PAPER_LATERAL = {levels: published.LATERAL_TABLE[f"manoeuvre{levels}"] for levels in MODES}
LATERAL_LIMIT = published.LATERAL_LIMIT_M
HEADING_LIMIT = published.HEADING_LIMIT
#: Penalty per log unit of a violated ordering (plus a margin of MARGIN log units).
PENALTY_WEIGHT = 5.0
MARGIN = 0.01
INFEASIBLE = 1e3
#: The subsets of the paper's numbers a fit can be asked to match (the orderings hold in each).
VARIANTS = ("joint", "tables", "text")


def route_keys(shape: str) -> tuple[str, str, str, str]:
    return ("route1", f"route2_{shape}", "route3", "route4")


def _hinge(smaller: np.ndarray, larger: np.ndarray) -> np.ndarray:
    """Penalty of 'smaller < larger' in log units (0 when it holds with a margin)."""
    gap = np.log(np.maximum(smaller, 1e-12)) - np.log(np.maximum(larger, 1e-12)) + MARGIN
    return np.maximum(gap, 0.0)


def constraint_terms(
    h3: np.ndarray,
    h5: np.ndarray,
    l3: np.ndarray,
    l5: np.ndarray,
    c3: np.ndarray,
    c5: np.ndarray,
    w3: np.ndarray,
    w5: np.ndarray,
) -> list[tuple[str, np.ndarray]]:
    """Named ordering violations (log units, 0 = holds); arrays ``(..., 4)`` per route, broadcastable."""
    terms: list[tuple[str, np.ndarray]] = []
    for r in range(4):
        name = f"R{r + 1}"
        terms.append((f"(1) heading 5 < 3 on {name}", _hinge(h5[..., r], h3[..., r])))
        terms.append((f"(1) lateral 5 < 3 on {name}", _hinge(l5[..., r], l3[..., r])))
        terms.append((f"(7) changes 3 < 5 on {name}", _hinge(c3[..., r] + 1.0, c5[..., r] + 1.0)))
        terms.append((f"(7) wheel-speed diff 5 < 3 on {name}", _hinge(w5[..., r], w3[..., r])))
    for label, arrays in (("heading", (h3, h5)), ("lateral", (l3, l5))):
        for mode, a in zip(MODES, arrays, strict=True):
            for r in (0, 1, 3):
                terms.append((f"(2) {label} {mode}-mode R3 worst vs R{r + 1}", _hinge(a[..., r], a[..., 2])))
            for r in (0, 2, 3):
                terms.append((f"(2) {label} {mode}-mode R2 best vs R{r + 1}", _hinge(a[..., 1], a[..., r])))
    for mode, a in zip(MODES, (l3, l5), strict=True):
        for r in (0, 1, 3):
            terms.append((f"(3) lateral {mode}-mode R{r + 1} < 0.2", _hinge(a[..., r], np.asarray(LATERAL_LIMIT))))
    terms.append(("(3) lateral 3-mode R3 > 0.2", _hinge(np.asarray(LATERAL_LIMIT), l3[..., 2])))
    terms.append(("(3) lateral 5-mode R3 < 0.2", _hinge(l5[..., 2], np.asarray(LATERAL_LIMIT))))
    for mode, a in zip(MODES, (h3, h5), strict=True):
        for r in (0, 1, 3):
            terms.append((f"(4) heading {mode}-mode R{r + 1} < 0.0262", _hinge(a[..., r], np.asarray(HEADING_LIMIT))))
        terms.append((f"(4) heading {mode}-mode R3 > 0.0262", _hinge(np.asarray(HEADING_LIMIT), a[..., 2])))
    return terms


def fit_term(h3: np.ndarray, h5: np.ndarray, l3: np.ndarray, l5: np.ndarray) -> np.ndarray:
    """Sum over the 16 cells of log(ours / paper)^2."""
    total = np.zeros(np.broadcast_shapes(h3.shape, h5.shape)[:-1])
    for ours, paper in ((h3, PAPER_HEADING[3]), (h5, PAPER_HEADING[5])):
        total = total + np.sum(np.log(np.maximum(ours, 1e-12) / np.asarray(paper)) ** 2, axis=-1)
    for ours, paper in ((l3, PAPER_LATERAL[3]), (l5, PAPER_LATERAL[5])):
        total = total + np.sum(np.log(np.maximum(ours, 1e-12) / np.asarray(paper)) ** 2, axis=-1)
    return total


def text_of(m3: dict[str, np.ndarray], m5: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The text's numbers of every pairing (text_numbers.text_values), from per-route arrays ``(..., 4)``
    holding ``max_abs_lateral_m`` and ``reach_m`` (Route-1 is index 0, Route-3 index 2)."""
    reach = {}
    for route, mode in published.REACH_DISTANCE_M:
        arrays = m3 if mode == "manoeuvre3" else m5
        reach[route, mode] = arrays["reach_m"][..., published.ROUTES.index(route)]
    return text_values(m3["max_abs_lateral_m"], m5["max_abs_lateral_m"], reach)


def objective_parts(m3: dict[str, np.ndarray], m5: dict[str, np.ndarray], reading: str) -> dict[str, np.ndarray]:
    """Each part of the objective for every pairing: ``m3`` arrays ``(A, 1, 4)``, ``m5`` arrays
    ``(1, B, 4)`` -> ``(A, B)`` for ``tables``, ``text`` and ``penalty`` (INFEASIBLE included)."""
    h3, h5 = m3["heading_mse_rad2"], m5["heading_mse_rad2"]
    l3, l5 = m3[reading], m5[reading]
    terms = constraint_terms(
        h3,
        h5,
        l3,
        l5,
        m3["manoeuvre_changes"],
        m5["manoeuvre_changes"],
        m3["rms_wheel_speed_difference_m_s"],
        m5["rms_wheel_speed_difference_m_s"],
    )
    completed = np.all(m3["completed"], axis=-1) & np.all(m5["completed"], axis=-1)
    penalty = PENALTY_WEIGHT * sum(t for _, t in terms)
    tables = fit_term(h3, h5, l3, l5)
    text = np.broadcast_to(text_misfit(text_of(m3, m5)), tables.shape)
    return {"tables": tables, "text": text, "penalty": np.where(completed, penalty, INFEASIBLE + penalty)}


def combine(parts: dict[str, np.ndarray], variant: str, text_weight: float) -> np.ndarray:
    """The objective a variant minimises: ``joint`` = tables + text_weight x text, each + penalty."""
    if variant == "tables":
        return parts["tables"] + parts["penalty"]
    if variant == "text":
        return parts["text"] + parts["penalty"]
    return parts["tables"] + text_weight * parts["text"] + parts["penalty"]
