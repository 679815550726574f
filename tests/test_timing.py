"""Sensor/actuator latency and the sensor's sampling period (``RobotParams.timing``).

The expected sequences come from a run without latency under the same open-loop duties: a
sensor latency of k steps must shift its reading sequence by exactly k, an actuator latency
the applied duties by exactly k, and a sampling period must hold each sample until the next
sampling instant (listed by hand below).
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import linefollow_env  # noqa: F401  (registers the ids)
from linefollow_env import BatchSimulator, RobotParams, TimingParams, default_robot
from linefollow_env.controller import BatchManoeuvreController, manoeuvre_duties
from linefollow_env.parameters import ParameterError
from linefollow_env.randomization import DomainRandomization
from linefollow_env.scenario import ScenarioError, parse_scenario, resolve_scenario, scenario_to_xml

STEPS = 400


def robot_with(**timing: object) -> RobotParams:
    return dataclasses.replace(default_robot(), timing=TimingParams(**timing))


def open_loop(robot: RobotParams, backend: str = "numpy") -> dict[str, np.ndarray]:
    """Readings, applied duties and poses under one fixed random duty sequence on Route-3."""
    scenario = resolve_scenario("route3")
    sim = BatchSimulator(scenario.route, robot, 1, scenario.floor, backend=backend)
    sim.reset(np.arange(1), scenario.start)
    duties = np.random.default_rng(0).uniform(0.2, 0.8, size=(STEPS, 1, 2))
    readings, applied, poses = [int(sim.reading[0])], [sim.duty[0].copy()], [sim.pose[0].copy()]
    for duty in duties:
        sim.step(duty)
        readings.append(int(sim.reading[0]))
        applied.append(sim.duty[0].copy())
        poses.append(sim.pose[0].copy())
    return {"reading": np.array(readings), "duty": np.array(applied), "pose": np.array(poses), "commanded": duties}


def closed_loop(robot: RobotParams, backend: str) -> list[tuple[np.ndarray, ...]]:
    """The 5-manoeuvre mode on Route-3 (it reads the delayed readings): every step's state."""
    scenario = resolve_scenario("route3")
    sim = BatchSimulator(scenario.route, robot, 1, scenario.floor, backend=backend)
    sim.reset(np.arange(1), scenario.start)
    policy = BatchManoeuvreController(1, 5, manoeuvre_duties(robot.manoeuvres, 5))
    trace = []
    for _ in range(STEPS):
        out = sim.step(policy(sim.reading))
        trace.append((sim.pose.copy(), sim.reading.copy(), sim.duty.copy(), out["reward"], out["terminated"]))
    return trace


def test_default_timing_builds_no_delay_line_and_an_identity_one_changes_nothing() -> None:
    assert not default_robot().timing.active
    assert BatchSimulator(resolve_scenario("route1").route, default_robot()).delays is None
    # A delay line with no latency and the step as period is the identity, bit for bit.
    identity = robot_with(sensor_period_s=0.02)
    assert BatchSimulator(resolve_scenario("route1").route, identity).delays is not None
    plain, same = open_loop(default_robot()), open_loop(identity)
    for key in ("reading", "duty", "pose"):
        np.testing.assert_array_equal(plain[key], same[key])


@pytest.mark.parametrize("k", [1, 3, 7])
def test_sensor_latency_of_k_steps_shifts_the_readings_by_exactly_k(k: int) -> None:
    plain, late = open_loop(default_robot()), open_loop(robot_with(sensor_latency_steps=k))
    np.testing.assert_array_equal(late["pose"], plain["pose"])  # open loop: the motion is the same
    np.testing.assert_array_equal(late["reading"][k:], plain["reading"][:-k])
    assert (late["reading"][:k] == plain["reading"][0]).all()  # before that: the start's reading
    assert len(set(plain["reading"].tolist())) > 5  # the sequence has something to shift


@pytest.mark.parametrize("k", [1, 4])
def test_actuator_latency_of_k_steps_applies_the_commands_k_steps_late(k: int) -> None:
    late = open_loop(robot_with(actuator_latency_steps=k))
    commanded = late["commanded"][:, 0]
    np.testing.assert_array_equal(late["duty"][1 + k :], commanded[:-k])
    start_duty = default_robot().manoeuvres.cruise_duty
    assert (late["duty"][1 : 1 + k] == start_duty).all()


def test_sensor_period_holds_each_sample_until_the_next_sampling_instant() -> None:
    plain, sampled = open_loop(default_robot()), open_loop(robot_with(sensor_period_s=0.05))
    # Sampling instants 0, 0.05, 0.10, 0.15, ... s fall at the first 20 ms steps at or after them:
    # steps 0, 3, 5, 8, 10, 13, 15, ... (j * 2.5 rounded up).
    sample_steps = [int(np.ceil(j * 2.5 - 1e-9)) for j in range(STEPS // 2)]
    assert sample_steps[:7] == [0, 3, 5, 8, 10, 13, 15]
    latest = np.array([max(s for s in sample_steps if s <= t) for t in range(STEPS + 1)])
    np.testing.assert_array_equal(sampled["reading"], plain["reading"][latest])
    # Latency counts from the sample: period and latency together.
    both = open_loop(robot_with(sensor_period_s=0.05, sensor_latency_steps=2))
    np.testing.assert_array_equal(both["reading"][2:], sampled["reading"][:-2])


def test_numba_kernel_and_numpy_path_stay_equal_with_latency_and_sampling() -> None:
    pytest.importorskip("numba")
    robot = robot_with(sensor_latency_steps=2, actuator_latency_steps=1, sensor_period_s=0.05)
    for a, b in zip(closed_loop(robot, "numpy"), closed_loop(robot, "numba"), strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_latency_changes_the_closed_loop_and_the_env_reads_the_delayed_reading() -> None:
    robot = robot_with(sensor_latency_steps=5)
    env = gym.make("LineFollow-v0", route="route3", robot=robot, observation_mode="index")
    obs, info = env.reset(seed=0)
    sim = env.unwrapped.sim
    for _ in range(50):
        obs, _, _, _, info = env.step(5)
        assert obs == info["reading"] == int(sim.reading[0])
    env.close()
    plain = closed_loop(default_robot(), "numpy")
    late = closed_loop(robot, "numpy")
    assert not np.array_equal(plain[-1][0], late[-1][0])


def test_timing_parameters_round_trip_through_dicts_and_scenario_files() -> None:
    robot = robot_with(sensor_latency_steps=2, actuator_latency_steps=3, sensor_period_s=0.04)
    assert RobotParams.from_dict(robot.to_dict()) == robot
    text = (
        '<scenario format_version="2"><route><start x_m="0" y_m="0" heading_deg="90"/><straight length_m="10"/>'
        "</route>"
        '<robot><timing sensor_latency_steps="2" actuator_latency_steps="3" sensor_period_s="0.04"/></robot>'
        "</scenario>"
    )
    scenario = parse_scenario(text)
    assert scenario.robots[0].params.timing == robot.timing
    again = parse_scenario(scenario_to_xml(scenario))
    assert again == scenario and again.robots[0].params.timing == robot.timing


@pytest.mark.parametrize(
    ("timing", "message"),
    [
        ({"sensor_latency_steps": -1}, "timing.sensor_latency_steps=-1 is invalid"),
        ({"actuator_latency_steps": 1.5}, "timing.actuator_latency_steps=1.5 is invalid"),
        ({"sensor_period_s": 0.0}, "timing.sensor_period_s=0.0 is invalid"),
    ],
)
def test_bad_timing_is_refused_by_name(timing: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError, match=message.replace(".", r"\.").replace("[", r"\[")):
        TimingParams(**timing)  # type: ignore[arg-type]


def test_a_sensor_period_below_the_step_is_refused() -> None:
    with pytest.raises(ValueError, match=r"sensor_period_s=0\.01 is invalid: expected at least the control step"):
        BatchSimulator(resolve_scenario("route1").route, robot_with(sensor_period_s=0.01))
    text = (
        '<scenario format_version="2"><route><start x_m="0" y_m="0" heading_deg="90"/><straight length_m="10"/>'
        '</route><robot><timing sensor_period_s="0.01"/></robot></scenario>'
    )
    with pytest.raises(ScenarioError, match=r"line 1: .*sensor_period_s=0.01 of robot 'robot0' is invalid"):
        parse_scenario(text)


def test_vector_env_robots_step_as_the_single_env_with_latency() -> None:
    robot = robot_with(sensor_latency_steps=3, actuator_latency_steps=2, sensor_period_s=0.06)
    single = gym.make("LineFollow-v0", route="route3", robot=robot, observation_mode="index")
    obs, _ = single.reset(seed=0)
    vector = gym.make_vec(
        "LineFollow-v0",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        route="route3",
        robot=robot,
        observation_mode="index",
    )
    observations, _ = vector.reset(seed=0)
    levels = np.random.default_rng(1).integers(0, 11, size=300)
    for action in levels:
        obs, _, terminated, truncated, info = single.step(int(action))
        observations, _, _, _, infos = vector.step(np.full(3, action))
        assert (observations == obs).all() and (infos["x"] == info["x"]).all()
        if terminated or truncated:
            break
    single.close()
    vector.close()


def test_domain_randomisation_draws_timing_and_leaves_the_other_draws_alone() -> None:
    base = DomainRandomization(motor_gain_spread=0.1)
    timed = DomainRandomization(
        motor_gain_spread=0.1, sensor_latency_steps_max=3, actuator_latency_steps_max=2, sensor_period_spread_s=0.03
    )
    robot, scenario = default_robot(), resolve_scenario("route1")
    drawn = []
    for seed in range(40):
        plain = base.sample(np.random.default_rng(seed), robot, scenario.floor, scenario.start)
        varied = timed.sample(np.random.default_rng(seed), robot, scenario.floor, scenario.start)
        assert varied.pop("timing") is not None and plain == varied
        drawn.append(timed.sample(np.random.default_rng(seed), robot, scenario.floor, scenario.start)["timing"])
    assert {t.sensor_latency_steps for t in drawn} == {0, 1, 2, 3}
    assert {t.actuator_latency_steps for t in drawn} == {0, 1, 2}
    assert all(0.02 <= t.sensor_period_s <= 0.05 for t in drawn)
    # In the env: each reset draws a robot's timing, and the episode runs with it.
    env = gym.make("LineFollow-v0", route="route1", randomize={"sensor_latency_steps_max": 3})
    latencies = set()
    for seed in range(40):
        env.reset(seed=seed)
        delays = env.unwrapped.sim.delays  # built at the first draw of a latency other than 0
        latencies.add(0 if delays is None else int(delays.sensor_latency[0]))
        env.step(5)
    env.close()
    assert latencies == {0, 1, 2, 3}
