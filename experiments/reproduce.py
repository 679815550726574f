"""The main job: run the paper's two hand-coded modes on its four routes and compare.

``linefollow reproduce`` runs the 3- and 5-manoeuvre controllers through the Gymnasium env on
Route-1..4, prints Tables I and II beside the paper's values (with the ratio), checks the
paper's claims, and writes under the results folder: ``tables.json``, ``tables.csv``,
``claims.json``, per-run travel logs (``logs/*.csv``), the figures (``figures/*.png``) and
``report.md``.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.rollout import Trajectory, rollout
from linefollow_env.env import LineFollowEnv
from linefollow_env.jsonio import write_json
from linefollow_env.parameters import RobotParams, default_robot
from linefollow_env.scenario import Scenario, resolve_scenario
from linefollow_env.wrappers import TravelLog

from . import paper
from .text_numbers import max_deviation, reach_distance_m, text_targets, within


@dataclass
class Run:
    """One controller on one route."""

    route: str
    mode: str
    trajectory: Trajectory
    line_width_m: float

    @property
    def metrics(self) -> dict[str, Any]:
        return self.trajectory.metrics

    @property
    def reach_distance_m(self) -> float:
        """Distance travelled until the axle midpoint stays over the line (text_numbers.py's reading)."""
        trace = self.trajectory.trace
        return float(reach_distance_m(trace["lateral_error"], trace["distance"], self.line_width_m / 2.0)[0])

    @property
    def distance_from_start_m(self) -> np.ndarray:
        """The paper's r: straight-line distance of the axle midpoint from where it started."""
        trace = self.trajectory.trace
        return np.hypot(trace["x"] - trace["x"][0], trace["y"] - trace["y"][0])


Results = dict[tuple[str, str], Run]


def run_all(
    scenarios: dict[str, Scenario],
    robot: RobotParams | None = None,
    progress: bool = True,
    log_dir: Path | None = None,
) -> Results:
    """Run both modes on every scenario (keys are the paper's route names); with ``log_dir``,
    keep each run's travel log there (``<route>_<mode>_0000.csv``)."""
    robot = robot or default_robot()
    jobs = [(route, mode) for route in scenarios for mode in paper.MODES]
    results: Results = {}
    bar = _progress(len(jobs), progress)
    for route, mode in jobs:
        bar.set_description(f"{route} {paper.MODE_LABELS[mode]}")
        env: Any = LineFollowEnv(route=scenarios[route], action_mode=mode, robot=robot)
        controller = ManoeuvreController(env.levels)
        if log_dir is not None:
            env = TravelLog(env, log_dir, prefix=f"{route}_{mode}", file_format="csv")
        results[route, mode] = Run(route, mode, rollout(env, controller, seed=0), scenarios[route].route.line_width_m)
        env.close()
        bar.update(1)
    bar.close()
    return results


class _NoBar:
    def set_description(self, _: str) -> None: ...

    def update(self, _: int) -> None: ...

    def close(self) -> None: ...


def _progress(total: int, enabled: bool) -> Any:
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm comes with the [experiments] extra; the job runs without it too
        return _NoBar()
    return tqdm(total=total, unit="run", leave=False)


# ---------------------------------------------------------------------- tables
def table_rows(results: Results) -> list[dict[str, Any]]:
    """One row per (table, route, mode): the paper's value, ours, their ratio, MSE and RMSE."""
    rows = []
    for table, values, metric in (
        ("heading", paper.HEADING_TABLE, paper.HEADING_METRIC),
        ("lateral", paper.LATERAL_TABLE, paper.LATERAL_METRIC),
    ):
        for mode in paper.MODES:
            for index, route in enumerate(paper.ROUTES):
                run = results.get((route, mode))
                if run is None:
                    continue
                ours = float(run.metrics[metric])
                reference = values[mode][index]
                rows.append(
                    {
                        "table": table,
                        "route": route,
                        "mode": mode,
                        "paper": reference,
                        "ours": ours,
                        "metric": metric,
                        "ratio": ours / reference,
                        "mse": run.metrics[f"{table}_mse_{'rad2' if table == 'heading' else 'm2'}"],
                        "rmse": run.metrics[f"{table}_rmse_{'rad' if table == 'heading' else 'm'}"],
                        "completed": run.metrics["completed"],
                    }
                )
    return rows


def format_tables(rows: list[dict[str, Any]]) -> str:
    """Tables I and II as text, paper beside ours."""
    lines = []
    titles = {
        "heading": "Table I - heading error: paper 'MSE (rad)' vs our mean square (rad^2) [our RMSE, rad]",
        "lateral": "Table II - lateral error: paper 'MSE (m)' vs our RMSE (m) [our MSE, m^2]",
    }
    for table in ("heading", "lateral"):
        lines.append(titles[table])
        lines.append(f"{'route':<8}{'mode':<13}{'paper':>10}{'ours':>10}{'ratio':>8}{'other':>11}  done")
        for row in rows:
            if row["table"] != table:
                continue
            other = row["rmse"] if table == "heading" else row["mse"]
            lines.append(
                f"{row['route']:<8}{paper.MODE_LABELS[row['mode']]:<13}{row['paper']:>10.6f}{row['ours']:>10.6f}"
                f"{row['ratio']:>8.2f}{other:>11.6f}  {'yes' if row['completed'] else 'NO'}"
            )
        lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------- claims
@dataclass
class Claim:
    number: int
    text: str
    passed: bool | None  # None: reported, not a pass/fail claim
    detail: str


def check_claims(results: Results) -> list[Claim]:
    """The paper's claims, each with our numbers."""
    have = all((route, mode) in results for route in paper.ROUTES for mode in paper.MODES)
    if not have:
        return []

    def m(route: str, mode: str, key: str) -> float:
        return float(results[route, mode].metrics[key])

    h, lat = paper.HEADING_METRIC, paper.LATERAL_METRIC
    claims = []
    worse = [
        (route, key)
        for route in paper.ROUTES
        for key in (h, lat)
        if not m(route, "manoeuvre5", key) < m(route, "manoeuvre3", key)
    ]
    claims.append(
        Claim(
            1,
            "5-mode below 3-mode on every route, heading and lateral",
            not worse,
            "holds on all 8 pairs" if not worse else f"fails for {worse}",
        )
    )
    ordering_ok, notes = True, []
    for mode in paper.MODES:
        for key, label in ((h, "heading"), (lat, "lateral")):
            values = {route: m(route, mode, key) for route in paper.ROUTES}
            worst, best = max(values, key=values.get), min(values, key=values.get)
            ordering_ok &= worst == "route3" and best == "route2"
            notes.append(f"{paper.MODE_LABELS[mode]} {label}: worst {worst}, best {best}")
    claims.append(Claim(2, "Route-3 the worst route in both modes, Route-2 the best", ordering_ok, "; ".join(notes)))
    lateral = {(r, mo): m(r, mo, lat) for r in paper.ROUTES for mo in paper.MODES}
    limit = paper.LATERAL_LIMIT_M
    ok3 = all(lateral[r, mo] <= limit for r in ("route1", "route2", "route4") for mo in paper.MODES)
    ok3 &= lateral["route3", "manoeuvre3"] > limit >= lateral["route3", "manoeuvre5"]
    claims.append(
        Claim(
            3,
            "lateral RMSE within 0.2 m on routes 1, 2, 4; Route-3 over it in 3-mode, within in 5-mode",
            ok3,
            ", ".join(f"{r}/{mo[-1]}: {v:.3f} m" for (r, mo), v in lateral.items()),
        )
    )
    heading = {(r, mo): m(r, mo, h) for r in paper.ROUTES for mo in paper.MODES}
    ok4 = all((heading[r, mo] > paper.HEADING_LIMIT) == (r == "route3") for r, mo in heading)
    claims.append(
        Claim(
            4,
            "heading (Table I value) within 0.0262 on all routes but Route-3, which exceeds it",
            ok4,
            ", ".join(f"{r}/{mo[-1]}: {v:.4f}" for (r, mo), v in heading.items()),
        )
    )
    max3 = np.array([m(r, "manoeuvre3", "max_abs_lateral_m") for r in paper.ROUTES])
    max5 = np.array([m(r, "manoeuvre5", "max_abs_lateral_m") for r in paper.ROUTES])
    largest, fraction = (float(v) for v in max_deviation(max3, max5))
    targets, tol = text_targets(), paper.TEXT_TOLERANCE
    ok5 = within(largest, targets["max_lateral_3mode_m"], tol)
    ok5 &= within(fraction, targets["max_lateral_fraction_5mode"], tol)
    claims.append(
        Claim(
            5,
            f"3-mode max lateral deviation within x{tol:g} of the paper's 0.37 m; the 5-mode's largest "
            f"reduction of it (paper: 65 %, i.e. 35 % remains) with the remaining fraction within x{tol:g}",
            ok5,
            f"3-mode max {largest:.3f} m ({paper.ROUTES[int(np.argmax(max3))]}), 5-mode max {max5.max():.3f} m; "
            "reduction per route "
            + ", ".join(f"{r}: {100 * (1 - b / a):.0f} %" for r, a, b in zip(paper.ROUTES, max3, max5, strict=True))
            + f"; up to {100 * (1 - fraction):.0f} %",
        )
    )
    reach = {key: results[key].reach_distance_m for key in paper.REACH_DISTANCE_M}
    ok6 = all(within(reach[key], d, tol) for key, d in paper.REACH_DISTANCE_M.items())
    claims.append(
        Claim(
            6,
            f"distance travelled to reach the line (axle midpoint over the line for {paper.REACH_HOLD_M:g} m) "
            f"within x{tol:g} of the paper's",
            ok6,
            ", ".join(
                f"{r} {paper.MODE_LABELS[mo]}: {reach[r, mo]:.1f} m (paper ~{d:g} m)"
                for (r, mo), d in paper.REACH_DISTANCE_M.items()
            ),
        )
    )
    changes_ok = all(
        m(r, "manoeuvre3", "manoeuvre_changes") < m(r, "manoeuvre5", "manoeuvre_changes") for r in paper.ROUTES
    )
    speed_ok = all(
        m(r, "manoeuvre5", "rms_wheel_speed_difference_m_s") < m(r, "manoeuvre3", "rms_wheel_speed_difference_m_s")
        for r in paper.ROUTES
    )
    claims.append(
        Claim(
            7,
            "ride comfort: 3-mode fewer manoeuvre changes; 5-mode smaller wheel-speed differences",
            changes_ok and speed_ok,
            "changes 3/5: "
            + ", ".join(
                f"{r}: {m(r, 'manoeuvre3', 'manoeuvre_changes'):.0f}/{m(r, 'manoeuvre5', 'manoeuvre_changes'):.0f}"
                for r in paper.ROUTES
            )
            + "; RMS wheel-speed difference 3/5 (m/s): "
            + ", ".join(
                f"{r}: {m(r, 'manoeuvre3', 'rms_wheel_speed_difference_m_s'):.3f}/"
                f"{m(r, 'manoeuvre5', 'rms_wheel_speed_difference_m_s'):.3f}"
                for r in paper.ROUTES
            ),
        )
    )
    cells = [
        (table, route, mode, ours / ref)
        for table, values, key in (("I", paper.HEADING_TABLE, h), ("II", paper.LATERAL_TABLE, lat))
        for mode in paper.MODES
        for route, ref in zip(paper.ROUTES, values[mode], strict=True)
        for ours in (m(route, mode, key),)
    ]
    factor = paper.CELL_TOLERANCE
    outside = [c for c in cells if not within(c[3], 1.0, factor)]
    claims.append(
        Claim(
            8,
            f"all 16 cells of Tables I and II within x{factor:g} of the paper's (the calibration's target)",
            not outside,
            f"{len(cells) - len(outside)}/16 within; worst ratio "
            f"{max((c[3] for c in cells), key=lambda q: abs(math.log(q))):.2f}"
            + ("; outside: " + ", ".join(f"{t} {r}/{mo[-1]} x{q:.2f}" for t, r, mo, q in outside) if outside else ""),
        )
    )
    return claims


def format_claims(claims: list[Claim]) -> str:
    mark = {True: "PASS", False: "FAIL", None: "INFO"}
    return "\n".join(f"[{mark[c.passed]}] ({c.number}) {c.text}\n        {c.detail}" for c in claims)


# ---------------------------------------------------------------------- files
def write_results(
    results: Results, rows: list[dict[str, Any]], claims: list[Claim], out_dir: Path, meta: dict[str, Any]
) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(
        out_dir / "tables.json",
        {"meta": meta, "rows": rows, "metrics": {f"{r}/{mo}": run.metrics for (r, mo), run in results.items()}},
    )
    with (out_dir / "tables.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    write_json(out_dir / "claims.json", [c.__dict__ for c in claims])


def learned_policy_rows(robot: RobotParams, enabled: bool = True) -> tuple[list[dict[str, Any]], str]:
    """The comparison on Route-1..4 and the competition tracks: the 3- and 5-mode, the tuned PID and
    the shipped PPO and DQN policies (our own files only, SHA-256 checked), each with its ratios to
    the 5-mode and its speed."""
    if not enabled:
        return [], "Learned policies: not evaluated (--no-learned)."
    try:
        from linefollow_agents.compare import comparison_rows, format_comparison
    except ImportError as exc:  # torch / stable-baselines3 are the [train] extra
        return [], f"Learned policies: skipped ({exc.name} is not installed: pip install 'linefollow-env[train]')."
    rows = comparison_rows(robot=robot)
    return rows, format_comparison(rows)


def reproduce(
    out_dir: Path,
    routes: dict[str, str | Path | Scenario] | None = None,
    robot: RobotParams | None = None,
    figures: bool = True,
    progress: bool = True,
    echo: Any = print,
    learned: bool = True,
    figure_axis: str = "route",
) -> tuple[Results, list[dict[str, Any]], list[Claim]]:
    """The whole main job; returns the runs, the table rows and the claims. After the paper's
    tables it also runs both modes on the shipped competition tracks (``competition.json``, a
    section of ``report.md``).

    ``learned``: also evaluate the shipped learned policies on the four paper routes, beside
    the 5-manoeuvre mode (needs the ``[train]`` extra; skipped with a note without it).
    ``figure_axis``: Figs. 8-10's x axis, ``"route"`` (distance along the route) or
    ``"straight-line"`` (distance from the start)."""
    started = time.perf_counter()
    robot = robot or default_robot()
    routes = routes or {name: name for name in paper.ROUTES}
    scenarios = {name: resolve_scenario(spec) for name, spec in routes.items()}
    results = run_all(scenarios, robot, progress, log_dir=out_dir / "logs")
    rows = table_rows(results)
    claims = check_claims(results)
    meta = {"robot": robot.to_dict(), "routes": {k: s.source for k, s in scenarios.items()}}
    write_results(results, rows, claims, out_dir, meta)
    figure_paths: list[Path] = []
    if figures:
        from .figures import make_figures

        figure_paths = make_figures(results, scenarios, robot, out_dir / "figures", figure_axis)
    learned, learned_text = learned_policy_rows(robot, learned)
    if learned:
        write_json(out_dir / "learned_policies.json", learned)
        if figures:  # the trade-off figure: the baselines beside the shipped comfort sweep of learned tables
            from .table_figures import pareto_figure

            paper_rows = [r for r in learned if r["route"] in paper.ROUTES]
            figure_paths.append(pareto_figure(out_dir / "figures", robot=robot, rows=paper_rows))
    from .report import write_report

    elapsed = time.perf_counter() - started
    report = write_report(out_dir, rows, claims, results, figure_paths, robot, elapsed, learned, learned_text)
    echo(format_tables(rows))
    if claims:
        echo("Claims of the paper, checked:")
        echo(format_claims(claims))
    echo("")
    echo(learned_text)
    from .competition import competition_rows, format_competition_table, write_competition

    competition = competition_rows(robot, progress)
    write_competition(competition, out_dir, report)
    echo("")
    echo(format_competition_table(competition))
    echo(f"\nwrote {report} and {out_dir / 'tables.json'} in {time.perf_counter() - started:.1f} s")
    return results, rows, claims
