"""linefollow-env: the line-following robot of Bakirci (2023) as a Gymnasium environment.

``import linefollow_env`` registers ``LineFollow-v0``; use
``gym.make("linefollow_env:LineFollow-v0", route="route3", action_mode="manoeuvre5")``.
"""

from gymnasium.envs.registration import register, registry

from .action_modes import ACTION_MODES
from .env import LineFollowEnv
from .floor import Floor
from .generator import RouteGeneratorConfig, random_route
from .observation_modes import OBSERVATION_MODES
from .parameters import (
    EpisodeParams,
    ManoeuvreTable,
    MotorParams,
    RobotParams,
    SensorParams,
    TimingParams,
    default_robot,
    shipped_robot,
)
from .route import Arc, Route, Straight
from .scenario import PAPER_ROUTES, Scenario, ScenarioError, load_scenario, save_scenario
from .scene import Scene
from .simulator import BatchSimulator
from .start import StartPose
from .vector import LineFollowVectorEnv

__version__ = "0.1.0"

__all__ = [
    "ACTION_MODES",
    "OBSERVATION_MODES",
    "PAPER_ROUTES",
    "Arc",
    "BatchSimulator",
    "EpisodeParams",
    "Floor",
    "LineFollowEnv",
    "LineFollowVectorEnv",
    "ManoeuvreTable",
    "MotorParams",
    "RobotParams",
    "Route",
    "RouteGeneratorConfig",
    "Scenario",
    "ScenarioError",
    "Scene",
    "SensorParams",
    "StartPose",
    "Straight",
    "TimingParams",
    "default_robot",
    "load_scenario",
    "random_route",
    "save_scenario",
    "shipped_robot",
]

#: Registered ids and the arguments each fixes. Every episode also ends by itself after 3x the
#: route's cruise time + 10 s; MAX_EPISODE_STEPS (30,000 steps: 600 s at the paper's 20 ms, less for a scenario with a
#: shorter time step) is a TimeLimit above that for the paper's routes.
MAX_EPISODE_STEPS = 30_000
REGISTERED_IDS = {
    "LineFollow-v0": {},
    "LineFollowManoeuvre3-v0": {"action_mode": "manoeuvre3"},
    "LineFollowManoeuvre5-v0": {"action_mode": "manoeuvre5"},
    "LineFollowPWM-v0": {"action_mode": "pwm"},
    "LineFollowSteer-v0": {"action_mode": "steer"},
}

for _env_id, _kwargs in REGISTERED_IDS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="linefollow_env.envs.linefollow:LineFollowEnv",
            vector_entry_point="linefollow_env.envs.linefollow:LineFollowVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=_kwargs,
        )
