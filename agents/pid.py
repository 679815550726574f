"""A PID line follower on PWM: what real line-follower builders run, as the third baseline.

**The rule.** The reading's centroid gives the line's position under the array,
``e = pitch x (mean index of the lit sensors - (count - 1) / 2)`` in metres (``e > 0``: the line
is right of the array's centre, as the manoeuvre modes' ``c``). The steering command is

    u = kp e + ki integral(e dt) + kd de/dt            (de/dt low-passed with time constant tau)

and the duties are ``(base + u, base - u)`` (left, right), clipped to the PWM range [-1, 1]
(the motors' saturation; a positive u turns right by speeding the left wheel up, as the
manoeuvre modes do). ``base`` is the robot's cruise duty, so on the line the PID drives the
5-manoeuvre mode's speed: both keep the mean of the two duties at cruise (until a duty clips).

**Lost line** (reading ``00000000``), three rules, the first that applies wins:

1. *A branch just seen* (``branch_memory_s`` > 0): within ``branch_memory_s`` of a reading that
   lit one outermost sensor (and not the other), the error is held at ``branch_error_m`` on
   that side. An acute corner's outgoing line crosses the array's edge just before the line
   ends under it, and then lies behind the array: the robot has to spin toward where it was
   seen, whatever the centroid said last.
2. *A gap* (``gap_straight_s`` > 0): lost right after a reading that lit only the two centre
   sensors (one or both), the robot drives straight (both duties at ``base``, the integral and
   the derivative held) for up to ``gap_straight_s``: a break or a dashed stretch of the line.
3. Otherwise the error is held at ``lost_error_m`` on the side the line was last seen (by
   default half a pitch beyond the outermost sensor), so the robot turns toward it, hard, with
   the integral and derivative running on as usual; before any sighting it drives straight.

Both extra rules are off (0 s) unless a gains file sets them; the shipped ones are chosen by
the second stage of :func:`tune_pid`.

**Batched.** :class:`BatchPIDController` holds one set of gains per robot (arrays), maps the
readings of N robots to their duties in a few array operations, and is a policy for
:func:`linefollow_env.controller.drive` or, as :class:`PIDPolicy`, for
:func:`linefollow_agents.evaluate.evaluate_batch` (the vector env, action mode ``pwm``).

**Tuning** (:func:`tune_pid`, ``linefollow tune-pid``): a documented grid search on generated
routes only (:data:`TUNING_SEEDS` and :data:`RULE_TUNING_SEEDS`, disjoint from the held-out
seeds), in two stages. The gains: every candidate beside the 5-manoeuvre mode on the same
paper-preset routes, with the lost-line rules at :data:`RULE_START`: the least lateral RMSE
whose comfort (RMS wheel-speed difference) and heading mean square are no worse than the
5-mode's, over all the tuning driving. The lost-line rules, with those gains: every
combination of :data:`RULE_GRID` on competition-preset routes (gaps, dashes, crossings, acute
corners): the most routes completed, ties to the least lateral RMSE over the paper-preset
tuning driving. The result ships as ``policies/pid.json``.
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
#: Competition-preset routes (difficulty 1) the lost-line rules are chosen on: above the gains'
#: tuning seeds, below the held-out ones.
RULE_TUNING_SEEDS = range(900_100, 900_300)


@dataclass(frozen=True)
class PIDGains:
    """Gains of the PID rule (see the module docstring); SI units, duties per metre of error.

    ``kp`` duty/m, ``ki`` duty/(m s), ``kd`` duty s/m; ``derivative_tau_s`` the derivative's
    low-pass time constant (0: the raw difference quotient); ``integral_limit_m_s`` bounds
    |integral(e dt)| (anti-windup); ``lost_error_m`` the error held while the line is lost
    (None: half a pitch beyond the outermost sensor); ``base_duty`` (None: the cruise duty);
    ``gap_straight_s``, ``branch_memory_s`` and ``branch_error_m`` (None: ``lost_error_m``'s)
    the lost-line rules of the module docstring (0 s: off).
    """

    kp: float
    kd: float = 0.0
    ki: float = 0.0
    derivative_tau_s: float = 0.0
    integral_limit_m_s: float = 0.2
    lost_error_m: float | None = None
    base_duty: float | None = None
    gap_straight_s: float = 0.0
    branch_memory_s: float = 0.0
    branch_error_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "ki", "derivative_tau_s", "integral_limit_m_s", "gap_straight_s", "branch_memory_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"pid.{name}={value!r} is invalid: expected a finite number >= 0")
        for name in ("lost_error_m", "base_duty", "branch_error_m"):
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


def reading_classes(robot: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Per reading 0..255: ``centred`` (only the two centre sensors lit, one or both: what a gap
    in a centred line leaves behind) and ``branch_side`` (-1 / +1: the leftmost / rightmost
    sensor lit and not the other; 0 otherwise)."""
    count = robot.sensors.count
    bits = unpack_reading(np.arange(256)).astype(bool)
    centre = np.zeros(count, dtype=bool)
    centre[(count - 1) // 2 : count // 2 + 1] = True
    lit = bits.any(axis=1)
    centred = lit & ~(bits & ~centre).any(axis=1)
    branch_side = bits[:, -1].astype(int) - bits[:, 0].astype(int)
    return centred, branch_side


def per_robot_gains(num_robots: object, gains: Any, kind: type) -> list[Any]:
    """One gain set per robot: ``gains`` (a ``kind``) for all, or a sequence of one per robot; checked."""
    if isinstance(num_robots, bool) or not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
        raise ValueError(f"num_robots={num_robots!r} is invalid: expected an integer >= 1")
    per_robot = [gains] * int(num_robots) if isinstance(gains, kind) else list(gains)
    if len(per_robot) != num_robots:
        raise ValueError(
            f"got {len(per_robot)} gain sets for {num_robots} robots: expected one for all or one per robot"
        )
    return per_robot


class RowSubsets:
    """Controllers batched over robots whose per-robot arrays are named in ``_ROW_ARRAYS``: a
    controller of some robots alone, and its memory written back (robots that restart alone)."""

    _ROW_ARRAYS: tuple[str, ...] = ()
    num_robots: int

    def take_rows(self, rows: np.ndarray) -> Any:
        """A controller of robots ``rows`` alone (copies of their parameters and memory)."""
        rows = np.asarray(rows, dtype=np.int64)
        subset = object.__new__(type(self))
        subset.__dict__.update(self.__dict__)
        subset.num_robots = len(rows)
        for name in self._ROW_ARRAYS:
            setattr(subset, name, getattr(self, name)[rows].copy())
        return subset

    def put_rows(self, rows: np.ndarray, subset: Any) -> None:
        """Write back the memory of :meth:`take_rows`' controller into robots ``rows``."""
        rows = np.asarray(rows, dtype=np.int64)
        for name in self._ROW_ARRAYS:
            getattr(self, name)[rows] = getattr(subset, name)


class BatchPIDController(RowSubsets):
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
        per_robot = per_robot_gains(num_robots, gains, PIDGains)
        n = self.num_robots = int(num_robots)
        robot = robot or default_robot()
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
        self.gap_straight_s = column("gap_straight_s", 0.0)
        self.branch_memory_s = column("branch_memory_s", 0.0)
        self.branch_error_m = np.array(
            [
                g.branch_error_m if g.branch_error_m is not None else lost
                for g, lost in zip(per_robot, self.lost_error_m, strict=True)
            ]
        )
        self.table = centroid_table(robot)
        self._centred_table, self._branch_table = reading_classes(robot)
        self.error = np.zeros(n)
        self.integral = np.zeros(n)
        self.derivative = np.zeros(n)
        #: -1 / +1: the side (left / right) the line was last seen on; 0: not yet seen.
        self.last_side = np.zeros(n)
        #: The last reading that showed the line lit only centre sensors.
        self.last_centred = np.zeros(n, dtype=bool)
        #: Seconds since the line was last seen (0 while it is seen).
        self.lost_s = np.zeros(n)
        #: The side of the last outermost-sensor sighting (0: none) and the seconds since it.
        self.branch_side = np.zeros(n)
        self.since_branch_s = np.full(n, np.inf)
        #: Robots driving straight over a gap at this step (their duties are ``base``).
        self.straight = np.zeros(n, dtype=bool)
        self._fresh = np.ones(n, dtype=bool)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the history of all robots, or of those in ``mask``."""
        rows = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        for array in (self.error, self.integral, self.derivative, self.last_side, self.lost_s, self.branch_side):
            array[rows] = 0.0
        self.since_branch_s[rows] = np.inf
        self.last_centred[rows] = False
        self.straight[rows] = False
        self._fresh[rows] = True

    def errors(self, readings: np.ndarray) -> np.ndarray:
        """The error ``e`` (m) of each robot's reading; a lost line gives the lost-line rules' error
        (module docstring); sets :attr:`straight` for the robots the gap rule drives straight."""
        readings = np.asarray(readings, dtype=np.int64)
        position = self.table[readings]
        seen = ~np.isnan(position)
        side = np.sign(position[seen])
        self.last_side[seen] = np.where(side != 0, side, self.last_side[seen])
        self.last_centred = np.where(seen, self._centred_table[readings], self.last_centred)
        self.lost_s = np.where(seen, 0.0, self.lost_s + self.dt_s)
        sighting = seen & (self._branch_table[readings] != 0)
        self.branch_side = np.where(sighting, self._branch_table[readings], self.branch_side)
        self.since_branch_s = np.where(sighting, 0.0, self.since_branch_s + self.dt_s)
        branch = ~seen & (self.since_branch_s <= self.branch_memory_s)
        self.straight = ~seen & ~branch & self.last_centred & (self.lost_s <= self.gap_straight_s)
        lost = np.where(branch, self.branch_side * self.branch_error_m, self.last_side * self.lost_error_m)
        return np.where(seen, position, np.where(self.straight, 0.0, lost))

    #: The per-robot arrays (gains and memory): what a subset of robots is made of.
    _ROW_ARRAYS = (
        "kp", "kd", "ki", "alpha", "integral_limit", "lost_error_m", "base", "gap_straight_s",
        "branch_memory_s", "branch_error_m", "error", "integral", "derivative", "last_side",
        "last_centred", "lost_s", "branch_side", "since_branch_s", "straight", "_fresh",
    )  # fmt: skip

    def step_rows(self, readings: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The duties ``(len(rows), 2)`` of robots ``rows`` alone for their ``readings``; the
        other robots' memory is untouched (robots that restart while the rest drive on)."""
        subset = self.take_rows(rows)
        duties = subset(readings)
        self.put_rows(rows, subset)
        return duties

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        error = self.errors(readings)
        previous = np.where(self._fresh, error, self.error)  # no derivative kick at the start
        self._fresh[:] = False
        quotient = (error - previous) / self.dt_s
        hold = self.straight
        derivative = self.derivative + self.alpha * (quotient - self.derivative)
        integral = np.clip(self.integral + error * self.dt_s, -self.integral_limit, self.integral_limit)
        # Over a gap the line's position is unknown, not zero: the memory of it is held, not fed.
        self.derivative = np.where(hold, self.derivative, derivative)
        self.integral = np.where(hold, self.integral, integral)
        self.error = error
        u = np.where(hold, 0.0, self.kp * error + self.ki * self.integral + self.kd * self.derivative)
        return np.clip(np.stack([self.base + u, self.base - u], axis=-1), -1.0, 1.0)


class ControllerPolicy:
    """A batched hand-coded controller (``controller_class(num_robots, gains, robot)``, called with
    the readings) as a batch policy of :func:`linefollow_agents.evaluate.evaluate_batch` (``pwm`` actions)."""

    observation_mode = "index"
    action_mode = "pwm"
    controller_class: Any = None

    def __init__(self, gains: Any, robot: RobotParams | None = None, name: str = "controller") -> None:
        self.gains = gains
        self.robot = robot or default_robot()
        self.name = name
        self._controller: Any = None
        self._readings = np.zeros(0, dtype=np.int64)

    def _take(self, observation: Any) -> None:
        """Keep what the controller needs of an observation (the readings, ``index`` mode)."""
        self._readings = np.asarray(observation, dtype=np.int64)

    def begin(self, observation: Any) -> None:
        self._take(observation)
        self._controller = self.controller_class(len(self._readings), self.gains, self.robot)

    def act(self) -> np.ndarray:
        assert self._controller is not None
        return self._controller(self._readings)

    def observe(self, actions: np.ndarray, observation: Any) -> None:
        self._take(observation)


class PIDPolicy(ControllerPolicy):
    """The PID as a batch policy of :func:`linefollow_agents.evaluate.evaluate_batch` (``pwm`` actions)."""

    controller_class = BatchPIDController

    def __init__(
        self, gains: PIDGains | Sequence[PIDGains], robot: RobotParams | None = None, name: str = "pid"
    ) -> None:
        super().__init__(gains, robot, name)


def load_pid(path: str | Path = PID_FILE) -> PIDGains:
    """The gains of a tuning result file (default: the shipped ``policies/pid.json``)."""
    return PIDGains.from_dict(json.loads(Path(path).read_text())["gains"])


# ---------------------------------------------------------------------- tuning
#: The documented search: every combination of these (duty/m, duty s/m, duty/(m s), s).
GRID: dict[str, tuple[float, ...]] = {
    "kp": (0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0),
    "kd": (0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5),
    "ki": (0.0, 0.2, 0.5),
    "derivative_tau_s": (0.0, 0.05, 0.1, 0.2),
}
#: The constraints: over all the tuning driving, the RMS wheel-speed difference (comfort) and the
#: heading mean square at most these multiples of the 5-mode's.
COMFORT_LIMIT = 1.0
HEADING_LIMIT = 1.0
#: The lost-line rules (s, s, m) while the gains are searched. The gap time covers the competition
#: preset's longest gap (1.2 m) at cruise speed (~0.97 m/s); the branch memory about as far (the
#: array runs ~0.2 m ahead of the axle); the branch error turns harder than the edge's 0.39 m.
RULE_START: dict[str, float | None] = {"gap_straight_s": 1.5, "branch_memory_s": 0.6, "branch_error_m": 1.0}
#: The second stage: every combination of these, on :data:`RULE_TUNING_SEEDS` (None: lost_error_m).
RULE_GRID: dict[str, tuple[float | None, ...]] = {
    "gap_straight_s": (0.0, 1.0, 1.5),
    "branch_memory_s": (0.0, 0.3, 0.6, 1.0),
    "branch_error_m": (None, 1.0, 2.0),
}


def grid_candidates(grid: dict[str, Iterable[Any]] = GRID, fixed: dict[str, Any] | None = None) -> list[PIDGains]:
    """Every combination of ``grid``'s values, each with the ``fixed`` fields too."""
    names = list(grid)
    return [
        PIDGains(**(fixed or {}), **dict(zip(names, values, strict=True)))
        for values in itertools.product(*grid.values())
    ]


def drive_candidates(
    candidates: Sequence[Any], routes: Sequence[Any], robot: RobotParams, chunk: int, policy: type | None = None
) -> list[list[dict]]:
    """Each candidate's rows on ``routes`` (candidates x routes robots, ``chunk`` robots a batch);
    ``policy``: the batch policy class taking one gain set per robot (default :class:`PIDPolicy`)."""
    from .evaluate import evaluate_batch

    policy = policy or PIDPolicy
    per_chunk = max(1, chunk // len(routes))
    out = []
    for first in range(0, len(candidates), per_chunk):
        group = candidates[first : first + per_chunk]
        rows = evaluate_batch(policy([g for g in group for _ in routes], robot), list(routes) * len(group), robot)
        out += [rows[k * len(routes) : (k + 1) * len(routes)] for k in range(len(group))]
    return out


def tune_lost_line_rules(
    gains: PIDGains,
    seeds: Sequence[int] = RULE_TUNING_SEEDS,
    paper_seeds: Sequence[int] = TUNING_SEEDS,
    grid: dict[str, Iterable[Any]] = RULE_GRID,
    robot: RobotParams | None = None,
    chunk: int = 4096,
) -> dict[str, Any]:
    """The second stage of :func:`tune_pid`: the lost-line rules for ``gains``.

    Every combination of ``grid`` drives the competition-preset routes of ``seeds``; the most
    completed wins, ties to the least lateral RMSE ratio to the 5-mode over the paper-preset
    routes of ``paper_seeds`` (inf where one of those is not completed). Returns the chosen
    gains and the record (every candidate's completion and tie-break score)."""
    from .evaluate import HandCodedPolicy, evaluate_batch
    from .table_search import make_route  # table_search imports this module

    robot = robot or default_robot()
    seeds, paper_seeds = list(seeds), list(paper_seeds)
    names = list(grid)
    base = {k: v for k, v in gains.to_dict().items() if k not in names}
    candidates = grid_candidates(grid, base)
    routes = [make_route(s, 1.0, robot) for s in seeds]
    completed = [sum(bool(r["completed"]) for r in rows) for rows in drive_candidates(candidates, routes, robot, chunk)]
    top = [k for k, c in enumerate(completed) if c == max(completed)]
    paper = [f"random:{s}" for s in paper_seeds]
    reference = evaluate_batch(HandCodedPolicy(5), paper, robot)
    tied = drive_candidates([candidates[k] for k in top], paper, robot, chunk)
    lateral = dict.fromkeys(range(len(candidates)), math.nan)
    for k, rows in zip(top, tied, strict=True):
        lateral[k] = score(candidates[k], rows, reference)["lateral_ratio"]
    best = min(top, key=lambda k: lateral[k])
    return {
        "gains": candidates[best],
        "record": {
            "objective": "most competition-preset routes completed; ties: least lateral RMSE ratio to the "
            "5-manoeuvre mode over the paper-preset tuning driving",
            "grid": {k: list(v) for k, v in grid.items()},
            "seeds": [seeds[0], seeds[-1]],
            "routes": len(seeds),
            "generator": "linefollow_env.generator.random_route, RouteGeneratorConfig.competition(1.0)",
            "candidates": {
                "columns": [*names, "completed", "paper_lateral_ratio"],
                "rows": [
                    [c.to_dict()[k] for k in names] + [completed[k], round(lateral[k], 4)]
                    for k, c in enumerate(candidates)
                ],
            },
        },
    }


def tune_pid(
    seeds: Sequence[int] = TUNING_SEEDS,
    grid: dict[str, Iterable[float]] = GRID,
    comfort_limit: float = COMFORT_LIMIT,
    heading_limit: float = HEADING_LIMIT,
    robot: RobotParams | None = None,
    chunk: int = 2048,
    rule_seeds: Sequence[int] = RULE_TUNING_SEEDS,
    rule_grid: dict[str, Iterable[Any]] = RULE_GRID,
    rule_start: dict[str, Any] = RULE_START,
) -> dict[str, Any]:
    """Grid search of the PID's gains on generated routes ``seeds``, then of its lost-line rules
    on the competition-preset routes ``rule_seeds`` (:func:`tune_lost_line_rules`; none: skipped).

    Every candidate drives every route (one batch of candidates x routes robots), as does the
    5-manoeuvre mode. A candidate is scored over all its tuning driving at once (:func:`score`:
    every step of every route weighs the same, so the many gentle routes, where the 5-mode
    hardly steers, do not drown the demanding ones): lateral RMSE, heading mean square and RMS
    wheel-speed difference, each over the 5-mode's. Feasible: every route completed, comfort
    ratio at most ``comfort_limit`` and heading ratio at most ``heading_limit``. Chosen: the
    feasible candidate of the least lateral ratio. The lost-line rules are at ``rule_start``
    meanwhile. Returns the gains, the objective, the record of the search and every candidate's
    score.
    """
    from .evaluate import HandCodedPolicy, evaluate_batch

    robot = robot or default_robot()
    started = time.perf_counter()
    seeds = list(seeds)
    routes = [f"random:{s}" for s in seeds]
    reference = evaluate_batch(HandCodedPolicy(5), routes, robot)
    if not all(r["completed"] for r in reference):
        raise RuntimeError("the 5-manoeuvre mode fails a tuning route: the ratios would mean nothing")
    candidates = grid_candidates(grid, rule_start)
    scores = [
        score(c, rows, reference)
        for c, rows in zip(candidates, drive_candidates(candidates, routes, robot, chunk), strict=True)
    ]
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
    chosen = PIDGains.from_dict(best["gains"])
    rules = None
    if len(rule_seeds):
        stage = tune_lost_line_rules(chosen, rule_seeds, seeds, rule_grid, robot, 2 * chunk)
        chosen, rules = stage["gains"], stage["record"]
    return {
        "gains": chosen.to_dict(),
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
            "lost_line_rules_meanwhile": dict(rule_start),
            "wall_s": round(time.perf_counter() - started, 1),
        },
        "lost_line_rules": rules,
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
    "RULE_GRID",
    "RULE_START",
    "RULE_TUNING_SEEDS",
    "TUNING_SEEDS",
    "BatchPIDController",
    "ControllerPolicy",
    "PIDGains",
    "PIDPolicy",
    "RowSubsets",
    "centroid_table",
    "drive_candidates",
    "load_pid",
    "reading_classes",
    "tune_lost_line_rules",
    "tune_pid",
]
