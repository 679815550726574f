"""``linefollow evaluate``: a policy's deterministic metrics on a route, as text or one JSON object.

Examples::

    linefollow evaluate --policy ppo_pwm --route route3 --json
    linefollow evaluate --policy manoeuvre5 --route random:1000000 --json
    linefollow evaluate --policy runs/dqn_manoeuvre5.zip --trust --route my_route.xml
    linefollow evaluate --policy dqn_manoeuvre5 --heldout 100 --json
    linefollow evaluate --policy observer --route route2 --randomize motor_gain_spread=0.05 --episodes 10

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
``--randomize KEY=VALUE`` (repeatable: the env's domain randomisation, e.g. ``motor_gain_spread``,
``sensor_noise_std_max``, ``actuator_latency_steps_max``): instead of one nominal episode, each
route is driven ``--episodes`` times (default 10) on robots drawn by seeds 0, 1, .., and the
5-manoeuvre mode on the same robots; printed per route: episodes completed, median errors and
the median (min..max) ratios to the 5-mode (``linefollow_agents.robustness``).
"""

from __future__ import annotations

from typing import Any

from linefollow_agents.robustness import MAX_EPISODES
from linefollow_env.generator import MAX_BATCH_ROUTES
from linefollow_env.jsonio import dumps

from .cli import CliError, Parser, int_in

#: Episodes a route under ``--randomize`` when ``--episodes`` is not given.
DEFAULT_EPISODES = 10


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
        help="manoeuvre5, manoeuvre3, pid, observer, observer_encoders, a shipped policy name "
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
    parser.add_argument(
        "--randomize",
        action="append",
        metavar="KEY=VALUE",
        help="domain randomisation (repeatable), e.g. motor_gain_spread=0.05: each route driven --episodes "
        "times on randomised robots, beside the 5-manoeuvre mode on the same robots",
    )
    parser.add_argument(
        "--episodes",
        type=int_in(1, MAX_EPISODES),
        metavar="N",
        help=f"with --randomize: episodes a route, seeds 0..N-1 (1..{MAX_EPISODES}; {DEFAULT_EPISODES} if not given)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def parse_randomize(items: list[str]) -> dict[str, Any]:
    """``--randomize`` items ``KEY=VALUE`` as the env's ``randomize`` table (checked by the env's own rules)."""
    from linefollow_agents.robustness import checked_randomization, randomization_keys

    keys = randomization_keys()
    spreads: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise CliError(f"--randomize {item!r}: expected KEY=VALUE, e.g. motor_gain_spread=0.05")
        if key not in keys:
            raise CliError(f"--randomize {item!r}: unknown key {key!r}: expected one of {sorted(keys)}")
        if key in spreads:
            raise CliError(f"--randomize {item!r}: {key} given twice")
        try:
            spreads[key] = keys[key](text)
        except ValueError:
            kind = "an integer" if keys[key] is int else "a number"
            raise CliError(f"--randomize {item!r}: {text!r} is not {kind}") from None
    try:
        checked_randomization(spreads)
    except ValueError as exc:
        raise CliError(f"--randomize: {exc}") from None
    return spreads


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
    if args.episodes is not None and not args.randomize:
        raise CliError("--episodes needs --randomize KEY=VALUE (nominal episodes are deterministic: one a route)")
    if args.randomize:
        if args.heldout is not None:
            raise CliError("give either --randomize or --heldout, not both")
        return _randomized(policy, args)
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


def _randomized(policy: Any, args: Any) -> int:
    from linefollow_agents.robustness import evaluate_randomized

    spreads = parse_randomize(args.randomize)
    episodes = args.episodes or DEFAULT_EPISODES
    routes = args.route or ["route1"]
    rows = evaluate_randomized(policy, routes, spreads, episodes)
    if args.json:
        print(dumps({"policy": policy.name, "randomize": spreads, "episodes": episodes, "routes": rows}))
    else:
        shown = ", ".join(f"{k}={v}" for k, v in spreads.items())
        print(
            f"{policy.name} under {shown}: {episodes} episodes a route (seeds 0..{episodes - 1}); medians over the "
            "completed episodes, ratios to the 5-manoeuvre mode on the same robots: median (min..max)"
        )
        for row in rows:
            print(
                f"{row['route']}: completed {row['completed']} of {row['episodes']}"
                f" (5-mode {row['manoeuvre5_completed']})"
            )
            for key, label in (
                ("lateral_rmse", "lateral RMSE"),
                ("heading_mse", "heading MSE"),
                ("rms_wheel_speed_difference", "RMS wheel-speed difference"),
                ("mean_speed", "mean speed"),
            ):
                median = row[f"{key}_ratio_to_manoeuvre5_median"]
                if median is None:
                    print(f"  {label}: no episode both completed")
                    continue
                low, high = row[f"{key}_ratio_to_manoeuvre5_min"], row[f"{key}_ratio_to_manoeuvre5_max"]
                print(f"  {label}: {median:.3f}x ({low:.3f}..{high:.3f})")
    return 0 if all(row["completed"] == row["episodes"] for row in rows) else 1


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
