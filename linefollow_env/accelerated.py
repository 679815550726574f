"""Optional numba kernel of :meth:`BatchSimulator.step` (``pip install numba``; the ``[fast]`` extra).

One compiled loop over the robots does what the numpy path does in ~150 array operations:
motors, eq. (7), local projection of the axle and the eight sensors, the reading, the metrics,
the episode-end flags and the reward. It follows the numpy path's formulas operation by
operation, so the two agree to rounding (the tests bound the difference); the numpy path stays
the reference and is used whenever numba is absent or ``backend="numpy"`` is asked for.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - exercised where numba is not installed
    njit = None

AVAILABLE = njit is not None
TWO_PI = 2.0 * math.pi


def _nearest(x, y, lo, hi, s_from, s_to, kind, s0, length, px, py, tx, ty, cx, cy, radius, turn, phi0):
    """Nearest point of segments lo..hi (restricted to s in [s_from, s_to]): (distance, tau, segment)."""
    best_distance = np.inf
    best_tau = 0.0
    best_segment = lo
    for j in range(lo, hi + 1):
        start, size = s0[j], length[j]
        tau_lo = min(max(s_from - start, 0.0), size)
        tau_hi = min(max(s_to - start, 0.0), size)
        if not (s_to >= start and s_from <= start + size):
            continue
        if kind[j] == 1:
            r = radius[j]
            rx, ry = x - cx[j], y - cy[j]
            along = ((turn[j] * (math.atan2(ry, rx) - phi0[j])) % TWO_PI) * r
            if tau_lo <= along <= tau_hi:
                distance = abs(math.hypot(rx, ry) - r)
                tau = along
            else:
                lo_angle = phi0[j] + turn[j] * tau_lo / r
                hi_angle = phi0[j] + turn[j] * tau_hi / r
                d_lo = math.hypot(rx - r * math.cos(lo_angle), ry - r * math.sin(lo_angle))
                d_hi = math.hypot(rx - r * math.cos(hi_angle), ry - r * math.sin(hi_angle))
                distance = min(d_lo, d_hi)
                tau = tau_lo if d_lo <= d_hi else tau_hi
        else:
            tau = min(max((x - px[j]) * tx[j] + (y - py[j]) * ty[j], tau_lo), tau_hi)
            distance = math.hypot(x - px[j] - tau * tx[j], y - py[j] - tau * ty[j])
        if distance < best_distance:
            best_distance, best_tau, best_segment = distance, tau, j
    return best_distance, best_tau, best_segment


def _step(
    duty, motor_state, transition, input_gain, wheel_gains, gain_scale, dead_band, saturation,
    pose, wheel_speed, wheel_radius, track_width, dt,
    kind, s0, length, px, py, h0, tx, ty, cx, cy, radius, turn, phi0, window_lo, window_hi, window_m,
    segment, progress, lateral_error, heading_error, distance_travelled, reading, bits,
    sensor_lateral, sensor_offset, line_width, line_brightness, ground_brightness, threshold, bright_line, noise,
    steps, line_lost_steps, sum_lateral_sq, sum_heading_sq, max_abs_lateral, steps_within_lateral,
    steps_within_heading, steps_line_lost, sum_speed_difference_sq, manoeuvre_changes, completed_ever,
    previous_duty, route_length, max_steps, end_tolerance, off_route_lateral, line_lost_limit,
    lateral_tolerance, heading_tolerance, cruise_speed, weights,
    reward, terminated, truncated, off_route_out, completed_out, omega_out,
):
    n = pose.shape[0]
    count = sensor_lateral.shape[0]
    for i in range(n):
        changed = duty[i, 0] != previous_duty[i, 0] or duty[i, 1] != previous_duty[i, 1]
        previous_duty[i, 0] = duty[i, 0]
        previous_duty[i, 1] = duty[i, 1]
        for w in range(2):
            u = duty[i, w]
            if saturation > 0.0:
                u = min(max(u, -saturation), saturation)
            if dead_band > 0.0 and abs(u) < dead_band:
                u = 0.0
            drive = u * wheel_gains[w] * gain_scale[i, w]
            z1, z2, z3 = motor_state[i, w, 0], motor_state[i, w, 1], motor_state[i, w, 2]
            n1 = transition[0, 0] * z1 + transition[0, 1] * z2 + transition[0, 2] * z3 + input_gain[0] * drive
            n2 = transition[1, 0] * z1 + transition[1, 1] * z2 + transition[1, 2] * z3 + input_gain[1] * drive
            n3 = transition[2, 0] * z1 + transition[2, 1] * z2 + transition[2, 2] * z3 + input_gain[2] * drive
            motor_state[i, w, 0], motor_state[i, w, 1], motor_state[i, w, 2] = n1, n2, n3
            wheel_speed[i, w] = n3 * wheel_radius
        v_left, v_right = wheel_speed[i, 0], wheel_speed[i, 1]
        v = 0.5 * (v_left + v_right)
        omega = (v_right - v_left) / track_width
        mid = pose[i, 2] + 0.5 * dt * omega
        pose[i, 0] += dt * v * math.cos(mid)
        pose[i, 1] += dt * v * math.sin(mid)
        pose[i, 2] += dt * omega
        distance_travelled[i] += abs(v) * dt
        omega_out[i] = omega

        # Project the axle and read the floor near the robot's progress.
        x, y, theta = pose[i, 0], pose[i, 1], pose[i, 2]
        previous_progress = progress[i]
        s_from, s_to = previous_progress - window_m, previous_progress + window_m
        lo, hi = window_lo[segment[i]], window_hi[segment[i]]
        best_distance, tau, j = _nearest(
            x, y, lo, hi, s_from, s_to, kind, s0, length, px, py, tx, ty, cx, cy, radius, turn, phi0
        )
        is_arc = kind[j] == 1
        r = radius[j] if is_arc else 1.0
        bend = turn[j] * tau / r if is_arc else 0.0
        tangent = h0[j] + bend
        if is_arc:
            angle = phi0[j] + bend
            qx, qy = cx[j] + r * math.cos(angle), cy[j] + r * math.sin(angle)
        else:
            qx, qy = px[j] + tau * tx[j], py[j] + tau * ty[j]
        cross = math.cos(tangent) * (y - qy) - math.sin(tangent) * (x - qx)
        lateral = best_distance if cross >= 0.0 else -best_distance
        segment[i] = j
        progress[i] = s0[j] + tau
        lateral_error[i] = lateral
        heading = ((theta - tangent + math.pi) % TWO_PI) - math.pi
        heading_error[i] = heading
        cos_t, sin_t = math.cos(theta), math.sin(theta)
        value = 0
        for k in range(count):
            sx = x + sensor_offset * cos_t - sensor_lateral[k] * sin_t
            sy = y + sensor_offset * sin_t + sensor_lateral[k] * cos_t
            d, _, _ = _nearest(
                sx, sy, lo, hi, s_from, s_to, kind, s0, length, px, py, tx, ty, cx, cy, radius, turn, phi0
            )
            brightness = line_brightness[i] if d <= 0.5 * line_width[i] else ground_brightness[i]
            brightness = brightness + noise[i, k]
            seen = brightness > threshold[i] if bright_line else brightness < threshold[i]
            bits[i, k] = seen
            value = value * 2 + (1 if seen else 0)
        reading[i] = value
        steps[i] += 1

        # Metrics, episode end, reward: as BatchSimulator.step's numpy path.
        lost = value == 0
        line_lost_steps[i] = line_lost_steps[i] + 1 if lost else 0
        abs_lateral = abs(lateral)
        sum_lateral_sq[i] += lateral**2
        sum_heading_sq[i] += heading**2
        max_abs_lateral[i] = max(max_abs_lateral[i], abs_lateral)
        steps_within_lateral[i] += abs_lateral <= lateral_tolerance
        steps_within_heading[i] += abs(heading) <= heading_tolerance
        steps_line_lost[i] += lost
        difference = wheel_speed[i, 1] - wheel_speed[i, 0]
        sum_speed_difference_sq[i] += difference**2
        manoeuvre_changes[i] += changed
        done = progress[i] >= route_length[i] - end_tolerance
        off = abs_lateral > off_route_lateral or line_lost_steps[i] > line_lost_limit
        completed_ever[i] = completed_ever[i] or done
        ended = done or off
        terminated[i] = ended
        truncated[i] = (not ended) and steps[i] >= max_steps[i]
        off_route_out[i] = off and not done
        completed_out[i] = done
        progress_step = (progress[i] - previous_progress) / (cruise_speed * dt)
        reward[i] = (
            weights[0] * progress_step
            - weights[1] * min(abs_lateral / off_route_lateral, 1.0) ** 2
            - weights[2] * 0.5 * (1.0 - math.cos(heading))
            + weights[3] * done
            - weights[4] * (off and not done)
        )


if AVAILABLE:
    _nearest = njit(cache=True)(_nearest)
    step_kernel = njit(cache=True)(_step)
else:  # pragma: no cover
    step_kernel = None
