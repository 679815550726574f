"""Property-based tests of every parameter dataclass: a parameter set is rejected with a
``ParameterError`` naming the field, the value and the range, or it is accepted and the robot it
describes drives with finite observations, rewards and infos (tests/fuzzing.py; budget:
tests/conftest.py)."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from conftest import fuzz_examples
from fuzzing import assert_finite, junk, mostly, outcome
from hypothesis import given, settings
from hypothesis import strategies as st

from linefollow_env import EpisodeParams, LineFollowEnv, RobotParams, default_robot
from linefollow_env.generator import GenerationError, RouteGeneratorConfig, random_route
from linefollow_env.parameters import ManoeuvreTable, MotorParams, ParameterError, SensorParams
from linefollow_env.randomization import DomainRandomization
from linefollow_env.scenario import resolve_scenario

STEPS = 40

#: Hostile values for a numeric field: NaN, inf, subnormals, 1e308, integers beyond float range,
#: bools, numbers of any size and sign, and junk.
values = st.one_of(
    st.floats(-8.0, 4.0).map(lambda e: 10.0**e),
    st.floats(-2.0, 2.0),
    st.sampled_from([0, 1, 8, 0.0, -0.0, 5e-324, 1e-193, 1.7976931348623157e308, 2**1024, 10**400, True, False]),
    st.floats(),
    st.integers(-(10**400), 10**400),
    junk,
)


def near(default: float) -> st.SearchStrategy:
    """Plausible values: within a decade of the default (for a zero default: 0 or 1e-4 .. 1.3),
    so that accepted sets are common and some range ends are crossed from both sides."""
    if default == 0:
        return st.one_of(st.just(0.0), st.floats(-4.0, 0.1).map(lambda e: 10.0**e))
    return st.floats(-1.0, 1.0).map(lambda e: default * 10.0**e)


def field(default: float) -> st.SearchStrategy:
    """Mostly plausible, sometimes hostile."""
    return mostly(near(default), values)


def tuple_field(defaults: tuple[float, ...], ordered: bool = False) -> st.SearchStrategy:
    plausible = st.tuples(*[near(d) for d in defaults])
    if ordered:
        plausible = plausible.map(lambda v: tuple(sorted(v)))
    n = len(defaults)
    hostile = st.one_of(
        st.tuples(*[values] * n), st.lists(values, max_size=n + 1), st.lists(values, max_size=n + 1).map(tuple), values
    )
    return mostly(plausible, hostile)


def kwargs_of(cls, **special: st.SearchStrategy) -> st.SearchStrategy:
    """Some fields of dataclass ``cls`` (the others keep their defaults), each from :func:`field`
    around its default, or from ``special``."""
    import dataclasses

    strategies = {}
    for item in dataclasses.fields(cls):
        if item.name in special:
            strategies[item.name] = special[item.name]
        elif item.name in ("motor", "sensors", "manoeuvres", "timing"):  # nested dataclasses: fuzzed on their own
            continue
        else:
            default = item.default
            strategies[item.name] = tuple_field(default) if isinstance(default, tuple) else field(default)
    return st.fixed_dictionaries({}, optional=strategies)


motor_kwargs = kwargs_of(MotorParams, saturation=st.one_of(st.none(), field(0.9)))
sensor_kwargs = kwargs_of(
    SensorParams,
    count=st.one_of(st.just(8), values),
    polarity=st.sampled_from(["bright", "dark", "BRIGHT", ""]),
)
table_kwargs = kwargs_of(
    ManoeuvreTable,
    deltas_3=tuple_field(ManoeuvreTable().deltas_3, ordered=True),
    deltas_5=tuple_field(ManoeuvreTable().deltas_5, ordered=True),
)
robot_kwargs = kwargs_of(RobotParams)
episode_kwargs = kwargs_of(EpisodeParams, progress_cap=st.one_of(st.just(math.inf), field(1.0)))
randomize_kwargs = kwargs_of(DomainRandomization)
duties = st.lists(
    st.tuples(st.sampled_from([-1.0, 0.0, 0.5, 1.0]), st.sampled_from([-1.0, 0.0, 0.5, 1.0])), min_size=1, max_size=4
)


@cache
def route1():
    return resolve_scenario("route1")


def build(factory, parts: dict, prefix: str):
    """``factory(**parts)``, or None after checking the ParameterError names a given field
    (``prefix.field=value``) and what is expected."""
    try:
        return factory(**parts)
    except ParameterError as error:
        message = str(error)
        assert message.startswith(prefix) and "expected" in message, message
        field = message.split("=", 1)[0].split(".", 1)[1].split("[")[0]
        # A field given, or a default made invalid by a given one (a delta around a new cruise duty).
        assert field in parts or "around cruise" in message, (field, parts)
        return None


def build_robot(parts: dict):
    """A RobotParams, or None after checking its error: a field of its own, or the combined
    bounds (top wheel speed: named on the wheel radius; cruise speed: on the cruise duty)."""
    try:
        return RobotParams(**parts)
    except ParameterError as error:
        message = str(error)
        own = message.split("=", 1)[0].split(".", 1)[1] in parts
        combined = "top wheel speed" in message or "cruise speed" in message
        assert (message.startswith("robot.") and (own or combined)) or (
            message.startswith("manoeuvres.cruise_duty") and combined
        ), message
        return None


def drive(env, actions, steps: int = STEPS) -> None:
    """Reset and step ``env``, every output finite (episode metrics included when it ends)."""
    obs, info = env.reset(seed=0)
    assert_finite(obs, "obs")
    assert_finite(info, "info")
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(actions[k % len(actions)])
        assert_finite(obs, "obs")
        assert math.isfinite(reward), reward
        assert_finite(info, "info")
        if terminated or truncated:
            assert_finite(info["episode_metrics"], "episode_metrics")
            obs, info = env.reset(seed=k)


@settings(max_examples=fuzz_examples(3.0))
@given(motor=motor_kwargs, sensors=sensor_kwargs, table=table_kwargs, robot=robot_kwargs, actions=duties)
def test_robot_parameters_are_in_range_or_a_parameter_error(motor, sensors, table, robot, actions):
    parts = {}
    for name, factory, given_kwargs, prefix in (
        ("motor", MotorParams, motor, "motor."),
        ("sensors", SensorParams, sensors, "sensors."),
        ("manoeuvres", ManoeuvreTable, table, "manoeuvres."),
    ):
        parts[name] = build(factory, given_kwargs, prefix)
        if parts[name] is None:
            outcome(False)
            return
    params = build_robot({**robot, **parts})
    if params is None:
        outcome(False)
        return
    try:
        env = LineFollowEnv(route=route1(), action_mode="pwm", robot=params)
    except ValueError as error:  # a valid robot whose sensors cannot see route1's floor
        assert "threshold" in str(error), str(error)
        outcome(False)
        return
    outcome(True)
    # An accepted robot is inside the documented ranges (checked here independently of the code).
    top = (
        params.wheel_radius_m
        * params.motor.gain_rad_s_per_duty
        * max(params.motor.gain_left_scale, params.motor.gain_right_scale)
    )
    assert top <= 10.0 and params.cruise_speed_m_s >= 0.01
    assert 0.02 <= params.track_width_m <= 5.0 and all(1e-4 <= t <= 10 for t in params.motor.time_constants_s)
    drive(env, actions)


@settings(max_examples=fuzz_examples(1.0))
@given(episode=episode_kwargs)
def test_episode_parameters_are_in_range_or_a_parameter_error(episode):
    params = build(EpisodeParams, episode, "episode.")
    outcome(params is not None)
    if params is None:
        return
    scenario = route1()
    # The paper's start turns the robot about its array: its axle starts offset x sin(heading) off
    # the line, and a tighter off-route bound would end every episode at its first step (refused).
    axle = abs(default_robot().sensors.offset_m * math.sin(scenario.start.heading_offset_rad))
    if params.off_route_lateral_m < axle:
        with pytest.raises(ValueError, match=r"puts the axle .* off-route bound"):
            LineFollowEnv(route=scenario, action_mode="manoeuvre5", episode=params)
        return
    env = LineFollowEnv(route=scenario, action_mode="manoeuvre5", episode=params)
    assert 0 < env.sim.max_steps < 2**40  # the time limit is a finite, small number of steps
    drive(env, [5, 0, 10])


@settings(max_examples=fuzz_examples(1.0))
@given(randomize=randomize_kwargs)
def test_randomisation_is_in_range_or_a_parameter_error(randomize):
    params = build(DomainRandomization, randomize, "randomize.")
    if params is None:
        outcome(False)
        return
    try:
        env = LineFollowEnv(route=route1(), action_mode="manoeuvre5", randomize=params)
    except ParameterError as error:  # spreads this floor and these sensors cannot take
        assert str(error).startswith("randomize:"), str(error)
        outcome(False)
        return
    outcome(True)
    drive(env, [5, 2, 8], steps=20)


config_kwargs = kwargs_of(
    RouteGeneratorConfig,
    total_length_m=st.one_of(st.none(), tuple_field((60.0, 150.0), ordered=True)),
    straight_length_m=st.one_of(st.none(), tuple_field((2.0, 15.0), ordered=True)),
    arc_radius_m=st.one_of(st.none(), tuple_field((2.2, 44.0), ordered=True)),
    arc_angle_deg=tuple_field((20.0, 180.0), ordered=True),
    corner_angle_deg=tuple_field((30.0, 90.0), ordered=True),
    corner_straight_m=st.one_of(st.none(), field(5.0)),
    lead_in_m=st.one_of(st.none(), field(5.0)),
    line_width_m=st.one_of(st.none(), field(0.15)),
    clearance_m=st.one_of(st.none(), field(1.2)),
    start_xy_m=tuple_field((1.0, -1.0)),
    start_heading_deg=st.one_of(st.none(), field(90.0)),
    # The generator's work grows with its attempts: the fuzz keeps them small (the range is checked too).
    max_attempts=st.one_of(st.integers(1, 300), st.sampled_from([0, -1, 10**6, True, 50.0])),
)


@settings(max_examples=fuzz_examples(1.0))
@given(config=config_kwargs, seed=st.integers(0, 2**32 - 1))
def test_generator_configs_are_in_range_or_a_parameter_error(config, seed):
    rng = np.random.default_rng(seed)
    try:
        scenario = random_route(rng, RouteGeneratorConfig(**config))
    except ParameterError as error:
        message = str(error)
        assert message.startswith("route_config") and "expected" in message, message
        outcome(False)
        return
    except GenerationError as error:  # a consistent configuration no route fits within its attempts
        assert "no valid route" in str(error)
        outcome(False)
        return
    outcome(True)
    resolved = RouteGeneratorConfig(**config).resolve()
    length = scenario.route.total_length_m
    assert math.isfinite(length) and resolved.total_length_m[0] - 1e-6 <= length <= resolved.total_length_m[1] + 1e-6
