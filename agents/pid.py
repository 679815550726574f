"""A PID line follower on PWM: what real line-follower builders run, as the third baseline.

**The rule.** The reading's centroid gives the line's position under the array,
``e = pitch x (mean index of the lit sensors - (count - 1) / 2)`` in metres (``e > 0``: the line
is right of the array's centre, as the manoeuvre modes' ``c``). The steering command is

    u = kp e + ki integral(e dt) + kd de/dt            (de/dt low-passed with time constant tau)

and the duties are ``(base + u, base - u)`` (left, right), clipped to the PWM range [-1, 1]
(the motors' saturation; a positive u turns right by speeding the left wheel up, as the
manoeuvre modes do). ``base`` is the robot's cruise duty, so on the line the PID drives the
5-manoeuvre mode's speed: both keep the mean of the two duties at cruise (until a duty clips).

**Lost line** (reading ``00000000``): the error is held at ``lost_error_m`` on the side the
line was last seen (by default half a pitch beyond the outermost sensor), so the robot turns
toward it, hard, with the integral and derivative running on as usual; before any sighting
it drives straight.

**Batched.** :class:`BatchPIDController` holds one set of gains per robot (arrays), maps the
readings of N robots to their duties in a few array operations, and is a policy for
:func:`linefollow_env.controller.drive` or, as :class:`PIDPolicy`, for
:func:`linefollow_agents.evaluate.evaluate_batch` (the vector env, action mode ``pwm``).

**Tuning** (:func:`tune_pid`, ``linefollow tune-pid``): a documented grid search on generated
routes only (:data:`TUNING_SEEDS`, disjoint from the held-out seeds), every candidate beside
the 5-manoeuvre mode on the same routes: the least lateral RMSE whose comfort (RMS wheel-speed
difference) and heading mean square are no worse than the 5-mode's, over all the tuning
driving; the result ships as ``policies/pid.json``.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.parameters import TIME_STEP_S, RobotParams, default_robot
from linefollow_env.sensors import unpack_reading

#: Where the tuned gains ship (with their search record and metrics).
PID_FILE = Path(__file__).resolve().parent / "policies" / "pid.json"
#: Generated routes the gains are tuned on: below the held-out seeds (1_000_000 ..), and apart
#: from the RL training's seeds (0 upward), so no route of any evaluation set is tuned on.
TUNING_SEEDS = range(900_000, 900_032)


@dataclass(frozen=True)
class PIDGains:
    """Gains of the PID rule (see the module docstring); SI units, duties per metre of error.

    ``kp`` duty/m, ``ki`` duty/(m s), ``kd`` duty s/m; ``derivative_tau_s`` the derivative's
    low-pass time constant (0: the raw difference quotient); ``integral_limit_m_s`` bounds
    |integral(e dt)| (anti-windup); ``lost_error_m`` the error held while the line is lost
    (None: half a pitch beyond the outermost sensor); ``base_duty`` (None: the cruise duty).
    """

    kp: float
    kd: float = 0.0
    ki: float = 0.0
    derivative_tau_s: float = 0.0
    integral_limit_m_s: float = 0.2
    lost_error_m: float | None = None
    base_duty: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "ki", "derivative_tau_s", "integral_limit_m_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"pid.{name}={value!r} is invalid: expected a finite number >= 0")
        for name in ("lost_error_m", "base_duty"):
            value = getattr(self, name)
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0
            ):
                raise ValueError(f"pid.{name}={value!r} is invalid: expected a finite number > 0 or None (default)")
        if self.base_duty is not None and self.base_duty > 1.0:
            raise ValueError(f"pid.base_duty={self.base_duty!r} is invalid: expected a duty in (0, 1]")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PIDGains:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown PID gain(s) {unknown}: expected any of {sorted(names)}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def centroid_table(robot: RobotParams) -> np.ndarray:
    """The line's position ``e`` (m, right positive) of each reading 0..255; NaN for a lost line."""
    sensors = robot.sensors
    bits = unpack_reading(np.arange(256)).astype(float)
    offsets = (np.arange(sensors.count) - (sensors.count - 1) / 2.0) * sensors.pitch_m
    lit = bits.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(lit > 0, bits @ offsets / lit, np.nan)


class BatchPIDController:
    """The PID rule for ``num_robots`` robots: readings ``(N,)`` -> duties ``(N, 2)``.

    ``gains``: one :class:`PIDGains` for all robots or one per robot (a tuning search runs
    every candidate in one batch). Call :meth:`reset` at an episode's start (or with a mask of
    robots that restart).
    """

    def __init__(
        self,
        num_robots: int,
        gains: PIDGains | Sequence[PIDGains],
        robot: RobotParams | None = None,
        dt_s: float | None = None,
    ) -> None:
        if isinstance(num_robots, bool) or not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_robots={num_robots!r} is invalid: expected an integer >= 1")
        n = self.num_robots = int(num_robots)
        robot = robot or default_robot()
        per_robot = [gains] * n if isinstance(gains, PIDGains) else list(gains)
        if len(per_robot) != n:
            raise ValueError(f"got {len(per_robot)} gain sets for {n} robots: expected one for all or one per robot")
        self.dt_s = TIME_STEP_S if dt_s is None else float(dt_s)
        sensors = robot.sensors
        edge_m = (sensors.count / 2.0) * sensors.pitch_m  # half a pitch beyond the outermost sensor

        def column(name: str, default: float) -> np.ndarray:
            return np.array([default if getattr(g, name) is None else float(getattr(g, name)) for g in per_robot])

        self.kp, self.kd, self.ki = column("kp", 0.0), column("kd", 0.0), column("ki", 0.0)
        tau = column("derivative_tau_s", 0.0)
        #: The derivative filter's weight of the new difference quotient (1: unfiltered).
        self.alpha = self.dt_s / (tau + self.dt_s)
        self.integral_limit = column("integral_limit_m_s", 0.0)
        self.lost_error_m = column("lost_error_m", edge_m)
        self.base = column("base_duty", robot.manoeuvres.cruise_duty)
        self.table = centroid_table(robot)
        self.error = np.zeros(n)
        self.integral = np.zeros(n)
        self.derivative = np.zeros(n)
        #: -1 / +1: the side (left / right) the line was last seen on; 0: not yet seen.
        self.last_side = np.zeros(n)
        self._fresh = np.ones(n, dtype=bool)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the history of all robots, or of those in ``mask``."""
        rows = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        for array in (self.error, self.integral, self.derivative, self.last_side):
            array[rows] = 0.0
        self._fresh[rows] = True

    def errors(self, readings: np.ndarray) -> np.ndarray:
        """The error ``e`` (m) of each robot's reading; a lost line gives the last side's ``lost_error_m``."""
        position = self.table[np.asarray(readings, dtype=np.int64)]
        seen = ~np.isnan(position)
        side = np.sign(position[seen])
        self.last_side[seen] = np.where(side != 0, side, self.last_side[seen])
        return np.where(seen, position, self.last_side * self.lost_error_m)

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        error = self.errors(readings)
        previous = np.where(self._fresh, error, self.error)  # no derivative kick at the start
        self._fresh[:] = False
        quotient = (error - previous) / self.dt_s
        self.derivative += self.alpha * (quotient - self.derivative)
        self.integral = np.clip(self.integral + error * self.dt_s, -self.integral_limit, self.integral_limit)
        self.error = error
        u = self.kp * error + self.ki * self.integral + self.kd * self.derivative
        return np.clip(np.stack([self.base + u, self.base - u], axis=-1), -1.0, 1.0)


class PIDPolicy:
    """The PID as a batch policy of :func:`linefollow_agents.evaluate.evaluate_batch` (``pwm`` actions)."""

    observation_mode = "index"
    action_mode = "pwm"

    def __init__(
        self, gains: PIDGains | Sequence[PIDGains], robot: RobotParams | None = None, name: str = "pid"
    ) -> None:
        self.gains = gains
        self.robot = robot or default_robot()
        self.name = name
        self._controller: BatchPIDController | None = None
        self._readings = np.zeros(0, dtype=np.int64)

    def begin(self, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)
        self._controller = BatchPIDController(len(self._readings), self.gains, self.robot)

    def act(self) -> np.ndarray:
        assert self._controller is not None
        return self._controller(self._readings)

    def observe(self, actions: np.ndarray, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)


def load_pid(path: str | Path = PID_FILE) -> PIDGains:
    """The gains of a tuning result file (default: the shipped ``policies/pid.json``)."""
    return PIDGains.from_dict(json.loads(Path(path).read_text())["gains"])


# ---------------------------------------------------------------------- tuning
#: The documented search: every combination of these (duty/m, duty s/m, duty/(m s), s).
GRID: dict[str, tuple[float, ...]] = {
    "kp": (0.75, 1.0, 1.5, 2.0, 2.5, 3.0),
    "kd": (0.02, 0.05, 0.1, 0.15, 0.2, 0.3),
    "ki": (0.0, 0.2, 0.5),
    "derivative_tau_s": (0.0, 0.05, 0.1, 0.2),
}
#: The constraints: over all the tuning driving, the RMS wheel-speed difference (comfort) and the
#: heading mean square at most these multiples of the 5-mode's.
COMFORT_LIMIT = 1.0
HEADING_LIMIT = 1.0


def grid_candidates(grid: dict[str, Iterable[float]] = GRID) -> list[PIDGains]:
    names = list(grid)
    return [PIDGains(**dict(zip(names, values, strict=True))) for values in itertools.product(*grid.values())]


def tune_pid(
    seeds: Sequence[int] = TUNING_SEEDS,
    grid: dict[str, Iterable[float]] = GRID,
    comfort_limit: float = COMFORT_LIMIT,
    heading_limit: float = HEADING_LIMIT,
    robot: RobotParams | None = None,
    chunk: int = 2048,
) -> dict[str, Any]:
    """Grid search of the PID's gains on generated routes ``seeds``.

    Every candidate drives every route (one batch of candidates x routes robots), as does the
    5-manoeuvre mode. A candidate is scored over all its tuning driving at once (:func:`score`:
    every step of every route weighs the same, so the many gentle routes, where the 5-mode
    hardly steers, do not drown the demanding ones): lateral RMSE, heading mean square and RMS
    wheel-speed difference, each over the 5-mode's. Feasible: every route completed, comfort
    ratio at most ``comfort_limit`` and heading ratio at most ``heading_limit``. Chosen: the
    feasible candidate of the least lateral ratio. Returns the gains, the objective, the
    record of the search and every candidate's score.
    """
    from .evaluate import HandCodedPolicy, evaluate_batch

    robot = robot or default_robot()
    started = time.perf_counter()
    seeds = list(seeds)
    routes = [f"random:{s}" for s in seeds]
    reference = evaluate_batch(HandCodedPolicy(5), routes, robot)
    if not all(r["completed"] for r in reference):
        raise RuntimeError("the 5-manoeuvre mode fails a tuning route: the ratios would mean nothing")
    candidates = grid_candidates(grid)
    per_chunk = max(1, chunk // len(routes))
    scores = []
    for first in range(0, len(candidates), per_chunk):
        group = candidates[first : first + per_chunk]
        gains = [g for g in group for _ in routes]
        rows = evaluate_batch(PIDPolicy(gains, robot), routes * len(group), robot)
        for k, candidate in enumerate(group):
            scores.append(score(candidate, rows[k * len(routes) : (k + 1) * len(routes)], reference))
    feasible = [
        s
        for s in scores
        if s["completed"] == len(routes) and s["comfort_ratio"] <= comfort_limit and s["heading_ratio"] <= heading_limit
    ]
    if not feasible:
        raise RuntimeError(
            f"no candidate of the grid completes every tuning route within the comfort limit "
            f"{comfort_limit} and the heading limit {heading_limit}: widen the grid"
        )
    best = min(feasible, key=lambda s: s["lateral_ratio"])
    names = list(grid)
    return {
        "gains": best["gains"],
        "objective": "least lateral RMSE ratio to the 5-manoeuvre mode over all the tuning driving, every route "
        f"completed, RMS wheel-speed difference ratio <= {comfort_limit}, heading mean square ratio "
        f"<= {heading_limit}; base duty = cruise duty (the 5-mode's speed)",
        "tuning": {k: v for k, v in best.items() if k != "gains"},
        "search": {
            "method": "grid",
            "grid": {k: list(v) for k, v in grid.items()},
            "candidates": len(candidates),
            "feasible": len(feasible),
            "seeds": [seeds[0], seeds[-1]],
            "routes": len(seeds),
            "generator": "linefollow_env.generator.random_route, default RouteGeneratorConfig",
            "comfort_limit": comfort_limit,
            "heading_limit": heading_limit,
            "wall_s": round(time.perf_counter() - started, 1),
        },
        "candidates": {
            "columns": [*names, "completed", "lateral_ratio", "heading_ratio", "comfort_ratio", "speed_ratio"],
            "rows": [
                [s["gains"][k] for k in names]
                + [s["completed"]]
                + [round(s[k], 4) for k in ("lateral_ratio", "heading_ratio", "comfort_ratio", "speed_ratio")]
                for s in scores
            ],
        },
    }


def pooled(rows: Sequence[dict[str, Any]], mean_square_key: str, root: bool = False) -> float:
    """The mean square (``root``: its root) over all the steps of ``rows``' episodes together."""
    steps = np.array([r["steps"] for r in rows], dtype=float)
    values = np.array([r[mean_square_key] for r in rows], dtype=float)
    values = values**2 if root else values
    mean = float((values * steps).sum() / steps.sum())
    return math.sqrt(mean) if root else mean


def score(gains: PIDGains, rows: Sequence[dict[str, Any]], reference: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One candidate over all its tuning driving against the 5-mode's (inf unless every route is completed):
    lateral RMSE, heading mean square, RMS wheel-speed difference, mean speed (progress / time), as ratios."""
    completed = sum(bool(r["completed"]) for r in rows)
    ratios = dict.fromkeys(("lateral_ratio", "heading_ratio", "comfort_ratio", "speed_ratio"), math.inf)
    if completed == len(rows):
        ratios = {
            "lateral_ratio": pooled(rows, "lateral_mse_m2") ** 0.5 / pooled(reference, "lateral_mse_m2") ** 0.5,
            "heading_ratio": pooled(rows, "heading_mse_rad2") / pooled(reference, "heading_mse_rad2"),
            "comfort_ratio": pooled(rows, "rms_wheel_speed_difference_m_s", root=True)
            / pooled(reference, "rms_wheel_speed_difference_m_s", root=True),
            "speed_ratio": (sum(r["progress_m"] for r in rows) / sum(r["time_s"] for r in rows))
            / (sum(r["progress_m"] for r in reference) / sum(r["time_s"] for r in reference)),
        }
    return {"gains": gains.to_dict(), "completed": completed, **ratios}


__all__ = [
    "COMFORT_LIMIT",
    "GRID",
    "HEADING_LIMIT",
    "PID_FILE",
    "TUNING_SEEDS",
    "BatchPIDController",
    "PIDGains",
    "PIDPolicy",
    "centroid_table",
    "load_pid",
    "tune_pid",
]
