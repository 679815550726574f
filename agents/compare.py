"""The comparison table: every controller beside the 5-manoeuvre mode on the paper's four routes
and the shipped competition tracks (crossings, gaps, acute corners, tight arcs).

One row per (controller, route): the paper's two hand-coded modes, the tuned PID
(:mod:`linefollow_agents.pid`) and each shipped learned policy, with lateral RMSE, heading mean
square, RMS wheel-speed difference (comfort) and mean speed (route progress / time), each with
its ratio to the 5-manoeuvre mode's on the same route, and completion. Time-averaged errors
only compare at equal speed, hence the speed column. The main job prints it
(:func:`format_comparison`) and writes it into its report (:func:`markdown_comparison`); both
come from the one column list :data:`COLUMNS`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from linefollow_env.parameters import RobotParams

from .evaluate import (
    COMPARED_POLICIES,
    COMPARISON_ROUTES,
    POLICIES_DIR,
    HandCodedPolicy,
    load_policy,
    manoeuvre5_baseline,
    route_rows,
)
from .memory_export import MemoryTablePolicy, load_memory_table
from .observer import OBSERVER_FILE, ObserverPolicy, load_observer
from .pid import PID_FILE, PIDPolicy, load_pid
from .table_policy import TABLE_FILE, TablePolicy, load_table

#: (header, cell) of each column; a cell formats one row.
COLUMNS: tuple[tuple[str, Callable[[dict[str, Any]], str]], ...] = (
    ("controller", lambda r: r["policy"]),
    ("route", lambda r: r["route"]),
    ("lateral RMSE (m)", lambda r: f"{r['lateral_rmse_m']:.4f}"),
    ("x 5-mode", lambda r: f"{r['lateral_rmse_ratio_to_manoeuvre5']:.2f}"),
    ("heading MSE (rad2)", lambda r: f"{r['heading_mse_rad2']:.5f}"),
    ("x 5-mode", lambda r: f"{r['heading_mse_ratio_to_manoeuvre5']:.2f}"),
    ("RMS dv (m/s)", lambda r: f"{r['rms_wheel_speed_difference_m_s']:.3f}"),
    ("x 5-mode", lambda r: f"{r['rms_wheel_speed_difference_ratio_to_manoeuvre5']:.2f}"),
    ("speed (m/s)", lambda r: f"{r['mean_speed_m_s']:.3f}"),
    ("x 5-mode", lambda r: f"{r['mean_speed_ratio_to_manoeuvre5']:.2f}"),
    ("done", lambda r: "yes" if r["completed"] else "NO"),
)


def baseline_rows(
    robot: RobotParams | None = None,
    baseline: dict[str, dict[str, Any]] | None = None,
    pid: bool = True,
    routes: Sequence[str] = COMPARISON_ROUTES,
) -> list[dict[str, Any]]:
    """Rows of the 3-mode, the 5-mode and (when ``pid`` and shipped) the tuned PID and the tuned
    observer controller (``policies/observer.json``)."""
    baseline = baseline or manoeuvre5_baseline(robot, routes)
    policies: list[Any] = [HandCodedPolicy(3), HandCodedPolicy(5)]
    if pid and PID_FILE.is_file():
        policies.append(PIDPolicy(load_pid(), robot))
    if pid and OBSERVER_FILE.is_file():
        policies.append(ObserverPolicy(load_observer(), robot))
    return [row for policy in policies for row in route_rows(policy, routes, baseline, robot)]


def comparison_rows(
    names: Sequence[str] = COMPARED_POLICIES,
    robot: RobotParams | None = None,
    routes: Sequence[str] = COMPARISON_ROUTES,
) -> list[dict[str, Any]]:
    """The baselines' rows, then the shipped memory table's (the deployable controller,
    ``policies/table_memory.json``), each shipped learned policy's (our own files only,
    hash-checked) and, after a policy, its distilled memory table where one is shipped
    (``policies/<name>_memory.json``, :mod:`linefollow_agents.memory_export`), on ``routes``
    (the paper's four and the competition tracks)."""
    baseline = manoeuvre5_baseline(robot, routes)
    rows = baseline_rows(robot, baseline, routes=routes)
    if TABLE_FILE.is_file():
        rows.extend(route_rows(TablePolicy(load_table(TABLE_FILE, robot)), routes, baseline, robot))
    for name in names:
        policy = load_policy(POLICIES_DIR / f"{name}.zip", shipped_only=True)
        rows.extend(route_rows(policy, routes, baseline, robot))
        memory = POLICIES_DIR / f"{name}_memory.json"
        if memory.is_file():
            table = MemoryTablePolicy(load_memory_table(memory), memory.stem)
            rows.extend(route_rows(table, routes, baseline, robot))
    return rows


def format_comparison(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a fixed-width text table (the main job's output)."""
    cells = [[cell(r) for _, cell in COLUMNS] for r in rows]
    headers = [header for header, _ in COLUMNS]
    widths = [max(len(h), *(len(c[k]) for c in cells)) for k, h in enumerate(headers)]

    def line(values: Sequence[str]) -> str:
        return "  ".join(
            v.ljust(w) if k < 2 else v.rjust(w) for k, (v, w) in enumerate(zip(values, widths, strict=True))
        )

    title = (
        "Every controller on the paper's routes and the competition tracks beside the 5-manoeuvre mode "
        "(x 5-mode: ratio to its value on the route, over the part it drove where it did not complete; speed: "
        "route progress / time). Learned policies and the PID's gains: from generated routes only."
    )
    return "\n".join([title, line(headers), *(line(c) for c in cells)])


def markdown_comparison(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a Markdown table (the main job's report)."""
    headers = [header.replace("rad2", "rad²") for header, _ in COLUMNS]
    align = ["---" if k < 2 else "---:" for k in range(len(COLUMNS))]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(cell(r) for _, cell in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


__all__ = ["COLUMNS", "baseline_rows", "comparison_rows", "format_comparison", "markdown_comparison"]
