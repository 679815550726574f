"""The third-order motor model: DC gain, exact step response, ZOH discretisation, options."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from conftest import DT, analytic_step_response

from linefollow_env.motor import DiscreteMotor, continuous_state_space, expm, wheel_speeds_rad_s, zoh_discretise
from linefollow_env.parameters import MotorParams, ParameterError

DEFAULT_TAUS = (0.10, 0.03, 0.01)


def run_constant(motor: DiscreteMotor, duty_lr: tuple[float, float], steps: int, state=None) -> np.ndarray:
    """Wheel speeds (steps + 1, 2) from rest (or ``state``) under a constant duty pair."""
    state = np.zeros((1, 2, 3)) if state is None else state
    duty = np.array([duty_lr], dtype=float)
    speeds = [wheel_speeds_rad_s(state)[0].copy()]
    for _ in range(steps):
        state = motor.step(state, duty)
        speeds.append(wheel_speeds_rad_s(state)[0].copy())
    return np.array(speeds)


# ------------------------------------------------------------------ DC gain
@pytest.mark.parametrize("duty", [0.6, -0.35, 1.0, 0.01])
def test_dc_gain_is_k(duty):
    motor = DiscreteMotor.from_params(MotorParams(), DT)
    speeds = run_constant(motor, (duty, duty), 800)  # 16 s >> 0.1 s slowest time constant
    np.testing.assert_allclose(speeds[-1], [20.0 * duty, 20.0 * duty], rtol=1e-12, atol=1e-12)


def test_per_wheel_gains_follow_scales():
    params = MotorParams(gain_rad_s_per_duty=15.0, gain_left_scale=0.9, gain_right_scale=1.2)
    motor = DiscreteMotor.from_params(params, DT)
    speeds = run_constant(motor, (0.5, 0.5), 800)
    np.testing.assert_allclose(speeds[-1], [15.0 * 0.9 * 0.5, 15.0 * 1.2 * 0.5], rtol=1e-12)


def test_steady_state_is_a_fixed_point_of_step():
    params = MotorParams(gain_left_scale=0.8, gain_right_scale=1.1)
    motor = DiscreteMotor.from_params(params, DT)
    duty = np.array([[0.3, -0.7], [0.6, 0.6]])
    state = motor.steady_state(duty)
    np.testing.assert_allclose(state[..., 2], 20.0 * duty * np.array([0.8, 1.1]), rtol=1e-14)
    np.testing.assert_allclose(motor.step(state, duty), state, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ step response
@pytest.mark.parametrize(
    ("gain", "taus", "dt"),
    [(20.0, DEFAULT_TAUS, DT), (7.5, (0.2, 0.05, 0.007), 0.01), (20.0, (0.01, 0.10, 0.03), 0.05)],
)
def test_step_response_matches_partial_fractions(gain, taus, dt):
    motor = DiscreteMotor.from_params(MotorParams(gain_rad_s_per_duty=gain, time_constants_s=taus), dt)
    speeds = run_constant(motor, (1.0, 1.0), 150)[:, 0]
    expected = analytic_step_response(np.arange(151) * dt, gain, taus)
    np.testing.assert_allclose(speeds, expected, rtol=0, atol=1e-9)


def test_step_response_scales_with_duty_and_wheel():
    motor = DiscreteMotor.from_params(MotorParams(gain_right_scale=0.5), DT)
    speeds = run_constant(motor, (0.4, -0.8), 60)
    t = np.arange(61) * DT
    np.testing.assert_allclose(speeds[:, 0], 0.4 * analytic_step_response(t, 20.0, DEFAULT_TAUS), atol=1e-9)
    np.testing.assert_allclose(speeds[:, 1], -0.8 * analytic_step_response(t, 10.0, DEFAULT_TAUS), atol=1e-9)


def test_first_sample_rises_like_a_third_order_system():
    t1, t2, t3 = DEFAULT_TAUS
    motor = DiscreteMotor.from_params(MotorParams(), DT)
    speeds = run_constant(motor, (1.0, 1.0), 2)[:, 0]
    assert speeds[0] == 0.0
    y1 = speeds[1] / 20.0
    # Leading Taylor term of a third-order lag: t^3 / (6 t1 t2 t3). At dt = 2 tau_e it is only
    # an order-of-magnitude guide, hence the loose factor.
    taylor = DT**3 / (6.0 * t1 * t2 * t3)
    assert 0.25 * taylor < y1 < 1.0 * taylor
    # The second-order model without the fastest pole (written out by hand) rises far faster.
    second_order = 1.0 - (t1 * math.exp(-DT / t1) - t2 * math.exp(-DT / t2)) / (t1 - t2)
    assert second_order > 2.0 * y1
    assert abs(second_order - y1) > 0.02


def test_step_with_out_aliasing_the_state_is_correct():
    # The simulator steps in place (out=state); the result must match a fresh computation.
    motor = DiscreteMotor.from_params(MotorParams(gain_left_scale=0.7), DT)
    rng = np.random.default_rng(1)
    state = rng.normal(size=(5, 2, 3))
    duty = rng.uniform(-1, 1, size=(5, 2))
    fresh = motor.step(state.copy(), duty)
    in_place = state.copy()
    returned = motor.step(in_place, duty, out=in_place)
    assert returned is in_place
    np.testing.assert_allclose(in_place, fresh, rtol=1e-15, atol=1e-15)
    # And independently: one step from a state x is Ad x + Bd K u.
    a, b = continuous_state_space(DEFAULT_TAUS)
    ad, bd = scipy.signal.cont2discrete((a, b[:, None], np.eye(3), np.zeros((3, 1))), DT, method="zoh")[:2]
    gains = np.array([20.0 * 0.7, 20.0])
    expected = state @ ad.T + (duty * gains)[..., None] * bd[:, 0]
    np.testing.assert_allclose(fresh, expected, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ discretisation
@pytest.mark.parametrize("dt", [0.001, 0.02, 0.1, 1.0])
@pytest.mark.parametrize("taus", [DEFAULT_TAUS, (0.5, 0.2, 0.004)])
def test_zoh_matches_scipy_cont2discrete(taus, dt):
    a, b = continuous_state_space(taus)
    ad, bd = zoh_discretise(a, b, dt)
    sad, sbd, *_ = scipy.signal.cont2discrete((a, b[:, None], np.eye(3), np.zeros((3, 1))), dt, method="zoh")
    np.testing.assert_allclose(ad, sad, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(bd, sbd[:, 0], rtol=1e-11, atol=1e-13)


def test_continuous_model_is_the_cascade_transfer_function():
    # C (sI - A)^-1 B at a few complex frequencies equals 1 / prod(tau s + 1).
    a, b = continuous_state_space(DEFAULT_TAUS)
    c = np.array([0.0, 0.0, 1.0])
    for s in (0.0, 1j, 3.0 + 7j, 50j):
        value = c @ np.linalg.solve(s * np.eye(3) - a, b)
        expected = 1.0 / np.prod([tau * s + 1.0 for tau in DEFAULT_TAUS])
        assert abs(value - expected) < 1e-12 * max(1.0, abs(expected))


@pytest.mark.parametrize("scale", [0.01, 0.3, 1.0, 5.0, 40.0])
def test_expm_matches_scipy(scale):
    rng = np.random.default_rng(int(scale * 100))
    for size in (2, 3, 4):
        matrix = rng.normal(size=(size, size)) * scale
        expected = scipy.linalg.expm(matrix)
        np.testing.assert_allclose(expm(matrix), expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("dt", [0.02, 0.5, 3.0])
def test_expm_matches_scipy_on_the_motor_matrix(dt):
    a, _ = continuous_state_space(DEFAULT_TAUS)
    np.testing.assert_allclose(expm(a * dt), scipy.linalg.expm(a * dt), rtol=1e-10, atol=1e-14)


def test_all_three_poles_matter_at_20_ms(robot):
    taus = robot.motor.time_constants_s
    assert len(set(taus)) == 3
    for tau in taus:
        assert math.exp(-DT / tau) > 0.1, f"the pole at tau={tau} s is negligible at dt={DT}"
    motor = DiscreteMotor.from_params(robot.motor, DT)
    eigenvalues = np.sort(np.linalg.eigvals(motor.transition).real)
    np.testing.assert_allclose(eigenvalues, np.sort(np.exp(-DT / np.array(taus))), rtol=1e-12)


# ------------------------------------------------------------------ dead band and saturation
def test_options_are_off_by_default(robot):
    params = MotorParams()
    assert params.dead_band == 0.0
    assert params.saturation is None
    assert robot.motor.dead_band == 0.0
    assert robot.motor.saturation is None
    motor = DiscreteMotor.from_params(params, DT)
    np.testing.assert_array_equal(motor.effective_duty(np.array([[0.001, -1.0]])), [[0.001, -1.0]])
    speeds = run_constant(motor, (0.001, -1.0), 800)
    np.testing.assert_allclose(speeds[-1], [0.02, -20.0], rtol=1e-12)


def test_dead_band_gives_zero_speed_below_it():
    motor = DiscreteMotor.from_params(MotorParams(dead_band=0.1), DT)
    speeds = run_constant(motor, (0.05, -0.099), 300)
    np.testing.assert_array_equal(speeds, 0.0)
    speeds = run_constant(motor, (0.15, -0.5), 800)
    np.testing.assert_allclose(speeds[-1], [20.0 * 0.15, -20.0 * 0.5], rtol=1e-12)


def test_dead_band_stops_a_moving_wheel():
    motor = DiscreteMotor.from_params(MotorParams(dead_band=0.2), DT)
    moving = motor.steady_state(np.array([[0.5, 0.5]]))
    speeds = run_constant(motor, (0.1, 0.1), 800, state=moving)
    np.testing.assert_allclose(speeds[-1], [0.0, 0.0], atol=1e-12)


def test_saturation_limits_the_effective_duty():
    motor = DiscreteMotor.from_params(MotorParams(saturation=0.5), DT)
    speeds = run_constant(motor, (0.8, -0.9), 800)
    np.testing.assert_allclose(speeds[-1], [10.0, -10.0], rtol=1e-12)
    speeds = run_constant(motor, (0.3, -0.3), 800)
    np.testing.assert_allclose(speeds[-1], [6.0, -6.0], rtol=1e-12)


@pytest.mark.parametrize(
    "changes",
    [
        {"dead_band": -0.1},
        {"dead_band": 1.0},
        {"saturation": 0.0},
        {"saturation": 1.5},
        {"time_constants_s": (0.1, 0.03)},
        {"time_constants_s": (0.1, -0.03, 0.01)},
        {"gain_rad_s_per_duty": math.nan},
    ],
)
def test_invalid_motor_parameters_raise(changes):
    with pytest.raises(ParameterError, match=next(iter(changes))):
        MotorParams(**changes)


# ------------------------------------------------------------------ why not forward Euler
def test_forward_euler_would_not_settle_at_dt_twice_tau_e():
    """Motivation of the exact ZOH: Euler's pole for tau_e = 0.01 at dt = 0.02 is 1 - dt/tau_e = -1.

    That is on the unit circle (marginal: an undamped oscillation, never settling); for any
    dt > 2 tau_e it is outside (unstable). The exact model settles to K u.
    """
    a, b = continuous_state_space(DEFAULT_TAUS)
    euler = np.eye(3) + DT * a
    assert np.max(np.abs(np.linalg.eigvals(euler))) >= 1.0 - 1e-12
    assert np.max(np.abs(np.linalg.eigvals(np.eye(3) + 0.025 * a))) > 1.0
    z = np.zeros(3)
    outputs = []
    for _ in range(1000):
        z = euler @ z + DT * b * 20.0
        outputs.append(z[2])
    swing = np.abs(np.diff(outputs[-100:])).max()
    assert swing > 0.01 * 20.0  # still oscillating after 20 s
    exact = run_constant(DiscreteMotor.from_params(MotorParams(), DT), (1.0, 1.0), 1000)[:, 0]
    assert np.abs(np.diff(exact[-100:])).max() < 1e-12
