"""The trade-off figure of the memory lookup tables: lateral RMSE against RMS wheel-speed difference.

:func:`pareto_figure` draws, per paper route, the 3-mode, the 5-mode, the tuned PID and the
observer controller as points and the family of learned tables of the comfort-weight sweep
(``agents/policies/table_sweep.json``, written by :func:`linefollow_agents.table_search.summarise`
from ``linefollow learn-table --comfort-weight W`` runs) as a line, the shipped table as a star,
the shipped learned policies (PPO, DQN) as points when the comparison's rows are given, and the
dominance box (at most the 5-mode's comfort and 0.7 x its lateral RMSE) shaded.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from linefollow_env.parameters import RobotParams

#: Where the sweep's family ships.
SWEEP_FILE = Path(__file__).resolve().parents[1] / "agents" / "policies" / "table_sweep.json"
#: The lateral bar of the dominance box (x the 5-mode's lateral RMSE).
LATERAL_BAR = 0.7
BASELINE_STYLE = {
    "manoeuvre3": ("tab:orange", "s", "3-manoeuvre"),
    "manoeuvre5": ("tab:blue", "o", "5-manoeuvre"),
    "pid": ("tab:green", "^", "PID"),
    "observer": ("tab:red", "h", "observer (Kalman + state feedback)"),
}
#: Markers of the shipped learned policies (any other name: grey).
LEARNED_STYLE = {
    "ppo_steer": ("tab:purple", "P", "ppo_steer (at cruise)"),
    "ppo_pwm": ("tab:brown", "v", "ppo_pwm (1.03-1.05x speed)"),
    "dqn_manoeuvre5": ("tab:olive", "X", "dqn_manoeuvre5"),
    "ppo_residual": ("tab:cyan", "D", "ppo_residual (PID + PPO, 1.01-1.04x)"),
}


def pareto_figure(
    out_dir: str | Path,
    sweep_file: str | Path = SWEEP_FILE,
    robot: RobotParams | None = None,
    rows: Sequence[dict[str, Any]] | None = None,
) -> Path:
    """``out_dir/pareto.png`` (see the module docstring). ``rows``: the comparison's rows
    (:func:`linefollow_agents.compare.comparison_rows`), whose baselines and shipped learned
    policies are drawn; without them the baselines are evaluated afresh."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from linefollow_agents.compare import baseline_rows
    from linefollow_env.scenario import PAPER_ROUTES

    sweep = json.loads(Path(sweep_file).read_text())
    if rows is None:
        rows = baseline_rows(robot, routes=PAPER_ROUTES)
    baselines = [r for r in rows if r["policy"] in BASELINE_STYLE]
    learned = [
        r for r in rows if r["policy"] not in BASELINE_STYLE and r["policy"] != "table_memory" and r["completed"]
    ]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 2, figsize=(10, 8), layout="constrained")
    for ax, route in zip(axes.flat, PAPER_ROUTES, strict=True):
        five = next(r for r in baselines if r["route"] == route and r["policy"] == "manoeuvre5")
        x5, y5 = five["rms_wheel_speed_difference_m_s"], five["lateral_rmse_m"]
        ax.fill_between([0, x5], 0, LATERAL_BAR * y5, color="tab:blue", alpha=0.08, label="dominance box")
        for row in baselines:
            if row["route"] != route:
                continue
            color, marker, label = BASELINE_STYLE.get(row["policy"], ("grey", "x", row["policy"]))
            ax.plot(
                row["rms_wheel_speed_difference_m_s"], row["lateral_rmse_m"], marker, color=color, ms=9, label=label
            )
        family = [(m, _route(m, route)) for m in sweep["members"]]
        family = [(m, r) for m, r in family if r is not None]
        family.sort(key=lambda item: item[1]["rms_wheel_speed_difference_m_s"])
        xs = [r["rms_wheel_speed_difference_m_s"] for _, r in family]
        ys = [r["lateral_rmse_m"] for _, r in family]
        ax.plot(xs, ys, "-", color="tab:red", marker="D", ms=5, label="learned tables (comfort-weight sweep)")
        for (member, _), x, y in zip(family, xs, ys, strict=True):
            ax.annotate(
                f"w={member['comfort_weight']:g}", (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points"
            )
        for row in learned:
            if row["route"] == route:
                color, marker, label = LEARNED_STYLE.get(row["policy"], ("grey", "x", row["policy"]))
                x, y = row["rms_wheel_speed_difference_m_s"], row["lateral_rmse_m"]
                ax.plot(x, y, marker, color=color, ms=9, label=label)
        shipped = _route(sweep.get("shipped", {}), route)
        if shipped is not None:
            ax.plot(
                shipped["rms_wheel_speed_difference_m_s"],
                shipped["lateral_rmse_m"],
                "*",
                color="black",
                ms=13,
                label="shipped table",
            )
        ax.set(title=route, xlabel="RMS wheel-speed difference (m/s)", ylabel="lateral RMSE (m)")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle("Precision against comfort: paper modes, PID, observer, learned memory tables and shipped policies")
    path = out / "pareto.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _route(member: dict[str, Any], route: str) -> dict[str, Any] | None:
    return next((r for r in member.get("paper_routes", []) if r["route"] == route and r["completed"]), None)


__all__ = ["SWEEP_FILE", "pareto_figure"]
