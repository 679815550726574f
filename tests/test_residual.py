"""The residual policy (``observation.pid_residual``): the PID base controller plus a learned correction."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from linefollow_agents.evaluate import LearnedPolicy, evaluate_batch, load_policy
from linefollow_agents.observations import FeatureBuilder, ObservationConfig
from linefollow_agents.observer import BatchObserverController, ObserverGains, ObserverPolicy, load_observer
from linefollow_agents.pid import BatchPIDController, PIDGains, PIDPolicy, load_pid
from linefollow_agents.table_search import HELDOUT_SEEDS, heldout_routes
from linefollow_agents.train_config import POLICIES_DIR, TrainConfig, load_config
from linefollow_agents.training_env import make_training_env
from linefollow_env.parameters import default_robot
from linefollow_env.sensors import pack_reading

COMPETITION_TRACKS = ["competition1", "competition2", "competition3", "competition4"]


class FixedResidual(LearnedPolicy):
    """A residual policy whose network always outputs ``action`` (no model needed)."""

    def __init__(self, config: ObservationConfig, action: tuple[float, float]) -> None:
        super().__init__(None, {"action_mode": "pwm", "observation": config.to_dict()}, Path("fixed.zip"))
        self.fixed = np.asarray(action, dtype=np.float32)

    def predict_features(self, features: np.ndarray) -> np.ndarray:
        return np.tile(self.fixed, (len(features), 1))


def assert_same_episodes(expected: list[dict], got: list[dict]) -> None:
    """Every metric of each episode equal (the return aside: the residual's reward terms differ)."""
    for want, row in zip(expected, got, strict=True):
        assert {k: row[k] for k in want if k != "episode_return"} == {
            k: v for k, v in want.items() if k != "episode_return"
        }


def test_step_rows_drives_those_robots_as_a_controller_of_their_own():
    gains = [load_pid(), PIDGains(kp=1.0, kd=0.1), replace(load_pid(), gap_straight_s=0.0)]
    whole, alone = BatchPIDController(3, gains), BatchPIDController(1, gains[1])
    readings = [0b00011000, 0b00001100, 0b00000110, 0, 0, 0b01100000]
    for reading in readings:
        before = whole.error.copy()
        np.testing.assert_array_equal(whole.step_rows(np.array([reading]), np.array([1])), alone(np.array([reading])))
        # The other robots' memory did not move.
        np.testing.assert_array_equal(whole.error[[0, 2]], before[[0, 2]])
    assert whole.integral[1] == alone.integral[0] and whole.lost_s[1] == alone.lost_s[0]


def test_zero_residual_is_the_pid_to_the_bit_and_a_residual_adds_to_its_duties():
    """At action 0 a residual policy's episodes are the PID's (the same metrics, every key), on
    routes that end at different times (the early ones restart while the others drive on)."""
    config = ObservationConfig(stack=2, wheel_speeds=True, edge=True, pid_residual=0.2).resolved()
    routes = ["route1", "route3", "random:1000001", "competition3"]
    pid_rows = evaluate_batch(PIDPolicy(PIDGains.from_dict(config.pid_gains)), routes)
    zero_rows = evaluate_batch(FixedResidual(config, (0.0, 0.0)), routes)
    assert_same_episodes(pid_rows, zero_rows)
    # A constant residual (+0.1, -0.1 duty: a right turn added) changes the driving.
    shifted = evaluate_batch(FixedResidual(config, (0.5, -0.5)), routes[:1])[0]
    assert shifted["lateral_mse_m2"] != pid_rows[0]["lateral_mse_m2"]


def test_builder_adds_the_scaled_clipped_action_to_the_pid_duties():
    config = ObservationConfig(pid_residual=0.5, pid_gains={"kp": 3.0})
    builder = FeatureBuilder(config, "pwm", 2)
    bits = np.array([[0, 0, 0, 0, 1, 1, 0, 0], [0, 0, 0, 1, 1, 0, 0, 0]], dtype=np.int8)
    features = builder.reset(bits)
    pid = BatchPIDController(2, PIDGains(kp=3.0))
    duties = pid(pack_reading(bits))
    np.testing.assert_array_equal(features[:, -2:], duties.astype(np.float32))
    # Actions beyond [-1, 1] are taken at the box's edge, and the duties stay in the PWM range.
    executed = builder.executed(np.array([[0.4, -3.0], [2.0, 2.0]]))
    np.testing.assert_array_equal(executed, np.clip(duties + 0.5 * np.array([[0.4, -1.0], [1.0, 1.0]]), -1.0, 1.0))


def test_training_env_runs_the_pid_through_episode_ends():
    """The training wrapper's executed duties equal a stand-alone PID fed the same readings plus the
    scaled action, the PID restarted where an episode ended (the terminal step's reset path): half
    the robots get action 0, the other half a full left duty, a circle that takes them off the route."""
    config = load_config("ppo_residual")
    config = replace(config, n_envs=8, observation=replace(config.observation, pid_residual=2.0))
    env = make_training_env(config)
    feature_env = env.venv
    env.seed(0)  # the randomised starts: a fixed draw (unseeded, a circling robot may stay on its route)
    features = env.reset()
    pid = BatchPIDController(config.n_envs, PIDGains.from_dict(config.observation.pid_gains))
    actions = np.zeros((config.n_envs, 2), dtype=np.float32)
    actions[1::2] = (1.0, 0.0)
    ends = np.zeros(config.n_envs, dtype=int)
    for _ in range(400):
        expected = np.clip(pid(pack_reading(features[:, :8])) + 2.0 * actions, -1.0, 1.0)
        env.step_async(actions)
        np.testing.assert_array_equal(feature_env._actions, expected)
        features, _, dones, _ = env.step_wait()
        ends += dones
        pid.reset(dones)
    assert ends[1::2].sum() >= 4 and ends[0::2].sum() == 0  # the circling robots restarted, the others drove on
    env.close()


def test_residual_options_are_checked_and_named():
    for bad in (-0.1, 2.5, True, "0.2", float("nan")):
        with pytest.raises(ValueError, match="pid_residual"):
            ObservationConfig(pid_residual=bad)
    with pytest.raises(ValueError, match=r"pid\.kp"):
        ObservationConfig(pid_residual=0.2, pid_gains={"kp": -1.0})
    with pytest.raises(ValueError, match="pid_gains"):
        ObservationConfig(pid_residual=0.2, pid_gains=[1.0])
    with pytest.raises(ValueError, match="action_mode='pwm'"):
        FeatureBuilder(ObservationConfig(pid_residual=0.2), "manoeuvre5", 1)
    base = load_config("ppo_residual").to_dict()
    with pytest.raises(ValueError, match="action_repeat=1"):
        TrainConfig.from_dict({**base, "action_repeat": 2})
    # A recipe that names no gains records the shipped PID's in its config (the policy's metadata).
    assert TrainConfig.from_dict(base).observation.pid_gains == load_pid().to_dict()
    assert ObservationConfig(pid_residual=0.2).size("pwm") == 8 + 2


def test_zero_residual_on_the_observer_is_the_observer_to_the_bit():
    """The observer base: at action 0 the episodes are the observer controller's own (every metric),
    on routes ending at different times; a constant residual changes the driving, and the observer
    is told it (its dead-reckoning follows the executed duties, not its own)."""
    config = ObservationConfig(stack=2, edge=True, pid_residual=0.2, residual_base="observer").resolved()
    assert config.observer_gains == load_observer().resolved().to_dict()
    routes = ["route2", "route3", "random:1000001", "competition3"]
    own = evaluate_batch(ObserverPolicy(ObserverGains.from_dict(config.observer_gains)), routes)
    zero = evaluate_batch(FixedResidual(config, (0.0, 0.0)), routes)
    assert_same_episodes(own, zero)
    turned = evaluate_batch(FixedResidual(config, (0.3, -0.3)), routes[:1])[0]
    assert turned["lateral_mse_m2"] != own[0]["lateral_mse_m2"]


def test_builder_feeds_the_observer_the_executed_duties_and_shows_its_estimates():
    config = ObservationConfig(pid_residual=0.5, residual_base="observer").resolved()
    gains = ObserverGains.from_dict(config.observer_gains)
    builder = FeatureBuilder(config, "pwm", 2)
    bits = np.array([[0, 0, 0, 0, 1, 1, 0, 0], [0, 0, 0, 1, 1, 0, 0, 0]], dtype=np.int8)
    observer = BatchObserverController(2, gains)
    features = builder.reset(bits)
    duties = observer(pack_reading(bits))
    np.testing.assert_array_equal(features[:, -5:-3], duties.astype(np.float32))
    sensors = default_robot().sensors  # the builder's robot: offset in pitches, heading, curvature x arm
    scale = np.array([1.0 / sensors.pitch_m, 1.0, sensors.offset_m])
    np.testing.assert_allclose(features[:, -3:], (observer.estimates() * scale).astype(np.float32), rtol=1e-6)
    for action in ([0.4, -1.0], [1.0, 0.2], [0.0, 0.0]):
        executed = builder.executed(np.array([action, action]))
        features = builder.step(executed, bits)
        duties = observer(pack_reading(bits), executed=executed)
        np.testing.assert_array_equal(features[:, -5:-3], duties.astype(np.float32))
    assert ObservationConfig(pid_residual=0.2, residual_base="observer").size("pwm") == 8 + 5


def test_observer_base_options_are_checked_and_named():
    with pytest.raises(ValueError, match="residual_base='kalman'"):
        ObservationConfig(pid_residual=0.2, residual_base="kalman")
    with pytest.raises(ValueError, match=r"observer_gains\.pid"):
        ObservationConfig(pid_residual=0.2, residual_base="observer", pid_gains={"kp": 1.0})
    with pytest.raises(ValueError, match="needs residual_base='observer'"):
        ObservationConfig(pid_residual=0.2, observer_gains={"offset_gain_rad_s_per_m": 1.0, "heading_gain_per_s": 1.0})
    with pytest.raises(ValueError, match="heading_gain_per_s=-1"):
        ObservationConfig(
            pid_residual=0.2,
            residual_base="observer",
            observer_gains={"offset_gain_rad_s_per_m": 1.0, "heading_gain_per_s": -1},
        )


#: The generalisation bar: held-out competition-preset routes completed (of 200).
COMPETITION_BAR = 190
#: LINEFOLLOW_FULL_EVAL=1: re-drive all 200 held-out competition routes, not a sample.
FULL_EVAL = os.environ.get("LINEFOLLOW_FULL_EVAL", "0") == "1"


def test_shipped_residual_policy_takes_competition_tracks():
    """``ppo_residual`` (trained on generated routes only, seeds < 1_000_000) completes every shipped
    competition track and >= 95 % of the 200 held-out competition-preset routes: the record's
    failures fail again and the others complete (the first 10 and every failure re-driven; all
    with LINEFOLLOW_FULL_EVAL=1)."""
    meta = json.loads((POLICIES_DIR / "ppo_residual.json").read_text())
    assert meta["training"]["route_seeds"][1] < HELDOUT_SEEDS[0]
    record = meta["heldout_competition"]
    assert record["n"] == 200 and record["seeds"] == [HELDOUT_SEEDS[0], HELDOUT_SEEDS[-1]]
    failed = set(record["failed_seeds"])
    assert record["completed"] == 200 - len(failed) >= COMPETITION_BAR
    policy = load_policy(POLICIES_DIR / "ppo_residual.zip", shipped_only=True)
    seeds = list(HELDOUT_SEEDS) if FULL_EVAL else sorted(failed | set(HELDOUT_SEEDS[:10]))
    rows = evaluate_batch(policy, [*heldout_routes("competition", seeds), *COMPETITION_TRACKS])
    assert {s for s, row in zip(seeds, rows, strict=False) if not row["completed"]} == failed & set(seeds)
    assert all(row["completed"] for row in rows[len(seeds) :]), COMPETITION_TRACKS
