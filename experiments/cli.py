"""The ``linefollow`` command: ``linefollow reproduce`` (more subcommands come with later issues)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    _, rows, _ = reproduce(Path(args.out), figures=not args.no_figures, progress=not args.no_progress)
    return 0 if all(row["completed"] for row in rows if row["mode"] == "manoeuvre5") else 1


def _calibrate(args: argparse.Namespace) -> int:
    from .calibrate import main as calibrate_main

    return calibrate_main(args.rest)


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
    rep.set_defaults(func=_reproduce)
    cal = sub.add_parser("calibrate", help="fit the robot's free parameters to the paper's tables",
                         description="Fit the robot's free parameters; pass --help after 'calibrate' for options.",
                         add_help=False)
    cal.add_argument("rest", nargs=argparse.REMAINDER)
    cal.set_defaults(func=_calibrate)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
