"""Issue 12's reproducers (actions, reset options, parameters, the vector env, backends): each
gives the documented error naming the value and what is valid, or finite behaviour.

The property-based suites (tests/test_fuzz_*.py) search the same surfaces at random; these are
the fixed cases the fuzz campaign found, so they stay fixed whatever the random budget.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import linefollow_env
from linefollow_agents.train_config import load_config
from linefollow_env import EpisodeParams, LineFollowEnv, RobotParams, default_robot
from linefollow_env.generator import RouteGeneratorConfig, random_route
from linefollow_env.parameters import ManoeuvreTable, MotorParams, ParameterError, SensorParams
from linefollow_env.randomization import DomainRandomization
from linefollow_env.scenario import load_scenario, resolve_scenario
from linefollow_env.vector import LineFollowVectorEnv

ROUTES_DIR = Path(__file__).resolve().parents[1] / "routes"
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "agents" / "hyperparams"


def state_of(sim):
    return sim.float_state.copy(), sim.int_state.copy(), sim.motor_state.copy()


def assert_same_state(before, sim):
    for a, b in zip(before, state_of(sim), strict=True):
        np.testing.assert_array_equal(b, a)


# ---------------------------------------------------------------------------- vector env
@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("actions", [np.array([5, 5]), np.full(5, 5), np.array([], dtype=np.int64), np.full((4, 1), 5)])
def test_vector_env_rejects_a_batch_of_the_wrong_length_before_stepping(backend, actions):
    pytest.importorskip("numba") if backend == "numba" else None
    envs = gym.make_vec("LineFollowManoeuvre5-v0", num_envs=4, vectorization_mode="vector_entry_point", backend=backend)
    envs.reset(seed=0)
    sim = envs.unwrapped.sim
    before = state_of(sim)
    with pytest.raises(ValueError, match=r"shape \(4,\)") as info:
        envs.step(actions)
    assert f"got shape {actions.shape}" in str(info.value)
    assert_same_state(before, sim)
    # The right batch still steps from the unchanged state: duties of level 0 on every robot.
    envs.step(np.full(4, 5))
    np.testing.assert_array_equal(sim.duty, np.full((4, 2), default_robot().manoeuvres.cruise_duty))


def test_vector_env_rejects_an_empty_batch_for_many_robots():
    envs = LineFollowVectorEnv(1024, action_mode="pwm")
    envs.reset(seed=0)
    before = state_of(envs.sim)
    with pytest.raises(ValueError, match=r"shape \(1024, 2\)"):
        envs.step(np.zeros((0, 2)))
    assert_same_state(before, envs.sim)


@pytest.mark.parametrize(
    "actions",
    [
        np.array([["0.5", "0.5"]] * 3),
        np.array([[True, False]] * 3),
        np.array([[0.5 + 0.5j, 0.1]] * 3),
        np.array([[0.5, 0.5]] * 3, dtype=object),
        np.ma.masked_array(np.zeros((3, 2)), mask=[[True, False]] * 3),
        np.zeros((4, 2)),
        np.zeros((3, 3)),
        [[0.1, 0.2], [0.3]],
    ],
    ids=["strings", "bools", "complex", "objects", "masked", "longer", "three-columns", "ragged"],
)
def test_vector_env_rejects_pwm_batches_that_are_not_real_duties(actions):
    envs = LineFollowVectorEnv(3, action_mode="pwm")
    envs.reset(seed=0)
    before = state_of(envs.sim)
    with pytest.raises(ValueError, match=r"actions .* are invalid"):
        envs.step(actions)
    assert_same_state(before, envs.sim)


def test_vector_env_takes_integer_pwm_batches_as_duties():
    envs = LineFollowVectorEnv(2, action_mode="pwm")
    envs.reset(seed=0)
    envs.step(np.array([[1, 0], [0, -1]]))
    np.testing.assert_array_equal(envs.sim.duty, [[1.0, 0.0], [0.0, -1.0]])


def test_simulator_refuses_duties_of_another_shape_on_both_paths():
    from linefollow_env import BatchSimulator

    scenario = resolve_scenario("route1")
    for backend in ("numpy", "numba") if linefollow_env.accelerated.AVAILABLE else ("numpy",):
        sim = BatchSimulator(scenario.route, default_robot(), 4, backend=backend)
        sim.reset(np.arange(4), scenario.start)
        with pytest.raises(ValueError, match=r"expected \(4, 2\)"):
            sim.step(np.zeros((2, 2)))


# ---------------------------------------------------------------------------- single env actions
class FloatLike:
    def __float__(self) -> float:
        return 0.5


PWM_REJECTED = {
    "dict": {"a": 1},
    "complex": 0.5 + 0.5j,
    "set": {1},
    "strings": ["0.5", "-0.5"],
    "bools": [True, False],
    "range": range(2),
    "float-like objects": [FloatLike(), FloatLike()],
    "masked array": np.ma.masked_array([0.5, 5.0], mask=[False, True]),
    "bool array": np.array([True, False]),
    "complex array": np.array([0.5 + 0.5j, 0.1]),
    "object array": np.array([0.5, 0.5], dtype=object),
    "string array": np.array(["0.5", "0.5"]),
    "huge integer": [10**400, 0],
    "numpy bools": [np.bool_(True), np.bool_(False)],
    "nested": [[0.5], [0.5]],
}


@pytest.mark.parametrize("action", PWM_REJECTED.values(), ids=PWM_REJECTED.keys())
def test_pwm_env_rejects_what_is_not_two_real_duties(make_env, action):
    env = make_env(action_mode="pwm")
    env.reset(seed=0)
    before = state_of(env.sim)
    with pytest.raises(ValueError) as info:
        env.step(action)
    assert type(info.value) is ValueError
    assert repr(action)[:20] in str(info.value) or "integer of" in str(info.value)
    assert_same_state(before, env.sim)


@pytest.mark.parametrize(
    "action", [[0.25, -1], (np.float32(0.25), np.int8(-1)), np.array([0.25, -1.0], dtype=np.float32), np.array([1, -1])]
)
def test_pwm_env_takes_real_numbers_of_any_numeric_type(make_env, action):
    env = make_env(action_mode="pwm")
    env.reset(seed=0)
    env.step(action)
    np.testing.assert_array_equal(env.sim.duty[0], np.asarray(action, dtype=np.float64))


@pytest.mark.parametrize(
    "action",
    [
        True,
        np.bool_(True),
        5.0,
        np.float64(5.0),
        "5",
        np.array([5]),
        None,
        5 + 0j,
        np.ma.masked_array(5, mask=False),
        10**400,
    ],
)
def test_discrete_env_rejects_bools_floats_and_containers(make_env, action):
    env = make_env(action_mode="manoeuvre5")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize("action", [5, np.int8(5), np.uint64(5), np.array(5), np.array(5, dtype=np.int16)])
def test_discrete_env_takes_integers_as_gymnasiums_discrete_does(make_env, action):
    env = make_env(action_mode="manoeuvre5")
    env.reset(seed=0)
    # Gymnasium's Discrete.contains takes these too, except uint64 (which it cannot cast to int64
    # safely); an in-range integer is an integer whatever its dtype.
    assert env.action_space.contains(action) or isinstance(action, np.uint64)
    env.step(action)
    np.testing.assert_array_equal(env.sim.duty[0], np.full(2, env.robot.manoeuvres.cruise_duty))


# ---------------------------------------------------------------------------- reset options
@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"lateral_offset": 10**400}, "lateral_offset=1000000"),
        (5, "options=5"),
        (["progress"], "['progress']"),
        ({"progress"}, "{'progress'}"),
        ({1: 0.0, "x": 0.0}, "'x', 1"),
        ([], "options=[]"),
        ({"lateral_offset": 1e300}, "1e+300"),
        ({"lateral_offset": 1.01}, "1.01"),
        ({"lateral_offset": True}, "True"),
        ({"progress": 60.0}, "progress=60.0"),
        ({"progress": -0.1}, "progress=-0.1"),
        ({"progress": math.nan}, "nan"),
        ({"heading_offset": 4.0}, "heading_offset=4.0"),
        ({"heading_offset": "0.1"}, "'0.1'"),
    ],
)
def test_invalid_reset_options_name_the_value_and_the_range(make_env, options, named):
    env = make_env(route="route1")  # 60 m long
    with pytest.raises(ValueError) as info:
        env.reset(seed=0, options=options)
    assert type(info.value) is ValueError
    assert named in str(info.value)
    assert "expected" in str(info.value)


def test_reset_options_at_their_bounds_are_accepted(make_env):
    env = make_env(route="route1")
    _, info = env.reset(seed=0, options={"lateral_offset": -1.0, "heading_offset": -math.pi, "progress": 0})
    assert info["lateral_error"] == pytest.approx(-1.0, abs=1e-9)
    assert env.sim.pose[0, 2] == pytest.approx(math.radians(90.0) - math.pi, abs=1e-12)
    # numpy scalars are real numbers too (the array, 0.2 m ahead, is placed 59.5 m along the route)
    _, info = env.reset(seed=0, options={"progress": np.float32(59.5), "lateral_offset": np.int64(1)})
    assert 59.0 < info["progress"] < 60.0


def test_vector_reset_rejects_options_that_are_not_a_dict():
    envs = LineFollowVectorEnv(2)
    for options in (5, [], ["progress"], {1: 0.0}):
        with pytest.raises(ValueError, match="option"):
            envs.reset(seed=0, options=options)
    with pytest.raises(ValueError, match="lateral_offset=2"):
        envs.reset(seed=0, options={"lateral_offset": 2})


# ---------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: RobotParams(wheel_radius_m=True), "robot.wheel_radius_m=True"),
        (lambda: RobotParams(track_width_m=2**1024), "robot.track_width_m=1797693"),
        (lambda: RobotParams(track_width_m=5e-324), "robot.track_width_m=5e-324"),
        (lambda: RobotParams(wheel_radius_m=5e-324), "robot.wheel_radius_m=5e-324"),
        (lambda: RobotParams(wheel_radius_m=4), "robot.wheel_radius_m=4"),
        (lambda: EpisodeParams(time_limit_factor=1e300), "episode.time_limit_factor=1e+300"),
        (lambda: EpisodeParams(off_route_penalty=True), "episode.off_route_penalty=True"),
        (lambda: MotorParams(gain_rad_s_per_duty=1.7976931348623157e308), "motor.gain_rad_s_per_duty=1.797"),
        (lambda: MotorParams(time_constants_s=(0.1, 0.03, True)), "motor.time_constants_s[2]=True"),
        (lambda: MotorParams(time_constants_s=[0.1, 0.03, 0.01]), "motor.time_constants_s=[0.1"),
        (lambda: MotorParams(dead_band=False), "motor.dead_band=False"),
        (lambda: MotorParams(saturation=True), "motor.saturation=True"),
        (lambda: SensorParams(count=8.0), "sensors.count=8.0"),
        (lambda: SensorParams(count=np.int64(9)), "sensors.count=np.int64(9)"),
        (lambda: SensorParams(pitch_m=1e-193), "sensors.pitch_m=1e-193"),
        (lambda: SensorParams(noise_std=True), "sensors.noise_std=True"),
        (lambda: ManoeuvreTable(cruise_duty=True), "manoeuvres.cruise_duty=True"),
        (lambda: ManoeuvreTable(deltas_3=(0.1, 0.2, "0.3")), "manoeuvres.deltas_3[2]='0.3'"),
        (lambda: DomainRandomization(start_lateral_m=True), "randomize.start_lateral_m=True"),
        (lambda: DomainRandomization(start_heading_rad=10.0), "randomize.start_heading_rad=10.0"),
        (lambda: RobotParams(motor="fast"), "robot.motor='fast'"),
        (lambda: RobotParams.from_dict({"motor": 5}), "robot.motor=5"),
    ],
)
def test_out_of_range_parameters_raise_parameter_error_naming_field_value_and_range(build, field):
    with pytest.raises(ParameterError) as info:
        build()
    message = str(info.value)
    assert message.startswith(field), message
    assert "expected" in message
    assert len(message) < 400  # a 2**1024 or a long tuple is cut, not printed in full


def test_the_top_wheel_speed_bounds_radius_and_motor_together():
    RobotParams(wheel_radius_m=0.5)  # 0.5 m x 20 rad/s per duty = 10 m/s: the bound itself
    with pytest.raises(ParameterError, match=r"robot.wheel_radius_m=0.5 .* top wheel speed .* it is 12.5 m/s"):
        RobotParams(wheel_radius_m=0.5, motor=MotorParams(gain_rad_s_per_duty=25.0))
    with pytest.raises(ParameterError, match=r"manoeuvres.cruise_duty=.* cruise speed .* at least 0.01 m/s"):
        RobotParams(wheel_radius_m=0.005, motor=MotorParams(gain_rad_s_per_duty=0.1))


def test_the_smallest_accepted_track_width_stays_finite(make_env):
    # track_width_m=5e-324 gave -inf/NaN on the first step; the smallest accepted (2 cm) with the
    # fastest wheels spins fast but stays finite.
    robot = RobotParams(
        track_width_m=0.02,
        wheel_radius_m=0.1,
        motor=MotorParams(gain_rad_s_per_duty=100.0),
        manoeuvres=ManoeuvreTable(cruise_duty=0.01, deltas_3=(0.5, 0.8, 0.99), deltas_5=(0.1, 0.2, 0.3, 0.5, 0.99)),
    )
    env = make_env(action_mode="pwm", robot=robot)
    env.reset(seed=0)
    for _ in range(50):
        _, reward, terminated, truncated, info = env.step([1.0, -1.0])
        assert math.isfinite(reward)
        assert all(math.isfinite(v) for v in info.values() if isinstance(v, float))
        if terminated or truncated:
            break
    assert abs(info["omega"]) > 100.0  # it did spin: 2 x 10 m/s across 2 cm


def test_random_route_with_a_bad_robot_or_config_is_a_parameter_error():
    with pytest.raises(ParameterError, match=r"sensors\.pitch_m=1e-193"):
        LineFollowEnv(route="random", robot=RobotParams(sensors=SensorParams(pitch_m=1e-193)))
    with pytest.raises(ParameterError, match="samples"):
        random_route(np.random.default_rng(0), RouteGeneratorConfig(total_length_m=(1e4, 2e4)))
    with pytest.raises(ParameterError, match=r"route_config.max_attempts=True"):
        random_route(np.random.default_rng(0), RouteGeneratorConfig(max_attempts=True))
    with pytest.raises(ParameterError, match=r"route_config.arc_angle_deg=\(20, 'x'\)"):
        random_route(np.random.default_rng(0), RouteGeneratorConfig(arc_angle_deg=(20, "x")))


def test_the_fastest_accepted_robot_gets_random_routes_within_the_sample_bound():
    # wheel_radius_m=4 once made the generator run 55 s on an 11 km route; the fastest accepted
    # cruise (0.25 m wheels, 4.8 m/s) gives routes of at most 150 s of cruise, ~730 m.
    fast = dataclasses.replace(default_robot(), wheel_radius_m=0.25)
    scenario = random_route(np.random.default_rng(0), robot=fast)
    config = RouteGeneratorConfig().resolve(fast)
    assert config.total_length_m[0] <= scenario.route.total_length_m <= config.total_length_m[1] <= 150 * 4.85


def test_shipped_robot_scenarios_and_hyperparameters_are_inside_the_ranges():
    robot = default_robot()
    assert robot.cruise_speed_m_s == pytest.approx(0.9697, abs=1e-4)
    for path in sorted(ROUTES_DIR.glob("*.xml")):
        load_scenario(path)
    names = sorted(p.stem for p in HYPERPARAMS_DIR.glob("*.toml"))
    assert len(names) == 16
    for name in names:
        config = load_config(name)
        config.episode_params  # noqa: B018 - constructing is the check
        DomainRandomization.coerce(config.randomize or None)
        config.generator_config.resolve(robot)


# ---------------------------------------------------------------------------- backends
def test_backend_is_chosen_on_gym_make_and_make_vec():
    env = gym.make("LineFollow-v0", backend="numpy")
    assert env.unwrapped.sim.backend == "numpy"
    envs = gym.make_vec("LineFollowPWM-v0", num_envs=2, vectorization_mode="vector_entry_point", backend="numpy")
    assert envs.unwrapped.sim.backend == "numpy"
    expected = "numba" if linefollow_env.accelerated.AVAILABLE else "numpy"
    assert gym.make("LineFollow-v0").unwrapped.sim.backend == expected
    for bad in ("gpu", None, "NUMPY"):
        with pytest.raises(ValueError, match=r"backend=.* is invalid: expected one of \['auto', 'numpy', 'numba'\]"):
            gym.make("LineFollow-v0", backend=bad)


def test_vector_env_num_envs_must_be_a_positive_integer():
    for bad in (0, -1, 2.5, "3", True, None):
        with pytest.raises(ValueError, match=r"num_envs=.* is invalid: expected an integer >= 1"):
            LineFollowVectorEnv(bad)
    assert LineFollowVectorEnv(np.int64(2)).num_envs == 2


def test_generator_work_is_bounded_by_attempts_times_samples():
    # 0.41 m spacing (the shipped robot's clearance / 3): 1640 m is ~3980 samples, the most
    # accepted; then at most 2e7 / 3980 = 5026 attempts.
    long_routes = RouteGeneratorConfig(total_length_m=(1500.0, 1640.0))
    assert long_routes.resolve().max_attempts == 5000
    with pytest.raises(ParameterError, match=r"route_config.max_attempts=6000 .* at most 50\d\d attempts"):
        dataclasses.replace(long_routes, max_attempts=6000).resolve()
    with pytest.raises(ParameterError, match=r"needs 4\d\d\d samples: expected at most 4000"):
        RouteGeneratorConfig(total_length_m=(1500.0, 1700.0)).resolve()


def test_cases_the_long_fuzz_found():
    # An integer beyond float range in an open-ended range (progress_cap's (0, inf]) overflowed
    # later; a lead-in longer than the longest straight, or total-length bounds narrower than the
    # shortest straight, made numpy's uniform draw fail ("high - low < 0").
    with pytest.raises(ParameterError, match=r"episode.progress_cap=1000.* expected a real number in \(0, inf\]"):
        EpisodeParams(progress_cap=10**400)
    with pytest.raises(ParameterError, match=r"route_config.lead_in_m=50.0 is invalid: expected <= the longest"):
        random_route(np.random.default_rng(0), RouteGeneratorConfig(lead_in_m=50.0))
    with pytest.raises(ParameterError, match=r"route_config.total_length_m=\(60.0, 61.0\) is too narrow"):
        random_route(np.random.default_rng(0), RouteGeneratorConfig(total_length_m=(60.0, 61.0)))
