"""The main job's Markdown report: tables, claims checklist, figures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from linefollow_env.jsonio import dumps
from linefollow_env.parameters import RobotParams

from . import paper


def write_report(
    out_dir: Path,
    rows: list[dict[str, Any]],
    claims: list[Any],
    results: Any,
    figures: list[Path],
    robot: RobotParams,
    elapsed_s: float,
    learned: list[dict[str, Any]] | None = None,
    learned_text: str = "",
) -> Path:
    lines = [
        "# linefollow-env: reproduction of Bakirci (2023), Tables I and II",
        "",
        "Both hand-coded controllers on the paper's four routes, through `gym.make`-able envs, "
        "with the shipped (calibrated) robot. Table I compares the paper's 'MSE (rad)' with our mean "
        "square heading error (rad²); Table II compares the paper's 'MSE (m)' with our lateral RMSE "
        "(m), the reading the calibration supports (see the README).",
        "",
    ]
    for table, title in (("heading", "Table I - heading error"), ("lateral", "Table II - lateral deviation")):
        other = "our RMSE (rad)" if table == "heading" else "our MSE (m²)"
        lines += [
            f"## {title}",
            "",
            f"| route | mode | paper | ours | ratio | {other} | completed |",
            "|---|---|---:|---:|---:|---:|---|",
        ]
        for row in rows:
            if row["table"] == table:
                value = row["rmse"] if table == "heading" else row["mse"]
                lines.append(
                    f"| {row['route']} | {paper.MODE_LABELS[row['mode']]} | {row['paper']:.6f} | {row['ours']:.6f} "
                    f"| {row['ratio']:.2f} | {value:.6f} | {'yes' if row['completed'] else 'no'} |"
                )
        lines.append("")
    ratios = [row["ratio"] for row in rows]
    if ratios:
        worst = max(max(ratios), 1 / min(ratios))
        lines += [f"All {len(ratios)} cells are within a factor of {worst:.2f} of the paper.", ""]
    if claims:
        mark = {True: "PASS", False: "FAIL", None: "INFO"}
        lines += ["## The paper's claims", ""]
        lines += [f"- **{mark[c.passed]}** ({c.number}) {c.text}: {c.detail}" for c in claims]
        lines.append("")
    lines += ["## Every controller beside the hand-coded 5-manoeuvre mode", ""]
    if learned:
        from linefollow_agents.compare import markdown_comparison

        lines += [
            "The 3- and 5-manoeuvre modes, the tuned PID (`agents/policies/pid.json`), the observer controller "
            "(`agents/policies/observer.json`: a Kalman estimate of the line inside the reading's band) and the "
            "shipped learned "
            "policies (trained on procedurally generated routes only, never on these), on the paper's four "
            "routes and the shipped competition tracks; x 5-mode = the value over the 5-manoeuvre mode's on the "
            "same route (over the part it drove where it did not complete); speed = route progress / time "
            "(time-averaged errors compare only at equal speed).",
            "",
            markdown_comparison(learned),
            "",
            "The learned policies keep the axle closer to the line by steering harder: compare the heading, "
            "comfort (RMS wheel-speed difference) and speed columns with the 5-manoeuvre mode's.",
        ]
    else:
        lines.append(learned_text)
    lines.append("")
    lines += [
        "## Per-run metrics",
        "",
        "| route | mode | time (s) | max abs e_y (m) | line lost (s) | changes |"
        " RMS dv (m/s) | within 0.2 m | within 1.5° |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (route, mode), run in results.items():
        m = run.metrics
        lines.append(
            f"| {route} | {paper.MODE_LABELS[mode]} | {m['time_s']:.1f} | {m['max_abs_lateral_m']:.3f} | "
            f"{m['line_lost_s']:.2f} | {m['manoeuvre_changes']} | {m['rms_wheel_speed_difference_m_s']:.4f} | "
            f"{100 * m['share_within_0_2m']:.0f} % | {100 * m['share_within_1_5deg']:.0f} % |"
        )
    lines.append("")
    if figures:
        lines += ["## Figures", ""]
        from .figures import CAPTIONS, SIGN_CONVENTION

        lines += [f"Sign convention of every figure: {SIGN_CONVENTION}.", ""]
        for path in figures:
            lines += [f"![{path.stem}](figures/{path.name})", "", f"*{CAPTIONS.get(path.stem, path.stem)}*", ""]
        lines.append("")
    lines += [
        "## Robot parameters",
        "",
        "```json",
        dumps(robot.to_dict(), indent=2),
        "```",
        "",
        f"Generated in {elapsed_s:.1f} s by `linefollow reproduce`.",
        "",
    ]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
