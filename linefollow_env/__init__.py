"""linefollow-env: the line-following robot of Bakirci (2023) as a Gymnasium environment.

``import linefollow_env`` registers ``LineFollow-v0``; use
``gym.make("linefollow_env:LineFollow-v0", route="route3", action_mode="manoeuvre5")``.
"""

from gymnasium.envs.registration import register, registry

from .env import ACTION_MODES, LineFollowEnv
from .parameters import EpisodeParams, ManoeuvreTable, MotorParams, RobotParams, SensorParams, default_robot
from .route import Arc, Route, Straight
from .scenario import PAPER_ROUTES, Scenario, ScenarioError, load_scenario
from .simulator import BatchSimulator, Floor, StartPose

__version__ = "0.1.0"

__all__ = [
    "ACTION_MODES",
    "PAPER_ROUTES",
    "Arc",
    "BatchSimulator",
    "EpisodeParams",
    "Floor",
    "LineFollowEnv",
    "ManoeuvreTable",
    "MotorParams",
    "RobotParams",
    "Route",
    "Scenario",
    "ScenarioError",
    "SensorParams",
    "StartPose",
    "Straight",
    "default_robot",
    "load_scenario",
]

if "LineFollow-v0" not in registry:
    # The env truncates itself by the route's length; no fixed TimeLimit fits every route.
    register(id="LineFollow-v0", entry_point="linefollow_env.env:LineFollowEnv")
