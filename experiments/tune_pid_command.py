"""``linefollow tune-pid``: tune the PID baseline's gains on generated routes and ship them.

Examples::

    linefollow tune-pid --force                   # redo the shipped agents/policies/pid.json
    linefollow tune-pid --out runs/pid.json --routes 16

The search (:func:`linefollow_agents.pid.tune_pid`), in two stages. The gains: every combination
of :data:`~linefollow_agents.pid.GRID` (kp, kd, ki, derivative filter) at the cruise duty, on the
generated routes of :data:`~linefollow_agents.pid.TUNING_SEEDS` (never a held-out or paper
route), each beside the 5-manoeuvre mode; the feasible candidate (every route completed, RMS
wheel-speed difference and heading mean square over all the tuning driving no worse than the
5-mode's) of the least lateral RMSE ratio wins. The lost-line rules (gap, branch): every
combination of :data:`~linefollow_agents.pid.RULE_GRID` on the competition-preset routes of
:data:`~linefollow_agents.pid.RULE_TUNING_SEEDS`; the most completed wins.
The file records the gains, the search and the chosen gains' metrics on the paper's four
routes and the 100 held-out routes (what ``tests/test_pid.py`` re-evaluates).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from linefollow_env.jsonio import dumps

from .cli import CliError, Parser, int_in, writable_file


def tuning_parser(prog: str, description: str, default_out: Path) -> Parser:
    """The parser of a tuning command: ``--out``, ``--routes N`` (the first N tuning routes), ``--force``."""
    from linefollow_agents.pid import TUNING_SEEDS

    parser = Parser(prog=prog, description=description)
    parser.add_argument("--out", default=str(default_out), help="result file")
    parser.add_argument(
        "--routes",
        type=int_in(1, len(TUNING_SEEDS)),
        help=f"tune on only the first N tuning routes, 1..{len(TUNING_SEEDS)} (default: all)",
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing result file")
    return parser


def build_parser() -> Parser:
    from linefollow_agents.pid import PID_FILE

    return tuning_parser(
        "linefollow tune-pid",
        "Grid-search the PID line follower's gains on generated routes (comfort- and heading-constrained, at "
        "cruise duty) and write them with their metrics.",
        PID_FILE,
    )


def output_file(out: str, force: bool) -> Path:
    """The result file, checked: writable, ``.json``, not overwritten unless ``force``."""
    path = writable_file(out, suffix=".json", make_folder=True)
    if path.exists() and not force:
        raise CliError(f"{path} exists: give --force to overwrite it (or --out FILE)")
    return path


def compact_json(data: object) -> str:
    """Indented JSON with every innermost list on one line (the candidates' table stays readable)."""
    text = dumps(data, indent=2)
    return re.sub(r"\[\s+([^\[\]{}]*?)\s+\]", lambda m: "[" + " ".join(m.group(1).split()) + "]", text)


def write_result(out: Path, result: dict, prog: str, argv: list[str] | None) -> None:
    """Record the full command line in ``result``, write it to ``out`` and print its summary."""
    result["command"] = f"{prog} " + " ".join(argv if argv is not None else sys.argv[1:])
    out.write_text(compact_json(result) + "\n")
    print(dumps({k: result[k] for k in ("gains", "tuning", "search")}, indent=2))


def main(argv: list[str] | None = None) -> int:
    """Tune, evaluate, write the file; print its summary. Returns 0 (bad input: CliError)."""
    args = build_parser().parse_args(argv)
    from linefollow_agents.evaluate import evaluate_heldout, paper_route_rows
    from linefollow_agents.pid import TUNING_SEEDS, PIDGains, PIDPolicy, tune_pid

    out = output_file(args.out, args.force)
    seeds = TUNING_SEEDS if args.routes is None else TUNING_SEEDS[: args.routes]
    result = tune_pid(seeds)
    policy = PIDPolicy(PIDGains.from_dict(result["gains"]))
    result["paper_routes"] = paper_route_rows(policy)
    result["heldout"] = evaluate_heldout(policy)
    write_result(out, result, "linefollow tune-pid", argv)
    return 0


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("tune-pid"))
