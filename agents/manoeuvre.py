"""The paper's hand-coded line followers (3- and 5-manoeuvre modes) as single-robot policies.

The rule, its tables and the batched controller live in the core
(:mod:`linefollow_env.controller`, documented there); :class:`ManoeuvreController` wraps the
rule for one env: ``act(observation)`` like any other agent.
"""

from __future__ import annotations

import numpy as np

from linefollow_env.controller import LOST, check_levels, level_table
from linefollow_env.sensors import pack_reading


class ManoeuvreController:
    """The paper's N-manoeuvre line follower as a policy for the discrete action modes.

    ``act(observation)`` takes the env's 8-bit observation (or an integer reading) and returns
    the action index ``level + N``. It keeps the last command to repeat while the line is lost;
    call ``reset()`` at each episode's start.
    """

    def __init__(self, levels: int) -> None:
        self.levels = check_levels(levels)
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
