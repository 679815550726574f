"""The paper's hand-coded line followers: the 3- and 5-manoeuvre modes.

Both read the 8-bit reading, locate the line at ``c = mean index of the sensors that see it -
3.5`` (c < 0: the line is left of the array's centre) and choose a steering level from |c|:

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
adjacent sensors see the line. Any other reading (three or more sensors lit at a corner or a
large heading error, or separated sensors) gives a c off that grid; it takes the level of the
nearest grid value, ties to the milder level. A reading whose lit sensors balance (c = 0, e.g.
``10000001``) drives straight. ``00000000`` (line lost) repeats the last command. The level's
sign follows the line: line left turns left (negative level).
"""

from __future__ import annotations

import numpy as np

from linefollow_env.sensors import pack_reading, unpack_reading

#: Level of |c| on the half-sensor grid 0, 0.5, ..., 3.5 for each mode.
LEVEL_GRID = {
    3: (0, 0, 1, 1, 2, 2, 3, 3),
    5: (0, 1, 1, 2, 3, 4, 4, 5),
}
LOST = 0


def line_position(reading: int) -> float | None:
    """c of a reading, in sensor pitches (None when no sensor sees the line)."""
    bits = unpack_reading(reading)
    lit = np.flatnonzero(bits)
    if lit.size == 0:
        return None
    return float(lit.mean() - 3.5)


def steering_level(reading: int, levels: int) -> int | None:
    """Signed steering level of a reading in the 3- or 5-manoeuvre mode (None: line lost)."""
    c = line_position(reading)
    if c is None:
        return None
    grid = LEVEL_GRID[levels]
    # Nearest half-sensor grid point; ties (quarters) go to the milder level.
    index = int(np.ceil(abs(c) * 2.0 - 0.5))
    level = grid[min(index, len(grid) - 1)]
    return -level if c < 0 else level


def level_table(levels: int) -> np.ndarray:
    """Signed level of every reading 0..255 (reading 0 -> 0, handled as 'repeat')."""
    return np.array([steering_level(r, levels) or 0 for r in range(256)], dtype=np.int64)


class ManoeuvreController:
    """The paper's N-manoeuvre line follower as a policy for the discrete action modes.

    ``act(observation)`` takes the env's 8-bit observation (or an integer reading) and returns
    the action index ``level + N``. It keeps the last command to repeat while the line is lost;
    call ``reset()`` at each episode's start.
    """

    def __init__(self, levels: int) -> None:
        if levels not in LEVEL_GRID:
            raise ValueError(f"levels={levels!r} is invalid: expected 3 or 5")
        self.levels = levels
        self.table = level_table(levels)
        self.last_level = 0

    @property
    def name(self) -> str:
        return f"manoeuvre{self.levels}"

    def reset(self) -> None:
        self.last_level = 0

    def act(self, observation: np.ndarray | int) -> int:
        reading = int(observation) if np.ndim(observation) == 0 else int(pack_reading(np.asarray(observation)))
        if reading != LOST:
            self.last_level = int(self.table[reading])
        return self.last_level + self.levels


def batch_actions(readings: np.ndarray, last_levels: np.ndarray, table: np.ndarray, levels: int) -> np.ndarray:
    """Vectorised :meth:`ManoeuvreController.act` over robots: action indices ``(N,)``.

    ``last_levels`` (N,) is updated in place (kept while the line is lost).
    """
    seen = readings != LOST
    last_levels[seen] = table[readings[seen]]
    return last_levels + levels
