"""The ``linefollow`` command: one subcommand per job (listed by ``linefollow --help``; each takes ``--help``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _reproduce(args: argparse.Namespace) -> int:
    from linefollow_env.parameters import SHIPPED_ROBOTS, shipped_robot

    from .reproduce import reproduce

    if args.robot not in SHIPPED_ROBOTS:
        print(f"linefollow reproduce: --robot {args.robot!r} is invalid: expected one of {list(SHIPPED_ROBOTS)}",
              file=sys.stderr)
        return 2
    _, rows, _ = reproduce(
        Path(args.out), robot=shipped_robot(args.robot), figures=not args.no_figures,
        progress=not args.no_progress, learned=not args.no_learned,
    )
    return 0 if all(row["completed"] for row in rows if row["mode"] == "manoeuvre5") else 1




def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="linefollow", description="linefollow-env: the line-following robot of "
                                     "Bakirci (2023) as a Gymnasium environment.")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run both hand-coded modes on the paper's four routes and compare "
                         "with Tables I and II", description="Reproduce the paper's Tables I and II, check its "
                         "claims, draw Figures 7-10 and write a report under the results folder.")
    rep.add_argument("--out", default="results", help="results folder (default: results)")
    rep.add_argument("--no-figures", action="store_true", help="skip the figures (no matplotlib needed)")
    rep.add_argument("--no-progress", action="store_true", help="no progress bar")
    rep.add_argument("--no-learned", action="store_true", help="skip the shipped learned policies' table")
    rep.add_argument("--robot", default="default", help="a shipped robot by name: default (the calibrated "
                     "robot, tables only) or joint_fit (tables and the text's numbers; docs/calibration.md)")
    rep.set_defaults(func=_reproduce)
    # Listed for --help only: main() hands these to their own modules before parsing.
    sub.add_parser("calibrate", help="fit the robot's free parameters to the paper's tables")
    sub.add_parser("play", help="drive the robot by keyboard (needs the [render] extra)")
    sub.add_parser("benchmark", help="speed against CartPole and Gymnasium's vector envs (prints a table)")
    sub.add_parser("view", help="draw a scenario file (route, start poses, objects) to a PNG")
    sub.add_parser("train", help="train PPO or DQN on generated routes (needs the [train] extra)")
    sub.add_parser("evaluate", help="evaluate a policy (learned or hand-coded) on a route; --json prints metrics")
    sub.add_parser("tune-pid", help="grid-search the PID baseline's gains on generated routes")
    sub.add_parser("sweep", help="seed studies and sweeps of training runs on Ray Tune (needs the [sweep] extra)")
    sub.add_parser("identify", help="identify the wheel motors from a log of duty and speed; writes a robot file")
    sub.add_parser("sil", help="run a C controller in the simulator (firmware in the loop); evaluate's metrics")
    sub.add_parser("model-cards", help="write a Hugging Face / SB3-style model card per shipped policy")
    return parser


#: Subcommands with their own argparse (so their --help is theirs): module under experiments/.
FORWARDED = {
    "calibrate": "calibrate",
    "play": "play",
    "benchmark": "benchmark",
    "view": "view_scenario",
    "train": "train_command",
    "evaluate": "evaluate_command",
    "tune-pid": "tune_pid_command",
    "sweep": "sweep_command",
    "identify": "identify",
    "sil": "sil",
    "model-cards": "model_cards",
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in FORWARDED:
        from importlib import import_module

        return int(import_module(f"linefollow_experiments.{FORWARDED[argv[0]]}").main(argv[1:]))
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
