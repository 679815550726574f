"""``linefollow learning-curve``: a training run's checkpoints on fixed held-out routes, as a PNG.

Examples::

    linefollow train ppo_pwm --out runs/ppo --checkpoint-every 500000
    linefollow learning-curve runs/ppo --trust --final runs/ppo/ppo_pwm.zip --out ppo_pwm.curve.png

Each checkpoint (``<name>_<steps>_steps.zip``) is evaluated deterministically on the 20 generated
routes of :data:`~linefollow_agents.learning_curve.CURVE_SEEDS` (held out from every training
run): mean episode return (the env's own reward), completion rate and mean lateral RMSE over the
completed routes, against training steps. ``--json`` also writes the points beside the PNG.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from linefollow_env.jsonio import write_json

from .cli import CliError, Parser, int_in, writable_file

#: (key, axis label) of the figure's three panels.
PANELS = (
    ("mean_return", "mean return"),
    ("completion_rate", "completion"),
    ("lateral_rmse_m_mean", "lateral RMSE (m)"),
)


def build_parser() -> Parser:
    from linefollow_agents.learning_curve import CURVE_SEEDS

    parser = Parser(
        prog="linefollow learning-curve",
        description="Evaluate a training run's checkpoints (train --checkpoint-every) on fixed held-out "
        "routes and plot return, completion and lateral RMSE against training steps.",
    )
    parser.add_argument("run", help="the run's folder (or its checkpoints sub-folder)")
    parser.add_argument("--out", default="learning_curve.png", help="the PNG to write")
    parser.add_argument("--final", help="also the run's final model (a .zip), at its recorded timesteps")
    parser.add_argument(
        "--routes",
        type=int_in(1, len(CURVE_SEEDS)),
        help=f"evaluate on only the first N of the {len(CURVE_SEEDS)} curve routes (default: all)",
    )
    parser.add_argument("--json", action="store_true", help="also write the points as JSON beside the PNG")
    parser.add_argument(
        "--trust", action="store_true", help="load checkpoints (pickles: they run code) of a run you made yourself"
    )
    return parser


def plot_curve(curve: dict[str, Any], out: Path) -> Path:
    """The three panels of ``curve`` (:func:`~linefollow_agents.learning_curve.learning_curve`) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [p["steps"] for p in curve["points"]]
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.0 * len(PANELS), 3.2), constrained_layout=True)
    for ax, (key, label) in zip(axes, PANELS, strict=True):
        ax.plot(steps, [p[key] for p in curve["points"]], marker="o", ms=3)
        if curve.get("selected_steps") is not None:
            ax.axvline(curve["selected_steps"], color="tab:green", ls="--", lw=1, label="kept ([selection])")
        ax.set_xlabel("training steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if curve.get("selected_steps") is not None:
        axes[0].legend(loc="lower right", fontsize=8)
    axes[1].set_ylim(-0.05, 1.05)
    fig.suptitle(
        f"{curve['policy']}: {curve['routes']} held-out routes (seeds {curve['seeds'][0]}..{curve['seeds'][1]})"
    )
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _selected_steps(model: Path) -> int | None:
    """The steps of the candidate a run with ``[selection]`` kept (its metadata's), else None."""
    import json

    try:
        metadata = json.loads(model.with_suffix(".json").read_text())
    except (OSError, ValueError):
        return None
    selection = metadata.get("selection") if isinstance(metadata, dict) else None
    steps = selection.get("chosen_steps") if isinstance(selection, dict) else None
    return steps if isinstance(steps, int) and not isinstance(steps, bool) else None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from linefollow_agents.evaluate import UntrustedModelError
    from linefollow_agents.learning_curve import CURVE_SEEDS, NoCheckpointsError, learning_curve

    out = writable_file(args.out, suffix=".png")
    if Path(args.run).is_file():
        raise CliError(f"{args.run!r} is a file: give the run's folder (its --out, or the checkpoints folder in it)")
    if args.final is not None and Path(args.final).suffix != ".zip":
        raise CliError(f"--final {args.final!r}: expected the run's final model, a .zip file")
    if args.final is not None and not Path(args.final).is_file():
        raise CliError(f"--final {args.final!r}: no such file (expected the run's final model .zip)")
    seeds = CURVE_SEEDS if args.routes is None else CURVE_SEEDS[: args.routes]

    def echo(point: dict[str, Any]) -> None:
        print(
            f"{point['steps']:>10} steps: return {point['mean_return']:.1f}, completion "
            f"{point['completion_rate']:.2f}, lateral RMSE {point['lateral_rmse_m_mean']:.4f} m",
            file=sys.stderr,
        )

    try:
        curve = learning_curve(args.run, seeds, final=args.final, trust=args.trust, on_point=echo)
    except (NoCheckpointsError, FileNotFoundError) as exc:
        raise CliError(str(exc)) from None
    except UntrustedModelError as exc:
        # The hint only where trusting would load the file (a hash that differs loads in no case).
        hint = " (give --trust for a run you made yourself)" if exc.needs_trust and not args.trust else ""
        raise CliError(f"{exc}{hint}") from None
    if args.final is not None:
        curve["selected_steps"] = _selected_steps(Path(args.final))
    plot_curve(curve, out)
    if args.json:
        write_json(out.with_suffix(".json"), curve)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("learning-curve"))
