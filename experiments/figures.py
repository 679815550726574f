"""The paper's figures from our runs (matplotlib, PNG): Fig. 7a/7b, 8, 9, 10 and trajectories."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.controller import level_name, manoeuvre_duties
from linefollow_env.kinematics import body_rates
from linefollow_env.motor import DiscreteMotor, wheel_speeds_rad_s
from linefollow_env.parameters import TIME_STEP_S, RobotParams
from linefollow_env.scenario import Scenario

from . import paper

COLORS = {"manoeuvre3": "tab:orange", "manoeuvre5": "tab:blue"}
#: Fig. 7a's window: straight driving, then a step into the manoeuvre at STEP_AT_S.
PROFILE_DURATION_S = 1.5
STEP_AT_S = 0.2


def manoeuvre_step_profiles(robot: RobotParams, levels: int) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """omega(t) (rad/s, clockwise positive as in the paper) after a step from straight into each right-turn level."""
    motor = DiscreteMotor.from_params(robot.motor, TIME_STEP_S)
    duties = manoeuvre_duties(robot.manoeuvres, levels)  # index level + levels
    steps = round(PROFILE_DURATION_S / TIME_STEP_S)
    step_at = round(STEP_AT_S / TIME_STEP_S)
    right_levels = np.arange(1, levels + 1)
    state = motor.steady_state(np.repeat(duties[levels][None, :], levels, axis=0))
    omega = np.zeros((steps + 1, levels))
    for k in range(1, steps + 1):
        duty = duties[right_levels + levels] if k > step_at else np.repeat(duties[levels][None, :], levels, axis=0)
        state = motor.step(state, duty)
        speed = wheel_speeds_rad_s(state) * robot.wheel_radius_m
        omega[k] = -body_rates(speed[:, 0], speed[:, 1], robot.track_width_m)[1]
    return np.arange(steps + 1) * TIME_STEP_S, {int(level): omega[:, i] for i, level in enumerate(right_levels)}


#: The sign convention of every figure: a right turn (clockwise, seen from above) is positive.
SIGN_CONVENTION = "right turn positive: ω clockwise +, v_l − v_r, heading clockwise from the start direction"
#: x axis of Figs. 8-10: the distance along the route (the projection's arc length), or the
#: straight-line distance from the start (the paper's axis is ambiguous; that one folds Route-4's
#: circle and Route-3's legs onto themselves).
X_AXES = {
    "route": "distance along the route s (m)",
    "straight-line": "straight-line distance from the start r (m)",
}
CAPTIONS = {
    "fig7a_manoeuvre_profiles": "Fig. 7a: angular velocity ω after a step from straight driving into each right-turn "
    "manoeuvre (clockwise +).",
    "fig7b_route3_omega": "Fig. 7b: angular velocity ω on Route-3 (clockwise +: right turns up).",
    "fig8_heading": "Fig. 8: heading against the distance, measured clockwise from the route's start direction "
    "(right turns up).",
    "fig9_lateral": "Fig. 9: total amount of lateral deviation |e_y| (unsigned: the distance of the axle midpoint "
    "from the centreline).",
    "fig10_wheel_speed_difference": "Fig. 10: wheel-speed difference v_l − v_r (positive in a right turn, as ω in "
    "Fig. 7).",
    "trajectories": "Trajectories of the axle midpoint over the routes (each panel at equal scale in x and y).",
}
#: Narrowest a trajectory panel may be, as a share of its height (a straight route is not a sliver).
MIN_PANEL_ASPECT = 0.45


def omega_clockwise_rad_s(trace: dict[str, np.ndarray]) -> np.ndarray:
    """Figs. 7a/7b's ω: the body rate, clockwise (a right turn) positive (the env's omega is CCW +)."""
    return -trace["omega"]


def wheel_speed_difference_right_m_s(trace: dict[str, np.ndarray]) -> np.ndarray:
    """Fig. 10's v_l − v_r: positive in a right turn, the sign of :func:`omega_clockwise_rad_s`."""
    return trace["v_left"] - trace["v_right"]


def heading_clockwise_deg(trace: dict[str, np.ndarray], start_heading_rad: float) -> np.ndarray:
    """Fig. 8's heading: degrees clockwise from the route's start direction (right turns raise it)."""
    return np.degrees(start_heading_rad - trace["theta"])


def x_values(run: Any, x_axis: str) -> np.ndarray:
    """Figs. 8-10's x values of ``run`` for ``x_axis`` (a key of :data:`X_AXES`)."""
    if x_axis not in X_AXES:
        raise ValueError(f"x_axis={x_axis!r} is invalid: expected one of {list(X_AXES)}")
    return run.trajectory.trace["progress"] if x_axis == "route" else run.distance_from_start_m


def make_figures(
    results: Any, scenarios: dict[str, Scenario], robot: RobotParams, out_dir: Path, x_axis: str = "route"
) -> list[Path]:
    """Figs. 7a, 7b, 8-10 and the trajectories as PNGs in ``out_dir``; Figs. 8-10 against ``x_axis``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if x_axis not in X_AXES:
        raise ValueError(f"x_axis={x_axis!r} is invalid: expected one of {list(X_AXES)}")
    xlabel = X_AXES[x_axis]
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    routes = [r for r in paper.ROUTES if (r, "manoeuvre3") in results and (r, "manoeuvre5") in results]

    # Fig. 7a: angular-velocity profile of every steering command; the legend beside the axes.
    fig, ax = plt.subplots(figsize=(9.5, 4.2), layout="constrained")
    for mode, levels, style in (("manoeuvre3", 3, "--"), ("manoeuvre5", 5, "-")):
        t, profiles = manoeuvre_step_profiles(robot, levels)
        for level, omega in profiles.items():
            ax.plot(t, omega, style, label=f"{paper.MODE_LABELS[mode]}: {level_name(robot.manoeuvres, levels, level)}")
    ax.axvline(STEP_AT_S, color="grey", lw=0.8)
    ax.set(
        xlabel="time t (s)",
        ylabel="angular velocity ω (rad/s, clockwise +)",
        title="Fig. 7a - ω after a step from straight driving into each manoeuvre",
    )
    fig.legend(loc="outside right center", fontsize=7)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / "fig7a_manoeuvre_profiles.png"))

    # Fig. 7b: omega over time on Route-3.
    if "route3" in routes:
        fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
        for mode in paper.MODES:
            run = results["route3", mode]
            ax.plot(
                run.trajectory.time_s,
                omega_clockwise_rad_s(run.trajectory.trace),
                color=COLORS[mode],
                lw=0.8,
                label=paper.MODE_LABELS[mode],
            )
        ax.set(xlabel="time t (s)", ylabel="ω (rad/s, clockwise +)", title="Fig. 7b - angular velocity on Route-3")
        fig.legend(loc="outside lower center", ncol=2)
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out_dir / "fig7b_route3_omega.png"))

    panels = (
        (
            8,
            "fig8_heading.png",
            "heading, clockwise from the start direction (deg)",
            lambda route, tr: heading_clockwise_deg(tr, scenarios[route].route.start_heading_rad),
        ),
        (9, "fig9_lateral.png", "lateral deviation |e_y| (m)", lambda _, tr: np.abs(tr["lateral_error"])),
        (
            10,
            "fig10_wheel_speed_difference.png",
            "wheel-speed difference v_l − v_r (m/s)",
            lambda _, tr: wheel_speed_difference_right_m_s(tr),
        ),
    )
    titles = {
        8: "Fig. 8 - heading",
        9: "Fig. 9 - total amount of lateral deviation",
        10: "Fig. 10 - wheel-speed difference (right turn +)",
    }
    for number, name, label, quantity in panels:
        fig, axes = plt.subplots(2, 2, figsize=(11, 7.6), layout="constrained")
        for ax, route in zip(axes.flat, routes, strict=False):
            for mode in paper.MODES:
                run = results[route, mode]
                ax.plot(
                    x_values(run, x_axis),
                    quantity(route, run.trajectory.trace),
                    color=COLORS[mode],
                    lw=0.8,
                    label=paper.MODE_LABELS[mode],
                )
            ax.set(title=route, xlabel=xlabel, ylabel=label)
            ax.grid(alpha=0.3)
        for ax in list(axes.flat)[len(routes) :]:
            ax.set_visible(False)
        fig.suptitle(f"{titles[number]} against the {xlabel.split(' (')[0]}")
        fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="outside lower center", ncol=2)
        paths.append(_save(fig, out_dir / name))

    # Trajectories: a 2 x 2 grid at equal scale, each panel at least MIN_PANEL_ASPECT as wide as high.
    columns = min(2, len(routes)) or 1
    rows = max(1, -(-len(routes) // columns))
    fig, axes = plt.subplots(rows, columns, figsize=(4.0 * columns, 5.2 * rows), layout="constrained", squeeze=False)
    for ax, route in zip(axes.flat, routes, strict=False):
        line = scenarios[route].route.polyline(0.05)
        ax.plot(line[:, 0], line[:, 1], color="black", lw=3, alpha=0.25, label="route")
        points = [line]
        for mode in paper.MODES:
            trace = results[route, mode].trajectory.trace
            ax.plot(trace["x"], trace["y"], color=COLORS[mode], lw=0.9, label=paper.MODE_LABELS[mode])
            points.append(np.column_stack([trace["x"], trace["y"]]))
        _equal_limits(ax, np.concatenate(points))
        ax.set(title=route, xlabel="x (m)", ylabel="y (m)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(routes) :]:
        ax.set_visible(False)
    fig.suptitle("Trajectories of the axle midpoint over the routes")
    fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="outside lower center", ncol=3)
    paths.append(_save(fig, out_dir / "trajectories.png"))
    return paths


def _equal_limits(ax: Any, points: np.ndarray, margin: float = 0.06) -> None:
    """Equal x/y scale with limits around ``points``; a panel no narrower than MIN_PANEL_ASPECT of its height."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 1e-3) * (1 + 2 * margin)
    span = np.maximum(span, MIN_PANEL_ASPECT * span[::-1])
    centre = (lo + hi) / 2
    ax.set_xlim(centre[0] - span[0] / 2, centre[0] + span[0] / 2)
    ax.set_ylim(centre[1] - span[1] / 2, centre[1] + span[1] / 2)
    ax.set_aspect("equal", adjustable="box")


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
