"""A memoryful lookup-table line follower a microcontroller runs: ``next_command[last_command][reading]``.

**What runs on the robot.** The controller's whole state is one byte, the index of the command
it gave last (``lf_state_t.last_command``). Each control step it reads the 8-bit IR reading and
looks up ``next = NEXT[last][reading]`` (``K x 256`` bytes: K = 17 commands, 4352 bytes), drives
the duty pair ``DUTY[next]`` (``K x 2`` int16: duty = value / 32767, left then right) and
remembers ``next``. No arithmetic, no floating point on the robot; the table is everything.
Because the table is indexed by the last command too, it carries the memory the paper's
hand-coded modes have (they repeat their last command while the line is lost) and more: it
can ramp its steering (a first-order smoothing toward the reading's target) and it can hold a
turn on an arc.

**Bit-exact.** The duties are the table's own int16 numbers, converted ``value / 32767.0`` in
IEEE double in Python and in C alike, so the C export (:mod:`linefollow_agents.table_export`)
drives the simulator to the same metrics as :class:`TablePolicy`, exactly (a test holds it).

**Commands.** Command ``k`` (0..K-1) is steering level ``j = k - M`` (M = (K-1)/2 = 8):
negative turns left, 0 (``STRAIGHT``) drives straight. Level j's duties are
``(base + u_j, base - u_j)`` (a positive u speeds the left wheel up: a right turn, as the
manoeuvre modes), each clipped to the PWM range [-1, 1], with
``u_j = sign(j) umax (|j| / M) ** exponent`` (fine steps near straight, where gentle arcs need
small differences, coarse ones for corners) and ``base`` the robot's cruise duty, so the table
drives the 5-manoeuvre mode's speed.

**How the table is built** from a small parameter vector (:class:`TableParams`, what the search
learns; :func:`build_table`), for each last level ``j`` and reading ``r``:

* the line's position ``c`` (sensor pitches, right positive: the mean index of the lit sensors
  - 3.5, as the manoeuvre modes) gives a target steering ``T(c) = sign(c) umax f(|c|)``, with
  ``f`` the piecewise-linear interpolation of the non-decreasing ``targets`` at |c| = 0.5, 1, ...,
  3.5 (and f(0) = 0);
* the memory: ``u = u_j + smoothing (T(c) - u_j) + integral c``: a first-order step from the
  last command toward the target (smoothing 1: no smoothing) plus an integrating term that
  keeps ramping while the line stays off-centre (how a turn on an arc is found and held);
  when the line is near the array's edge (``|c| >= snap``) the step goes at least to the target
  at once, so a corner turns at once and the last command before the line leaves the array
  sideways is a sharp one (which the lost-line rule below tells from a gap); the next level is
  the one whose ``u`` is nearest (ties to the milder level);
* **lost line** (reading 0): the last command decides. A last level of at least
  ``lost_threshold`` (a turn was under way, e.g. the line left the array sideways at a sharp
  corner) turns on toward the side last seen at ``max(|j|, lost_level)``; a milder last level
  is repeated (a gap in a straight line is crossed straight on, as the manoeuvre modes do);
* **crossings**: a reading whose lit sensors form two or more separate runs
  (:func:`linefollow_env.controller.separate_runs`: the own line and a crossing one) drives
  straight (level 0), as competition rules require and the manoeuvre modes do.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.controller import LOST, separate_runs
from linefollow_env.parameters import RobotParams, default_robot
from linefollow_env.sensors import unpack_reading

#: Steering levels per side (M): K = 2 M + 1 commands.
LEVELS_PER_SIDE = 8
NUM_COMMANDS = 2 * LEVELS_PER_SIDE + 1
#: The straight command's index (level 0).
STRAIGHT = LEVELS_PER_SIDE
#: Duty units of the duty table: duty = value / DUTY_SCALE (int16, so |duty| <= 1 fits).
DUTY_SCALE = 32767
#: Where the shipped table lives (with its search record and metrics).
POLICIES_DIR = Path(__file__).resolve().parent / "policies"
TABLE_FILE = POLICIES_DIR / "table_memory.json"
#: Format version of a table file.
TABLE_FORMAT = 1
#: |c| of the targets (sensor pitches): the half-sensor grid of one or two adjacent lit sensors.
TARGET_GRID = tuple(0.5 * k for k in range(1, 8))


def _number(name: str, value: object, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"table.{name}={value!r} is invalid: expected a number in [{low:g}, {high:g}]")
    number = float(value)
    if not math.isfinite(number) or not low <= number <= high:
        raise ValueError(f"table.{name}={value!r} is invalid: expected a number in [{low:g}, {high:g}]")
    return number


@dataclass(frozen=True)
class TableParams:
    """The parameters a table is built from (see the module docstring); every one checked.

    ``umax`` steering duty of the outermost level (0, 1]; ``exponent`` the level spacing
    [1, 4]; ``targets`` seven non-decreasing fractions of ``umax`` in [0, 1] (the target at
    |c| = 0.5 .. 3.5); ``smoothing`` (0, 1]; ``integral`` duty per sensor pitch per step
    [0, 0.1]; ``lost_threshold`` and ``lost_level`` levels 0..M; ``base_duty`` None: the
    robot's cruise duty.
    """

    umax: float
    exponent: float
    targets: tuple[float, ...]
    smoothing: float
    integral: float
    lost_threshold: int
    lost_level: int
    snap: float = 4.0
    base_duty: float | None = None

    def __post_init__(self) -> None:
        _number("umax", self.umax, 1e-6, 1.0)
        _number("exponent", self.exponent, 1.0, 4.0)
        _number("smoothing", self.smoothing, 1e-6, 1.0)
        _number("integral", self.integral, 0.0, 0.1)
        targets = self.targets
        if not isinstance(targets, (tuple, list)) or len(targets) != len(TARGET_GRID):
            raise ValueError(
                f"table.targets={targets!r} is invalid: expected {len(TARGET_GRID)} fractions of umax "
                f"(at |c| = {', '.join(f'{c:g}' for c in TARGET_GRID)})"
            )
        for k, value in enumerate(targets):
            _number(f"targets[{k}]", value, 0.0, 1.0)
        if any(b < a for a, b in itertools.pairwise(targets)):
            raise ValueError(f"table.targets={list(targets)!r} is invalid: expected non-decreasing fractions")
        object.__setattr__(self, "targets", tuple(float(t) for t in targets))
        for name in ("lost_threshold", "lost_level"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= LEVELS_PER_SIDE:
                raise ValueError(f"table.{name}={value!r} is invalid: expected an integer level 0..{LEVELS_PER_SIDE}")
        _number("snap", self.snap, 0.0, 4.0)
        if self.base_duty is not None:
            _number("base_duty", self.base_duty, 1e-6, 1.0)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TableParams:
        if not isinstance(data, dict):
            raise ValueError(f"table parameters {data!r} are invalid: expected an object of {cls.names()}")
        unknown = sorted(set(data) - set(cls.names()))
        missing = sorted(n for n in cls.names() if n not in data and n not in ("base_duty", "snap"))
        if unknown or missing:
            raise ValueError(f"table parameters: unknown {unknown}, missing {missing}: expected the keys {cls.names()}")
        values = dict(data)
        values["targets"] = tuple(values["targets"]) if isinstance(values["targets"], list) else values["targets"]
        return cls(**values)

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["targets"] = list(self.targets)
        return data


# ---------------------------------------------------------------------- the table
def reading_features() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per reading 0..255: line position c (pitches, right positive; 0 when lost), lost, crossing."""
    bits = unpack_reading(np.arange(256)).astype(float)
    lit = bits.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(lit > 0, bits @ np.arange(8.0) / np.maximum(lit, 1) - 3.5, 0.0)
    lost = np.arange(256) == LOST
    crossing = np.array([separate_runs(r) >= 2 for r in range(256)])
    return c, lost, crossing


def level_steering(params: TableParams) -> np.ndarray:
    """The steering duty ``u_j`` of each command (level -M .. M), ``(K,)``."""
    levels = np.arange(-LEVELS_PER_SIDE, LEVELS_PER_SIDE + 1)
    return np.sign(levels) * params.umax * (np.abs(levels) / LEVELS_PER_SIDE) ** params.exponent


def duty_table(params: TableParams, robot: RobotParams | None = None) -> np.ndarray:
    """The duty pair of each command in 1/32767 units, ``(K, 2)`` int16 (left, right), in [-1, 1]."""
    robot = robot or default_robot()
    base = robot.manoeuvres.cruise_duty if params.base_duty is None else params.base_duty
    u = level_steering(params)
    duties = np.clip(np.stack([base + u, base - u], axis=-1), -1.0, 1.0)
    return np.round(duties * DUTY_SCALE).astype(np.int16)


def next_command_table(params: TableParams) -> np.ndarray:
    """``NEXT[last][reading]``, ``(K, 256)`` uint8 (see the module docstring)."""
    c, lost, crossing = reading_features()
    u = level_steering(params)
    grid = np.concatenate([[0.0], TARGET_GRID])
    fractions = np.concatenate([[0.0], params.targets])
    target = np.sign(c) * params.umax * np.interp(np.abs(c), grid, fractions)
    wanted = u[:, None] + params.smoothing * (target[None, :] - u[:, None]) + params.integral * c[None, :]
    # The line near the array's edge (|c| >= snap): at least the target at once (no smoothing lag).
    edge = np.abs(c) >= params.snap
    snapped = np.where(np.abs(wanted) >= np.abs(target), wanted, target)
    wanted = np.where(edge[None, :], snapped, wanted)
    # Nearest level; ties to the milder (smaller |level|): compare distances, then |level|.
    distance = np.abs(wanted[:, :, None] - u[None, None, :])
    levels = np.arange(-LEVELS_PER_SIDE, LEVELS_PER_SIDE + 1)
    order = np.lexsort((np.broadcast_to(np.abs(levels), distance.shape), distance), axis=-1)
    chosen = levels[order[..., 0]]
    # Lost line: the last command decides.
    last = levels
    turning = np.abs(last) >= max(params.lost_threshold, 1)
    lost_levels = np.where(turning, np.sign(last) * np.maximum(np.abs(last), params.lost_level), last)
    chosen[:, lost] = lost_levels[:, None]
    chosen[:, crossing] = 0
    return (chosen + LEVELS_PER_SIDE).astype(np.uint8)


@dataclass(frozen=True)
class CommandTable:
    """A built table: ``next_command`` ``(K, 256)`` uint8 and ``duties`` ``(K, 2)`` int16 (1/32767)."""

    next_command: np.ndarray
    duties: np.ndarray

    def __post_init__(self) -> None:
        nxt, duties = np.asarray(self.next_command), np.asarray(self.duties)
        if nxt.shape != (NUM_COMMANDS, 256) or nxt.dtype != np.uint8:
            raise ValueError(
                f"next_command of shape {nxt.shape}, dtype {nxt.dtype} is invalid: expected ({NUM_COMMANDS}, 256) uint8"
            )
        if int(nxt.max()) >= NUM_COMMANDS:
            bad = np.argwhere(nxt >= NUM_COMMANDS)[0]
            raise ValueError(
                f"next_command[{bad[0]}][{bad[1]}]={int(nxt[tuple(bad)])} is invalid: "
                f"expected a command 0..{NUM_COMMANDS - 1}"
            )
        if duties.shape != (NUM_COMMANDS, 2) or duties.dtype != np.int16:
            raise ValueError(
                f"duties of shape {duties.shape}, dtype {duties.dtype} is invalid: expected ({NUM_COMMANDS}, 2) int16"
            )
        if int(np.abs(duties.astype(np.int64)).max()) > DUTY_SCALE:
            bad = np.argwhere(np.abs(duties.astype(np.int64)) > DUTY_SCALE)[0]
            raise ValueError(
                f"duties[{bad[0]}][{bad[1]}]={int(duties[tuple(bad)])} is invalid: expected |value| <= {DUTY_SCALE}"
            )

    @classmethod
    def build(cls, params: TableParams, robot: RobotParams | None = None) -> CommandTable:
        return cls(next_command_table(params), duty_table(params, robot))

    @property
    def duties_float(self) -> np.ndarray:
        """The duties as the robot applies them: value / 32767.0 in IEEE double, ``(K, 2)``."""
        return self.duties.astype(np.float64) / float(DUTY_SCALE)

    @property
    def size_bytes(self) -> int:
        return int(self.next_command.nbytes + self.duties.nbytes)


# ---------------------------------------------------------------------- batched evaluation
class BatchTableController:
    """Tables for ``num_robots`` robots (one for all or one per robot): readings ``(N,)`` -> duties ``(N, 2)``."""

    def __init__(self, num_robots: int, tables: CommandTable | Sequence[CommandTable]) -> None:
        if isinstance(num_robots, bool) or not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_robots={num_robots!r} is invalid: expected an integer >= 1")
        n = self.num_robots = int(num_robots)
        if isinstance(tables, CommandTable):
            self._next = tables.next_command[None]
            self._duties = tables.duties_float[None]
            self._which = np.zeros(n, dtype=np.int64)
        else:
            tables = list(tables)
            if len(tables) != n:
                raise ValueError(f"got {len(tables)} tables for {n} robots: expected one for all or one per robot")
            self._next = np.stack([t.next_command for t in tables])
            self._duties = np.stack([t.duties_float for t in tables])
            self._which = np.arange(n)
        self.last_command = np.full(n, STRAIGHT, dtype=np.int64)

    def reset(self) -> None:
        self.last_command[:] = STRAIGHT

    def commands(self, readings: np.ndarray) -> np.ndarray:
        """The command index of each robot's reading (remembered as its last command)."""
        readings = np.asarray(readings, dtype=np.int64)
        self.last_command = self._next[self._which, self.last_command, readings].astype(np.int64)
        return self.last_command

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        return self._duties[self._which, self.commands(readings)]


class TablePolicy:
    """Tables as a batch policy of :func:`linefollow_agents.evaluate.evaluate_batch` (``pwm`` actions)."""

    observation_mode = "index"
    action_mode = "pwm"

    def __init__(self, tables: CommandTable | Sequence[CommandTable], name: str = "table_memory") -> None:
        self.tables = tables
        self.name = name
        self._controller: BatchTableController | None = None
        self._readings = np.zeros(0, dtype=np.int64)

    def begin(self, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)
        self._controller = BatchTableController(len(self._readings), self.tables)

    def act(self) -> np.ndarray:
        assert self._controller is not None
        return self._controller(self._readings)

    def observe(self, actions: np.ndarray, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)


# ---------------------------------------------------------------------- files
def table_record(params: TableParams, robot: RobotParams | None = None) -> dict[str, Any]:
    """The JSON record of a table: its parameters and the built table itself (what the C export holds)."""
    table = CommandTable.build(params, robot)
    return {
        "format": TABLE_FORMAT,
        "params": params.to_dict(),
        "num_commands": NUM_COMMANDS,
        "straight": STRAIGHT,
        "duty_scale": DUTY_SCALE,
        "reading_bit_order": "sensor 0 (leftmost) is the most significant bit",
        "size_bytes": table.size_bytes,
        "duties": table.duties.tolist(),
        "next_command": table.next_command.tolist(),
    }


def load_table(path: str | Path = TABLE_FILE, robot: RobotParams | None = None) -> CommandTable:
    """The table of a table file (default: the shipped one), rebuilt from its parameters and
    checked equal to the table stored beside them (a file whose two disagree is refused)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no table file {path}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a JSON table file ({exc})") from None
    record = data.get("table", data) if isinstance(data, dict) else None
    if not isinstance(record, dict) or record.get("format") != TABLE_FORMAT:
        got = record.get("format") if isinstance(record, dict) else type(data).__name__
        raise ValueError(f"{path}: table format {got!r} is invalid: expected {TABLE_FORMAT}")
    params = TableParams.from_dict(record.get("params"))
    table = CommandTable.build(params, robot)
    try:
        next_command = np.asarray(record["next_command"], dtype=np.int64)
        duties = np.asarray(record["duties"], dtype=np.int64)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: the stored table is missing or not integers ({exc})") from None
    if next_command.shape != table.next_command.shape or duties.shape != table.duties.shape:
        raise ValueError(
            f"{path}: stored next_command {next_command.shape} / duties {duties.shape} are invalid: expected "
            f"{table.next_command.shape} / {table.duties.shape}"
        )
    stored = CommandTable(next_command.astype(np.uint8), duties.astype(np.int16))
    if not (np.array_equal(stored.next_command, table.next_command) and np.array_equal(stored.duties, table.duties)):
        raise ValueError(f"{path}: the stored table differs from the one its parameters build (edited or damaged)")
    return table


__all__ = [
    "DUTY_SCALE",
    "NUM_COMMANDS",
    "STRAIGHT",
    "TABLE_FILE",
    "BatchTableController",
    "CommandTable",
    "TableParams",
    "TablePolicy",
    "duty_table",
    "load_table",
    "next_command_table",
    "table_record",
]
