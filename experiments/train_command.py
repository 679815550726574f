"""``linefollow train``: train a PPO or DQN line follower from a hyper-parameter file.

Examples::

    linefollow train ppo_pwm --ship               # retrain the shipped PPO (PWM) policy
    linefollow train dqn_manoeuvre5 --ship        # retrain the shipped DQN (5 manoeuvres)
    linefollow train --algo ppo --action-mode manoeuvre3 --out runs/ --tensorboard runs/tb
    linefollow train agents/hyperparams/dqn_manoeuvre3.toml --timesteps 200000 --checkpoint-every 50000

Everything tuned lives in the TOML file (``agents/hyperparams/<algo>_<action_mode>.toml``); the
flags only say where to write, how long, which seed, and what to log. ``--algo`` and
``--action-mode`` only name a file (``<algo>_<action_mode>.toml``), so they are refused beside a
file given by name or path (the file says its algorithm and action mode). ``--ship`` writes into
the package's ``policies`` folder and adds the evaluation on the paper's four routes and the
100 held-out generated routes to the metadata (and, for a reading-only discrete policy, the C
header and JSON lookup table); it refuses to overwrite a shipped policy unless ``--force`` is
given (``--force`` means nothing without ``--ship``, and ``--out`` nothing with it: each such pair
is refused). ``--timesteps N`` trains N steps rounded up to the algorithm's whole collection rounds
(PPO: ``n_steps`` x ``n_envs``; DQN: ``train_freq`` x ``n_envs``), which is also the progress
bar's total. ``--checkpoint-every STEPS`` writes ``<out>/checkpoints/<name>_<steps>_steps.zip``
with its metadata JSON beside it, so ``linefollow evaluate --policy CHECKPOINT.zip`` runs it.
The metadata records the full command line (``training.command``). A recipe with a
``[selection]`` table saves the candidate best on the validation routes instead of the last
model (:mod:`linefollow_agents.selection`).
"""

from __future__ import annotations

import shlex
import shutil
import sys
from pathlib import Path

from linefollow_env.jsonio import dumps

from .cli import CliError, Parser, int_in, writable_dir

#: Seeds SB3 and numpy take (a 32-bit unsigned integer), as a recipe's.
SEED_RANGE = (0, 2**32 - 1)  # train_config.MAX_SEED (not imported: it brings torch)
#: Timesteps of a run, as a recipe's total_timesteps (train_config.MAX_TIMESTEPS).
TIMESTEPS_RANGE = (1, 10**10)
#: Where a run is written without --out and --ship.
DEFAULT_OUT = "runs"


def build_parser() -> Parser:
    parser = Parser(
        prog="linefollow train",
        description="Train a PPO or DQN line follower on "
        "procedurally generated routes (never the paper's four) from a hyper-parameter "
        "file, then evaluate it on the paper routes and 100 held-out ones.",
    )
    parser.add_argument(
        "config",
        nargs="?",
        help="hyper-parameter file: a name in agents/hyperparams (ppo_pwm, "
        "dqn_manoeuvre5, ...) or a .toml path; or give --algo and --action-mode instead",
    )
    parser.add_argument(
        "--algo",
        choices=("ppo", "dqn"),
        help="instead of a file (refused beside one), with --action-mode: "
        "use agents/hyperparams/<algo>_<action_mode>.toml",
    )
    parser.add_argument(
        "--action-mode",
        choices=("pwm", "steer", "manoeuvre5", "manoeuvre3"),
        help="instead of a file, with --algo (see --algo)",
    )
    parser.add_argument(
        "--out",
        help=f"output folder (default: {DEFAULT_OUT}; not with --ship, which writes into the policies folder)",
    )
    parser.add_argument(
        "--ship",
        action="store_true",
        help="write the model into agents/policies and record its evaluation in the metadata (a shipped policy)",
    )
    parser.add_argument(
        "--force", action="store_true", help="only with --ship: overwrite a shipped policy of that name"
    )
    parser.add_argument(
        "--timesteps",
        type=int_in(*TIMESTEPS_RANGE),
        help="override total_timesteps of the file (rounded up to whole "
        "rollouts: PPO n_steps x n_envs, DQN train_freq x n_envs)",
    )
    parser.add_argument(
        "--seed", type=int_in(*SEED_RANGE), help="override the file's seed, 0..2**32-1 (same seed: same model on CPU)"
    )
    parser.add_argument("--tensorboard", metavar="DIR", help="write TensorBoard logs to DIR (needs tensorboard)")
    parser.add_argument(
        "--checkpoint-every",
        type=int_in(1),
        metavar="STEPS",
        help="save a checkpoint (model and metadata: evaluable) every STEPS steps under OUT/checkpoints",
    )
    parser.add_argument(
        "--threads",
        type=int_in(1),
        default=1,
        help="torch threads, >= 1 (1: fastest for small MLPs and needed for bit-repeatable runs)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-eval", action="store_true", help="skip the evaluation after training")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Train, save ``<out>/<name>.zip`` + ``<name>.json`` (+ evaluation); print a summary.
    Returns 0; bad input (also ``--ship`` over a shipped policy without ``--force``) raises CliError."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    if args.config is None:
        if not (args.algo and args.action_mode):
            raise CliError("give a hyper-parameter file, or both --algo and --action-mode")
        args.config = f"{args.algo}_{args.action_mode}"
    elif args.algo or args.action_mode:
        flags = " ".join(
            f"{flag} {value}" for flag, value in (("--algo", args.algo), ("--action-mode", args.action_mode)) if value
        )
        raise CliError(
            f"{flags} name a hyper-parameter file, and {args.config!r} is given too: give one of them "
            "(a file sets its own algo and action_mode)"
        )
    if args.force and not args.ship:
        raise CliError("--force only applies with --ship (to overwrite a shipped policy): give both or neither")
    if args.ship and args.out is not None:
        raise CliError(
            f"--ship writes into the policies folder, so --out {args.out!r} would be ignored: give one of them"
        )
    # The agents' stack loads in seconds: bad flags are refused before it.
    from linefollow_agents.evaluate import record_evaluation
    from linefollow_agents.train import train
    from linefollow_agents.train_config import POLICIES_DIR, config_path, load_config

    try:
        config = load_config(args.config)
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    if args.out is not None and Path(args.out).resolve() == POLICIES_DIR.resolve():
        # The shipped files' folder by another road: it takes --ship (and --force over a shipped file).
        raise CliError(
            f"--out {args.out!r} is the shipped policies' folder: train there with --ship "
            "(and --force to overwrite a shipped policy), or give another --out"
        )
    out = POLICIES_DIR if args.ship else writable_dir(DEFAULT_OUT if args.out is None else args.out)
    if args.ship and (out / f"{config.name}.zip").exists() and not args.force:
        raise CliError(
            f"{out / (config.name + '.zip')} is a shipped policy: give --force to overwrite it "
            "(or train without --ship, into --out DIR, to keep it)"
        )
    if args.tensorboard:
        import tensorboard  # noqa: F401  (a missing [tensorboard] extra is reported by the CLI)

        writable_dir(args.tensorboard, "--tensorboard")
    result = train(
        config,
        out,
        total_timesteps=args.timesteps,
        seed=args.seed,
        progress=not args.no_progress,
        tensorboard=args.tensorboard,
        checkpoint_every=args.checkpoint_every,
        threads=args.threads,
        command=shlex.join(["linefollow", "train", *argv]),
    )
    if args.ship:
        shutil.copyfile(config_path(args.config), out / f"{config.name}.toml")
    summary: dict = {"model": str(result.model_path), "training": result.metadata["training"]}
    if "selection" in result.metadata:
        record = result.metadata["selection"]
        summary["selection"] = {k: record[k] for k in ("chosen_steps", "trained_timesteps", "validation_seeds")}
    if not args.no_eval:
        sections = record_evaluation(result.model_path, trust=True)  # the model this run just wrote
        rows, heldout = sections["paper_routes"], sections["heldout"]
        summary.update(
            {
                "paper_routes": [
                    {
                        k: r[k]
                        for k in ("route", "lateral_rmse_m", "lateral_rmse_ratio_to_manoeuvre5", "completed", "time_s")
                    }
                    for r in rows
                ],
                "heldout": {k: heldout[k] for k in ("n", "completed", "completion_rate", "lateral_rmse_m_mean")},
            }
        )
    print(dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("train"))
