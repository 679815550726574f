"""Export a reading-only discrete policy as a 256-entry lookup table (C header and JSON).

Why a table: a discrete policy that sees only the paper's 8-bit reading is a pure function of
256 inputs, so its network can be replaced by ``uint8_t action[256]`` — a few hundred bytes of
flash, one memory read per control step, no floating point, bit-exact with the trained model
(:func:`check_table` holds it so, for every reading). The entry for ``reading`` is the action
index ``k`` (manoeuvre level ``k - N``); the header also carries the duty pair of each index.

What cannot be exported this way, and why: a policy whose observation has any option beyond
the reading (:class:`~linefollow_agents.observations.ObservationConfig` with ``stack > 1``,
``previous``, ``age``, ``last_action`` or ``wheel_speeds``) is a function of its history or of
continuous encoder speeds, not of the reading: a stack of 4 readings alone has ``256**4`` (4
billion) inputs, and speeds are real numbers; :func:`policy_table` refuses it. One such case is
still a small finite state: the reading, the last different reading and the last command
(``dqn_manoeuvre5``), which :mod:`linefollow_agents.memory_export` writes as a table of line
classes (about 3 KB) with its C controller. The others need their network on the robot. Continuous (``pwm``) policies
are refused too: their outputs are duties, not indices (a reading-only PWM policy could be
tabulated as 256 duty pairs, but none is shipped). Note the table has no memory: reading 0
(line lost) maps to one fixed action, whereas the paper's controllers repeat their last command.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.action_modes import ACTION_MODES
from linefollow_env.controller import manoeuvre_duties
from linefollow_env.jsonio import write_json
from linefollow_env.parameters import TIME_STEP_S, RobotParams, default_robot
from linefollow_env.sensors import unpack_reading

from .evaluate import LearnedPolicy

READINGS = np.arange(256)


class NotExportableError(ValueError):
    """The policy is no function of the 8-bit reading alone (or has no discrete actions)."""


def policy_table(policy: LearnedPolicy) -> np.ndarray:
    """The action index of each reading 0..255 (``uint8``), from the model's greedy actions."""
    levels = ACTION_MODES.get(policy.action_mode, 0)
    if not levels:
        raise NotExportableError(
            f"{policy.name}: action_mode={policy.action_mode!r} is continuous: only the "
            "manoeuvre modes export as an index table"
        )
    if not policy.config.reading_only:
        seen = policy.config.describe(policy.action_mode)
        raise NotExportableError(
            f"{policy.name} sees more than the current reading ({seen}): its action is no function of 256 readings"
        )
    rules = [name for name in ("hold_when_lost", "snap_at_edge") if getattr(policy.config, name)]
    if rules:  # the table is the network's output; the C around it knows no rules
        raise NotExportableError(
            f"{policy.name} has rules around its network ({', '.join(rules)}): a 256-entry table holds the "
            "network's output only (a memory table, linefollow export, holds the lost-line rules)"
        )
    features = unpack_reading(READINGS).astype(np.float32)
    table = policy.predict_features(features).reshape(-1)
    return table.astype(np.uint8)


def check_table(policy: LearnedPolicy, table: np.ndarray) -> None:
    """Raise ``AssertionError`` unless ``table[r]`` is the policy's action for every reading ``r``,
    each asked alone (as the robot would)."""
    for reading in READINGS:
        features = unpack_reading(int(reading)).astype(np.float32)[None]
        action = int(policy.predict_features(features).reshape(-1)[0])
        if action != int(table[reading]):
            raise AssertionError(f"reading {reading:08b}: table gives {int(table[reading])}, the policy {action}")


def _duties(action_mode: str, robot: RobotParams) -> np.ndarray:
    return manoeuvre_duties(robot.manoeuvres, ACTION_MODES[action_mode])


def table_json(policy: LearnedPolicy, table: np.ndarray, robot: RobotParams | None = None) -> dict[str, Any]:
    """The table as a JSON-able record: actions, levels, duties and where it came from."""
    robot = robot or default_robot()
    levels = ACTION_MODES[policy.action_mode]
    return {
        "policy": policy.name,
        "action_mode": policy.action_mode,
        "model_sha256": policy.metadata.get("sha256"),
        "reading_bit_order": "sensor 0 (leftmost) is the most significant bit",
        "decision_period_s": round(TIME_STEP_S * policy.action_repeat, 6),
        "actions": [int(a) for a in table],
        "levels": [int(a) - levels for a in table],
        "duties": [[round(float(d), 6) for d in row] for row in _duties(policy.action_mode, robot)],
    }


def c_header(policy: LearnedPolicy, table: np.ndarray, robot: RobotParams | None = None) -> str:
    """A self-contained C99 header: ``LF_ACTION[256]`` and ``LF_DUTY[n][2]`` (left, right)."""
    robot = robot or default_robot()
    duties = _duties(policy.action_mode, robot)
    guard = f"LINEFOLLOW_{policy.name.upper()}_H".replace("-", "_")
    rows = []
    for start in range(0, 256, 16):
        rows.append("    " + ", ".join(f"{int(a):2d}" for a in table[start : start + 16]) + f",  /* {start:3d}.. */")
    duty_rows = [
        f"    {{{d[0]:.6f}f, {d[1]:.6f}f}},  /* action {k}: level {k - ACTION_MODES[policy.action_mode]:+d} */"
        for k, d in enumerate(duties)
    ]
    return "\n".join(
        [
            f"/* {policy.name}: a reading-only {policy.action_mode} policy as a lookup table.",
            " * Generated by linefollow_agents.export from the model with SHA-256",
            f" * {policy.metadata.get('sha256')}.",
            " * Index: the 8-bit IR reading, sensor 0 (leftmost) the most significant bit.",
            " * Value: the action index k; the manoeuvre level is k - LF_STRAIGHT. */",
            f"#ifndef {guard}",
            f"#define {guard}",
            "#include <stdint.h>",
            f"#define LF_STRAIGHT {ACTION_MODES[policy.action_mode]}",
            f"/* Read and act every LF_PERIOD_MS ms (trained deciding every {policy.action_repeat} x 20 ms). */",
            f"#define LF_PERIOD_MS {round(1000 * TIME_STEP_S * policy.action_repeat)}",
            f"#define LF_NUM_ACTIONS {len(duties)}",
            "static const uint8_t LF_ACTION[256] = {",
            *rows,
            "};",
            "/* PWM duty (left, right) of each action index, in [-1, 1]. */",
            "static const float LF_DUTY[LF_NUM_ACTIONS][2] = {",
            *duty_rows,
            "};",
            f"#endif /* {guard} */",
            "",
        ]
    )


def export_policy(policy: LearnedPolicy, out_dir: str | Path, robot: RobotParams | None = None) -> tuple[Path, Path]:
    """Write ``<name>.h`` and ``<name>.table.json`` (after checking the table); returns both paths."""
    table = policy_table(policy)
    check_table(policy, table)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    header = out / f"{policy.name}.h"
    header.write_text(c_header(policy, table, robot))
    record = out / f"{policy.name}.table.json"
    write_json(record, table_json(policy, table, robot), indent=1)
    return header, record


__all__ = ["NotExportableError", "c_header", "check_table", "export_policy", "policy_table", "table_json"]
