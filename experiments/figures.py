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


def make_figures(results: Any, scenarios: dict[str, Scenario], robot: RobotParams, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    routes = [r for r in paper.ROUTES if (r, "manoeuvre3") in results and (r, "manoeuvre5") in results]

    # Fig. 7a: angular-velocity profile of every steering command.
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for mode, levels, style in (("manoeuvre3", 3, "--"), ("manoeuvre5", 5, "-")):
        t, profiles = manoeuvre_step_profiles(robot, levels)
        for level, omega in profiles.items():
            ax.plot(t, omega, style, label=f"{paper.MODE_LABELS[mode]}: {level_name(robot.manoeuvres, levels, level)}")
    ax.axvline(STEP_AT_S, color="grey", lw=0.8)
    ax.set(xlabel="time t (s)", ylabel="angular velocity ω (rad/s, clockwise +)",
           title="Fig. 7a - ω after a step from straight driving into each manoeuvre")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / "fig7a_manoeuvre_profiles.png"))

    # Fig. 7b: omega over time on Route-3.
    if "route3" in routes:
        fig, ax = plt.subplots(figsize=(8, 3.8))
        for mode in paper.MODES:
            run = results["route3", mode]
            ax.plot(run.trajectory.time_s, -run.trajectory.trace["omega"], color=COLORS[mode],
                    lw=0.8, label=paper.MODE_LABELS[mode])
        ax.set(xlabel="time t (s)", ylabel="ω (rad/s, clockwise +)", title="Fig. 7b - angular velocity on Route-3")
        ax.legend()
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out_dir / "fig7b_route3_omega.png"))

    for number, key, label, scale in (
        (8, "theta", "heading θ (deg)", np.degrees),
        (9, "lateral_error", "lateral deviation e_y (m, left +)", None),
        (10, None, "wheel-speed difference v_r - v_l (m/s)", None),
    ):
        fig, axes = plt.subplots(2, 2, figsize=(11, 7))
        for ax, route in zip(axes.flat, routes, strict=False):
            for mode in paper.MODES:
                run = results[route, mode]
                trace = run.trajectory.trace
                y = trace["v_right"] - trace["v_left"] if key is None else trace[key]
                y = scale(y) if scale else y
                ax.plot(run.distance_from_start_m, y, color=COLORS[mode], lw=0.8, label=paper.MODE_LABELS[mode])
            ax.set(title=route, xlabel="distance from start r (m)", ylabel=label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        titles = {
            8: "Fig. 8 - heading vs r",
            9: "Fig. 9 - lateral deviation vs r",
            10: "Fig. 10 - wheel-speed difference vs r",
        }
        fig.suptitle(titles[number])
        names = {8: "fig8_heading.png", 9: "fig9_lateral.png", 10: "fig10_wheel_speed_difference.png"}
        paths.append(_save(fig, out_dir / names[number]))

    fig, axes = plt.subplots(1, len(routes), figsize=(4 * len(routes), 5.5))
    for ax, route in zip(np.atleast_1d(axes), routes, strict=False):
        line = scenarios[route].route.polyline(0.05)
        ax.plot(line[:, 0], line[:, 1], color="black", lw=3, alpha=0.25, label="route")
        for mode in paper.MODES:
            trace = results[route, mode].trajectory.trace
            ax.plot(trace["x"], trace["y"], color=COLORS[mode], lw=0.9, label=paper.MODE_LABELS[mode])
        ax.set(title=route, xlabel="x (m)", ylabel="y (m)", aspect="equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Trajectories of the axle midpoint over the routes")
    paths.append(_save(fig, out_dir / "trajectories.png"))
    return paths


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
