"""``linefollow model-cards``: a Hugging Face / SB3-style model card for each shipped policy, offline.

One folder per policy, in the layout ``huggingface_sb3`` / rl-zoo3 use when they push a model:

=================  ==============================================================================
``README.md``      the card: env id, algorithm, what the policy sees, the evaluation as
                   "mean ± std" per paper route, how to load it, training, hyper-parameters
``results.json``   the evaluation: per route and per episode (return, lateral RMSE, completed, time)
``env_kwargs.yml`` the env's keyword arguments for the evaluation (JSON, which is YAML)
``hyperparams.toml``  the recipe the policy was trained from (``agents/policies/<name>.toml``)
``replay.mp4``     a replay made with ``gymnasium.wrappers.RecordVideo`` (needs the [render] extra)
``<name>.zip``     the model (unless ``--no-model``): SB3 files unpickle when loaded
=================  ==============================================================================

**What "10 deterministic episodes" means here.** The env and the policies are deterministic, so
ten runs from one start would be one run ten times. Each of the ten episodes on a paper route
starts from that route's own start moved by the env's start randomisation, seeded 0..9:
lateral offset + U(-5, 5) cm, heading offset + U(-0.1, 0.1) rad (:data:`CARD_RANDOMIZE`);
nothing else varies (robot, floor and sensors are the calibrated, noise-free ones), and the
policy acts greedily. The reward is the registered env's default (``EpisodeParams()``, the
paper's env), not the policy's training reward, so the returns of all policies compare.

The command writes the same bytes for the same policies (no dates), except the video encoder's.
The 40 episodes of a policy run as one batch of the vector env, the network row by row
(``linefollow_agents.evaluate.greedy_rows``), so each episode is exactly what a single env gives.
The cards of the shipped policies are committed under ``agents/policies/cards/`` (without the
model files, which sit beside them in ``agents/policies/``): ``linefollow model-cards --out
agents/policies/cards --no-model``.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import statistics
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from linefollow_agents.evaluate import LearnedPolicy, evaluate_batch, load_policy
from linefollow_agents.train_config import POLICIES_DIR
from linefollow_agents.zoo import ZOO_RECIPES
from linefollow_env.scenario import PAPER_ROUTES

from .cli import Parser, writable_dir

#: The shipped policies with a card (every model in agents/policies/).
CARD_POLICIES = (
    "ppo_pwm",
    "ppo_steer",
    "dqn_manoeuvre5",
    "dqn_manoeuvre5_gaps",
    "dqn_manoeuvre5_reading",
    "ppo_residual",
)
#: Episodes per paper route, seeded 0 .. N-1.
EPISODES_PER_ROUTE = 10
#: What varies between a route's episodes: the start (see the module docstring).
CARD_RANDOMIZE = {"start_lateral_m": 0.05, "start_heading_rad": 0.1}
#: The replay: Route-3's first sharp corner (at 20 m), from 8 m before it (on the line, aligned,
#: at cruise speed) to 4 m after it: about 10 s, a few hundred KB of MP4.
REPLAY_ROUTE = "route3"
REPLAY_START_PROGRESS_M = 12.0
REPLAY_END_PROGRESS_M = 24.0
#: A cap on the replay's length (if a policy stopped short of the end).
REPLAY_MAX_S = 30.0
ENV_IDS = {
    "pwm": "LineFollowPWM-v0",
    "steer": "LineFollowSteer-v0",
    "manoeuvre5": "LineFollowManoeuvre5-v0",
    "manoeuvre3": "LineFollowManoeuvre3-v0",
}
ALGO_NAMES = {"ppo": "PPO", "dqn": "DQN"}


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and population std (numpy's default, what SB3's evaluate_policy reports)."""
    return statistics.fmean(values), statistics.pstdev(values)


def evaluate_card(policy: LearnedPolicy) -> dict[str, Any]:
    """The card's evaluation: 10 deterministic episodes per paper route, starts varied by seed."""
    routes = [r for r in PAPER_ROUTES for _ in range(EPISODES_PER_ROUTE)]
    seeds = [s for _ in PAPER_ROUTES for s in range(EPISODES_PER_ROUTE)]
    rows = evaluate_batch(policy, routes, randomize=CARD_RANDOMIZE, seeds=seeds)
    per_route: dict[str, Any] = {}
    for route in PAPER_ROUTES:
        episodes = [
            {
                "seed": seed,
                "return": row["episode_return"],
                "lateral_rmse_m": row["lateral_rmse_m"],
                "completed": bool(row["completed"]),
                "time_s": row["time_s"],
                "steps": int(row["steps"]),
            }
            for r, seed, row in zip(routes, seeds, rows, strict=True)
            if r == route
        ]
        mean_reward, std_reward = _mean_std([e["return"] for e in episodes])
        rmse_mean, rmse_std = _mean_std([e["lateral_rmse_m"] for e in episodes])
        per_route[route] = {
            "mean_reward": mean_reward,
            "std_reward": std_reward,
            "lateral_rmse_m_mean": rmse_mean,
            "lateral_rmse_m_std": rmse_std,
            "completed": sum(e["completed"] for e in episodes),
            "episodes": episodes,
        }
    everything = [e["return"] for route in per_route.values() for e in route["episodes"]]
    mean_reward, std_reward = _mean_std(everything)
    return {
        "env_id": ENV_IDS[policy.action_mode],
        "algo": policy.metadata["algo"],
        "policy": policy.name,
        "is_deterministic": True,
        "n_eval_episodes": EPISODES_PER_ROUTE,
        "routes": list(PAPER_ROUTES),
        "what_varies": "the start: lateral offset + U(-start_lateral_m, +start_lateral_m), heading offset "
        "+ U(-start_heading_rad, +start_heading_rad) around each route's own start, seeds 0..9",
        "randomize": CARD_RANDOMIZE,
        "reward": "the registered env's default reward (EpisodeParams()), not the training reward",
        "mean_reward": mean_reward,
        "std_reward": std_reward,
        "per_route": per_route,
    }


def card_env_kwargs(policy: LearnedPolicy) -> dict[str, Any]:
    """``gym.make(env_id, **these)`` is the env of the evaluation (with ``route`` set per episode)."""
    return {"observation_mode": policy.observation_mode, "randomize": CARD_RANDOMIZE}


def record_replay(policy: LearnedPolicy, out: Path) -> Path:
    """Route-3's first corner (:data:`REPLAY_START_PROGRESS_M` .. :data:`REPLAY_END_PROGRESS_M`)
    through ``gymnasium.wrappers.RecordVideo``."""
    import gymnasium as gym

    from linefollow_agents.observations import FeatureObservation
    from linefollow_agents.zoo import ActionRepeat

    env_id = ENV_IDS[policy.action_mode]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "video"  # a new folder: RecordVideo warns about one that exists
        mode = policy.observation_mode
        env: Any = gym.make(env_id, route=REPLAY_ROUTE, render_mode="rgb_array", observation_mode=mode)
        dt_s = env.unwrapped.sim.dt_s
        env = gym.wrappers.RecordVideo(
            env, str(folder), episode_trigger=lambda _: True, name_prefix="replay", disable_logger=True
        )
        if policy.action_repeat > 1:
            env = ActionRepeat(env, policy.action_repeat)
        env = FeatureObservation(env, policy.config)
        features, info = env.reset(
            seed=0, options={"progress": REPLAY_START_PROGRESS_M, "lateral_offset": 0.0, "heading_offset": 0.0}
        )
        for _ in range(round(REPLAY_MAX_S / dt_s / policy.action_repeat)):
            action = policy.predict_features(features[None])[0]
            features, _, terminated, truncated, info = env.step(action)
            if terminated or truncated or info["progress"] >= REPLAY_END_PROGRESS_M:
                break
        env.close()  # RecordVideo writes the video on closing
        video = next(folder.glob("replay*.mp4"))
        target = out / "replay.mp4"
        shutil.copyfile(video, target)
    return target


def _front_matter(results: dict[str, Any]) -> str:
    env_id, algo = results["env_id"], ALGO_NAMES[results["algo"]]
    lines = [
        "---",
        "library_name: stable-baselines3",
        "tags:",
        f"- {env_id}",
        "- deep-reinforcement-learning",
        "- reinforcement-learning",
        "- stable-baselines3",
        "- line-following",
        "model-index:",
        f"- name: {algo}",
        "  results:",
    ]
    for route, r in results["per_route"].items():
        lines += [
            "  - task:",
            "      type: reinforcement-learning",
            "      name: reinforcement-learning",
            "    dataset:",
            f"      name: {env_id} {route}",
            f"      type: {env_id}",
            "    metrics:",
            "    - type: mean_reward",
            f"      value: {r['mean_reward']:.2f} +/- {r['std_reward']:.2f}",
            "      name: mean_reward",
            "      verified: false",
        ]
    return "\n".join([*lines, "---", ""])


def zoo_form(name: str, algo: str) -> str:
    """Where a recipe's rl-zoo3 translation is, or that it has none (not every recipe is translated)."""
    if name in ZOO_RECIPES.get(algo, {}).values():
        return f"rl-zoo3 form: `agents/hyperparams/rl_zoo3/{algo}.yml`"
    return "no rl-zoo3 form: `linefollow train` only"


def card_text(policy: LearnedPolicy, results: dict[str, Any], with_model: bool) -> str:
    meta = policy.metadata
    env_id, algo, name = results["env_id"], ALGO_NAMES[results["algo"]], policy.name
    training = meta["training"]
    rows = [
        f"| {route} | {r['mean_reward']:.2f} ± {r['std_reward']:.2f} | {r['lateral_rmse_m_mean']:.4f} ± "
        f"{r['lateral_rmse_m_std']:.4f} | {r['completed']}/{len(r['episodes'])} |"
        for route, r in results["per_route"].items()
    ]
    # In a card folder with the model: its files; else the shipped copy, by name (hash-checked both ways).
    # A copy outside the package is refused unless trusted: it unpickles (see docs/security.md).
    loader = f'load_policy("{name}.zip", trust=True)' if with_model else f'resolve_policy("{name}")'
    decision = f"every {policy.action_repeat * 20} ms" if policy.action_repeat > 1 else "every 20 ms"
    wrap = f"ActionRepeat(env, {policy.action_repeat})" if policy.action_repeat > 1 else "env"
    return "\n".join(
        [
            _front_matter(results),
            f"# {algo} agent playing {env_id} (`{name}`)",
            "",
            f"A line follower for the calibrated robot of linefollow-env (Bakirci 2023's robot), trained with "
            f"stable-baselines3 {training['stable_baselines3']} on procedurally generated routes only (never the "
            "paper's four routes it is evaluated on).",
            "",
            f"- **Env id**: `{env_id}` (`import linefollow_env`); actions: `{policy.action_mode}`, {decision}",
            f"- **Algorithm**: {algo} (`{meta['config']['policy']}`)",
            f"- **Sees**: {meta['observation']['description']} (observation_mode `{policy.observation_mode}` through "
            "`linefollow_agents.observations.FeatureObservation`)",
            f"- **env_kwargs** (evaluation): `{json.dumps(card_env_kwargs(policy))}` (`env_kwargs.yml`)",
            f"- **Hyper-parameters**: `hyperparams.toml` ({zoo_form(policy.name, results['algo'])})",
            "",
            f"## Evaluation: {results['n_eval_episodes']} deterministic episodes per paper route",
            "",
            "Episode return (the env's default reward) and lateral RMSE, mean ± std (population std, as SB3's "
            "`evaluate_policy`); the policy acts greedily. The env is deterministic, so what differs between a "
            f"route's episodes is {results['what_varies']}. Per-episode numbers: `results.json`.",
            "",
            "| route | return | lateral RMSE (m) | completed |",
            "|---|---|---|---|",
            *rows,
            "",
            f"All {len(results['routes']) * results['n_eval_episodes']} episodes: "
            f"return {results['mean_reward']:.2f} ± {results['std_reward']:.2f}.",
            "",
            f"Replay: `replay.mp4`, {REPLAY_ROUTE}'s first sharp corner (progress {REPLAY_START_PROGRESS_M:g} m to "
            f"{REPLAY_END_PROGRESS_M:g} m, starting on the line), recorded with `gymnasium.wrappers.RecordVideo`.",
            "",
            "## Usage",
            "",
            "```python",
            "import gymnasium as gym",
            "import linefollow_env",
            f"from linefollow_agents.evaluate import {'load_policy' if with_model else 'resolve_policy'}",
            "from linefollow_agents.observations import FeatureObservation",
            *(["from linefollow_agents.zoo import ActionRepeat"] if policy.action_repeat > 1 else []),
            "",
            f"policy = {loader}  # checks the SHA-256 in its metadata JSON, then unpickles",
            f'env = gym.make("{env_id}", route="route3", observation_mode="{policy.observation_mode}")',
            f"env = FeatureObservation({wrap}, policy.config)",
            "obs, info = env.reset(seed=0)",
            "action = policy.predict_features(obs[None])[0]",
            "```",
            "",
            "**SB3 model files unpickle when loaded: load only files from a source you trust.**",
            "",
            "## Training",
            "",
            f"`{training['command']}`: {_steps_and_time(meta)} "
            f"({training['threads']} thread), route seeds {training['route_seeds'][0]}..{training['route_seeds'][1]} "
            f"(held-out routes {training['heldout_seeds'][0]}..{training['heldout_seeds'][1]}: "
            f"{meta['heldout']['completed']}/{meta['heldout']['n']} completed), torch {training['torch']}.",
            "",
            "Written by `linefollow model-cards`.",
            "",
        ]
    )


def _steps_and_time(meta: dict[str, Any]) -> str:
    """The run's steps and wall time; with a selection, the candidate it kept of how many steps in all
    (the wall time is the whole run's, its selection included, not the kept candidate's)."""
    training, selection = meta["training"], meta.get("selection")
    if isinstance(selection, dict) and "trained_timesteps" in selection:
        return (
            f"{selection['trained_timesteps']:,} steps and the selection of a candidate on "
            f"{selection['routes']} validation routes in {training['wall_time_s']:g} s, the "
            f"{selection['chosen_steps']:,}-step candidate kept"
        )
    return f"{training['timesteps']:,} steps in {training['wall_time_s']:g} s"


def write_card(name: str, out_dir: Path, with_model: bool = True, video: bool = True) -> Path:
    """One policy's card folder ``out_dir/name``; returns it."""
    policy = load_policy(POLICIES_DIR / f"{name}.zip", shipped_only=True)
    folder = out_dir / name
    folder.mkdir(parents=True, exist_ok=True)
    results = evaluate_card(policy)
    (folder / "results.json").write_text(json.dumps(results, indent=2, allow_nan=False) + "\n")
    (folder / "env_kwargs.yml").write_text(json.dumps(card_env_kwargs(policy), indent=2) + "\n")
    shutil.copyfile(POLICIES_DIR / f"{name}.toml", folder / "hyperparams.toml")
    if with_model:
        shutil.copyfile(POLICIES_DIR / f"{name}.zip", folder / f"{name}.zip")
        shutil.copyfile(POLICIES_DIR / f"{name}.json", folder / f"{name}.json")
    if video:
        record_replay(policy, folder)
    (folder / "README.md").write_text(card_text(policy, results, with_model))
    return folder


def main(argv: list[str] | None = None) -> int:
    parser = Parser(
        prog="linefollow model-cards",
        description="Write a Hugging Face / SB3-style model card for each shipped policy, offline: one folder "
        "per policy with README.md (env id, algorithm, mean +/- std return and lateral RMSE over 10 "
        "deterministic episodes per paper route, the starts varied by seed), results.json, env_kwargs.yml, "
        "hyperparams.toml, the model and a RecordVideo replay (replay.mp4).",
    )
    parser.add_argument(
        "--out", default="model_cards", help="folder for the cards, one sub-folder per policy (default: model_cards)"
    )
    parser.add_argument(
        "--policy",
        action="append",
        choices=CARD_POLICIES,
        help="a policy to write (repeatable; default: all shipped policies)",
    )
    parser.add_argument("--no-model", action="store_true", help="do not copy the model files into the cards")
    parser.add_argument("--no-video", action="store_true", help="skip the replay video (no [render] extra needed)")
    args = parser.parse_args(argv)
    missing = [m for m in ("pygame", "moviepy") if importlib.util.find_spec(m) is None]
    if not args.no_video and missing:
        print(
            f"linefollow model-cards: the replay video needs {' and '.join(missing)} (the [render] extra): "
            "pip install 'linefollow-env[render]', or pass --no-video",
            file=sys.stderr,
        )
        return 2
    out = writable_dir(args.out)
    for name in args.policy or CARD_POLICIES:
        folder = write_card(name, out, with_model=not args.no_model, video=not args.no_video)
        print(f"wrote {folder}")
    return 0
