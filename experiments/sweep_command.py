"""``linefollow sweep CONFIG``: seed studies and hyper-parameter sweeps on Ray Tune (the ``[sweep]`` extra).

Examples::

    linefollow sweep agents/sweeps/ppo_pwm_seeds.toml              # local Ray, the machine's cores
    linefollow sweep ppo_pwm_seeds --timesteps 200000 --out /tmp/s   # shortened, elsewhere
    linefollow sweep ppo_pwm_seeds --address auto                  # the cluster of `ray start --head`
    linefollow sweep ppo_pwm_seeds --address ray://HOST:10001      # a remote Ray head (Ray client)
    linefollow sweep ppo_pwm_seeds --resume                        # continue an interrupted sweep

The sweep file (:mod:`linefollow_agents.sweep_config`) names a recipe of ``agents/hyperparams``,
the values to vary, the CPUs per trial and what to report. Each trial trains and evaluates
(:mod:`linefollow_agents.sweep`); the command prints a line per trial event and a final table,
and writes ``<out>/<name>/``: ``trials.csv`` / ``trials.json`` (one row per trial), ``best/``
(the best trial's model + metadata), ``timing.json`` and a figure (``seeds.png``: per-trial
bars of the lateral RMSE ratio on each paper route; ``pareto.png``: lateral RMSE ratio vs
comfort with the Pareto front). Exit code 0 when every trial finished, 1 when one failed or the
sweep was interrupted (Ctrl-C: Tune saves its state; ``--resume`` continues), 2 on bad input.
"""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path
from typing import Any

from linefollow_env.generator import MAX_BATCH_ROUTES

from .cli import CliError, Parser, int_in, writable_dir
from .train_command import TIMESTEPS_RANGE


def build_parser() -> Parser:
    parser = Parser(
        prog="linefollow sweep",
        description="Run a sweep file (recipe, values to vary, "
        "CPUs per trial, what to report) on Ray Tune: train and evaluate every trial, "
        "print a table, write results/sweeps/<name>/.",
    )
    parser.add_argument("config", help="sweep file: a .toml path or a name in agents/sweeps (ppo_pwm_seeds, ...)")
    parser.add_argument(
        "--address",
        help="an existing Ray cluster: auto (this machine's `ray start --head`), "
        "ray://HOST:PORT or HOST:PORT; default: a local Ray with this machine's cores",
    )
    parser.add_argument("--num-cpus", type=int_in(1), help="local Ray only: CPUs to use (default: all)")
    parser.add_argument("--out", default="results/sweeps", help="results folder")
    parser.add_argument(
        "--timesteps",
        type=int_in(*TIMESTEPS_RANGE),
        help="override the training steps of every trial (a shortened run)",
    )
    parser.add_argument(
        "--heldout",
        type=int_in(0, MAX_BATCH_ROUTES),
        help=f"override the number of held-out routes each trial is evaluated on (0..{MAX_BATCH_ROUTES})",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted sweep in <out>/<name> (finished trials are kept, not rerun)",
    )
    parser.add_argument("--no-figure", action="store_true", help="skip the figure (no matplotlib needed)")
    return parser


def _fail(message: str) -> int:
    raise CliError(message)


def main(argv: list[str] | None = None) -> int:
    """Run the sweep; returns 0 (all trials finished), 1 (a trial failed or interrupted), 2 (bad input)."""
    args = build_parser().parse_args(argv)
    from linefollow_agents.ray_session import RayAddressError, RayMissingError, check_address, require_ray
    from linefollow_agents.sweep_config import SweepError, load_sweep

    if args.num_cpus is not None and args.address is not None:
        return _fail("--num-cpus is for a local Ray only: a cluster at --address has its own CPUs")
    try:
        require_ray()
        sweep = load_sweep(args.config, timesteps=args.timesteps, heldout=args.heldout)
        check_address(args.address)
    except (RayMissingError, SweepError, RayAddressError) as exc:
        return _fail(str(exc))
    from linefollow_agents.ray_session import ray_session
    from linefollow_agents.sweep import check_resume, format_table, run_sweep

    # What can be known without Ray is checked before it starts (~10-20 s).
    writable_dir(args.out, make=False)  # made by the run: a refused address leaves no folder
    local_cpus = args.num_cpus or os.cpu_count() or 1
    if args.address is None and sweep.cpus > local_cpus:
        return _fail(f"{sweep.source}: resources.cpus: {sweep.cpus:g} CPUs per trial, but a local Ray has {local_cpus}")
    if args.resume:
        try:
            check_resume(sweep, (Path(args.out) / sweep.name).resolve())
        except SweepError as exc:
            return _fail(str(exc))

    where = f"the Ray cluster at {args.address}" if args.address else "a local Ray"
    try:
        with ray_session(args.address, args.num_cpus):
            print(
                f"sweep {sweep.name}: {sweep.n_trials} trial(s) of {Path(sweep.recipe).stem} ({sweep.search} over "
                f"{', '.join(sweep.vary)}), {sweep.cpus:g} CPU(s) each, on {where}",
                flush=True,
            )
            outcome = run_sweep(sweep, args.out, resume=args.resume)
    except (SweepError, RayAddressError) as exc:
        return _fail(str(exc))
    print(format_table(outcome))
    if not args.no_figure and sweep.figure != "none" and any(r["status"] == "ok" for r in outcome.rows):
        path = draw_figure(outcome.rows, sweep, outcome.out_dir)
        print(f"figure: {path}")
    print(f"rows: {outcome.out_dir / 'trials.csv'}, {outcome.out_dir / 'trials.json'} ({outcome.wall_s:.0f} s)")
    if outcome.failed:
        print(f"{len(outcome.failed)} trial(s) failed: see the table", file=sys.stderr)
    if outcome.interrupted:
        print(f"interrupted: resume with {resume_command(args)}", file=sys.stderr)
    return 1 if outcome.failed or outcome.interrupted else 0


def resume_command(args: Any) -> str:
    """The command that resumes this run: the same file and overrides (a resume with others is refused)."""
    words = ["linefollow", "sweep", args.config, "--resume"]
    for option in ("out", "timesteps", "heldout", "address", "num_cpus"):
        value = getattr(args, option)
        if value is not None and not (option == "out" and value == "results/sweeps"):
            words += [f"--{option.replace('_', '-')}", str(value)]
    return shlex.join(words)


# ---------------------------------------------------------------------- figures
def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats on both coordinates (lower is better), by x."""
    front = [
        i
        for i, (x, y) in enumerate(points)
        if not any((x2 <= x and y2 <= y) and (x2 < x or y2 < y) for x2, y2 in points)
    ]
    return sorted(front, key=lambda i: points[i])


def draw_figure(rows: list[dict[str, Any]], sweep: Any, out_dir: Path) -> Path:
    """``seeds.png`` (per-trial bars on each paper route) or ``pareto.png`` (precision vs comfort)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from linefollow_agents.sweep_config import PAPER_ROUTE_METRICS

    ok = [r for r in rows if r["status"] == "ok"]
    keys = list(sweep.vary)
    labels = [
        " ".join(
            f"{k.split('.')[-1]}={r[k]:.3g}" if isinstance(r[k], float) else f"{k.split('.')[-1]}={r[k]}" for k in keys
        )
        for r in ok
    ]
    if sweep.figure == "pareto":
        x = [r["lateral_rmse_ratio_mean"] for r in ok]
        y = [r["rms_wheel_speed_difference_m_s"] for r in ok]
        front = pareto_front(list(zip(x, y, strict=True)))
        fig, ax = plt.subplots(figsize=(7, 4.5))
        ax.scatter(x, y, color="tab:blue", zorder=3)
        ax.plot([x[i] for i in front], [y[i] for i in front], "-o", color="tab:red", label="Pareto front", zorder=2)
        for xi, yi, label in zip(x, y, labels, strict=True):
            ax.annotate(label, (xi, yi), fontsize=7, xytext=(4, 4), textcoords="offset points")
        ax.axvline(1.0, color="grey", lw=0.8, ls="--", label="5-manoeuvre mode's lateral RMSE")
        ax.set(
            xlabel="lateral RMSE / 5-manoeuvre mode's (mean over Route-1..4; lower: more precise)",
            ylabel="RMS wheel-speed difference (m/s; lower: more comfortable)",
            title=f"{sweep.name}: precision vs comfort",
        )
        ax.legend(fontsize=8)
        path = out_dir / "pareto.png"
    else:
        import numpy as np

        fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(ok) + 2), 4.5))
        width = 0.8 / len(PAPER_ROUTE_METRICS)
        for j, metric in enumerate(PAPER_ROUTE_METRICS):
            ax.bar(
                np.arange(len(ok)) + (j - 1.5) * width,
                [r[metric] for r in ok],
                width,
                label=metric.removeprefix("lateral_rmse_ratio_").replace("route", "Route-"),
            )
        ax.axhline(1.0, color="grey", lw=0.8, ls="--", label="5-manoeuvre mode")
        ax.set_xticks(np.arange(len(ok)), labels, fontsize=8)
        ax.set(ylabel="lateral RMSE / 5-manoeuvre mode's", title=f"{sweep.name}: per trial, per paper route")
        ax.legend(fontsize=8, ncol=5)
        path = out_dir / "seeds.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("sweep"))
