"""Deterministic evaluation of learned and hand-coded line followers, with the same metrics.

Every policy — a trained SB3 model or the paper's 3-/5-manoeuvre mode — is run the same way:
all routes at once on one batched :class:`~linefollow_env.vector.LineFollowVectorEnv` (one
route per robot; step for step identical to single envs), the learned policy acting greedily
(``deterministic=True``), no randomisation, each route from its scenario's own start. The
metrics are the env's ``episode_metrics`` (lateral and heading MSE/RMSE, max |e_y|, completion,
time, time within the tolerances, RMS wheel-speed difference (comfort), manoeuvre changes),
exactly what :func:`linefollow_agents.rollout.rollout` reports for the hand-coded controllers.

Routes (``ROUTE`` of ``linefollow evaluate``): a paper route's name (``route1`` .. ``route4``),
a scenario file, or ``random:SEED`` (the generator's route of that seed; training uses seeds
below 1_000_000, the held-out set is :data:`~linefollow_agents.train.HELDOUT_SEEDS`).

**Security** (``docs/security.md``). Model files are pickles: :func:`load_policy` unpickles only
what :mod:`linefollow_agents.policy_files` lets through (this package's shipped policies, or a file
given ``trust=True``), after it has checked the metadata and the archive.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.action_modes import ACTION_MODES
from linefollow_env.controller import batch_actions, level_table
from linefollow_env.parameters import EpisodeParams, RobotParams, default_robot
from linefollow_env.scenario import COMPETITION_ROUTES, PAPER_ROUTES, Scenario, resolve_scenario
from linefollow_env.vector import LineFollowVectorEnv

from .observations import FeatureBuilder, ObservationConfig
from .policy_files import (
    PolicyFileError,
    UntrustedModelError,
    algorithms,
    check_archive,
    check_metadata,
    check_spaces,
    check_trust,
    is_shipped,
    metadata_of,
    one_line,
)
from .train_config import HELDOUT_SEEDS, POLICIES_DIR
from .training_env import generated_route

#: The shipped policies the main job evaluates (files ``agents/policies/<name>.zip`` + ``.json``).
SHIPPED_POLICIES = ("ppo_pwm", "ppo_steer", "dqn_manoeuvre5", "dqn_manoeuvre5_gaps", "ppo_residual")
#: Shipped for what they show, not held to the issue's bars: the reading-only DQN, whose 256-entry
#: table (``dqn_manoeuvre5_reading.h``) is the smallest firmware, fails Route-3 and 10 of 100 held-out.
REFERENCE_POLICIES = ("dqn_manoeuvre5_reading",)
#: Every shipped network, as the main job's comparison shows them.
COMPARED_POLICIES = (*SHIPPED_POLICIES, *REFERENCE_POLICIES)
HAND_CODED = {"manoeuvre5": 5, "manoeuvre3": 3}
#: Metric keys copied into table rows.
ROW_METRICS = (
    "lateral_rmse_m",
    "lateral_mse_m2",
    "heading_mse_rad2",
    "heading_rmse_rad",
    "max_abs_lateral_m",
    "completed",
    "time_s",
    "time_to_complete_s",
    "share_within_0_2m",
    "share_within_1_5deg",
    "rms_wheel_speed_difference_m_s",
    "manoeuvre_changes",
    "line_lost_s",
    "progress_m",
    "mean_speed_m_s",
)


# ---------------------------------------------------------------------- policies
class HandCodedPolicy:
    """The paper's N-manoeuvre mode as a batch policy (repeats its last command while the line is lost)."""

    observation_mode = "index"

    def __init__(self, levels: int) -> None:
        self.levels = levels
        self.name = f"manoeuvre{levels}"
        self.action_mode = self.name
        self.table = level_table(levels)
        self._readings = np.zeros(0, dtype=np.int64)
        self._last = np.zeros(0, dtype=np.int64)

    def begin(self, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)
        self._last = np.zeros(len(self._readings), dtype=np.int64)

    def act(self) -> np.ndarray:
        return batch_actions(self._readings, self._last, self.table, self.levels)

    def observe(self, actions: np.ndarray, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)


@dataclass
class LearnedPolicy:
    """A trained SB3 model with the metadata that says what it sees and how it acts."""

    model: Any
    metadata: dict[str, Any]
    path: Path

    def __post_init__(self) -> None:
        self.name = str(self.metadata.get("name", self.path.stem))
        self.action_mode = str(self.metadata["action_mode"])
        obs = {k: v for k, v in self.metadata["observation"].items() if k in ObservationConfig.__dataclass_fields__}
        self.config = ObservationConfig.from_dict(obs)
        self.observation_mode = self.config.env_observation_mode
        #: The policy decides every ``action_repeat`` env steps and holds its action in between.
        self.action_repeat = int(self.metadata.get("action_repeat", 1))
        self._step = 0
        self._held = np.zeros(0)
        self._builder: FeatureBuilder | None = None
        self._features = np.zeros((0, 0), dtype=np.float32)
        # Discrete features (no encoder speeds, no PWM duties among them) repeat: remember their actions.
        discrete = not self.config.wheel_speeds and not (self.config.last_action and not ACTION_MODES[self.action_mode])
        self._cache: dict[bytes, np.ndarray] | None = {} if discrete else None

    def begin(self, observation: Any) -> None:
        n = len(observation["reading"] if isinstance(observation, dict) else observation)
        self._builder = FeatureBuilder(self.config, self.action_mode, n)
        self._features = self._builder.reset(observation)
        self._step = 0

    def act(self) -> np.ndarray:
        if self._step % self.action_repeat == 0:
            assert self._builder is not None
            self._held = self._builder.executed(self.predict_features(self._features))
        return self._held

    def observe(self, actions: np.ndarray, observation: Any) -> None:
        assert self._builder is not None
        self._step += 1
        if self._step % self.action_repeat == 0:  # the features of the next decision
            self._features = self._builder.step(actions, observation)

    def predict_features(self, features: np.ndarray) -> np.ndarray:
        """Greedy actions of a batch of feature vectors, each row computed alone (see :func:`greedy_rows`)."""
        return greedy_rows(self.model, features, self._cache)


def greedy_rows(model: Any, features: np.ndarray, cache: dict[bytes, np.ndarray] | None = None) -> np.ndarray:
    """The model's greedy (``deterministic=True``) actions of a batch of feature vectors, row by row.

    Why row by row: a network's matrix products round differently with the batch's size (torch
    picks its kernels and their summation order by shape), so a batched call gives a robot's
    action a last-bit dependence on how many other robots are evaluated beside it, and over a
    few thousand closed-loop steps that grows into different metrics (``ppo_pwm`` on Route-3:
    heading MSE 0.009274 alone, 0.008944 beside Routes 1, 2, 4). Each row here is its own call
    of batch size 1, as on the robot, so a route's metrics are the same whatever else is
    evaluated with it. ``cache`` (optional) maps a row's bytes to its action: exact, since a
    row's action depends on the row alone; worth it for policies of discrete features.
    The actions are post-processed as SB3's ``predict`` does (PWM duties clipped to the box).
    """
    import torch
    from gymnasium import spaces

    policy = model.policy
    rows = np.ascontiguousarray(features, dtype=np.float32)
    out: list[np.ndarray | None] = [None] * len(rows)
    todo = []
    for i, row in enumerate(rows):
        hit = None if cache is None else cache.get(row.tobytes())
        if hit is None:
            todo.append(i)
        else:
            out[i] = hit
    if todo:
        tensor = torch.as_tensor(rows[todo])
        policy.set_training_mode(False)
        network = greedy_network(policy)
        with torch.inference_mode():
            computed = [network(tensor[k : k + 1]).cpu().numpy()[0] for k in range(len(todo))]
        for i, action in zip(todo, computed, strict=True):
            out[i] = action
            if cache is not None:
                cache[rows[i].tobytes()] = action
    actions = np.stack(out)  # type: ignore[arg-type]
    space = policy.action_space
    if isinstance(space, spaces.Box):
        actions = policy.unscale_action(actions) if policy.squash_output else np.clip(actions, space.low, space.high)
    return actions


def greedy_network(policy: Any) -> Any:
    """A callable of an observation tensor giving the SB3 policy's greedy action tensor.

    For a Gaussian actor-critic (PPO on PWM) it is the actor's layers alone (features, actor
    MLP, mean): the same operations as ``policy._predict(obs, deterministic=True)``, which
    returns the distribution's mean, without building the distribution each call (5x faster
    at batch size 1; ``tests/test_agents_train.py`` holds the two equal). Otherwise ``_predict``.
    """
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    if isinstance(policy, ActorCriticPolicy) and isinstance(policy.action_dist, DiagGaussianDistribution):

        def network(obs: Any) -> Any:
            features = policy.extract_features(obs, policy.pi_features_extractor)
            return policy.action_net(policy.mlp_extractor.forward_actor(features))

    else:

        def network(obs: Any) -> Any:
            return policy._predict(obs, deterministic=True)

    return network


def load_policy(path: str | Path, shipped_only: bool = False, trust: bool = False) -> LearnedPolicy:
    """Load a model file (``.zip``) and its metadata (``.json`` beside it).

    Loading unpickles (the zip's ``data`` entry holds cloudpickled objects), so the file must be
    one this package ships (inside its ``policies`` folder, with its SHA-256 recorded in the
    metadata there and equal) or ``trust`` must say its source is trusted (a file you trained
    yourself); otherwise :class:`UntrustedModelError` is raised before anything is unpickled.
    A recorded SHA-256 that differs is refused in every case (a tampered or damaged file);
    ``shipped_only`` refuses anything not shipped, trusted or not.

    Bad files raise :class:`PolicyFileError` (a ``ValueError``) naming the file: metadata that is no
    JSON or fails :func:`check_metadata` (checked first, before the trust check), an archive that
    fails :func:`check_archive` (no SB3 zip, or another algorithm's model; checked before loading),
    a trusted file SB3 fails to load, a model whose spaces are not its metadata's (:func:`check_spaces`).
    """
    path = Path(path).resolve()
    if path.suffix != ".zip":
        path = path.with_suffix(".zip")
    if not path.is_file():
        raise FileNotFoundError(f"no model file {path}")
    metadata = metadata_of(path)
    if metadata is None:
        raise FileNotFoundError(
            f"{path}: no metadata file {path.with_suffix('.json').name} beside it (what the "
            "policy sees and how it acts is recorded there)"
        )
    check_trust(path, metadata, shipped_only, trust)
    check_archive(path, metadata["algo"])
    algo = algorithms()[metadata["algo"]]
    try:
        with warnings.catch_warnings():
            # An n-step DQN saves its replay buffer class (NStepReplayBuffer); on loading SB3 then warns
            # that n_steps "is ignored". Evaluation never touches the replay buffer: nothing is lost.
            warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored", category=UserWarning)
            model = algo.load(path, device="cpu")
    except Exception as exc:  # a trusted file SB3 cannot load: say which, and why (--debug: the traceback)
        raise PolicyFileError(
            f"{path}: cannot load it as the {metadata['algo'].upper()} model its metadata says "
            f"({type(exc).__name__}: {one_line(str(exc), 200)})"
        ) from exc
    policy = LearnedPolicy(model, metadata, path)
    check_spaces(policy)
    return policy


def resolve_policy(spec: str | Path, shipped_only: bool = False, trust: bool = False) -> Any:
    """``manoeuvre5`` / ``manoeuvre3``, ``pid`` (the tuned PID, ``policies/pid.json``), ``observer``
    (the tuned observer controller, ``policies/observer.json``), ``observer_encoders`` (the same on the
    wheel encoders, its wheels' gains estimated),
    ``table_memory`` (the learnt memory table), a shipped memory table (``dqn_manoeuvre5_memory``),
    a shipped policy's name (``ppo_pwm``) or a model path.

    A bare name (no directory, no ``.zip``) is only ever one of those, never a file in the
    working directory; a path loads with :func:`load_policy` (``trust``).
    """
    spec = str(spec)
    if spec in HAND_CODED:
        return HandCodedPolicy(HAND_CODED[spec])
    if spec == "pid":
        from .pid import PIDPolicy, load_pid

        return PIDPolicy(load_pid())
    if spec in ("observer", "observer_encoders"):
        from .observer import ObserverPolicy, load_observer

        return ObserverPolicy(load_observer(), name=spec, encoders=spec == "observer_encoders")
    if spec == "table_memory":
        from .table_policy import TABLE_FILE, TablePolicy, load_table

        return TablePolicy(load_table(TABLE_FILE))
    if spec.isidentifier() and spec.endswith("_memory") and (POLICIES_DIR / f"{spec}.json").is_file():
        from .memory_export import MemoryTablePolicy, load_memory_table

        return MemoryTablePolicy(load_memory_table(POLICIES_DIR / f"{spec}.json"), spec)
    if Path(spec).name == spec and not spec.endswith(".zip"):
        shipped = POLICIES_DIR / f"{spec}.zip"
        if spec.isidentifier() and shipped.is_file():
            return load_policy(shipped, shipped_only=True)
        names = [*controller_names(), *learned_policy_names()]
        raise ValueError(
            f"--policy {spec!r} is not a hand-coded mode or shipped policy: expected one of {names}, "
            "or a path to a model .zip (e.g. ./model.zip, with --trust)"
        )
    return load_policy(spec, shipped_only=shipped_only, trust=trust)


def controller_names() -> list[str]:
    """The names :func:`resolve_policy` takes that are no learned model: the hand-coded modes, the
    tuned baselines and the lookup tables."""
    memory = sorted(p.stem for p in POLICIES_DIR.glob("*_memory.json") if p.stem != "table_memory")
    return [*sorted(HAND_CODED), "pid", "observer", "observer_encoders", "table_memory", *memory]


def learned_policy_names() -> list[str]:
    """The shipped learned policies' names (``policies/<name>.zip``)."""
    return sorted(p.stem for p in POLICIES_DIR.glob("*.zip"))


# ---------------------------------------------------------------------- routes
def resolve_route(spec: str | Path | Scenario, robot: RobotParams | None = None) -> Scenario:
    """A paper route's name, a scenario file, a :class:`Scenario` or ``random:SEED``."""
    if isinstance(spec, str) and spec.startswith("random:"):
        try:
            seed = int(spec.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"route {spec!r} is invalid: expected random:SEED with an integer SEED") from None
        if seed < 0:
            raise ValueError(f"route {spec!r} is invalid: SEED={seed} must be a non-negative integer")
        return generated_route(seed, robot=robot)
    return resolve_scenario(spec)


def route_label(spec: str | Path | Scenario) -> str:
    return spec.name if isinstance(spec, Scenario) else str(spec)


# ---------------------------------------------------------------------- evaluation
def evaluate_batch(
    policy: HandCodedPolicy | LearnedPolicy,
    routes: Sequence[str | Path | Scenario],
    robot: RobotParams | None = None,
    episode: EpisodeParams | None = None,
    randomize: dict[str, Any] | None = None,
    seeds: Sequence[int] | None = None,
) -> list[dict[str, Any]]:
    """One deterministic episode of ``policy`` on each route (all at once): its ``episode_metrics``
    and ``episode_return`` (the sum of the env's rewards).

    Each route is driven by the robot its scenario describes (a file's ``<robot>``, else the shipped
    one), as ``gym.make`` drives it, unless ``robot`` is given for all. ``episode`` defaults to the
    env's (the paper's) end conditions, so the metrics compare with the hand-coded controllers'
    whatever reward a policy was trained with. ``randomize`` (the
    env's domain randomisation, off by default) with one seed per route (``seeds``, default 0
    for all) varies the episodes, e.g. their starts.
    """
    scenarios = [resolve_route(r, robot or default_robot()) for r in routes]
    if robot is not None:
        return _evaluate_scenarios(policy, scenarios, robot, episode, randomize, seeds)
    # Each route with the robot its scenario describes (as gym.make drives it): one batch per robot.
    groups: dict[RobotParams, list[int]] = {}
    for index, scenario in enumerate(scenarios):
        groups.setdefault(scenario.robots[0].params, []).append(index)
    rows: list[dict[str, Any] | None] = [None] * len(scenarios)
    for params, members in groups.items():
        chosen = None if seeds is None else [seeds[i] for i in members]
        found = _evaluate_scenarios(policy, [scenarios[i] for i in members], params, episode, randomize, chosen)
        for i, row in zip(members, found, strict=True):
            rows[i] = row
    return [row for row in rows if row is not None]


def _evaluate_scenarios(
    policy: HandCodedPolicy | LearnedPolicy,
    scenarios: list[Scenario],
    robot: RobotParams,
    episode: EpisodeParams | None,
    randomize: dict[str, Any] | None,
    seeds: Sequence[int] | None,
) -> list[dict[str, Any]]:
    """:func:`evaluate_batch` of one robot on ``scenarios``, in one vector env."""
    n = len(scenarios)
    env = LineFollowVectorEnv(
        n,
        route=scenarios if n > 1 else scenarios[0],
        action_mode=policy.action_mode,
        robot=robot,
        episode=episode,
        observation_mode=policy.observation_mode,
        randomize=randomize,
    )
    observation, _ = env.reset(seed=0 if seeds is None else [int(s) for s in seeds])
    start_progress_m = env.sim.progress_m.copy()
    policy.begin(observation)
    results: list[dict[str, Any] | None] = [None] * n
    returns = np.zeros(n)
    while any(r is None for r in results):
        actions = policy.act()
        observation, rewards, terminated, truncated, infos = env.step(actions)
        returns += np.where([r is None for r in results], rewards, 0.0)
        ended = np.flatnonzero((terminated | truncated) & infos.get("_episode_metrics", np.zeros(n, bool)))
        for i in ended:
            if results[i] is None:
                metrics = infos["episode_metrics"]
                results[i] = {k: v[i].item() for k, v in metrics.items() if not k.startswith("_")}
                results[i]["mean_speed_m_s"] = mean_speed(results[i], float(start_progress_m[i]))
                results[i]["episode_return"] = float(returns[i])
        # A time-out by the registry's limit would not report metrics; the env's own limit always does.
        policy.observe(actions, observation)
    env.close()
    return [r for r in results if r is not None]


def mean_speed(metrics: dict[str, Any], start_progress_m: float = 0.0) -> float:
    """Route progress per second of an episode (m/s): how fast the robot got along the route,
    whatever its path (the errors it is compared by are time averages, comparable at equal speed)."""
    return (metrics["progress_m"] - start_progress_m) / metrics["time_s"] if metrics["time_s"] > 0 else 0.0


def evaluate_routes(
    policy: HandCodedPolicy | LearnedPolicy, routes: Sequence[str | Path | Scenario], robot: RobotParams | None = None
) -> list[dict[str, Any]]:
    """Rows ``{policy, route, <metrics>}`` of :func:`evaluate_batch`."""
    metrics = evaluate_batch(policy, routes, robot)
    return [{"policy": policy.name, "route": route_label(r), **m} for r, m in zip(routes, metrics, strict=True)]


def evaluate_heldout(
    policy: HandCodedPolicy | LearnedPolicy, seeds: Sequence[int] = HELDOUT_SEEDS, robot: RobotParams | None = None
) -> dict[str, Any]:
    """Generalisation: completion and errors on generated routes never used in training."""
    seeds = list(seeds)
    return heldout_summary(policy.name, seeds, evaluate_batch(policy, [f"random:{s}" for s in seeds], robot))


def heldout_summary(policy_name: str, seeds: Sequence[int], rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The summary of :func:`evaluate_heldout` from the per-route metrics ``rows`` of ``seeds`` (in order)."""
    seeds = list(seeds)
    done = [r for r in rows if r["completed"]]
    lateral = np.array([r["lateral_rmse_m"] for r in done]) if done else np.zeros(0)
    return {
        "policy": policy_name,
        "seeds": [seeds[0], seeds[-1]] if seeds else [],
        "n": len(rows),
        "completed": len(done),
        "completion_rate": len(done) / len(rows) if rows else float("nan"),
        "failed_seeds": [s for s, r in zip(seeds, rows, strict=True) if not r["completed"]],
        "lateral_rmse_m_mean": float(lateral.mean()) if done else None,
        "lateral_rmse_m_median": float(np.median(lateral)) if done else None,
        "lateral_rmse_m_max": float(lateral.max()) if done else None,
        "heading_mse_rad2_mean": float(np.mean([r["heading_mse_rad2"] for r in done])) if done else None,
        "max_abs_lateral_m_max": float(max(r["max_abs_lateral_m"] for r in done)) if done else None,
        "time_s_mean": float(np.mean([r["time_s"] for r in done])) if done else None,
    }


#: The 5-manoeuvre mode's metrics copied beside a policy's (``manoeuvre5_<key>``): what it is compared with.
BASELINE_METRICS = ("lateral_rmse_m", "heading_mse_rad2", "rms_wheel_speed_difference_m_s", "mean_speed_m_s")
#: Ratio keys of a row (``<key>_ratio_to_manoeuvre5``): the row's metric over the 5-mode's on the same route.
RATIO_KEYS = {
    "lateral_rmse_m": "lateral_rmse",
    "heading_mse_rad2": "heading_mse",
    "rms_wheel_speed_difference_m_s": "rms_wheel_speed_difference",
    "mean_speed_m_s": "mean_speed",
}


#: The comparison's routes: the paper's four, then the shipped competition tracks.
COMPARISON_ROUTES: tuple[str, ...] = (*PAPER_ROUTES, *COMPETITION_ROUTES)


def manoeuvre5_baseline(
    robot: RobotParams | None = None, routes: Sequence[str] = PAPER_ROUTES
) -> dict[str, dict[str, Any]]:
    """The 5-manoeuvre mode's metrics on each of ``routes`` (route name -> metrics)."""
    return {r["route"]: r for r in evaluate_routes(HandCodedPolicy(5), list(routes), robot)}


def route_rows(
    policy: Any,
    routes: Sequence[str] = PAPER_ROUTES,
    baseline: dict[str, dict[str, Any]] | None = None,
    robot: RobotParams | None = None,
) -> list[dict[str, Any]]:
    """Rows on ``routes``, with the 5-manoeuvre mode's metrics and the ratios to them
    (``lateral_rmse_ratio_to_manoeuvre5``, ``heading_mse_...``, ``rms_wheel_speed_difference_...``,
    ``mean_speed_...``; on a route the 5-mode does not complete, its metrics are those of the
    part it drove). ``policy``: any batch policy of :func:`evaluate_batch` (learned, hand-coded, PID)."""
    routes = list(routes)
    if baseline is None or any(route not in baseline for route in routes):
        baseline = {**(baseline or {}), **manoeuvre5_baseline(robot, routes)}
    rows = []
    for row in evaluate_routes(policy, routes, robot):
        out = {
            "policy": row["policy"],
            "action_mode": policy.action_mode,
            "route": row["route"],
            **{k: row[k] for k in ROW_METRICS if k in row},
        }
        hand_coded = baseline[row["route"]]
        out["manoeuvre5_completed"] = bool(hand_coded["completed"])
        out.update({f"manoeuvre5_{k}": hand_coded[k] for k in BASELINE_METRICS})
        for key, label in RATIO_KEYS.items():
            out[f"{label}_ratio_to_manoeuvre5"] = row[key] / hand_coded[key] if hand_coded[key] else math.nan
        rows.append(out)
    return rows


def paper_route_rows(
    policy: Any, baseline: dict[str, dict[str, Any]] | None = None, robot: RobotParams | None = None
) -> list[dict[str, Any]]:
    """:func:`route_rows` on the four paper routes."""
    return route_rows(policy, PAPER_ROUTES, baseline, robot)


def evaluate_shipped_on_paper_routes(
    names: Sequence[str] = SHIPPED_POLICIES, robot: RobotParams | None = None, routes: Sequence[str] = PAPER_ROUTES
) -> list[dict[str, Any]]:
    """The main job's table: each shipped policy on ``routes`` (default Route-1..4), one row per
    (policy, route).

    Loads only this package's own files (inside ``policies/`` with a matching SHA-256). Rows:
    ``policy, action_mode, route, lateral_rmse_m, lateral_mse_m2, heading_mse_rad2,
    heading_rmse_rad, max_abs_lateral_m, completed, time_s, ...`` plus
    the 5-manoeuvre mode's ``manoeuvre5_<key>`` for each key of :data:`BASELINE_METRICS`, and
    ``lateral_rmse_ratio_to_manoeuvre5``.
    """
    baseline = manoeuvre5_baseline(robot, routes)
    rows: list[dict[str, Any]] = []
    for name in names:
        policy = load_policy(POLICIES_DIR / f"{name}.zip", shipped_only=True)
        rows.extend(route_rows(policy, routes, baseline, robot))
    return rows


def record_evaluation(model_path: str | Path, shipped_only: bool = False, trust: bool = False) -> dict[str, Any]:
    """Evaluate a trained model on the paper routes and the held-out routes and record both in its
    metadata JSON (``paper_routes``, ``heldout``; for a reading-only discrete policy also its
    exported table, ``export``; for a policy of (reading, last different reading, last command)
    its distilled memory table, ``<name>_memory.json`` / ``.h`` / ``.c`` beside it, ``memory_export``).
    Re-running it on a shipped file re-evaluates without retraining.
    Returns the recorded sections. ``trust``: as :func:`load_policy` (a model this run trained)."""
    from .train import update_metadata

    policy = load_policy(model_path, shipped_only=shipped_only, trust=trust)
    sections: dict[str, Any] = {"paper_routes": paper_route_rows(policy), "heldout": evaluate_heldout(policy)}
    if policy.config.reading_only and ACTION_MODES[policy.action_mode]:
        from .export import export_policy

        header, table = export_policy(policy, policy.path.parent)
        sections["export"] = {"c_header": header.name, "table_json": table.name}
    else:
        from .export import NotExportableError
        from .memory_export import check_exportable, export_memory_policy

        try:
            check_exportable(policy)
        except NotExportableError:
            pass  # no table of a few KB: the network runs on the robot
        else:
            record = export_memory_policy(policy, policy.path.parent)
            sections["memory_export"] = {"table_json": f"{record['name']}.json", **record["export"]}
    update_metadata(policy.path.with_suffix(".json"), **sections)
    return sections


def shipped_metadata(name: str) -> dict[str, Any]:
    """The metadata JSON of a shipped policy (what it sees, its training run and metrics)."""
    return json.loads((POLICIES_DIR / f"{name}.json").read_text())


__all__ = [
    "ACTION_MODES",
    "COMPARED_POLICIES",
    "REFERENCE_POLICIES",
    "SHIPPED_POLICIES",
    "HandCodedPolicy",
    "LearnedPolicy",
    "PolicyFileError",
    "UntrustedModelError",
    "check_archive",
    "check_metadata",
    "controller_names",
    "evaluate_batch",
    "evaluate_heldout",
    "evaluate_routes",
    "evaluate_shipped_on_paper_routes",
    "heldout_summary",
    "is_shipped",
    "learned_policy_names",
    "load_policy",
    "paper_route_rows",
    "resolve_policy",
    "resolve_route",
]
