"""``linefollow tune-observer``: tune the observer baseline on generated routes and ship it.

Examples::

    linefollow tune-observer --force              # redo the shipped agents/policies/observer.json
    linefollow tune-observer --out runs/observer.json --routes 16

The search (:func:`linefollow_agents.observer.tune_observer`): every combination of
:data:`~linefollow_agents.observer.GRID` (offset and heading gains, the filter's heading and
curvature noise) on the generated routes of :data:`~linefollow_agents.pid.TUNING_SEEDS` (never a
held-out or paper route), each beside the 5-manoeuvre mode; the candidate inside the dominance bar
(lateral <= 0.7x, heading <= 1x, comfort <= 1x the 5-mode's) on the most routes wins, ties to the
least median worst ratio. The lost-line rules are the shipped PID's. The file records the gains,
the search and the chosen gains' metrics on the paper's four routes, the competition tracks and
the 100 held-out routes (what ``tests/test_observer.py`` re-evaluates).
"""

from __future__ import annotations

from .cli import Parser
from .tune_pid_command import output_file, tuning_parser, write_result


def build_parser() -> Parser:
    from linefollow_agents.observer import OBSERVER_FILE

    return tuning_parser(
        "linefollow tune-observer",
        "Grid-search the observer line follower (a Kalman estimate of the line inside the reading's band, state "
        "feedback on it) on generated routes, route by route against the dominance bar, and write it with its "
        "metrics.",
        OBSERVER_FILE,
    )


def main(argv: list[str] | None = None) -> int:
    """Tune, evaluate, write the file; print its summary. Returns 0 (bad input: CliError)."""
    args = build_parser().parse_args(argv)
    from linefollow_agents.evaluate import COMPARISON_ROUTES, evaluate_heldout, route_rows
    from linefollow_agents.observer import ObserverGains, ObserverPolicy, tune_observer
    from linefollow_agents.pid import TUNING_SEEDS

    out = output_file(args.out, args.force)
    seeds = TUNING_SEEDS if args.routes is None else TUNING_SEEDS[: args.routes]
    result = tune_observer(seeds)
    policy = ObserverPolicy(ObserverGains.from_dict(result["gains"]))
    result["comparison_routes"] = route_rows(policy, COMPARISON_ROUTES)
    result["heldout"] = evaluate_heldout(policy)
    write_result(out, result, "linefollow tune-observer", argv)
    return 0


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("tune-observer"))
