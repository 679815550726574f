"""Learning the memory table's parameters: a cross-entropy search on generated routes only.

**Routes** (:func:`training_routes`). Search seed ``s`` trains on :data:`ROUTES_PER_SEARCH`
generated routes of the seeds ``TRAINING_SEED_START + 1000 s + i`` (i = 0 .. 19; 700_000 ..
704_019 for the search seeds 0 .. 4: below the held-out seeds 1_000_000 .., apart from the PID's
tuning seeds 900_000 .. and never a paper route). The mix is a curriculum flattened into one
set (:data:`ROUTE_MIX`): 40 % paper-preset routes (straights, arcs, corners up to 90 deg: what
the paper's routes are like), 20 % the competition preset at ``difficulty`` 0.5 and 40 % the
full competition preset (crossings, gaps and dashes, tight arcs, corners up to 150 deg).

**Score** (:func:`score`), like the PID's tuning (:func:`linefollow_agents.pid.score`): over all
the driving at once (every step weighs the same), each candidate's lateral RMSE, heading mean
square, RMS wheel-speed difference (comfort) and mean speed as ratios to the 5-manoeuvre mode's
on the same routes (the routes the 5-mode completes; the candidate must complete every route).
The bars are per route, so the objective is too: to minimise, the mean over the routes of the
lateral ratio (+ ``comfort_weight`` x the mean comfort ratio), plus :data:`PENALTY` x each
constraint's violation, pooled and per route (each route's capped at
:data:`ROUTE_VIOLATION_CAP`, averaged): heading ratio <= 1, comfort ratio <= the comfort limit
(default 1), speed ratio within 1 +- 0.05; and :data:`FAIL_PENALTY` per route not completed.
Why not the pooled score alone (the PID's): pooled, the corner-heavy routes outweigh the gentle
ones, and the result pays on the gentle ones (the PID: 2.3x the 5-mode's comfort on Route-2; a
first pooled table search: 1.15-1.22x on Routes 1, 2, 4 at a pooled 0.99x).

The search's episodes end at :data:`SEARCH_TIME_LIMIT_FACTOR` x the cruise time (a time-out
is a route not completed). **Search** (:func:`learn_table`): the cross-entropy method over the parameter box
(:data:`SPACE`, normalised to [0, 1]^d): each generation draws :data:`POPULATION` candidates
from a diagonal Gaussian (clipped to the box), evaluates them all in ONE batched simulator run
(robots = candidates x routes), and moves the Gaussian to the mean and spread of the
:data:`ELITES` best (smoothed by :data:`CEM_SMOOTHING`; the spread never below
:data:`MIN_SPREAD`). The best candidate ever evaluated is the result. Same seed, same result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from linefollow_env.generator import RouteGeneratorConfig, random_route
from linefollow_env.parameters import EpisodeParams, RobotParams, default_robot
from linefollow_env.scenario import Scenario

from .evaluate import (
    COMPARISON_ROUTES,
    HandCodedPolicy,
    evaluate_batch,
    heldout_summary,
    manoeuvre5_baseline,
    route_rows,
)
from .pid import PIDPolicy, load_pid, pooled
from .table_policy import LEVELS_PER_SIDE, TARGET_GRID, CommandTable, TableParams, TablePolicy

#: First route seed of the search (search seed s uses TRAINING_SEED_START + 1000 s + i).
TRAINING_SEED_START = 700_000
ROUTES_PER_SEARCH = 20
#: Share of the training routes of each preset (name, competition difficulty or None for paper).
ROUTE_MIX: tuple[tuple[float, float | None], ...] = ((0.4, None), (0.2, 0.5), (0.4, 1.0))
#: Held-out routes (never trained on): 200 of each preset.
HELDOUT_SEEDS = range(1_000_000, 1_000_200)

POPULATION = 32
ELITES = 6
GENERATIONS = 24
CEM_SMOOTHING = 0.7
INITIAL_SPREAD = 0.25
MIN_SPREAD = 0.02
#: Objective weight of one unit of constraint violation, and per route not completed.
PENALTY = 10.0
FAIL_PENALTY = 2.0
COMFORT_LIMIT = 1.0
HEADING_LIMIT = 1.0
SPEED_TOLERANCE = 0.05
COMFORT_WEIGHT = 0.0
#: The search's episodes end at 1.5 x the route's cruise time (the env's default: 3 x): a
#: candidate that slow fails the speed constraint anyway, and its circling would hold up the batch.
SEARCH_TIME_LIMIT_FACTOR = 1.5
#: The most one route's violation of one constraint counts (see :func:`score`).
ROUTE_VIOLATION_CAP = 1.0
#: The keys of :func:`score`'s result besides ``completed`` and ``routes`` (all inf when no route counts).
SCORE_KEYS = (
    "lateral_ratio",
    "heading_ratio",
    "comfort_ratio",
    "speed_ratio",
    "lateral_ratio_route_mean",
    "comfort_ratio_route_mean",
    "lateral_ratio_route_max",
    "comfort_ratio_route_max",
    "heading_ratio_route_max",
    "violation",
    "route_violation",
    "objective",
)

#: The searched box: name -> (low, high) of each coordinate (targets: seven fractions, sorted).
SPACE: dict[str, tuple[float, float]] = {
    "umax": (0.05, 1.0),
    "exponent": (1.0, 4.0),
    **{f"target{k}": (0.0, 1.0) for k in range(len(TARGET_GRID))},
    "smoothing": (0.02, 1.0),
    "integral": (0.0, 0.02),
    "lost_threshold": (0.0, float(LEVELS_PER_SIDE)),
    "lost_level": (0.0, float(LEVELS_PER_SIDE)),
    "snap": (1.5, 4.0),
}
#: Where the search starts: near the 5-mode's shape (targets growing with |c|), mild smoothing.
START = {
    "umax": 0.35,
    "exponent": 2.0,
    **{f"target{k}": (k + 1) / len(TARGET_GRID) for k in range(len(TARGET_GRID))},
    "smoothing": 0.5,
    "integral": 0.002,
    "lost_threshold": 4.0,
    "lost_level": 8.0,
    "snap": 3.0,
}


def decode(unit: np.ndarray) -> TableParams:
    """The parameters of a point of the normalised box [0, 1]^d (levels rounded, targets sorted)."""
    unit = np.clip(np.asarray(unit, dtype=float), 0.0, 1.0)
    values = {name: lo + u * (hi - lo) for (name, (lo, hi)), u in zip(SPACE.items(), unit, strict=True)}
    targets = sorted(round(values[f"target{k}"], 6) for k in range(len(TARGET_GRID)))
    return TableParams(
        umax=round(float(values["umax"]), 6),
        exponent=round(float(values["exponent"]), 6),
        targets=tuple(float(t) for t in targets),
        smoothing=round(float(values["smoothing"]), 6),
        integral=round(float(values["integral"]), 7),
        lost_threshold=round(values["lost_threshold"]),
        lost_level=round(values["lost_level"]),
        snap=round(float(values["snap"]), 4),
    )


def encode(values: dict[str, float]) -> np.ndarray:
    return np.array([(values[name] - lo) / (hi - lo) for name, (lo, hi) in SPACE.items()])


def route_preset(index: int, count: int = ROUTES_PER_SEARCH) -> float | None:
    """The competition difficulty of training route ``index`` (None: the paper preset)."""
    edge = 0.0
    for share, difficulty in ROUTE_MIX:
        edge += share * count
        if index < round(edge):
            return difficulty
    return ROUTE_MIX[-1][1]


def make_route(seed: int, difficulty: float | None, robot: RobotParams | None = None) -> Scenario:
    """The generated route of ``seed`` of the paper preset (None) or the competition preset at ``difficulty``."""
    config = RouteGeneratorConfig.paper() if difficulty is None else RouteGeneratorConfig.competition(difficulty)
    label = "paper" if difficulty is None else f"competition{difficulty:g}"
    return random_route(np.random.default_rng(int(seed)), config, robot, name=f"{label}:{int(seed)}")


def training_routes(seed: int, count: int = ROUTES_PER_SEARCH, robot: RobotParams | None = None) -> list[Scenario]:
    """The search's routes of search seed ``seed`` (see the module docstring)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 100:
        raise ValueError(f"seed={seed!r} is invalid: expected an integer 0..99")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= 1000:
        raise ValueError(f"routes={count!r} is invalid: expected an integer 1..1000")
    first = TRAINING_SEED_START + 1000 * int(seed)
    return [make_route(first + i, route_preset(i, count), robot) for i in range(count)]


def heldout_routes(
    preset: str, seeds: Sequence[int] = HELDOUT_SEEDS, robot: RobotParams | None = None
) -> list[Scenario]:
    """Held-out routes of ``preset`` ("paper" or "competition")."""
    if preset not in ("paper", "competition"):
        raise ValueError(f"preset={preset!r} is invalid: expected 'paper' or 'competition'")
    return [make_route(s, None if preset == "paper" else 1.0, robot) for s in seeds]


def _ratio(mine: float, theirs: float) -> float:
    return mine / theirs if theirs > 0 else (1.0 if mine == 0 else math.inf)


def score(
    rows: Sequence[dict[str, Any]],
    reference: Sequence[dict[str, Any]],
    comfort_weight: float = COMFORT_WEIGHT,
    comfort_limit: float = COMFORT_LIMIT,
    both_completed: bool = False,
) -> dict[str, Any]:
    """Ratios to the 5-mode over the routes it completes, pooled and per route; the objective (module docstring).

    ``both_completed``: the ratios only over the routes ``rows`` completes too (for a candidate
    that may fail routes: a failed route's errors, e.g. heading while it circles off the line,
    would otherwise weigh on the constraints as well as cost :data:`FAIL_PENALTY`)."""
    completed = sum(bool(r["completed"]) for r in rows)
    ok = [i for i, r in enumerate(reference) if r["completed"] and (rows[i]["completed"] or not both_completed)]
    if not ok:
        return {"completed": completed, "routes": len(rows), **dict.fromkeys(SCORE_KEYS, math.inf)}
    mine = [rows[i] for i in ok]
    theirs = [reference[i] for i in ok]
    ratios = {
        "lateral_ratio": math.sqrt(pooled(mine, "lateral_mse_m2") / pooled(theirs, "lateral_mse_m2")),
        "heading_ratio": pooled(mine, "heading_mse_rad2") / pooled(theirs, "heading_mse_rad2"),
        "comfort_ratio": pooled(mine, "rms_wheel_speed_difference_m_s", root=True)
        / pooled(theirs, "rms_wheel_speed_difference_m_s", root=True),
        "speed_ratio": (sum(r["progress_m"] for r in mine) / sum(r["time_s"] for r in mine))
        / (sum(r["progress_m"] for r in theirs) / sum(r["time_s"] for r in theirs)),
    }
    per_route = {
        key: [_ratio(a[metric], b[metric]) for a, b in zip(mine, theirs, strict=True)]
        for key, metric in (
            ("lateral", "lateral_rmse_m"),
            ("heading", "heading_mse_rad2"),
            ("comfort", "rms_wheel_speed_difference_m_s"),
            ("speed", "mean_speed_m_s"),
        )
    }
    pooled_violation = (
        max(0.0, ratios["heading_ratio"] - HEADING_LIMIT)
        + max(0.0, ratios["comfort_ratio"] - comfort_limit)
        + max(0.0, abs(ratios["speed_ratio"] - 1.0) - SPEED_TOLERANCE)
    )
    # Each route's violations, each capped at ROUTE_VIOLATION_CAP (a route where the 5-mode hardly
    # errs would otherwise outweigh all others), averaged over the routes.
    route_violation = float(
        np.mean(
            [
                min(max(0.0, h - HEADING_LIMIT), ROUTE_VIOLATION_CAP)
                + min(max(0.0, c - comfort_limit), ROUTE_VIOLATION_CAP)
                + min(max(0.0, abs(v - 1.0) - SPEED_TOLERANCE), ROUTE_VIOLATION_CAP)
                for h, c, v in zip(per_route["heading"], per_route["comfort"], per_route["speed"], strict=True)
            ]
        )
    )
    lateral_mean = float(np.mean(per_route["lateral"]))
    comfort_mean = float(np.mean(per_route["comfort"]))
    objective = (
        lateral_mean
        + comfort_weight * comfort_mean
        + PENALTY * (pooled_violation + route_violation)
        + FAIL_PENALTY * (len(rows) - completed)
    )
    if not all(math.isfinite(v) for v in (*ratios.values(), lateral_mean, comfort_mean, route_violation)):
        objective = math.inf
    return {
        "completed": completed,
        "routes": len(rows),
        **ratios,
        "lateral_ratio_route_mean": lateral_mean,
        "comfort_ratio_route_mean": comfort_mean,
        "lateral_ratio_route_max": max(per_route["lateral"]),
        "comfort_ratio_route_max": max(per_route["comfort"]),
        "heading_ratio_route_max": max(per_route["heading"]),
        "violation": pooled_violation,
        "route_violation": route_violation,
        "objective": objective,
    }


def evaluate_candidates(
    params: Sequence[TableParams],
    routes: Sequence[Scenario],
    robot: RobotParams | None = None,
    episode: EpisodeParams | None = None,
) -> list[list[dict[str, Any]]]:
    """Each candidate's metrics on every route, all in one batched run (robots = candidates x routes)."""
    tables = [CommandTable.build(p, robot) for p in params]
    per_robot = [t for t in tables for _ in routes]
    rows = evaluate_batch(TablePolicy(per_robot), list(routes) * len(tables), robot, episode=episode)
    n = len(routes)
    return [rows[k * n : (k + 1) * n] for k in range(len(tables))]


def learn_table(
    seed: int = 0,
    comfort_weight: float = COMFORT_WEIGHT,
    comfort_limit: float = COMFORT_LIMIT,
    generations: int = GENERATIONS,
    population: int = POPULATION,
    routes: int = ROUTES_PER_SEARCH,
    robot: RobotParams | None = None,
    on_generation: Callable[[int, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """The cross-entropy search (module docstring); returns the best parameters, their training
    score and the search record (every generation's best and the Gaussian's mean)."""
    for name, value, low in (("generations", generations, 1), ("population", population, ELITES + 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name}={value!r} is invalid: expected an integer >= {low}")
    for name, value in (("comfort_weight", comfort_weight), ("comfort_limit", comfort_limit)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value) or value < 0:
            raise ValueError(f"{name}={value!r} is invalid: expected a number >= 0 (inf: no limit)")
    robot = robot or default_robot()
    started = time.perf_counter()
    scenarios = training_routes(seed, routes, robot)
    episode = EpisodeParams(time_limit_factor=SEARCH_TIME_LIMIT_FACTOR)
    reference = evaluate_batch(HandCodedPolicy(5), scenarios, robot, episode=episode)
    rng = np.random.default_rng(int(seed))
    mean = encode(START)
    spread = np.full(len(SPACE), INITIAL_SPREAD)
    best: dict[str, Any] | None = None
    history = []
    for generation in range(generations):
        units = np.clip(mean + spread * rng.standard_normal((population, len(SPACE))), 0.0, 1.0)
        if generation == 0:
            units[0] = mean  # the start itself is a candidate
        candidates = [decode(u) for u in units]
        results = evaluate_candidates(candidates, scenarios, robot, episode)
        scores = [score(r, reference, comfort_weight, comfort_limit) for r in results]
        order = np.argsort([s["objective"] for s in scores], kind="stable")
        elite = units[order[:ELITES]]
        mean = CEM_SMOOTHING * elite.mean(axis=0) + (1 - CEM_SMOOTHING) * mean
        spread = np.maximum(CEM_SMOOTHING * elite.std(axis=0) + (1 - CEM_SMOOTHING) * spread, MIN_SPREAD)
        top = scores[order[0]]
        if best is None or top["objective"] < best["score"]["objective"]:
            best = {"params": candidates[order[0]].to_dict(), "score": top, "generation": generation}
        record = {
            "generation": generation,
            **{k: _round(v) for k, v in top.items()},
            "best_so_far": _round(best["score"]["objective"]),
        }
        history.append(record)
        if on_generation is not None:
            on_generation(generation, record)
    assert best is not None
    return {
        "params": best["params"],
        "training": {k: _round(v) for k, v in best["score"].items()},
        "found_in_generation": best["generation"],
        "search": {
            "method": "cross-entropy method (diagonal Gaussian over the normalised box, clipped)",
            "seed": int(seed),
            "space": {k: list(v) for k, v in SPACE.items()},
            "start": START,
            "population": population,
            "elites": ELITES,
            "generations": generations,
            "smoothing": CEM_SMOOTHING,
            "initial_spread": INITIAL_SPREAD,
            "min_spread": MIN_SPREAD,
            "time_limit_factor": SEARCH_TIME_LIMIT_FACTOR,
            "routes": routes,
            "route_seeds": [TRAINING_SEED_START + 1000 * seed, TRAINING_SEED_START + 1000 * seed + routes - 1],
            "route_mix": [
                {"share": share, "preset": "paper" if d is None else f"competition(difficulty={d:g})"}
                for share, d in ROUTE_MIX
            ],
            "reference_completed": sum(bool(r["completed"]) for r in reference),
            "objective": "mean over routes of the lateral ratio + comfort_weight x mean comfort ratio + "
            f"{PENALTY:g} x (violations of heading <= {HEADING_LIMIT:g}, comfort <= comfort_limit, "
            f"|speed - 1| <= {SPEED_TOLERANCE:g}, pooled and per route capped at {ROUTE_VIOLATION_CAP:g} and "
            f"averaged) + {FAIL_PENALTY:g} per route not completed; ratios to the 5-manoeuvre mode on the routes "
            "it completes",
            "comfort_weight": comfort_weight,
            "comfort_limit": comfort_limit,
            "wall_s": round(time.perf_counter() - started, 1),
            "history": history,
        },
    }


def heldout_completion(policy: Any, robot: RobotParams | None = None) -> dict[str, Any]:
    """Completion (and the 5-mode's) on the 200 held-out routes of each preset (:data:`HELDOUT_SEEDS`)."""
    out = {}
    for preset in ("paper", "competition"):
        routes = heldout_routes(preset, HELDOUT_SEEDS, robot)
        summary = heldout_summary(policy.name, HELDOUT_SEEDS, evaluate_batch(policy, routes, robot))
        summary["preset"] = preset
        out[preset] = summary
    return out


def comparison(table_policy: Any, robot: RobotParams | None = None, heldout: bool = True) -> dict[str, Any]:
    """The 3-mode, the 5-mode, the tuned PID and ``table_policy`` on the paper and competition
    routes (rows of :func:`linefollow_agents.evaluate.route_rows`, ratios to the 5-mode) and their
    held-out completion."""
    policies = [HandCodedPolicy(3), HandCodedPolicy(5), PIDPolicy(load_pid(), robot), table_policy]
    baseline = manoeuvre5_baseline(robot, COMPARISON_ROUTES)
    rows = [row for policy in policies for row in route_rows(policy, COMPARISON_ROUTES, baseline, robot)]
    held = {p.name: heldout_completion(p, robot) for p in policies} if heldout else {}
    return {"rows": rows, "heldout": held}


#: The issue's bars on every paper route (ratios to the 5-mode): (key of a route row, bar).
BARS = (
    ("lateral_rmse_ratio_to_manoeuvre5", 0.7),
    ("heading_mse_ratio_to_manoeuvre5", 1.0),
    ("rms_wheel_speed_difference_ratio_to_manoeuvre5", 1.0),
)
HELDOUT_BAR = 0.95
#: Route-row keys a summary keeps.
SUMMARY_KEYS = (
    "route",
    "completed",
    "lateral_rmse_m",
    "heading_mse_rad2",
    "rms_wheel_speed_difference_m_s",
    "mean_speed_m_s",
    "lateral_rmse_ratio_to_manoeuvre5",
    "heading_mse_ratio_to_manoeuvre5",
    "rms_wheel_speed_difference_ratio_to_manoeuvre5",
    "mean_speed_ratio_to_manoeuvre5",
)


def bars_met(record: dict[str, Any]) -> dict[str, Any]:
    """Which of the issue's bars a result record (``linefollow learn-table``'s file) meets, and its worst ratios."""
    rows = record["paper_routes"]
    out: dict[str, Any] = {}
    for key, bar in BARS:
        worst = max(r[key] for r in rows)
        out[key.split("_ratio")[0]] = {"bar": bar, "worst": round(worst, 4), "met": bool(worst <= bar)}
    speed = [abs(r["mean_speed_ratio_to_manoeuvre5"] - 1.0) for r in rows]
    out["equal_speed"] = {"bar": SPEED_TOLERANCE, "worst": round(max(speed), 4), "met": max(speed) <= SPEED_TOLERANCE}
    out["paper_routes_completed"] = all(r["completed"] for r in rows)
    for preset, summary in record.get("heldout", {}).items():
        out[f"heldout_{preset}"] = {
            "bar": HELDOUT_BAR,
            "completion": summary["completion_rate"],
            "met": summary["completion_rate"] >= HELDOUT_BAR,
        }
    return out


def summarise(record: dict[str, Any]) -> dict[str, Any]:
    """A result record cut to what the seed table and the sweep need."""
    search = record["search"]
    return {
        "seed": search["seed"],
        "comfort_weight": search["comfort_weight"],
        "comfort_limit": search["comfort_limit"],
        "params": record["table"]["params"],
        "training": record["training"],
        "paper_routes": [{k: r[k] for k in SUMMARY_KEYS} for r in record["paper_routes"]],
        "competition_routes": [
            {k: r[k] for k in (*SUMMARY_KEYS, "manoeuvre5_completed") if k in r} for r in record["competition_routes"]
        ],
        "heldout_completion": {k: v["completion_rate"] for k, v in record.get("heldout", {}).items()},
        "bars": bars_met(record),
        "wall_s": search["wall_s"],
        "command": record.get("command"),
    }


def _round(value: Any) -> Any:
    return round(value, 5) if isinstance(value, float) and math.isfinite(value) else value


__all__ = [
    "BARS",
    "HELDOUT_SEEDS",
    "SPACE",
    "TRAINING_SEED_START",
    "bars_met",
    "comparison",
    "decode",
    "encode",
    "evaluate_candidates",
    "heldout_completion",
    "heldout_routes",
    "learn_table",
    "make_route",
    "score",
    "summarise",
    "training_routes",
]
