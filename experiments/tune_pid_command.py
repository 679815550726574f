"""``linefollow tune-pid``: tune the PID baseline's gains on generated routes and ship them.

Examples::

    linefollow tune-pid --force                   # redo the shipped agents/policies/pid.json
    linefollow tune-pid --out runs/pid.json --routes 16

The search (:func:`linefollow_agents.pid.tune_pid`): every combination of
:data:`~linefollow_agents.pid.GRID` (kp, kd, ki, derivative filter) at the cruise duty, on the
generated routes of :data:`~linefollow_agents.pid.TUNING_SEEDS` (never a held-out or paper
route), each beside the 5-manoeuvre mode; the feasible candidate (every route completed, RMS
wheel-speed difference and heading mean square over all the tuning driving no worse than the
5-mode's) of the least lateral RMSE ratio wins.
The file records the gains, the search and the chosen gains' metrics on the paper's four
routes and the 100 held-out routes (what ``tests/test_pid.py`` re-evaluates).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    from linefollow_agents.pid import PID_FILE

    parser = argparse.ArgumentParser(prog="linefollow tune-pid", description="Grid-search the PID line follower's "
                                     "gains on generated routes (comfort- and heading-constrained, at cruise "
                                     "duty) and write them with their metrics.")  # fmt: skip
    parser.add_argument("--out", default=str(PID_FILE), help=f"result file (default: the shipped {PID_FILE.name})")
    parser.add_argument("--routes", type=int, help="tune on only the first N tuning routes (default: all 32)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing result file")
    return parser


def compact_json(data: object) -> str:
    """Indented JSON with every innermost list on one line (the candidates' table stays readable)."""
    text = json.dumps(data, indent=2)
    return re.sub(r"\[\s+([^\[\]{}]*?)\s+\]", lambda m: "[" + " ".join(m.group(1).split()) + "]", text)


def main(argv: list[str] | None = None) -> int:
    """Tune, evaluate, write the file; print its summary. Returns 0, or 2 on bad input."""
    args = build_parser().parse_args(argv)
    from linefollow_agents.evaluate import evaluate_heldout, paper_route_rows
    from linefollow_agents.pid import TUNING_SEEDS, PIDGains, PIDPolicy, tune_pid

    out = Path(args.out)
    if out.exists() and not args.force:
        print(f"linefollow tune-pid: {out} exists: give --force to overwrite it (or --out FILE)", file=sys.stderr)
        return 2
    if args.routes is not None and not 1 <= args.routes <= len(TUNING_SEEDS):
        print(f"linefollow tune-pid: --routes {args.routes} is invalid: expected 1..{len(TUNING_SEEDS)}",
              file=sys.stderr)  # fmt: skip
        return 2
    seeds = TUNING_SEEDS if args.routes is None else TUNING_SEEDS[: args.routes]
    result = tune_pid(seeds)
    policy = PIDPolicy(PIDGains.from_dict(result["gains"]))
    result["paper_routes"] = paper_route_rows(policy)
    result["heldout"] = evaluate_heldout(policy)
    result["command"] = "linefollow tune-pid " + " ".join(argv if argv is not None else sys.argv[1:])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(compact_json(result) + "\n")
    print(json.dumps({k: result[k] for k in ("gains", "tuning", "search")}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
