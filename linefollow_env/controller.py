"""The paper's hand-coded line followers: manoeuvre tables, the steering rule and the drive loop.

**Manoeuvres.** An N-level mode (N = 3 or 5) has ``2N + 1`` actions. Action ``k`` is level
``k - N``: negative levels turn left (counter-clockwise), positive right (clockwise), and ``N``
(level 0) drives straight at cruise duty. The paper's Fig. 7b plots clockwise omega as positive;
our ``info["omega"]`` is counter-clockwise positive, so a right turn shows there as negative.
Level ``j`` slows the wheel on the inside of the turn by ``deltas[|j| - 1]`` and speeds the other
up by as much.

**The rule.** Both modes read the 8-bit reading, locate the line at ``c = mean index of the
sensors that see it - 3.5`` (c < 0: the line is left of the array's centre) and choose a steering
level from |c|:

=============  ==========================================  =====================================
|c|            3-manoeuvre mode                            5-manoeuvre mode
=============  ==========================================  =====================================
0              straight                                    straight
0.5            straight (the paper names no command)       slow           (``00010000``)
1.0            mid-slow     (``00110000``)                 slow
1.5            mid-slow                                    mid            (``00100000``)
2.0            mid-fast     (``01100000``)                 mid-fast       (``01100000``)
2.5            mid-fast                                    fast
3.0            fast-sharp   (``11000000``)                 fast
3.5            fast-sharp                                  sharp          (``10000000``)
=============  ==========================================  =====================================

The two modes' tables are on the half-sensor grid, which is where c lies whenever one or two
adjacent sensors see the line. A single run of three or more lit sensors (a corner or a large
heading error) gives a c off that grid; it takes the level of the nearest grid value, ties to
the milder level. A reading whose lit sensors balance (c = 0) drives straight; so does
``11111111``, the array square on a crossing line. ``00000000`` (line lost) repeats the last
command, which carries the robot straight through a gap in the line. The level's sign follows
the line: line left turns left (negative level).

**Crossings and junctions** (beyond the paper's tables): a reading whose lit sensors form two or
more separate runs (``11011000``: the own line and a crossing line beside it, a junction, a
patch) drives straight, as competition rules require at a crossing; on the paper's four routes
such readings never occur (a test drives both modes there), so Tables I and II are unchanged.

**The drive loop.** :func:`drive` steps anything shaped like a
:class:`~linefollow_env.simulator.BatchSimulator` (the simulator itself, a
:class:`~linefollow_env.scene.Scene`) under a batch policy, usually a
:class:`BatchManoeuvreController`, until every robot's episode has ended, and says per robot how
and when it ended. The completion study, :meth:`Scene.run_controllers
<linefollow_env.scene.Scene.run_controllers>` and the calibration's batched evaluation all drive
through it. The agent-facing single-robot policy is ``linefollow_agents.manoeuvre.ManoeuvreController``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Protocol

import numpy as np

from .parameters import EpisodeParams, ManoeuvreTable
from .sensors import unpack_reading

#: Level of |c| on the half-sensor grid 0, 0.5, ..., 3.5 for each mode.
LEVEL_GRID = {
    3: (0, 0, 1, 1, 2, 2, 3, 3),
    5: (0, 1, 1, 2, 3, 4, 4, 5),
}
#: The reading of a lost line (no sensor sees it).
LOST = 0


# ---------------------------------------------------------------------- manoeuvre tables
def manoeuvre_duties(table: ManoeuvreTable, levels: int) -> np.ndarray:
    """Wheel duties ``(2 * levels + 1, 2)`` = (left, right) of each action index."""
    deltas = np.asarray(table.deltas(levels))
    signed = np.concatenate([-deltas[::-1], [0.0], deltas])  # level -N .. N
    # A right turn (positive level) speeds the left wheel up and slows the right one.
    return np.stack([table.cruise_duty + signed, table.cruise_duty - signed], axis=-1)


def level_name(table: ManoeuvreTable, levels: int, level: int) -> str:
    """Human name of a signed level, e.g. ``'mid-fast left'``, ``'straight'``."""
    if level == 0:
        return "straight"
    side = "left" if level < 0 else "right"
    return f"{table.names(levels)[abs(level) - 1]} {side}"


# ---------------------------------------------------------------------- the rule
def check_levels(levels: object) -> int:
    """``levels`` as an int, or a ValueError naming it and the valid modes."""
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or int(levels) not in LEVEL_GRID:
        raise ValueError(f"levels={levels!r} is invalid: expected 3 or 5")
    return int(levels)


def line_position(reading: int) -> float | None:
    """c of a reading, in sensor pitches (None when no sensor sees the line)."""
    bits = unpack_reading(reading)
    lit = np.flatnonzero(bits)
    if lit.size == 0:
        return None
    return float(lit.mean() - 3.5)


def separate_runs(reading: int) -> int:
    """How many separate runs of lit sensors a reading has (``01100110``: 2)."""
    bits = int(reading) & 0xFF
    return bin(bits & ~(bits >> 1)).count("1")


def steering_level(reading: int, levels: int) -> int | None:
    """Signed steering level of a reading in the 3- or 5-manoeuvre mode (None: line lost)."""
    c = line_position(reading)
    if c is None:
        return None
    if separate_runs(reading) >= 2:  # a crossing or a junction: straight through
        return 0
    grid = LEVEL_GRID[levels]
    # Nearest half-sensor grid point; ties (quarters) go to the milder level.
    index = int(np.ceil(abs(c) * 2.0 - 0.5))
    level = grid[min(index, len(grid) - 1)]
    return -level if c < 0 else level


def level_table(levels: int) -> np.ndarray:
    """Signed level of every reading 0..255 (reading 0 -> 0, handled as 'repeat')."""
    return np.array([steering_level(r, levels) or 0 for r in range(256)], dtype=np.int64)


@cache
def _shared_level_table(levels: int) -> np.ndarray:
    table = level_table(levels)
    table.flags.writeable = False
    return table


def batch_actions(readings: np.ndarray, last_levels: np.ndarray, table: np.ndarray, levels: int) -> np.ndarray:
    """The rule over robots of one mode: action indices ``(N,)`` of readings ``(N,)``.

    ``table`` is :func:`level_table` of ``levels``; ``last_levels`` (N,) is updated in place
    (kept while the line is lost).
    """
    seen = readings != LOST
    last_levels[seen] = table[readings[seen]]
    return last_levels + levels


class BatchManoeuvreController:
    """The N-manoeuvre line follower for ``num_robots`` robots at once: a batch policy mapping
    readings ``(num_robots,)`` to wheel duties ``(num_robots, 2)``.

    ``levels`` is one mode (3 or 5) for all robots or one per robot; ``duties`` one duty table
    (:func:`manoeuvre_duties`, ``(2 * levels + 1, 2)``) for all robots or one per robot, so that
    robots of different manoeuvre tables and modes can share one simulator. Each robot repeats
    its last command while its line is lost; :meth:`reset` forgets them (straight).
    """

    def __init__(self, num_robots: int, levels: int | Sequence[int], duties: np.ndarray | Sequence[np.ndarray]) -> None:
        if isinstance(num_robots, bool) or not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_robots={num_robots!r} is invalid: expected an integer >= 1")
        n = self.num_robots = int(num_robots)
        per_robot = [levels] * n if np.ndim(levels) == 0 else list(levels)  # type: ignore[arg-type]
        if len(per_robot) != n:
            raise ValueError(f"got {len(per_robot)} levels for {n} robots: expected one for all or one per robot")
        #: Each robot's mode (3 or 5).
        self.levels = np.array([check_levels(value) for value in per_robot], dtype=np.int64)
        shared = isinstance(duties, np.ndarray) and duties.ndim == 2
        tables = [np.asarray(duties, dtype=float)] * n if shared else [np.asarray(d, dtype=float) for d in duties]
        if len(tables) != n:
            raise ValueError(f"got {len(tables)} duty tables for {n} robots: expected one for all or one per robot")
        for index, (mode, table) in enumerate(zip(self.levels, tables, strict=True)):
            if table.shape != (2 * mode + 1, 2):
                raise ValueError(
                    f"robot {index}: duty table of shape {table.shape} does not fit the {mode}-manoeuvre mode: "
                    f"expected ({2 * mode + 1}, 2) (manoeuvre_duties)"
                )
        width = 2 * int(self.levels.max()) + 1
        if shared:
            self._duties = np.broadcast_to(tables[0], (n, width, 2))
        else:
            # Robots of the narrower mode never index past their own 2N + 1 actions.
            self._duties = np.full((n, width, 2), np.nan)
            for index, table in enumerate(tables):
                self._duties[index, : len(table)] = table
        self._rows = np.arange(n)
        #: The robots of each mode (one index array per mode present).
        self._groups = [(int(mode), np.flatnonzero(self.levels == mode)) for mode in np.unique(self.levels)]
        #: Each robot's last signed level (kept while its line is lost).
        self.last_levels = np.zeros(n, dtype=np.int64)

    def reset(self) -> None:
        self.last_levels[:] = 0

    def actions(self, readings: np.ndarray) -> np.ndarray:
        """Action indices ``(num_robots,)`` (``level + N``) of the readings; remembers the levels."""
        readings = np.asarray(readings, dtype=np.int64)
        if len(self._groups) == 1:
            mode = self._groups[0][0]
            return batch_actions(readings, self.last_levels, _shared_level_table(mode), mode)
        out = np.zeros(self.num_robots, dtype=np.int64)
        for mode, rows in self._groups:
            last = self.last_levels[rows]
            out[rows] = batch_actions(readings[rows], last, _shared_level_table(mode), mode)
            self.last_levels[rows] = last
        return out

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        """Wheel duties ``(num_robots, 2)`` of the readings (each robot's own table)."""
        return self._duties[self._rows, self.actions(readings)]


# ---------------------------------------------------------------------- the drive loop
class Drivable(Protocol):
    """What :func:`drive` steps: a :class:`~linefollow_env.simulator.BatchSimulator` or a
    :class:`~linefollow_env.scene.Scene` (per-robot arrays, robot order fixed)."""

    reading: np.ndarray
    lateral_error_m: np.ndarray
    episode: EpisodeParams

    @property
    def max_steps(self) -> int: ...

    def step(self, duties: np.ndarray) -> dict[str, np.ndarray]: ...


#: How an episode ended (:attr:`Drive.cause`); "" means it was still running.
CAUSES = ("completed", "collision", "off_route", "line_lost", "time_limit")


@dataclass(frozen=True)
class Drive:
    """Per robot, how and when its episode ended in :func:`drive`.

    ``cause`` (N,) is one of :data:`CAUSES`: ``off_route`` when |e_y| was beyond
    ``episode.off_route_lateral_m``, ``line_lost`` when the line was unseen too long,
    ``time_limit`` at the target's time limit or the robot's ``max_steps``. ``steps`` (N,) is
    the number of steps it drove up to its end. ``recorded`` holds, per requested attribute of the
    target, its value for each robot at the step that robot's episode ended.
    """

    cause: np.ndarray
    steps: np.ndarray
    recorded: dict[str, np.ndarray]


def drive(
    target: Drivable,
    policy: Callable[[np.ndarray], np.ndarray],
    max_steps: int | np.ndarray | None = None,
    record: Sequence[str] = (),
    on_step: Callable[[dict[str, np.ndarray]], None] | None = None,
) -> Drive:
    """Step ``target`` (reset beforehand) under ``policy`` (readings -> duties ``(N, 2)``) until
    every robot's episode has ended.

    ``max_steps`` (one for all or one per robot) ends robot i's episode after that many steps
    (a ``time_limit``) in place of the target's own time limit; by default the target's limits
    hold. Robots whose episode has ended go on receiving the policy's duties (a
    :class:`BatchSimulator` keeps moving them, a :class:`Scene` holds them) until all have ended.
    ``record`` names target attributes (e.g. ``"progress_m"``, ``"sum_lateral_sq"``) to keep
    for each robot as they were when its episode ended. ``on_step`` sees every step's result.
    """
    reading = np.asarray(target.reading)
    n = len(reading)
    limits = None if max_steps is None else np.broadcast_to(np.asarray(max_steps, dtype=np.int64), (n,))
    bound = target.max_steps if limits is None else int(limits.max())
    cause = np.full(n, "", dtype=object)
    ended_at = np.zeros(n, dtype=np.int64)
    recorded = {name: np.zeros_like(np.asarray(getattr(target, name))) for name in record}
    off_route_m = target.episode.off_route_lateral_m
    for step in range(1, bound + 1):
        active = cause == ""
        if not active.any():
            break
        out = target.step(policy(target.reading))
        if on_step is not None:
            on_step(out)
        terminated = out["terminated"]
        truncated = out["truncated"] if limits is None else ~terminated & (step >= limits)
        ended = active & (terminated | truncated)
        if not ended.any():
            continue
        lateral_m = np.asarray(target.lateral_error_m)
        collision = out.get("collision", np.zeros(n, dtype=bool))
        for i in np.flatnonzero(ended):
            if out["completed"][i]:
                cause[i] = "completed"
            elif collision[i]:
                cause[i] = "collision"
            elif out["off_route"][i]:
                cause[i] = "off_route" if abs(lateral_m[i]) > off_route_m else "line_lost"
            else:
                cause[i] = "time_limit"
        ended_at[ended] = step
        for name, values in recorded.items():
            values[ended] = np.asarray(getattr(target, name))[ended]
    return Drive(cause, ended_at, recorded)
