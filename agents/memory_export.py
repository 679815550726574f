"""Export a discrete policy with memory as a finite-state lookup table a microcontroller runs.

A policy that sees the current reading, the last *different* reading and its last command
(``ObservationConfig(previous=True, last_action=True)``, as ``dqn_manoeuvre5``) has no
continuous input: its network is a function of a finite state, so it can be written out as a
table, bit-exact with the network on every state the table holds. Over all 256 x 256 readings
and 11 commands that table is 720 KB; this export keeps it to a few KB by indexing readings by
their **line class** (:func:`reading_classes`, 256 bytes):

* reading 0 (line lost) is class 0;
* a reading whose lit sensors form one run of one or two sensors (what the line under the
  array lights on a paper route, 99.9 % of its steps) is its own class: 15 classes;
* a wider single run (the line crossed at a steep angle, at a corner) is the class of its
  central one or two sensors (``01111000`` -> ``00110000``): the same line position;
* two or more separate runs (a crossing line; :func:`linefollow_env.controller.separate_runs`)
  are :data:`CROSSING`: the controller drives straight and keeps its memory, as the paper's
  modes and competition rules do.

**What runs on the robot** (:func:`c_header`, :func:`c_source`): the state is three bytes
(``lf_state_t``: the current line class, the previous different one, the last command). Each
step: ``c = LF_CLASS[reading]``; a crossing commands straight; otherwise, when ``c`` differs
from the current class, the current becomes the previous; then
``next = LF_NEXT[current][previous][last]``, remembered as the last command. 16 x 16 x 11
bytes of ``LF_NEXT`` (2816) plus the class map (256) and the duties: about 3.2 KB, no
arithmetic. :class:`MemoryTablePolicy` is the same state machine in numpy for the batched
evaluator, :class:`CompiledMemoryPolicy` the compiled C through ``ctypes``; both drive the
simulator in the policy's manoeuvre action mode with the command index, so their metrics are
equal exactly (a test holds it).

**Distilled, not re-learnt** (:func:`memory_table`): entry ``[c][p][a]`` is the network's greedy
action on the features of class ``c``'s reading, class ``p``'s reading and command ``a``, each
row computed alone as :meth:`~linefollow_agents.evaluate.LearnedPolicy.predict_features`
computes it in evaluation; a policy with the lost-line rule (``hold_when_lost``) has its class-0
entries ``[0][p][a] = a``, and one with ``straight_when_lost_centred`` has ``[0][p][a]`` = straight
for the centred classes ``p`` (:data:`CENTRED_CLASSES`): the rules written into the table.
Wherever a robot sees line readings of one or two lit sensors, the table and the network choose
the same command; they may differ after a wider reading or a crossing (the network sees those
bits, the table their class).
"""

from __future__ import annotations

import ctypes
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.action_modes import ACTION_MODES
from linefollow_env.controller import manoeuvre_duties, separate_runs
from linefollow_env.jsonio import write_json
from linefollow_env.parameters import RobotParams, default_robot
from linefollow_env.scenario import COMPETITION_ROUTES, PAPER_ROUTES
from linefollow_env.sensors import unpack_reading

from .evaluate import LearnedPolicy, route_rows
from .export import NotExportableError
from .observations import BITS, ObservationConfig, action_width, centred_readings
from .table_export import check_c_name, source_preamble, write_c_files
from .table_search import bars_met, heldout_completion

#: Format version of a memory-table file.
MEMORY_TABLE_FORMAT = 1
#: Lit sensors a line class keeps: the line lights one or two of the array's sensors.
LINE_WIDTH_SENSORS = 2


def line_class_reading(reading: int) -> int | None:
    """The reading of ``reading``'s line class: 0, a run of one or two sensors (the central ones
    of a wider run), or None for two or more separate runs (a crossing)."""
    reading = int(reading)
    if not 0 <= reading <= 255:
        raise ValueError(f"reading={reading!r} is invalid: expected an integer 0..255")
    if reading == 0:
        return 0
    if separate_runs(reading) >= 2:
        return None
    lit = [i for i in range(BITS) if reading >> (BITS - 1 - i) & 1]
    first, last = lit[0], lit[-1]
    while last - first + 1 > LINE_WIDTH_SENSORS:
        first, last = first + 1, last - 1
    return sum(1 << (BITS - 1 - i) for i in range(first, last + 1))


#: The readings of the line classes, in class order (class 0: reading 0, the line lost).
CLASS_READINGS: tuple[int, ...] = tuple(sorted({r for r in map(line_class_reading, range(256)) if r is not None}))
NUM_CLASSES = len(CLASS_READINGS)
#: The class map's value of a crossing reading (no line class).
CROSSING = NUM_CLASSES
#: ``lf_state_t.current`` before the first reading.
NO_CLASS = 255


def reading_classes() -> np.ndarray:
    """The line class of every reading, ``(256,)`` uint8 (:data:`CROSSING` for a crossing)."""
    index = {r: k for k, r in enumerate(CLASS_READINGS)}
    return np.array(
        [CROSSING if (c := line_class_reading(r)) is None else index[c] for r in range(256)], dtype=np.uint8
    )


#: The classes whose readings are centred on the bar (``straight_when_lost_centred``): a wider
#: reading's class keeps its mean position, so a reading is centred exactly when its class is.
CENTRED_CLASSES: tuple[int, ...] = tuple(
    int(k) for k in np.flatnonzero(centred_readings(unpack_reading(np.array(CLASS_READINGS))))
)


#: The observation a policy must have to be exported here (any other option: not a finite state this small).
MEMORY_OBSERVATION = ObservationConfig(previous=True, last_action=True)
#: The observations a memory table can hold: the memory, with or without each lost-line rule.
MEMORY_OBSERVATIONS = tuple(
    replace(MEMORY_OBSERVATION, hold_when_lost=hold, straight_when_lost_centred=straight)
    for hold in (False, True)
    for straight in (False, True)
)


def check_exportable(policy: LearnedPolicy) -> None:
    """Raise :class:`NotExportableError` unless ``policy`` is a discrete policy deciding every step
    on exactly (reading, last different reading, last command)."""
    config = ObservationConfig(**{**policy.config.to_dict(), "age_max": MEMORY_OBSERVATION.age_max})
    if config not in MEMORY_OBSERVATIONS:
        raise NotExportableError(
            f"policy {policy.name!r} sees {policy.config.describe(policy.action_mode)}: a memory table needs "
            "exactly the reading, the last different reading and the last command (no stack, age or speeds; "
            "of the rules only hold_when_lost and straight_when_lost_centred)"
        )
    if not ACTION_MODES.get(policy.action_mode):
        raise NotExportableError(
            f"policy {policy.name!r} has action mode {policy.action_mode!r}: expected a manoeuvre mode "
            f"(one of {[m for m, levels in ACTION_MODES.items() if levels]})"
        )
    if policy.action_repeat != 1:
        raise NotExportableError(
            f"policy {policy.name!r} decides every {policy.action_repeat} steps: a memory table decides every step"
        )


@dataclass(frozen=True)
class MemoryTable:
    """A built memory table: ``next_command`` ``(K, K, A)`` uint8 over (current class, previous
    class, last command), for a manoeuvre ``action_mode`` with A = 2 levels + 1 commands."""

    next_command: np.ndarray
    action_mode: str

    def __post_init__(self) -> None:
        levels = ACTION_MODES.get(self.action_mode)
        if not levels:
            raise ValueError(f"action_mode={self.action_mode!r} is invalid: expected a manoeuvre mode")
        table = np.asarray(self.next_command)
        shape = (NUM_CLASSES, NUM_CLASSES, action_width(self.action_mode))
        if table.shape != shape or table.dtype != np.uint8:
            raise ValueError(
                f"next_command of shape {table.shape}, dtype {table.dtype} is invalid: expected {shape} uint8"
            )
        if int(table.max()) >= shape[2]:
            bad = tuple(int(i) for i in np.argwhere(table >= shape[2])[0])
            raise ValueError(
                f"next_command{list(bad)}={int(table[bad])} is invalid: expected a command 0..{shape[2] - 1}"
            )

    @property
    def num_commands(self) -> int:
        return int(self.next_command.shape[2])

    @property
    def straight(self) -> int:
        return int(ACTION_MODES[self.action_mode])

    @property
    def size_bytes(self) -> int:
        """Bytes on the robot: the class map and the next-command table (the duties are the mode's)."""
        return 256 + int(self.next_command.nbytes)


def class_features(action_mode: str) -> np.ndarray:
    """The feature rows of every (current class, previous class, last command), in table order."""
    commands = action_width(action_mode)
    bits = unpack_reading(np.array(CLASS_READINGS)).astype(np.float32)
    current, previous, last = np.meshgrid(
        np.arange(NUM_CLASSES), np.arange(NUM_CLASSES), np.arange(commands), indexing="ij"
    )
    one_hot = np.eye(commands, dtype=np.float32)[last.reshape(-1)]
    return np.concatenate([bits[current.reshape(-1)], bits[previous.reshape(-1)], one_hot], axis=1)


def memory_table(policy: LearnedPolicy) -> MemoryTable:
    """The policy's memory table (see the module docstring): every entry its greedy action, each row alone."""
    check_exportable(policy)
    actions = policy.predict_features(class_features(policy.action_mode)).reshape(-1)
    commands = action_width(policy.action_mode)
    table = actions.astype(np.uint8).reshape(NUM_CLASSES, NUM_CLASSES, commands)
    if policy.config.hold_when_lost:  # reading 0 (class 0) repeats the last command, whatever the network says
        table[0] = np.arange(commands, dtype=np.uint8)
    if policy.config.straight_when_lost_centred:  # ... or drives straight when lost from the bar's middle
        table[0, CENTRED_CLASSES, :] = ACTION_MODES[policy.action_mode]
    return MemoryTable(table, policy.action_mode)


# ---------------------------------------------------------------------- batched evaluation
class MemoryTablePolicy:
    """The table's state machine for N robots at once, a batch policy of
    :func:`linefollow_agents.evaluate.evaluate_batch` (command indices of its manoeuvre mode)."""

    observation_mode = "index"

    def __init__(self, table: MemoryTable, name: str = "memory_table") -> None:
        self.table = table
        self.name = name
        self.action_mode = table.action_mode
        self._classes = reading_classes().astype(np.int64)
        self._readings = np.zeros(0, dtype=np.int64)
        self.current = self.previous = self.last = np.zeros(0, dtype=np.int64)

    def begin(self, observation: np.ndarray) -> None:
        n = len(observation)
        self._readings = np.asarray(observation, dtype=np.int64)
        self.current = np.full(n, NO_CLASS, dtype=np.int64)
        self.previous = np.zeros(n, dtype=np.int64)
        self.last = np.full(n, self.table.straight, dtype=np.int64)

    def act(self) -> np.ndarray:
        c = self._classes[self._readings]
        line = c != CROSSING
        first = line & (self.current == NO_CLASS)
        moved = line & ~first & (c != self.current)
        self.previous = np.where(moved, self.current, self.previous)
        self.current = np.where(line, c, self.current)
        looked = self.table.next_command[np.where(line, self.current, 0), self.previous, self.last]
        self.last = np.where(line, looked, self.table.straight).astype(np.int64)
        return self.last.copy()

    def observe(self, actions: np.ndarray, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)


# ---------------------------------------------------------------------- C
def c_header(table: MemoryTable, name: str, source: str = "", robot: RobotParams | None = None) -> str:
    """The C99 header of ``table``: ``LF_CLASS[256]``, ``LF_NEXT[K][K][A]``, ``LF_DUTY[A][2]``."""
    robot = robot or default_robot()
    duties = manoeuvre_duties(robot.manoeuvres, ACTION_MODES[table.action_mode])
    guard = f"LINEFOLLOW_{name.upper()}_H".replace("-", "_")
    classes = reading_classes()
    class_rows = ["    " + ", ".join(f"{int(v):2d}" for v in classes[s : s + 16]) + "," for s in range(0, 256, 16)]
    rows = []
    for c, reading in enumerate(CLASS_READINGS):
        rows.append(f"    {{ /* current class {c}: {reading:08b} */")
        for p in range(NUM_CLASSES):
            values = ", ".join(f"{int(v):2d}" for v in table.next_command[c, p])
            rows.append(f"        {{{values}}}, /* previous {CLASS_READINGS[p]:08b} */")
        rows.append("    },")
    duty_rows = [
        f"    {{{d[0]:.6f}f, {d[1]:.6f}f}}, /* command {k}: level {k - table.straight:+d} */"
        for k, d in enumerate(duties)
    ]
    return "\n".join(
        [
            f"/* {name}: a {table.action_mode} policy with memory as a finite-state lookup table "
            f"({table.size_bytes} bytes of tables).",
            " * Generated by linefollow_agents.memory_export" + (f" from {source}." if source else "."),
            " * Reading: the 8-bit IR array, sensor 0 (leftmost) the most significant bit; 0 = line lost.",
            " * State: the current line class, the previous different class, the last command.",
            " * Each step (every 20 ms): c = LF_CLASS[reading]; a crossing (LF_CROSSING) drives LF_STRAIGHT;",
            " * else a new class shifts current into previous, and next = LF_NEXT[current][previous][last]. */",
            f"#ifndef {guard}",
            f"#define {guard}",
            "#include <stdint.h>",
            f"#define LF_NUM_CLASSES {NUM_CLASSES}",
            f"#define LF_CROSSING {CROSSING}",
            f"#define LF_NO_CLASS {NO_CLASS}",
            f"#define LF_NUM_COMMANDS {table.num_commands}",
            f"#define LF_STRAIGHT {table.straight}",
            "typedef struct {",
            "    uint8_t current;",
            "    uint8_t previous;",
            "    uint8_t last_command;",
            "} lf_state_t;",
            "static const uint8_t LF_CLASS[256] = {",
            *class_rows,
            "};",
            "static const uint8_t LF_NEXT[LF_NUM_CLASSES][LF_NUM_CLASSES][LF_NUM_COMMANDS] = {",
            *rows,
            "};",
            "/* PWM duty (left, right) of each command, in [-1, 1]. */",
            "static const float LF_DUTY[LF_NUM_COMMANDS][2] = {",
            *duty_rows,
            "};",
            "void lf_reset(lf_state_t *state);",
            "uint8_t lf_control(uint8_t reading, lf_state_t *state);",
            f"#endif /* {guard} */",
            "",
        ]
    )


def c_source(name: str) -> str:
    """The C controller using the header ``<name>.h``."""
    return "\n".join(
        [
            *source_preamble(name),
            "void lf_reset(lf_state_t *state) {",
            "    state->current = LF_NO_CLASS;",
            "    state->previous = 0;",
            "    state->last_command = LF_STRAIGHT;",
            "}",
            "",
            "uint8_t lf_control(uint8_t reading, lf_state_t *state) {",
            "    uint8_t c = LF_CLASS[reading];",
            "    /* A state that is no class or command (memory corrupted) restarts. */",
            "    if (state->previous >= LF_NUM_CLASSES || state->last_command >= LF_NUM_COMMANDS ||",
            "        (state->current >= LF_NUM_CLASSES && state->current != LF_NO_CLASS)) {",
            "        lf_reset(state);",
            "    }",
            "    if (c == LF_CROSSING) {",
            "        state->last_command = LF_STRAIGHT;",
            "        return LF_STRAIGHT;",
            "    }",
            "    if (state->current != LF_NO_CLASS && c != state->current) state->previous = state->current;",
            "    state->current = c;",
            "    state->last_command = LF_NEXT[c][state->previous][state->last_command];",
            "    return state->last_command;",
            "}",
            "",
        ]
    )


def export_c(table: MemoryTable, out_dir: str | Path, name: str, source: str = "") -> tuple[Path, Path]:
    """Write ``<name>.h`` and ``<name>.c`` into ``out_dir``; returns both paths. Compile them with
    :func:`linefollow_agents.table_export.compile_table`."""
    return write_c_files(out_dir, name, c_header(table, name, source), c_source(name))


class LfMemoryState(ctypes.Structure):
    """``lf_state_t`` of the exported header."""

    _fields_ = [("current", ctypes.c_uint8), ("previous", ctypes.c_uint8), ("last_command", ctypes.c_uint8)]


class CompiledMemoryPolicy:
    """The compiled C controller (:func:`~linefollow_agents.table_export.compile_table` of
    :func:`export_c`'s files) through ``ctypes`` as a batch policy of
    :func:`~linefollow_agents.evaluate.evaluate_batch`: one ``lf_state_t`` per robot,
    ``lf_control`` per robot and step."""

    observation_mode = "index"

    def __init__(self, library: str | Path, action_mode: str, name: str = "memory_table_c") -> None:
        self.lib = ctypes.CDLL(str(library))
        self.lib.lf_control.argtypes = [ctypes.c_uint8, ctypes.POINTER(LfMemoryState)]
        self.lib.lf_control.restype = ctypes.c_uint8
        self.lib.lf_reset.argtypes = [ctypes.POINTER(LfMemoryState)]
        self.lib.lf_reset.restype = None
        self.action_mode = action_mode
        self.name = name
        self._states: list[LfMemoryState] = []
        self._readings = np.zeros(0, dtype=np.int64)

    def begin(self, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)
        self._states = [LfMemoryState() for _ in self._readings]
        for state in self._states:
            self.lib.lf_reset(ctypes.byref(state))

    def act(self) -> np.ndarray:
        return np.array(
            [self.lib.lf_control(int(r), ctypes.byref(s)) for r, s in zip(self._readings, self._states, strict=True)],
            dtype=np.int64,
        )

    def observe(self, actions: np.ndarray, observation: np.ndarray) -> None:
        self._readings = np.asarray(observation, dtype=np.int64)


# ---------------------------------------------------------------------- files
def table_record(table: MemoryTable, policy: LearnedPolicy | None = None) -> dict[str, Any]:
    """The JSON record of a table (what the C export holds) and the model it was distilled from."""
    return {
        "format": MEMORY_TABLE_FORMAT,
        "policy": None if policy is None else policy.name,
        "model_sha256": None if policy is None else policy.metadata.get("sha256"),
        "action_mode": table.action_mode,
        "reading_bit_order": "sensor 0 (leftmost) is the most significant bit",
        "class_readings": list(CLASS_READINGS),
        "classes": reading_classes().tolist(),
        "size_bytes": table.size_bytes,
        "next_command": table.next_command.tolist(),
    }


def load_memory_table(path: str | Path) -> MemoryTable:
    """The table of a memory-table file (its ``table`` record), every field checked; the class map
    must be this module's (a table indexed otherwise would be misread)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no memory-table file {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a JSON memory-table file ({exc})") from None
    record = data.get("table", data) if isinstance(data, dict) else None
    if not isinstance(record, dict) or record.get("format") != MEMORY_TABLE_FORMAT:
        got = record.get("format") if isinstance(record, dict) else type(data).__name__
        raise ValueError(f"{path}: memory-table format {got!r} is invalid: expected {MEMORY_TABLE_FORMAT}")
    if record.get("classes") != reading_classes().tolist() or record.get("class_readings") != list(CLASS_READINGS):
        raise ValueError(f"{path}: its class map differs from linefollow_agents.memory_export.reading_classes()")
    mode = record.get("action_mode")
    if not isinstance(mode, str) or not ACTION_MODES.get(mode):
        raise ValueError(f"{path}: action_mode={mode!r} is invalid: expected a manoeuvre mode")
    try:
        values = np.asarray(record["next_command"], dtype=np.int64)
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{path}: next_command is missing or not integers ({exc})") from None
    shape = (NUM_CLASSES, NUM_CLASSES, action_width(mode))
    if values.shape != shape or values.min(initial=0) < 0 or values.max(initial=0) >= shape[2]:
        raise ValueError(
            f"{path}: next_command of shape {values.shape} is invalid: expected {shape} commands 0..{shape[2] - 1}"
        )
    return MemoryTable(values.astype(np.uint8), mode)


def export_memory_policy(
    policy: LearnedPolicy,
    out_dir: str | Path,
    name: str | None = None,
    heldout: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Distil ``policy`` into its memory table, write ``<name>.h``, ``<name>.c`` and ``<name>.json``
    (default name ``<policy>_memory``) into ``out_dir`` and return the JSON record: the table, the
    model it came from, its rows on the paper and competition routes beside the 5-manoeuvre mode,
    its completion on 200 held-out routes of each preset (unless not ``heldout``) and the issue's
    bars (:func:`~linefollow_agents.table_search.bars_met`)."""
    name = check_c_name(name or f"{policy.name}_memory")  # before the evaluation, not after it
    table = memory_table(policy)
    table_policy = MemoryTablePolicy(table, name)
    record: dict[str, Any] = {
        "name": name,
        "table": table_record(table, policy),
        "paper_routes": route_rows(table_policy, PAPER_ROUTES),
        "competition_routes": route_rows(table_policy, COMPETITION_ROUTES),
    }
    if heldout:
        record["heldout"] = heldout_completion(table_policy)
    record["bars"] = bars_met(record)
    header, source = export_c(table, out_dir, name, source=f"{policy.name} (SHA-256 {policy.metadata.get('sha256')})")
    record["export"] = {"c_header": header.name, "c_source": source.name}
    if command is not None:
        record["command"] = command
    write_json(Path(out_dir) / f"{name}.json", record, indent=1)
    return record


__all__ = [
    "CENTRED_CLASSES",
    "CLASS_READINGS",
    "CROSSING",
    "NUM_CLASSES",
    "CompiledMemoryPolicy",
    "MemoryTable",
    "MemoryTablePolicy",
    "c_header",
    "c_source",
    "check_exportable",
    "export_c",
    "export_memory_policy",
    "line_class_reading",
    "load_memory_table",
    "memory_table",
    "reading_classes",
    "table_record",
]
