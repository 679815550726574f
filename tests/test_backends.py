"""The optional numba kernel against the numpy reference path: the same trajectories, to the bit.

Every comparison is exact (``assert_array_equal`` on the whole packed state: poses, speeds,
progress, errors, running metrics, counters, rewards and flags): the two paths evaluate the same
IEEE operations in the same order, arcs' angles included (linefollow_env/angles.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from linefollow_env import BatchSimulator, default_robot
from linefollow_env.controller import BatchManoeuvreController, drive, manoeuvre_duties
from linefollow_env.floor import Floor
from linefollow_env.parameters import EpisodeParams
from linefollow_env.scenario import resolve_scenario

pytest.importorskip("numba")


def run(
    backend,
    route,
    steps,
    levels=5,
    noise=0.0,
    pwm_seed=None,
    robot=None,
    episode=None,
    duty_range=(-1, 1),
    duty_scale=1.0,
):
    robot = robot or default_robot()
    scenario = resolve_scenario(route)
    sim = BatchSimulator([scenario.route] * 3, robot, 3, [scenario.floor] * 3, backend=backend, episode=episode)
    assert sim.backend == backend
    for i in range(3):
        sim.set_variation(i, gain_scale=(1.0, 1.0 + 0.02 * i), noise_std=noise, floor=Floor())
    sim.rng = np.random.default_rng(0)
    sim.reset(np.arange(3), scenario.start)
    if pwm_seed is None:
        controller = BatchManoeuvreController(3, levels, manoeuvre_duties(robot.manoeuvres, levels))

        def policy(reading):
            return controller(reading) * duty_scale
    else:
        rng = np.random.default_rng(pwm_seed)

        def policy(reading):
            return rng.uniform(*duty_range, size=(3, 2))

    trace = []

    def keep(out):
        trace.append(
            (
                sim.float_state.copy(),
                sim.int_state.copy(),
                sim.motor_state.copy(),
                out["reward"],
                out["terminated"],
                out["truncated"],
            )
        )

    drive(sim, policy, max_steps=steps, on_step=keep)
    assert len(trace) == steps, "no episode may end early: the traces compare every step"
    return trace, [sim.episode_metrics(i) for i in range(3)]


def assert_identical(reference, fast):
    for step, (a, b) in enumerate(zip(reference, fast, strict=True)):
        for part_a, part_b in zip(a, b, strict=True):
            np.testing.assert_array_equal(part_b, part_a, err_msg=f"step {step}")


@pytest.mark.parametrize("levels", [3, 5])
@pytest.mark.parametrize("route", ["route1", "route2", "route3", "route4"])
def test_numba_kernel_matches_numpy_path_bit_for_bit(route, levels):
    reference, reference_metrics = run("numpy", route, 1800, levels=levels)
    fast, fast_metrics = run("numba", route, 1800, levels=levels)
    assert_identical(reference, fast)
    for a, b in zip(reference_metrics, fast_metrics, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)


def test_numba_kernel_matches_on_generated_routes():
    # Generated routes are mostly arcs, where the paths once differed by ~1e-14 (np.arctan2's SIMD
    # rounding against the C library's atan2).
    from linefollow_env.generator import random_route

    for seed in (0, 1, 2):
        scenario = random_route(np.random.default_rng(seed))
        traces = []
        for backend in ("numpy", "numba"):
            sim = BatchSimulator(scenario.route, default_robot(), 1, scenario.floor, backend=backend)
            sim.reset(np.arange(1), scenario.start)
            trace = []

            def keep(out, sim=sim, trace=trace):
                trace.append((sim.float_state.copy(), sim.int_state.copy(), out["reward"]))

            policy = BatchManoeuvreController(1, 5, manoeuvre_duties(default_robot().manoeuvres, 5))
            drive(sim, policy, max_steps=2500, on_step=keep)
            traces.append(trace)
        assert len(traces[0]) > 900
        assert_identical(*traces)


def test_portable_atan2_is_the_same_in_both_paths_and_within_two_ulp_of_the_c_library():
    import math

    from linefollow_env import angles, segment_search

    rng = np.random.default_rng(5)
    y, x = rng.normal(size=20_000) * 10.0 ** rng.uniform(-3, 3, 20_000), rng.normal(size=20_000)
    y[:4], x[:4] = (0.0, 1.0, -1.0, 0.0), (-2.0, 0.0, 0.0, 0.0)
    vectorised = angles.atan2(y, x)
    scalar = np.array([segment_search._atan2(a, b) for a, b in zip(y, x, strict=True)])
    np.testing.assert_array_equal(scalar, vectorised)
    reference = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    assert np.all(np.abs(vectorised - reference) <= 2 * np.spacing(np.abs(reference)) + 1e-300)


def test_numba_kernel_matches_with_noise_and_random_pwm():
    reference, _ = run("numpy", "route4", 400, noise=0.3, pwm_seed=3)
    fast, _ = run("numba", "route4", 400, noise=0.3, pwm_seed=3)
    assert_identical(reference, fast)


@pytest.mark.parametrize(
    ("episode", "route", "duty_range"),
    [
        (EpisodeParams(speed_tracking_weight=1.5, comfort_weight=0.7), "route3", (-1, 1)),
        # The 5-mode's duties x 1.4 (None: no random duties): above cruise, where the overspeed term charges.
        (EpisodeParams(overspeed_weight=2.5), "route1", None),
    ],
    ids=["speed_tracking_comfort", "overspeed"],
)
def test_numba_kernel_matches_with_speed_and_comfort_rewards(episode, route, duty_range):
    """The speed and comfort reward terms (0 by default) in both paths: random duties make them vary."""
    drive = {"pwm_seed": 5, "duty_range": duty_range} if duty_range else {"duty_scale": 1.4}
    reference, _ = run("numpy", route, 300, episode=episode, **drive)
    fast, _ = run("numba", route, 300, episode=episode, **drive)
    plain, _ = run("numpy", route, 300, **drive)
    assert_identical(reference, fast)
    reward = 3  # the reward's place in a trace entry (see run)
    for a, p in zip(reference, plain, strict=True):
        assert np.all(a[reward] < p[reward] + 1e-12)  # the terms only ever subtract
    assert any(np.any(a[reward] < p[reward] - 0.1) for a, p in zip(reference, plain, strict=True))


def test_numba_kernel_matches_with_dead_band_and_saturation():
    base = default_robot()
    motor = dataclasses.replace(base.motor, dead_band=0.08, saturation=0.9, gain_left_scale=0.97)
    robot = dataclasses.replace(base, motor=motor)
    reference, _ = run("numpy", "route1", 300, pwm_seed=4, robot=robot)
    fast, _ = run("numba", "route1", 300, pwm_seed=4, robot=robot)
    assert_identical(reference, fast)


def test_unknown_backend_is_rejected():
    scenario = resolve_scenario("route1")
    with pytest.raises(ValueError, match="backend='gpu'"):
        BatchSimulator(scenario.route, default_robot(), backend="gpu")


def test_parallel_kernel_matches_numpy_path_for_many_robots():
    from linefollow_env import threads

    n = threads.PARALLEL_MIN_ROBOTS
    robot = default_robot()
    scenario = resolve_scenario("route4")
    sims = {}
    for backend in ("numpy", "numba"):
        sim = BatchSimulator(scenario.route, robot, n, scenario.floor, backend=backend)
        gains = np.linspace(0.9, 1.1, n)
        for i in range(n):
            sim.set_variation(i, gain_scale=(1.0, float(gains[i])))
        sim.reset(np.arange(n), scenario.start)
        drive(sim, BatchManoeuvreController(n, 5, manoeuvre_duties(robot.manoeuvres, 5)), max_steps=200)
        sims[backend] = sim
    np.testing.assert_array_equal(sims["numba"].float_state, sims["numpy"].float_state)
    np.testing.assert_array_equal(sims["numba"].int_state, sims["numpy"].int_state)
    assert np.ptp(sims["numpy"].pose[:, 0]) > 0.01, "the robots must differ for the test to mean anything"


@pytest.mark.parametrize("route", ["route3", "route4"])
def test_resets_in_the_kernel_match_the_numpy_path_bit_for_bit(route):
    # Random duties: robots leave the route often and are reset (some to a start of their own,
    # as a randomised reset places them) between steps; every step's whole state is compared.
    n, steps, hold = 48, 300, 25
    robot = default_robot()
    scenario = resolve_scenario(route)
    shifted = dataclasses.replace(scenario.start, progress_m=scenario.start.progress_m + 0.3)
    duties = np.repeat(np.random.default_rng(5).uniform(-1.0, 1.0, (steps // hold, n, 2)), hold, axis=0)
    sims = {}
    for backend in ("numpy", "numba"):
        sim = BatchSimulator(scenario.route, robot, n, scenario.floor, backend=backend)
        for i in range(n):
            sim.set_variation(i, gain_scale=(1.0, 0.9 + 0.2 * i / n), noise_std=0.02 if i % 3 == 0 else 0.0)
        sim.rng = np.random.default_rng(0)
        sim.reset(np.arange(n), scenario.start, initial_duty=np.linspace(0.2, 0.6, n))
        sims[backend] = sim
    resets = 0
    for k, duty in enumerate(duties):
        states = []
        for sim in sims.values():
            out = sim.step(duty)
            ended = np.flatnonzero(out["terminated"] | out["truncated"])
            if ended.size:
                starts = [shifted if (i + k) % 2 else scenario.start for i in ended]
                sim.reset(ended, starts if k % 2 else scenario.start)
            states.append((sim.float_state.copy(), sim.int_state.copy(), sim.motor_state.copy(), sim.bits.copy()))
        resets += ended.size  # the numba sim's (the same as the numpy sim's: the states are equal)
        for reference, fast in zip(*states, strict=True):
            np.testing.assert_array_equal(fast, reference)
    assert resets >= n // 2, "robots must leave the route and be reset for the test to mean anything"


def test_episode_metrics_kernel_matches_the_numpy_formulas_bit_for_bit():
    # Robots part-way, off route, completed, and one with no step yet (the means divide by one).
    n = 64
    robot = default_robot()
    scenario = resolve_scenario("route2")
    sim = BatchSimulator(scenario.route, robot, n, scenario.floor, backend="numba")
    sim.reset(np.arange(n), scenario.start)
    duties = np.random.default_rng(2).uniform(-0.2, 1.0, (n, 2))
    for _ in range(80):
        sim.step(duties)
    sim.completed[::5] = 1  # as if they had reached the end (the time to complete is then finite)
    sim.reset(np.array([3]), scenario.start)  # no step taken since
    indices = np.array([0, 1, 3, 5, 10, 17, 40, 63])
    spread = sim.episode_metrics_spread(indices)
    reference = sim.episode_metrics_batch(indices)  # metrics.episode_metrics_from_totals (numpy)
    assert list(spread) == list(reference)
    others = np.setdiff1d(np.arange(n), indices)
    for key, values in reference.items():
        assert spread[key].dtype == values.dtype, key
        np.testing.assert_array_equal(spread[key][indices], values, err_msg=key)
        assert not spread[key][others].any(), key
    assert np.isnan(reference["time_to_complete_s"]).any() and np.isfinite(reference["time_to_complete_s"]).any()
    assert reference["steps"][2] == 0 and np.ptp(reference["lateral_rmse_m"]) > 0


def single_env_trace(backend, action_mode, **kwargs):
    """Every step's outputs of a single env driven by seeded random actions through episode ends,
    a pickle round trip midway (the env's compiled-entry plan is rebuilt, not pickled)."""
    import pickle

    from linefollow_env import LineFollowEnv

    # Many episodes, each long enough to leave the first piece (random routes all begin alike).
    short = {"time_limit_factor": 0.01, "time_limit_margin_s": 4.0, "line_lost_timeout_s": 1.0}
    env = LineFollowEnv(action_mode=action_mode, backend=backend, episode=short, **kwargs)
    assert env.sim.backend == backend
    env.action_space.seed(1)
    actions = [env.action_space.sample() for _ in range(2000)]
    trace = [env.reset(seed=2)]
    for k, action in enumerate(actions):
        if k == 1000:
            env = pickle.loads(pickle.dumps(env))
        observation, reward, terminated, truncated, info = env.step(action)
        trace.append((observation, reward, terminated, truncated, info))
        if terminated or truncated:
            trace.append(env.reset())
    return trace


@pytest.mark.parametrize(
    ("action_mode", "kwargs"),
    [
        ("manoeuvre3", {"route": "route2"}),
        ("pwm", {"route": "route4", "randomize": {"sensor_noise_std_max": 0.3, "motor_gain_spread": 0.05}}),
        ("steer", {"route": "random", "route_config": "competition"}),
    ],
)
def test_single_env_steps_alike_on_both_backends(action_mode, kwargs):
    """The single env's kernel step (BatchSimulator.step_one: the compiled entry with arguments made
    once) against the numpy path, to the bit: sensor noise, routes changed at reset (random
    routes, with gaps), pickling."""
    reference, fast = single_env_trace("numpy", action_mode, **kwargs), single_env_trace("numba", action_mode, **kwargs)
    assert sum(len(entry) == 2 for entry in reference) > 5, "several episodes: resets and route changes count"
    assert len(fast) == len(reference)
    for step, (a, b) in enumerate(zip(reference, fast, strict=True)):
        assert repr(b) == repr(a), f"step {step}"


def test_noise_is_drawn_only_while_some_robot_has_it():
    """``noisy_robots`` follows set_variation (the column's one writer: the view is read-only), so a
    step draws noise exactly while some robot has it: switched on, the readings are noisy; switched
    off again, the generator is left alone (the next draw equals a fresh generator's)."""
    scenario = resolve_scenario("route1")
    sim = BatchSimulator(scenario.route, default_robot(), 4, scenario.floor, backend="numba")
    assert sim.noisy_robots == 0
    with pytest.raises(ValueError, match="read-only"):
        sim.noise_std[0] = 0.5
    sim.set_variation(2, noise_std=0.6)
    sim.set_variation(2, noise_std=0.4)
    sim.set_variation(3, noise_std=0.6)
    assert sim.noisy_robots == 2 and sim.noise_std.tolist() == [0.0, 0.0, 0.4, 0.6]
    sim.rng = np.random.default_rng(3)
    sim.reset(np.arange(4), scenario.start)
    duties = np.full((4, 2), default_robot().manoeuvres.cruise_duty)
    readings = set()
    for _ in range(20):
        sim.step(duties)
        readings.add(tuple(sim.reading.tolist()))
    assert len(readings) > 1  # brightness noise of 0.4-0.6 flips sensors of robots 2 and 3
    for i in (2, 3):
        sim.set_variation(i, noise_std=0.0)
    assert sim.noisy_robots == 0
    sim.rng = np.random.default_rng(3)
    sim.step(duties)
    assert sim.rng.standard_normal() == np.random.default_rng(3).standard_normal()


def test_kernel_angle_modulo_is_pythons_to_the_bit():
    import math

    from linefollow_env import segment_search

    rng = np.random.default_rng(9)
    two_pi = 2.0 * math.pi
    special = [0.0, -0.0, two_pi, np.nextafter(two_pi, 0.0), np.nextafter(0.0, 1.0), -1e-300, -two_pi, 7.0, -7.0]
    angles = np.concatenate([special, rng.uniform(-20.0, 20.0, 5000), rng.normal(size=500) * 1e4])
    for angle in angles.tolist():
        got, expected = segment_search._mod_two_pi(angle), angle % two_pi
        assert got == expected and math.copysign(1.0, got) == math.copysign(1.0, expected), angle
