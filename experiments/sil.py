"""``linefollow sil CONTROLLER.c --route ROUTE``: a C controller in the loop, with ``linefollow evaluate``'s metrics.

The controller implements ``linefollow_controller.h`` (shipped in ``linefollow_agents/firmware``,
documented in ``docs/firmware.md``); it is compiled with the system's ``cc`` and run in a child
process, one per route. Examples::

    linefollow sil agents/firmware/manoeuvre5.c --route route1 --json
    linefollow sil my_controller.c --route route3 --route my_track.xml --budget-ms 0.5 --robot robot.json

Exit codes: 0 every route completed, 1 a route not completed, 2 bad input (no such file, a
compile error, an unknown route, a bad option), 3 the controller failed at a step (crash, error
code, NaN or out-of-range command, CPU budget overrun, hang): one line on stderr says which step.
"""

from __future__ import annotations

import argparse
import math
import sys

from .cli import Parser

CONTROLLER_FAULT = 3


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="linefollow sil",
        description="Compile a C line-following controller (linefollow_controller.h) and run it in the simulator "
        "(firmware in the loop); prints the same metrics as linefollow evaluate.",
    )
    parser.add_argument("controller", help="the controller's C source file")
    parser.add_argument(
        "--route", action="append", help="route1..route4, a scenario file or random:SEED (repeatable; default route1)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--budget-ms", type=float, default=1.0, help="CPU time one lf_step call may take, in ms (default 1)"
    )
    parser.add_argument(
        "--robot", help="a robot file (JSON, e.g. from linefollow identify); default: the shipped robot"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from linefollow_agents.firmware import ControllerError, FirmwareError, run_firmware

    from .evaluate_command import print_rows
    from .identify import LogError, read_robot_file

    try:
        if not (math.isfinite(args.budget_ms) and args.budget_ms > 0):
            raise ValueError(f"--budget-ms={args.budget_ms} is invalid: expected a CPU time > 0 ms")
        robot = read_robot_file(args.robot) if args.robot else None
        rows = run_firmware(args.controller, args.route or ["route1"], robot, budget_s=args.budget_ms * 1e-3)
    except ControllerError as fault:
        print(f"linefollow sil: {args.controller}: {fault}", file=sys.stderr)
        return CONTROLLER_FAULT
    except (FirmwareError, LogError, FileNotFoundError, ValueError) as exc:
        print(f"linefollow sil: {exc}", file=sys.stderr)
        return 2
    print_rows(rows, rows[0]["policy"], args.json)
    return 0 if all(row["completed"] for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
