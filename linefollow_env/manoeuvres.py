"""Discrete steering commands: manoeuvre levels as pairs of wheel duties.

An N-level mode (N = 3 or 5) has ``2N + 1`` actions. Action ``k`` is level ``k - N``: negative
levels turn left (counter-clockwise), positive right (clockwise), and ``N`` (level 0) drives
straight at cruise duty. The paper's Fig. 7b plots clockwise omega as positive; our
``info["omega"]`` is counter-clockwise positive, so a right turn shows there as negative.
Level ``j`` slows the wheel on the inside of the turn by ``deltas[|j| - 1]`` and speeds the other
up by as much.
"""

from __future__ import annotations

import numpy as np

from .parameters import ManoeuvreTable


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
