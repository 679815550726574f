"""``linefollow evaluate``: a policy's deterministic metrics on a route, as text or one JSON object.

Examples::

    linefollow evaluate --policy ppo_pwm --route route3 --json
    linefollow evaluate --policy manoeuvre5 --route random:1000000 --json
    linefollow evaluate --policy runs/dqn_manoeuvre5.zip --trust --route my_route.xml
    linefollow evaluate --policy dqn_manoeuvre5 --heldout 100 --json

``--policy``: ``manoeuvre5`` / ``manoeuvre3`` (the paper's hand-coded modes), ``pid`` (the tuned
PID baseline), a shipped policy's name (``ppo_pwm``, ``dqn_manoeuvre5``) or a path to a model
file with its metadata JSON beside it (a training checkpoint too). A route's metrics do not
depend on the other routes evaluated with it (the network runs per robot).
Model files are pickles (loading one runs code): only the shipped policies load as they are
(their SHA-256 checked); any other file needs ``--trust`` (docs/security.md). A bare name is
never a file in the working directory.
``--route``: a paper route (``route1`` .. ``route4``), a scenario file, or ``random:SEED``.
The metrics are those of the hand-coded controllers (lateral and heading MSE/RMSE, max |e_y|,
completion, time, comfort as RMS wheel-speed difference, manoeuvre changes, ...).
"""

from __future__ import annotations

from typing import Any

from linefollow_env.generator import MAX_BATCH_ROUTES
from linefollow_env.jsonio import dumps

from .cli import CliError, Parser, int_in


def build_parser() -> Parser:
    parser = Parser(
        prog="linefollow evaluate",
        description="Evaluate a learned or hand-coded "
        "line follower deterministically on a route (metrics as the paper's "
        "controllers report them).",
    )
    parser.add_argument(
        "--policy",
        required=True,
        help="manoeuvre5, manoeuvre3, pid, observer, a shipped policy name "
        "(ppo_pwm, dqn_manoeuvre5) or a path to a model .zip (needs --trust)",
    )
    parser.add_argument(
        "--trust",
        action="store_true",
        help="load a model file that is not a shipped policy: "
        "model files are pickles and loading one runs code; only for files from a source you "
        "trust (docs/security.md)",
    )
    parser.add_argument(
        "--route", action="append", help="route1..route4, a scenario file or random:SEED (repeatable; default route1)"
    )
    parser.add_argument(
        "--heldout",
        type=int_in(1, MAX_BATCH_ROUTES),
        metavar="N",
        help=f"instead: the first N (1..{MAX_BATCH_ROUTES}) held-out generated routes (seeds 1_000_000..), summarised",
    )
    parser.add_argument(
        "--address",
        help="with --heldout: evaluate on Ray (auto, ray://HOST:PORT; the [sweep] "
        "extra); without it Ray is used, locally, from 2000 routes on",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def _fmt(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def main(argv: list[str] | None = None) -> int:
    """Print the metrics; returns 0 when every route was completed, 1 otherwise (bad input: CliError)."""
    args = build_parser().parse_args(argv)
    from linefollow_agents.evaluate import evaluate_routes, resolve_policy

    if args.heldout is not None and args.route:
        raise CliError("give either --route or --heldout, not both")
    try:
        policy = resolve_policy(args.policy, trust=args.trust)
    except (FileNotFoundError, RuntimeError) as exc:
        raise CliError(f"--policy {args.policy!r}: {exc}") from None
    if args.address and args.heldout is None:
        raise CliError("--address needs --heldout N (mass evaluation)")
    if args.heldout is not None:
        # The distribution lives in linefollow_agents.distributed: same numbers, spread over Ray.
        from linefollow_agents.distributed import evaluate_heldout_auto, heldout_seeds

        summary = evaluate_heldout_auto(args.policy, heldout_seeds(args.heldout), args.address, policy, args.trust)
        print(dumps(summary) if args.json else "\n".join(f"{k}: {_fmt(v)}" for k, v in summary.items()))
        return 0 if summary["completed"] == summary["n"] else 1
    routes = args.route or ["route1"]
    rows = evaluate_routes(policy, routes)
    print_rows(rows, policy.name, args.json)
    return 0 if all(row["completed"] for row in rows) else 1


def print_rows(rows: list[dict[str, Any]], policy_name: str, as_json: bool) -> None:
    """Metrics rows as text, or as one JSON object (a row, or ``{policy, runs}`` for several)."""
    if as_json:
        print(dumps(rows[0] if len(rows) == 1 else {"policy": policy_name, "runs": rows}))
        return
    for row in rows:
        print(f"{row['policy']} on {row['route']}:")
        for key, value in row.items():
            if key not in ("policy", "route"):
                print(f"  {key}: {_fmt(value)}")


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("evaluate"))
