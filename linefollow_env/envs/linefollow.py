"""The env classes the registry points at."""

from ..env import LineFollowEnv
from ..vector import LineFollowVectorEnv

__all__ = ["LineFollowEnv", "LineFollowVectorEnv"]
