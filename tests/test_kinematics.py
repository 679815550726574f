"""Eq. (7) midpoint kinematics, alone and through the whole motor -> kinematics chain."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DT, analytic_step_response, eq7_chord_radius, fit_circle

from linefollow_env import MotorParams, StartPose
from linefollow_env.kinematics import body_rates, integrate_pose


def test_body_rates_are_mean_speed_and_ccw_yaw_rate():
    v, omega = body_rates(np.array([0.4, 1.0, -0.2]), np.array([0.6, 1.0, 0.2]), 0.4)
    np.testing.assert_allclose(v, [0.5, 1.0, 0.0])
    np.testing.assert_allclose(omega, [0.5, 0.0, 1.0])  # right wheel faster -> counter-clockwise


@pytest.mark.parametrize("theta0", [0.0, 0.3, -2.0, math.pi / 2])
def test_equal_speeds_drive_a_straight_line(theta0):
    pose = np.array([[1.0, -2.0, theta0]])
    v = 0.7
    for k in range(1, 101):
        integrate_pose(pose, np.array([v]), np.array([0.0]), DT)
        t = k * DT
        np.testing.assert_allclose(
            pose[0], [1.0 + v * t * math.cos(theta0), -2.0 + v * t * math.sin(theta0), theta0], atol=1e-12
        )


def test_constant_rates_put_every_point_on_eq7s_circle():
    """Eq. (7) moves along a chord of length dt v at the mid heading: every point lies on a circle
    of radius rho = dt v / (2 sin(dt omega / 2)) centred rho to the left of the start pose."""
    v = np.array([0.6, 0.6, 1.5, 0.3])
    omega = np.array([0.5, -0.5, 3.0, -7.0])
    theta0 = np.array([0.0, 1.0, -2.5, 0.2])
    pose = np.column_stack([np.array([0.0, 3.0, -1.0, 0.5]), np.array([0.0, -4.0, 2.0, 0.1]), theta0])
    start = pose.copy()
    rho = np.array([eq7_chord_radius(vi, wi, DT) for vi, wi in zip(v, omega, strict=True)])
    centre = start[:, :2] + rho[:, None] * np.column_stack([-np.sin(theta0), np.cos(theta0)])
    # rho differs measurably from the continuous-time v / omega.
    assert np.all(np.abs(rho - v / omega) > 1e-7)
    for k in range(1, 400):
        integrate_pose(pose, v, omega, DT)
        np.testing.assert_allclose(np.hypot(*(pose[:, :2] - centre).T), np.abs(rho), rtol=0, atol=1e-9)
        np.testing.assert_allclose(pose[:, 2], theta0 + k * DT * omega, rtol=0, atol=1e-12)
    # Closed-form point k: centre + rho (sin(theta_k), -cos(theta_k)).
    theta_k = theta0 + 399 * DT * omega
    expected = centre + rho[:, None] * np.column_stack([np.sin(theta_k), -np.cos(theta_k)])
    np.testing.assert_allclose(pose[:, :2], expected, atol=1e-9)


def test_heading_is_left_unwrapped():
    pose = np.zeros((1, 3))
    for _ in range(500):
        integrate_pose(pose, np.array([0.5]), np.array([2.0]), DT)
    assert pose[0, 2] == pytest.approx(500 * DT * 2.0, abs=1e-12)
    assert pose[0, 2] > 2 * math.pi


# ------------------------------------------------------------------ through the full chain
def test_chain_equal_duties_converge_to_r_k_u(make_sim, robot):
    u = 0.5
    sim = make_sim(StartPose(progress_m=1.0, pivot="axle"), initial_duty=0.0)
    xs = [sim.pose[0, 0]]
    for _ in range(300):
        sim.step(np.array([[u, u]]))
        xs.append(sim.pose[0, 0])
        assert sim.pose[0, 1] == 0.0 and sim.pose[0, 2] == 0.0
    xs = np.array(xs)
    r, k = robot.wheel_radius_m, robot.motor.gain_rad_s_per_duty
    # After the transient (6 s >> 0.1 s) every step covers dt r K u.
    np.testing.assert_allclose(np.diff(xs)[-50:], DT * r * k * u, rtol=0, atol=1e-12)
    # During the transient: x_k = x_0 + dt r sum_{j<=k} y(j dt), y the analytic step response.
    y = analytic_step_response(np.arange(1, 301) * DT, k * u, robot.motor.time_constants_s)
    np.testing.assert_allclose(xs[1:] - xs[0], DT * r * np.cumsum(y), rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.distance_m[0], xs[-1] - xs[0], rtol=1e-12)


@pytest.mark.parametrize(
    ("duties", "scales"),
    [((0.4, 0.6), (1.0, 1.0)), ((0.7, 0.5), (1.0, 1.0)), ((0.5, 0.5), (0.9, 1.0))],
)
def test_chain_constant_difference_converges_to_eq7_circle(make_sim, robot, duties, scales):
    motor = MotorParams(
        gain_rad_s_per_duty=robot.motor.gain_rad_s_per_duty,
        time_constants_s=robot.motor.time_constants_s,
        gain_left_scale=scales[0],
        gain_right_scale=scales[1],
    )
    params = robot.with_changes(motor=motor)
    sim = make_sim(StartPose(progress_m=1.0, pivot="axle"), robot_params=params, initial_duty=0.0)
    poses = []
    for _ in range(700):
        sim.step(np.array([duties]))
        poses.append(sim.pose[0].copy())
    poses = np.array(poses)[300:]  # 6 s of transient discarded
    r, k, d = robot.wheel_radius_m, robot.motor.gain_rad_s_per_duty, robot.track_width_m
    v_l, v_r = r * k * scales[0] * duties[0], r * k * scales[1] * duties[1]
    v, omega = (v_l + v_r) / 2, (v_r - v_l) / d
    rho_signed = eq7_chord_radius(v, omega, DT)
    rho = abs(rho_signed)
    cx, cy, radius = fit_circle(poses[:, :2])
    assert radius == pytest.approx(rho, abs=1e-9)
    # Eq. (7)'s closed form: the fixed centre is rho to the left of every pose (x_k, y_k, theta_k).
    # (Integrating with the heading at the step's start would give the same radius, rotated.)
    theta = poses[:, 2]
    np.testing.assert_allclose(poses[:, 0] - rho_signed * np.sin(theta), cx, rtol=0, atol=1e-9)
    np.testing.assert_allclose(poses[:, 1] + rho_signed * np.cos(theta), cy, rtol=0, atol=1e-9)
    assert abs(radius - abs(v / omega)) > 1e-7  # not the continuous-time circle
    np.testing.assert_allclose(np.diff(poses[:, 2]), DT * omega, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(*np.diff(poses[:, :2], axis=0).T), DT * v, rtol=0, atol=1e-12)
