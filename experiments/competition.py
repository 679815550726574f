"""The hand-coded modes on the shipped competition tracks (crossings, gaps, acute corners, tight
arcs): the main job's table after the paper's Tables I and II.

The paper's controllers were designed for its four routes; a failure here (an acute corner, a
tight arc) is the honest result the learning work sets out to beat, not a bug of the track.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from linefollow_env.parameters import RobotParams
from linefollow_env.scenario import COMPETITION_ROUTES, resolve_scenario

from . import paper

#: What each shipped competition file tests (docs/competition_routes.md has the drawings).
FEATURES = {
    "competition1": "figure-eight, one 90 deg crossing",
    "competition2": "a single break, a dashed stretch, a break on an arc",
    "competition3": "acute corners of 120 and 135 deg",
    "competition4": "tight arcs, radius 0.8-1.2 m",
}


def competition_rows(robot: RobotParams, progress: bool = False) -> list[dict[str, Any]]:
    """Both hand-coded modes on every shipped competition file: one row per (route, mode)."""
    from .reproduce import run_all  # the paper job's runner: the same env, controller and rollout

    scenarios = {name: resolve_scenario(name) for name in COMPETITION_ROUTES}
    results = run_all(scenarios, robot, progress)
    rows = []
    for (route, mode), run in results.items():
        m = run.metrics
        rows.append(
            {
                "route": route,
                "features": FEATURES.get(route, ""),
                "mode": mode,
                "completed": bool(m["completed"]),
                "progress_m": float(m["progress_m"]),
                "route_length_m": float(m["route_length_m"]),
                "lateral_rmse_m": float(m["lateral_rmse_m"]),
                "max_abs_lateral_m": float(m["max_abs_lateral_m"]),
                "heading_mse_rad2": float(m["heading_mse_rad2"]),
                "line_lost_s": float(m["line_lost_s"]),
                "time_s": float(m["time_s"]),
            }
        )
    return rows


def format_competition_table(rows: list[dict[str, Any]]) -> str:
    """The rows as text."""
    lines = [
        "Competition tracks (routes/competition*.xml) - the paper's hand-coded modes",
        f"{'route':<14}{'mode':<13}{'done':>5}{'progress':>15}{'lat RMSE':>10}{'max |e_y|':>10}"
        f"{'head MSE':>10}{'lost s':>8}{'time s':>8}  features",
    ]
    for r in rows:
        progress = f"{r['progress_m']:.1f}/{r['route_length_m']:.1f} m"
        lines.append(
            f"{r['route']:<14}{paper.MODE_LABELS[r['mode']]:<13}{'yes' if r['completed'] else 'NO':>5}{progress:>15}"
            f"{r['lateral_rmse_m']:>10.4f}{r['max_abs_lateral_m']:>10.3f}{r['heading_mse_rad2']:>10.5f}"
            f"{r['line_lost_s']:>8.2f}{r['time_s']:>8.1f}  {r['features']}"
        )
    return "\n".join(lines)


def write_competition(rows: list[dict[str, Any]], out_dir: Path, report: Path | None = None) -> Path:
    """``competition.json`` in ``out_dir``; with ``report``, the table appended to that Markdown file."""
    path = out_dir / "competition.json"
    path.write_text(json.dumps(rows, indent=2))
    if report is not None:
        lines = [
            "",
            "## Competition tracks (the hand-coded modes)",
            "",
            "| route | features | mode | completed | progress (m) | lateral RMSE (m) | max abs e_y (m) | "
            "heading MSE (rad²) | line lost (s) |",
            "|---|---|---|---|---:|---:|---:|---:|---:|",
        ]
        for r in rows:
            lines.append(
                f"| {r['route']} | {r['features']} | {paper.MODE_LABELS[r['mode']]} "
                f"| {'yes' if r['completed'] else 'no'} "
                f"| {r['progress_m']:.1f} / {r['route_length_m']:.1f} | {r['lateral_rmse_m']:.4f} "
                f"| {r['max_abs_lateral_m']:.3f} | {r['heading_mse_rad2']:.5f} | {r['line_lost_s']:.2f} |"
            )
        with report.open("a", encoding="utf-8") as handle:
            handle.write("\n".join(lines) + "\n")
    return path
