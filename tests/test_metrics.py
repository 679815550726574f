"""Running totals, reward, episode-end rules and episode metrics (``linefollow_env.metrics``).

Expected values are worked out by hand in each test's docstring or comments, or derived from the
env's per-step infos independently of the running totals.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_env import (
    BatchSimulator,
    EpisodeParams,
    Route,
    StartPose,
    Straight,
    accelerated,
    default_robot,
    metrics,
)
from linefollow_env.parameters import ParameterError
from linefollow_env.scenario import resolve_scenario

DT = 0.02
NEEDS_NUMBA = pytest.mark.skipif(not accelerated.AVAILABLE, reason="numba is not installed")
BACKENDS = ["numpy", pytest.param("numba", marks=NEEDS_NUMBA)]


def zero_totals(n: int) -> dict[str, np.ndarray]:
    floats = {"distance_m", "sum_lateral_sq", "sum_heading_sq", "max_abs_lateral_m", "sum_speed_difference_sq"}
    return {name: np.zeros(n, dtype=float if name in floats else np.int64) for name in metrics.RUNNING_TOTALS}


# ---------------------------------------------------------------------------- time limit
def test_time_limit_is_factor_times_cruise_time_plus_margin_in_whole_steps():
    """2 x (10 m / 0.8 m/s = 12.5 s) + 1.5 s = 26.5 s = 883.3 steps of 30 ms -> 884;
    2 x (4 m / 0.8 m/s = 5 s) + 1.5 s = 11.5 s = 383.3 steps -> 384."""
    episode = EpisodeParams(time_limit_factor=2.0, time_limit_margin_s=1.5)
    assert metrics.time_limit_steps(10.0, 0.8, episode, 0.03) == 884
    limits = metrics.time_limit_steps(np.array([10.0, 4.0]), np.array([0.8, 0.8]), episode, 0.03)
    assert limits.dtype == np.int64
    assert limits.tolist() == [884, 384]


def test_line_lost_limit_is_the_timeout_in_steps():
    assert metrics.line_lost_limit_steps(EpisodeParams(), DT) == 150  # 3 s / 20 ms
    assert metrics.line_lost_limit_steps(EpisodeParams(line_lost_timeout_s=0.2), DT) == 10


@pytest.mark.parametrize("backend", BACKENDS)
def test_episode_is_truncated_at_the_hand_computed_time_limit(backend, reference_robot):
    """A 3 m route at the reference cruise speed 0.6 m/s: 0.1 x 5 s + 0.05 s = 0.55 s = 27.5 steps -> 28.
    Driving straight at cruise the robot covers 0.336 m by then: no other end comes first."""
    route = Route([Straight(3.0)], name="short")
    episode = EpisodeParams(time_limit_factor=0.1, time_limit_margin_s=0.05)
    sim = BatchSimulator(route, reference_robot, 1, episode=episode, backend=backend)
    sim.reset(np.array([0]), StartPose())
    cruise = np.full((1, 2), reference_robot.manoeuvres.cruise_duty)
    for step in range(1, 29):
        out = sim.step(cruise)
        assert not out["terminated"][0]
        assert out["truncated"][0] == (step == 28), step


# ---------------------------------------------------------------------------- episode end
def test_episode_end_flags_by_hand():
    """Robot 0 reached the end (within the tolerance), 1 is beyond 1 m laterally, 2 has lost the
    line for 11 > 10 steps, 3 is at its time limit, 4 has lost the line for exactly 10 steps and
    is otherwise fine, 5 completes while beyond 1 m laterally (completion wins)."""
    episode = EpisodeParams()
    end = metrics.episode_end(
        progress_m=np.array([10.0 - 1e-10, 5.0, 5.0, 5.0, 5.0, 10.0]),
        route_length_m=np.full(6, 10.0),
        lateral_error_m=np.array([0.0, -1.01, 0.3, 0.0, 0.9, 1.2]),
        line_lost_steps=np.array([0, 0, 11, 0, 10, 0]),
        steps=np.array([5, 5, 5, 100, 5, 5]),
        max_steps=np.full(6, 100),
        episode=episode,
        line_lost_limit=10,
    )
    assert end["completed"].tolist() == [True, False, False, False, False, True]
    assert end["off_route"].tolist() == [False, True, True, False, False, False]
    assert end["terminated"].tolist() == [True, True, True, False, False, True]
    assert end["truncated"].tolist() == [False, False, False, True, False, False]


@pytest.mark.parametrize("backend", BACKENDS)
def test_line_lost_for_longer_than_the_timeout_ends_off_route(backend, reference_robot, straight_route):
    """Started 0.6 m left of the line, aligned, the outermost sensor (0.35 m) is 0.25 m from it:
    the reading is 0 from the first step. Timeout 0.2 s = 10 steps: off route at step 11, with
    reward 1 (progress at cruise) - 0.5 x 0.6^2 (lateral) - 10 (off route) = -9.18."""
    episode = EpisodeParams(line_lost_timeout_s=0.2)
    sim = BatchSimulator(straight_route(), reference_robot, 1, episode=episode, backend=backend)
    sim.reset(np.array([0]), StartPose(progress_m=1.0, lateral_offset_m=0.6))
    cruise = np.full((1, 2), reference_robot.manoeuvres.cruise_duty)
    for step in range(1, 12):
        out = sim.step(cruise)
        assert sim.reading[0] == 0
        assert out["terminated"][0] == out["off_route"][0] == (step == 11), step
    assert out["reward"][0] == pytest.approx(1.0 - 0.5 * 0.36 - 10.0, abs=1e-9)
    assert sim.episode_metrics(0)["line_lost_s"] == pytest.approx(11 * DT, abs=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_completing_a_short_route_by_hand(backend, reference_robot):
    """1 m straight at 0.012 m per step: the end is reached at step 84 (83 x 0.012 = 0.996 m, then
    clamped at 1 m); that step's progress term is 0.004 / 0.012 = 1/3, plus the bonus 10. The axle
    is then 84 x 0.012 - 1 = 0.008 m past the end, which the projection (clamped at the end) counts
    as that step's lateral error: -0.5 x 0.008^2 in the reward, 0.008^2 / 84 the lateral MSE."""
    route = Route([Straight(1.0)], name="one_metre")
    sim = BatchSimulator(route, reference_robot, 1, backend=backend)
    sim.reset(np.array([0]), StartPose())
    cruise = np.full((1, 2), reference_robot.manoeuvres.cruise_duty)
    for step in range(1, 85):
        out = sim.step(cruise)
        assert out["completed"][0] == out["terminated"][0] == (step == 84), step
    assert out["reward"][0] == pytest.approx(1.0 / 3.0 + 10.0 - 0.5 * 0.008**2, abs=1e-9)
    m = sim.episode_metrics(0)
    assert m["completed"] is True
    assert m["steps"] == 84
    assert m["time_to_complete_s"] == pytest.approx(84 * DT, abs=1e-12)
    assert m["progress_m"] == pytest.approx(1.0, abs=1e-9)
    assert m["distance_m"] == pytest.approx(84 * 0.012, abs=1e-9)
    assert m["lateral_mse_m2"] == pytest.approx(0.008**2 / 84, rel=1e-6)
    assert m["max_abs_lateral_m"] == pytest.approx(0.008, abs=1e-9)
    assert m["share_within_0_2m"] == m["share_within_1_5deg"] == 1.0


# ---------------------------------------------------------------------------- reward
def test_step_reward_terms_by_hand():
    """Default weights, cruise 0.6 m/s, 20 ms (0.012 m a step at cruise):
    0: on the line at cruise: 1. 1: |e_y| 0.5 m, e_psi 60 deg: 1 - 0.5 x 0.25 - 0.5 x (1 - 0.5) / 2 = 0.75.
    2: beyond 1 m the lateral term is capped: 1 - 0.5 = 0.5, and off route: -10 -> -9.5.
    3: completed with half a step's progress: 0.5 + 10. 4: twice cruise, no cap: 2."""
    reward = metrics.step_reward(
        progress_gain_m=np.array([0.012, 0.012, 0.012, 0.006, 0.024]),
        lateral_error_m=np.array([0.0, -0.5, 1.5, 0.0, 0.0]),
        heading_error_rad=np.array([0.0, math.pi / 3, 0.0, 0.0, 0.0]),
        completed=np.array([False, False, False, True, False]),
        off_route=np.array([False, False, True, False, False]),
        episode=EpisodeParams(),
        cruise_speed_m_s=0.6,
        dt_s=DT,
        wheel_speed_m_s=np.array([[0.6, 0.6], [0.5, 0.7], [0.6, 0.6], [0.3, 0.3], [1.2, 1.2]]),
    )
    np.testing.assert_allclose(reward, [1.0, 0.75, -9.5, 10.5, 2.0], rtol=0, atol=1e-12)


def test_progress_cap_caps_only_the_progress_term():
    """Cap 1: twice cruise earns 1, half cruise still 0.5."""
    no = np.zeros(2, dtype=bool)
    reward = metrics.step_reward(
        np.array([0.024, 0.006]),
        np.zeros(2),
        np.zeros(2),
        no,
        no,
        EpisodeParams(progress_cap=1.0),
        0.6,
        DT,
        np.full((2, 2), 0.6),
    )
    np.testing.assert_allclose(reward, [1.0, 0.5], rtol=0, atol=1e-12)


def test_speed_tracking_and_comfort_terms_by_hand():
    """Cruise 0.6 m/s, progress at cruise (1 per step), on the line. Wheels (l, r) in m/s:
    0: (0.6, 0.6) at cruise, straight: no penalty, 1.
    1: (0.9, 0.9), 1.5x cruise: speed term 2 x |0.9 - 0.6| / 0.6 = 1 -> 0; comfort 0.
    2: (0.3, 0.9): mean 0.6, no speed penalty; difference 0.6 m/s = 1 cruise: comfort 3 x 1^2 -> -2.
    3: (0.0, 0.3): mean 0.15 (|0.15 - 0.6| / 0.6 = 0.75 -> 1.5), difference 0.5 cruise (3 x 0.25 = 0.75):
       1 - 1.5 - 0.75 = -1.25."""
    n = 4
    no = np.zeros(n, dtype=bool)
    wheels = np.array([[0.6, 0.6], [0.9, 0.9], [0.3, 0.9], [0.0, 0.3]])
    episode = EpisodeParams(speed_tracking_weight=2.0, comfort_weight=3.0)
    reward = metrics.step_reward(np.full(n, 0.012), np.zeros(n), np.zeros(n), no, no, episode, 0.6, DT, wheels)
    np.testing.assert_allclose(reward, [1.0, 0.0, -2.0, -1.25], rtol=0, atol=1e-12)
    # Both weights 0 (the default): the reward is bit for bit the one without the terms.
    plain = metrics.step_reward(np.full(n, 0.012), np.zeros(n), np.zeros(n), no, no, EpisodeParams(), 0.6, DT, wheels)
    np.testing.assert_array_equal(plain, np.ones(n))


def test_overspeed_term_charges_only_speed_above_cruise_by_hand():
    """Cruise 0.6 m/s, progress at cruise, on the line, weight 2. Wheels (l, r) in m/s:
    0: (0.6, 0.6) at cruise: 1. 1: (0.9, 0.9), 1.5x: 2 x (0.9 - 0.6) / 0.6 = 1 -> 0.
    2: (0.3, 0.3), half cruise: slower is not charged -> 1. 3: (0.6, 0.9): mean 0.75, 2 x 0.25 = 0.5 -> 0.5."""
    n = 4
    no = np.zeros(n, dtype=bool)
    wheels = np.array([[0.6, 0.6], [0.9, 0.9], [0.3, 0.3], [0.6, 0.9]])
    episode = EpisodeParams(overspeed_weight=2.0)
    reward = metrics.step_reward(np.full(n, 0.012), np.zeros(n), np.zeros(n), no, no, episode, 0.6, DT, wheels)
    np.testing.assert_allclose(reward, [1.0, 0.0, 1.0, 0.5], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["speed_tracking_weight", "overspeed_weight", "comfort_weight"])
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf])
def test_new_reward_weights_are_validated(name, value):
    with pytest.raises(ValueError, match=name):
        EpisodeParams(**{name: value})


def test_driving_off_the_route_terminates_when_hand_computed(make_env, reference_robot):
    """Route-1 runs up +y. Reset perpendicular (heading offset +90 deg about the array centre at
    y = 10.25): the axle starts at x = +0.25 (lateral -0.25) and drives along -x at cruise speed
    0.6 m/s, 0.012 m per step; |e_y| first exceeds 1 m at step 105 (-0.25 + 105 * 0.012 = 1.01)."""
    env = make_env(route="route1", action_mode="pwm", robot=reference_robot)
    _, info = env.reset(options={"progress": 10.0, "heading_offset": math.pi / 2, "lateral_offset": 0.0})
    assert info["lateral_error"] == pytest.approx(-0.25, abs=1e-12)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated) and steps < 200:
        _, reward, terminated, truncated, info = env.step(np.array([0.6, 0.6], dtype=np.float32))
        steps += 1
    assert steps == 105
    assert terminated and not truncated
    assert info["is_success"] is False
    assert info["lateral_error"] == pytest.approx(-0.25 + 105 * 0.012, abs=1e-6)
    # Reward: no progress, -0.5 lateral (capped), -0.5 * (1 - cos 90 deg) / 2 heading, -10 off route.
    assert reward == pytest.approx(-0.5 - 0.25 - 10.0, abs=1e-6)


def test_reward_is_one_per_step_on_the_line_at_cruise(make_env):
    env = make_env(route="route1", action_mode="manoeuvre3")
    env.reset(options={"progress": 5.0, "heading_offset": 0.0})
    for _ in range(20):
        _, reward, *_ = env.step(3)
        assert reward == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_progress_cap_stops_rewarding_speed_above_cruise(backend):
    """Full duty on both wheels drives 1/cruise_duty x cruise: the progress term is then worth exactly the cap."""
    robot, scenario = default_robot(), resolve_scenario("route1")
    rewards = {}
    for cap in (math.inf, 1.0):
        episode = EpisodeParams(lateral_weight=0.0, heading_weight=0.0, progress_cap=cap)
        sim = BatchSimulator([scenario.route], robot, 1, [scenario.floor], episode=episode, backend=backend)
        sim.reset(np.arange(1), StartPose(progress_m=1.0))  # aligned on Route-1's 30 m straight
        for _ in range(150):  # the motors settle (time constants <= 0.1 s); still on the straight
            reward = sim.step(np.ones((1, 2)))["reward"][0]
        rewards[cap] = reward
    full_duty_speed = 1.0 / robot.manoeuvres.cruise_duty  # in cruise speeds: the steady speed is linear in duty
    assert rewards[math.inf] == pytest.approx(full_duty_speed, rel=1e-3)
    assert rewards[1.0] == 1.0


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_progress_cap_must_be_positive(bad):
    with pytest.raises(ParameterError, match=r"episode\.progress_cap"):
        EpisodeParams(progress_cap=bad)


# ---------------------------------------------------------------------------- totals and metrics
def test_running_totals_and_metrics_of_three_steps_by_hand():
    """Three steps of one robot (20 ms each):

    e_y 0.1, -0.3, 0.2 m: sum of squares 0.14, MSE 0.14/3, max 0.3, within 0.2 m: 2 of 3 (0.2 counts).
    e_psi 0.01, 0.02, -0.03 rad: MSE 0.0014/3; within 1.5 deg (0.02618 rad): 2 of 3.
    readings 24, 0, 0: 2 steps lost (0.04 s), current streak 2.
    wheels (0.5, 0.6), (0.6, 0.6), (0.7, 0.4) m/s: differences 0.1, 0, -0.3: RMS sqrt(0.10/3).
    duties changed on steps 2 and 3: 2 changes. Speeds 0.55, 0.6, 0.55 m/s: 0.034 m.
    """
    totals = zero_totals(1)
    steps = [
        (0.55, 0.1, 0.01, 24, (0.5, 0.6), False),
        (0.60, -0.3, 0.02, 0, (0.6, 0.6), True),
        (0.55, 0.2, -0.03, 0, (0.7, 0.4), True),
    ]
    for speed, lateral, heading, reading, wheels, changed in steps:
        errors = (np.array([lateral]), np.array([heading]))
        metrics.accumulate_step(
            totals, np.array([speed]), DT, *errors, np.array([reading]), np.array([wheels]), np.array([changed])
        )
    assert totals["line_lost_steps"][0] == 2
    totals["completed"][0] = 1
    inputs = {**totals, "progress_m": np.array([7.5]), "route_length_m": np.array([7.5])}
    m = metrics.episode_metrics_from_totals(inputs, DT)
    assert list(m) == list(metrics.METRIC_KEYS)
    expected = {
        "steps": 3,
        "time_s": 0.06,
        "completed": True,
        "time_to_complete_s": 0.06,
        "progress_m": 7.5,
        "route_length_m": 7.5,
        "distance_m": 0.034,
        "lateral_mse_m2": 0.14 / 3,
        "lateral_rmse_m": math.sqrt(0.14 / 3),
        "heading_mse_rad2": 0.0014 / 3,
        "heading_rmse_rad": math.sqrt(0.0014 / 3),
        "max_abs_lateral_m": 0.3,
        "share_within_0_2m": 2 / 3,
        "share_within_1_5deg": 2 / 3,
        "line_lost_s": 0.04,
        "rms_wheel_speed_difference_m_s": math.sqrt(0.10 / 3),
        "manoeuvre_changes": 2,
    }
    for key, value in expected.items():
        assert m[key][0] == pytest.approx(value, abs=1e-12), key


def test_line_lost_streak_restarts_when_the_line_is_seen():
    totals = zero_totals(2)
    for reading in ([0, 0], [0, 24], [0, 0]):
        metrics.accumulate_step(
            totals, np.zeros(2), DT, np.zeros(2), np.zeros(2), np.array(reading), np.zeros((2, 2)), np.zeros(2, bool)
        )
    assert totals["line_lost_steps"].tolist() == [3, 1]
    assert totals["steps_line_lost"].tolist() == [3, 2]


def test_metrics_of_an_episode_without_steps_and_not_completed():
    """No step yet: means over at least one step (all 0), no completion time."""
    inputs = {**zero_totals(1), "progress_m": np.zeros(1), "route_length_m": np.array([60.0])}
    m = metrics.episode_metrics_from_totals(inputs, DT)
    assert m["steps"][0] == 0 and m["time_s"][0] == 0.0 and not m["completed"][0]
    assert math.isnan(m["time_to_complete_s"][0])
    assert m["lateral_mse_m2"][0] == m["share_within_0_2m"][0] == 0.0


def test_metrics_are_new_arrays_and_missing_totals_are_named():
    inputs = {**zero_totals(2), "progress_m": np.array([1.0, 2.0]), "route_length_m": np.full(2, 5.0)}
    m = metrics.episode_metrics_from_totals(inputs, DT)
    for key, value in m.items():
        for source in inputs.values():
            assert not np.shares_memory(value, source), key
    del inputs["sum_heading_sq"]
    with pytest.raises(ValueError, match="sum_heading_sq"):
        metrics.episode_metrics_from_totals(inputs, DT)


def test_episode_metrics_agree_with_the_per_step_infos(make_env):
    """The metrics of an episode, re-derived from its infos (errors, readings, wheel speeds, duties)
    without the running totals: a hand-coded controller with a random action every 7th step."""
    env = make_env(route="route3", action_mode="manoeuvre5")
    controller = ManoeuvreController(5)
    rng = np.random.default_rng(5)
    observation, info = env.reset(seed=0)
    controller.reset()
    infos, duties = [], [(info["pwm_left"], info["pwm_right"])]
    for step in range(600):
        action = int(rng.integers(0, 11)) if step % 7 == 6 else controller.act(observation)
        observation, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        duties.append((info["pwm_left"], info["pwm_right"]))
        if terminated or truncated:
            break
    lateral = np.array([i["lateral_error"] for i in infos])
    heading = np.array([i["heading_error"] for i in infos])
    speeds = np.array([(i["v_left"], i["v_right"]) for i in infos])
    lost = np.array([i["line_lost"] for i in infos])
    changes = sum(a != b for a, b in itertools.pairwise(duties))
    m = env.sim.episode_metrics(0)
    assert m["steps"] == len(infos)
    assert m["time_s"] == pytest.approx(len(infos) * DT, abs=1e-12)
    assert m["lateral_mse_m2"] == pytest.approx(np.mean(lateral**2), rel=1e-12)
    assert m["heading_rmse_rad"] == pytest.approx(math.sqrt(np.mean(heading**2)), rel=1e-12)
    assert m["max_abs_lateral_m"] == pytest.approx(np.max(np.abs(lateral)), rel=1e-15)
    assert m["share_within_0_2m"] == pytest.approx(np.mean(np.abs(lateral) <= 0.2), abs=1e-15)
    assert m["share_within_1_5deg"] == pytest.approx(np.mean(np.abs(heading) <= math.radians(1.5)), abs=1e-15)
    assert m["line_lost_s"] == pytest.approx(lost.sum() * DT, abs=1e-12)
    assert m["rms_wheel_speed_difference_m_s"] == pytest.approx(
        math.sqrt(np.mean((speeds[:, 1] - speeds[:, 0]) ** 2)), rel=1e-12
    )
    assert m["manoeuvre_changes"] == changes
    assert m["distance_m"] == pytest.approx(infos[-1]["distance"], rel=1e-15)
    assert 0 < changes < len(infos)  # the check is not vacuous: some steps changed, some did not
    assert 0 < m["share_within_1_5deg"] < 1
