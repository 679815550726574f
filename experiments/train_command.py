"""``linefollow train``: train a PPO or DQN line follower from a hyper-parameter file.

Examples::

    linefollow train ppo_pwm --ship               # retrain the shipped PPO (PWM) policy
    linefollow train dqn_manoeuvre5 --ship        # retrain the shipped DQN (5 manoeuvres)
    linefollow train --algo ppo --action-mode manoeuvre3 --out runs/ --tensorboard runs/tb
    linefollow train agents/hyperparams/dqn_manoeuvre3.toml --timesteps 200000 --checkpoint-every 50000

Everything tuned lives in the TOML file (``agents/hyperparams/<algo>_<action_mode>.toml``); the
flags only say where to write, how long, which seed, and what to log. ``--ship`` writes into
the package's ``policies`` folder and adds the evaluation on the paper's four routes and the
100 held-out generated routes to the metadata (and, for a reading-only discrete policy, the C
header and JSON lookup table); it refuses to overwrite a shipped policy unless ``--force`` is
given. ``--timesteps N`` trains N steps rounded up to the algorithm's whole collection rounds
(PPO: ``n_steps`` x ``n_envs``; DQN: ``train_freq`` x ``n_envs``), which is also the progress
bar's total. ``--checkpoint-every STEPS`` writes ``<out>/checkpoints/<name>_<steps>_steps.zip``
with its metadata JSON beside it, so ``linefollow evaluate --policy CHECKPOINT.zip`` runs it.
The metadata records the full command line (``training.command``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="linefollow train", description="Train a PPO or DQN line follower on "
                                     "procedurally generated routes (never the paper's four) from a hyper-parameter "
                                     "file, then evaluate it on the paper routes and 100 held-out ones.")  # fmt: skip
    parser.add_argument("config", nargs="?", help="hyper-parameter file: a name in agents/hyperparams (ppo_pwm, "
                        "dqn_manoeuvre5, ...) or a .toml path; or give --algo and --action-mode")  # fmt: skip
    parser.add_argument("--algo", choices=("ppo", "dqn"), help="with --action-mode: use <algo>_<action_mode>.toml")
    parser.add_argument("--action-mode", choices=("pwm", "manoeuvre5", "manoeuvre3"))
    parser.add_argument("--out", default="runs", help="output folder (default: runs; --ship: the policies folder)")
    parser.add_argument("--ship", action="store_true", help="write the model into agents/policies and record its "
                        "evaluation in the metadata (a shipped policy)")  # fmt: skip
    parser.add_argument("--force", action="store_true", help="with --ship: overwrite a shipped policy of that name")
    parser.add_argument("--timesteps", type=int, help="override total_timesteps of the file (rounded up to whole "
                        "rollouts: PPO n_steps x n_envs, DQN train_freq x n_envs)")  # fmt: skip
    parser.add_argument("--seed", type=int, help="override the file's seed (same seed: same model on CPU)")
    parser.add_argument("--tensorboard", metavar="DIR", help="write TensorBoard logs to DIR (needs tensorboard)")
    parser.add_argument("--checkpoint-every", type=int, metavar="STEPS", help="save a checkpoint (model and "
                        "metadata: evaluable) every STEPS steps under OUT/checkpoints")  # fmt: skip
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1: fastest for small MLPs "
                        "and needed for bit-repeatable runs)")  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-eval", action="store_true", help="skip the evaluation after training")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Train, save ``<out>/<name>.zip`` + ``<name>.json`` (+ evaluation); print a summary.
    Returns 0, or 2 (one line on stderr) when ``--ship`` would overwrite a shipped policy without ``--force``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    from linefollow_agents.evaluate import record_evaluation
    from linefollow_agents.train import POLICIES_DIR, config_path, load_config, train

    if args.config is None:
        if not (args.algo and args.action_mode):
            build_parser().error("give a hyper-parameter file, or both --algo and --action-mode")
        args.config = f"{args.algo}_{args.action_mode}"
    config = load_config(args.config)
    out = POLICIES_DIR if args.ship else Path(args.out)
    if args.ship and (out / f"{config.name}.zip").exists() and not args.force:
        print(f"linefollow train: {out / (config.name + '.zip')} is a shipped policy: give --force to overwrite it "
              "(or --out DIR to train beside it)", file=sys.stderr)  # fmt: skip
        return 2
    if args.tensorboard:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            print("--tensorboard needs the tensorboard package: pip install tensorboard", file=sys.stderr)
            return 2
    result = train(config, out, total_timesteps=args.timesteps, seed=args.seed, progress=not args.no_progress,
                   tensorboard=args.tensorboard, checkpoint_every=args.checkpoint_every,
                   threads=args.threads, command=shlex.join(["linefollow", "train", *argv]))  # fmt: skip
    if args.ship:
        shutil.copyfile(config_path(args.config), out / f"{config.name}.toml")
    summary: dict = {"model": str(result.model_path), "training": result.metadata["training"]}
    if not args.no_eval:
        sections = record_evaluation(result.model_path, trust=True)  # the model this run just wrote
        rows, heldout = sections["paper_routes"], sections["heldout"]
        summary.update({"paper_routes": [{k: r[k] for k in ("route", "lateral_rmse_m", "lateral_rmse_ratio_to_"
                                                            "manoeuvre5", "completed", "time_s")} for r in rows],
                        "heldout": {k: heldout[k] for k in ("n", "completed", "completion_rate",
                                                            "lateral_rmse_m_mean")}})  # fmt: skip
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
