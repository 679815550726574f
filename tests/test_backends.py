"""The optional numba kernel against the numpy reference path: the same trajectories."""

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


def run(backend, route, steps, levels=5, noise=0.0, pwm_seed=None, robot=None, episode=None):
    robot = robot or default_robot()
    scenario = resolve_scenario(route)
    sim = BatchSimulator([scenario.route] * 3, robot, 3, [scenario.floor] * 3, backend=backend, episode=episode)
    assert sim.backend == backend
    for i in range(3):
        sim.set_variation(i, gain_scale=(1.0, 1.0 + 0.02 * i), noise_std=noise, floor=Floor())
    sim.rng = np.random.default_rng(0)
    sim.reset(np.arange(3), scenario.start)
    if pwm_seed is None:
        policy = BatchManoeuvreController(3, levels, manoeuvre_duties(robot.manoeuvres, levels))
    else:
        rng = np.random.default_rng(pwm_seed)

        def policy(reading):
            return rng.uniform(-1, 1, size=(3, 2))

    trace = []

    def keep(out):
        trace.append((sim.pose.copy(), sim.reading.copy(), out["reward"], out["terminated"], out["truncated"]))

    drive(sim, policy, max_steps=steps, on_step=keep)
    assert len(trace) == steps, "no episode may end early: the traces compare every step"
    return trace, [sim.episode_metrics(i) for i in range(3)]


@pytest.mark.parametrize("route", ["route1", "route2", "route3", "route4"])
def test_numba_kernel_matches_numpy_path(route):
    reference, reference_metrics = run("numpy", route, 1500)
    fast, fast_metrics = run("numba", route, 1500)
    for (pose_a, reading_a, *flags_a), (pose_b, reading_b, *flags_b) in zip(reference, fast, strict=True):
        np.testing.assert_allclose(pose_b, pose_a, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(reading_b, reading_a)
        for a, b in zip(flags_a, flags_b, strict=True):
            np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9)
    for a, b in zip(reference_metrics, fast_metrics, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_allclose(b[key], a[key], rtol=1e-9, atol=1e-12, err_msg=key)


def test_numba_kernel_matches_with_noise_and_random_pwm():
    reference, _ = run("numpy", "route4", 400, noise=0.3, pwm_seed=3)
    fast, _ = run("numba", "route4", 400, noise=0.3, pwm_seed=3)
    for (pose_a, reading_a, *_), (pose_b, reading_b, *_) in zip(reference, fast, strict=True):
        np.testing.assert_allclose(pose_b, pose_a, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(reading_b, reading_a)


def test_numba_kernel_matches_with_speed_tracking_and_comfort_rewards():
    """The two reward terms (0 by default) in both paths: random duties make both terms vary."""
    episode = EpisodeParams(speed_tracking_weight=1.5, comfort_weight=0.7)
    reference, _ = run("numpy", "route3", 300, pwm_seed=5, episode=episode)
    fast, _ = run("numba", "route3", 300, pwm_seed=5, episode=episode)
    plain, _ = run("numpy", "route3", 300, pwm_seed=5)
    for (_, _, reward_a, *_), (_, _, reward_b, *_), (_, _, reward_0, *_) in zip(reference, fast, plain, strict=True):
        np.testing.assert_allclose(reward_b, reward_a, rtol=1e-12, atol=1e-12)
        assert np.all(reward_a < reward_0 + 1e-12)  # both terms only ever subtract
    assert any(np.any(a[2] < p[2] - 0.1) for a, p in zip(reference, plain, strict=True))


def test_numba_kernel_matches_with_dead_band_and_saturation():
    base = default_robot()
    motor = dataclasses.replace(base.motor, dead_band=0.08, saturation=0.9, gain_left_scale=0.97)
    robot = dataclasses.replace(base, motor=motor)
    reference, _ = run("numpy", "route1", 300, pwm_seed=4, robot=robot)
    fast, _ = run("numba", "route1", 300, pwm_seed=4, robot=robot)
    for (pose_a, *_), (pose_b, *_) in zip(reference, fast, strict=True):
        np.testing.assert_allclose(pose_b, pose_a, rtol=0, atol=1e-9)


def test_unknown_backend_is_rejected():
    scenario = resolve_scenario("route1")
    with pytest.raises(ValueError, match="backend='gpu'"):
        BatchSimulator(scenario.route, default_robot(), backend="gpu")


def test_parallel_kernel_matches_numpy_path_for_many_robots():
    from linefollow_env import accelerated

    n = accelerated.PARALLEL_MIN_ROBOTS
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
    np.testing.assert_allclose(sims["numba"].pose, sims["numpy"].pose, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(sims["numba"].reading, sims["numpy"].reading)
    assert np.ptp(sims["numpy"].pose[:, 0]) > 0.01, "the robots must differ for the test to mean anything"
