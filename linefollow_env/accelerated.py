"""Optional numba kernels of :class:`BatchSimulator`'s step, reset and episode metrics (the ``[fast]`` extra).

One compiled loop over the robots does what the numpy path does in ~150 array operations:
motors, eq. (7), local projection of the axle and the eight sensors (the painted line of the
local window and of the far parts listed near the robot's segment), the reading, the metrics,
the episode-end flags and the reward. It follows the numpy path's formulas operation by
operation (the tests hold the two to the same trajectories); the numpy path stays the reference
and is used whenever numba is absent or ``backend="numpy"`` is asked for. The state comes packed
(see ``state.py``): numba's call overhead grows with the number of arguments. The scalar searches of
the route near a robot (nearest point, on the line or not, within reach) are ``segment_search.py``'s.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from . import kernel_cache
from . import state as st
from .metrics import METRIC_KEYS
from .segment_search import SEES_SLACK_M, _mod_two_pi, _nearest, _sees_line, _sees_line_painted, _within_reach

try:
    from numba import get_num_threads, njit, prange
except ImportError:  # pragma: no cover - exercised where numba is not installed
    njit, prange = None, range

    def get_num_threads() -> int:
        return 1


AVAILABLE = njit is not None
#: Rows of the kernel's float output: reward, omega; bool output: terminated, truncated, off_route, completed.
OUT_REWARD, OUT_OMEGA = 0, 1
OUT_TERMINATED, OUT_TRUNCATED, OUT_OFF_ROUTE, OUT_COMPLETED = 0, 1, 2, 3


# What the kernel's short names hold (kept short: the formulas below read as the numpy path's):
#   st              the state module: column indices (st.X, st.SUM_LATERAL_SQ, ...), segment columns
#                   (st.S0, st.KIND, ...) and parameter slots (st.P_DT, st.P_W_PROGRESS, ...)
#   fs              float_state (N, len(st.FLOATS)): the simulator's per-robot float columns
#   ints            int_state (N, len(st.INTS)): its per-robot int columns (segment hint, reading, counters)
#   p               the simulator's scalars packed in st.PARAMS order, read as p[st.P_...]
#   seg_f, seg_i    the route bank's packed segments (RouteBank.packed()): float and int columns per segment
#   near_f, near_i  the far parts near each segment (RouteBank.packed()): arc-length range and segment per row
#   motor_state     (N, 2, 3) motor states per wheel; transition, input_gain: the ZOH motor model
#                   (DiscreteMotor); wheel_gains: per-wheel duty gains (rad/s per duty)
#   duty            (N, 2) duties of this step; bits (N, count): the sensor bits written back
#   sensor_lateral  (count,) lateral positions of the sensors (m, left positive); noise (N, count) brightness noise
#   out_f, out_b    outputs: rows OUT_REWARD, OUT_OMEGA (float) and OUT_TERMINATED .. OUT_COMPLETED (bool)
#   i robot, w wheel (0 left, 1 right), k sensor; u, drive: the wheel's clipped duty and its motor input;
#   z1..z3 / n1..n3: the motor state before / after the step; j, tau: nearest segment and arc length along it;
#   lo, hi: the window of segments searched; done / off / ended: completed / off route / terminated.
def _observe_robot(i, noise_row, bits, fs, ints, seg_f, seg_i, near_f, near_i, sensor_lateral, noise, p):
    """Project robot ``i``'s axle and sensors near its progress and read the floor (the numpy
    path's ``BatchSimulator._observe``); ``noise[noise_row]`` is its brightness noise (row 0 of a
    one-row ``noise``, whatever ``noise_row``: the shared zeros). Returns
    the progress before the projection."""
    count = sensor_lateral.shape[0]
    gapped = p[st.P_HAS_GAPS] > 0.0  # any route of the bank with gaps: the sensors need the painted search
    x, y, theta = fs[i, st.X], fs[i, st.Y], fs[i, st.THETA]
    previous_progress = fs[i, st.PROGRESS]
    s_from, s_to = previous_progress - p[st.P_WINDOW], previous_progress + p[st.P_WINDOW]
    hint = ints[i, st.SEGMENT]
    lo, hi = seg_i[hint, st.WINDOW_LO], seg_i[hint, st.WINDOW_HI]
    best_distance, tau, j = _nearest(x, y, lo, hi, s_from, s_to, seg_f, seg_i)
    is_arc = seg_i[j, st.KIND] == 1
    r = seg_f[j, st.RADIUS] if is_arc else 1.0
    bend = seg_f[j, st.TURN] * tau / r if is_arc else 0.0
    tangent = seg_f[j, st.H0] + bend
    if is_arc:
        angle = seg_f[j, st.PHI0] + bend
        qx, qy = seg_f[j, st.CX] + r * math.cos(angle), seg_f[j, st.CY] + r * math.sin(angle)
    else:
        qx, qy = seg_f[j, st.PX] + tau * seg_f[j, st.TX], seg_f[j, st.PY] + tau * seg_f[j, st.TY]
    if is_arc:
        cross = math.cos(tangent) * (y - qy) - math.sin(tangent) * (x - qx)
    else:  # a straight's tangent is its h0, whose cosine and sine the route holds (tx, ty = cos, sin h0)
        cross = seg_f[j, st.TX] * (y - qy) - seg_f[j, st.TY] * (x - qx)
    lateral = best_distance if cross >= 0.0 else -best_distance
    ints[i, st.SEGMENT] = j
    fs[i, st.PROGRESS] = seg_f[j, st.S0] + tau
    fs[i, st.LATERAL] = lateral
    fs[i, st.HEADING] = _mod_two_pi(theta - tangent + math.pi) - math.pi
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    half_width = 0.5 * fs[i, st.LINE_WIDTH]
    offset = p[st.P_SENSOR_OFFSET]
    # The array's centre and the radius of a circle about it holding every sensor: a segment
    # farther than half a line width plus that radius from the centre is out of every sensor's
    # reach, and is passed over for all of them at once (most of the window, most of the time).
    array_x, array_y = x + offset * cos_t, y + offset * sin_t
    array_radius = 0.0
    for k in range(count):
        array_radius = max(array_radius, abs(sensor_lateral[k]))
    reach = half_width + array_radius + SEES_SLACK_M
    hits = 0  # bit k: sensor k is over the painted line
    everyone = (1 << count) - 1
    for j in range(lo, hi + 1):
        if hits == everyone:
            break
        if not _within_reach(array_x, array_y, j, s_from, s_to, seg_f, seg_i, reach):
            continue
        # A straight's whole line is nowhere farther from a sensor than the straight itself, and the
        # sensors' signed offsets from that line are affine along the bar (the array centre's, plus
        # each sensor's lateral position times cos(theta - h0)): a sensor beyond the half width of
        # the line (with the filters' slack) is out without its exact test; most sensors are.
        if seg_i[j, st.KIND] == 1:
            normal_offset, normal_rate, line_reach = 0.0, 0.0, np.inf
        else:
            tx, ty = seg_f[j, st.TX], seg_f[j, st.TY]
            normal_offset = (array_y - seg_f[j, st.PY]) * tx - (array_x - seg_f[j, st.PX]) * ty
            normal_rate = cos_t * tx + sin_t * ty
            line_reach = half_width + SEES_SLACK_M
        for k in range(count):
            if (hits >> k) & 1 or abs(normal_offset + sensor_lateral[k] * normal_rate) > line_reach:
                continue
            sx = x + offset * cos_t - sensor_lateral[k] * sin_t
            sy = y + offset * sin_t + sensor_lateral[k] * cos_t
            if gapped:
                on_line = _sees_line_painted(sx, sy, j, j, s_from, s_to, seg_f, seg_i, half_width)
            else:
                on_line = _sees_line(sx, sy, j, j, s_from, s_to, seg_f, seg_i, half_width)
            if on_line:
                hits |= 1 << k
    for row in range(seg_i[hint, st.NEAR_LO], seg_i[hint, st.NEAR_HI]):  # far parts: a crossing's other pass
        other = near_i[row]
        s_lo, s_hi = near_f[row, st.NEAR_S_FROM], near_f[row, st.NEAR_S_TO]
        if hits == everyone or not _within_reach(array_x, array_y, other, s_lo, s_hi, seg_f, seg_i, reach):
            continue
        for k in range(count):
            if (hits >> k) & 1:
                continue
            sx = x + offset * cos_t - sensor_lateral[k] * sin_t
            sy = y + offset * sin_t + sensor_lateral[k] * cos_t
            if _sees_line_painted(sx, sy, other, other, s_lo, s_hi, seg_f, seg_i, half_width):
                hits |= 1 << k
    line, ground = fs[i, st.LINE_BRIGHTNESS], fs[i, st.GROUND_BRIGHTNESS]
    threshold, bright_line = fs[i, st.THRESHOLD], p[st.P_BRIGHT_LINE] > 0.0
    # One row of noise serves every robot: the zeros of a noise-free step (a row per robot would
    # be 64 bytes a robot read for nothing, at N = 16384 a megabyte a step).
    noise_values = noise[noise_row] if noise.shape[0] > 1 else noise[0]
    value = 0
    for k in range(count):
        brightness = (line if (hits >> k) & 1 else ground) + noise_values[k]
        seen = brightness > threshold if bright_line else brightness < threshold
        bits[i, k] = seen
        value = value * 2 + (1 if seen else 0)
    ints[i, st.READING] = value
    return previous_progress


def _wheel_drive(u, w, i, fs, wheel_gains, p):
    """Wheel ``w``'s motor input for duty ``u``: after the drive's saturation and dead band (as
    ``DiscreteMotor.effective_duty``), times the wheel's duty gain and robot ``i``'s gain scale."""
    if p[st.P_SATURATION] > 0.0:
        u = min(max(u, -p[st.P_SATURATION]), p[st.P_SATURATION])
    if p[st.P_DEAD_BAND] > 0.0 and abs(u) < p[st.P_DEAD_BAND]:
        u = 0.0
    return u * wheel_gains[w] * fs[i, st.GAIN_LEFT + w]


def _step_robot(
    i,
    duty,
    d,
    motor_state,
    bits,
    fs,
    ints,
    seg_f,
    seg_i,
    near_f,
    near_i,
    transition,
    input_gain,
    wheel_gains,
    sensor_lateral,
    noise,
    p,
    out_f,
    out_b,
):
    """One step of robot ``i`` under the duties ``duty[d]``: motors, eq. (7), the observation,
    metrics, end flags, reward."""
    dt = p[st.P_DT]
    changed = duty[d, 0] != fs[i, st.DUTY_LEFT] or duty[d, 1] != fs[i, st.DUTY_RIGHT]
    fs[i, st.DUTY_LEFT] = duty[d, 0]
    fs[i, st.DUTY_RIGHT] = duty[d, 1]
    for w in range(2):
        drive = _wheel_drive(duty[d, w], w, i, fs, wheel_gains, p)
        z1, z2, z3 = motor_state[i, w, 0], motor_state[i, w, 1], motor_state[i, w, 2]
        n1 = transition[0, 0] * z1 + transition[0, 1] * z2 + transition[0, 2] * z3 + input_gain[0] * drive
        n2 = transition[1, 0] * z1 + transition[1, 1] * z2 + transition[1, 2] * z3 + input_gain[1] * drive
        n3 = transition[2, 0] * z1 + transition[2, 1] * z2 + transition[2, 2] * z3 + input_gain[2] * drive
        motor_state[i, w, 0], motor_state[i, w, 1], motor_state[i, w, 2] = n1, n2, n3
        fs[i, st.V_LEFT + w] = n3 * p[st.P_WHEEL_RADIUS]
    v_left, v_right = fs[i, st.V_LEFT], fs[i, st.V_RIGHT]
    v = 0.5 * (v_left + v_right)
    omega = (v_right - v_left) / p[st.P_TRACK_WIDTH]
    mid = fs[i, st.THETA] + 0.5 * dt * omega
    fs[i, st.X] += dt * v * math.cos(mid)
    fs[i, st.Y] += dt * v * math.sin(mid)
    fs[i, st.THETA] += dt * omega
    fs[i, st.DISTANCE] += abs(v) * dt
    out_f[OUT_OMEGA, i] = omega

    # Project the axle and read the floor near the robot's progress.
    previous_progress = _observe_robot(i, i, bits, fs, ints, seg_f, seg_i, near_f, near_i, sensor_lateral, noise, p)
    lateral, heading, value = fs[i, st.LATERAL], fs[i, st.HEADING], ints[i, st.READING]
    ints[i, st.STEPS] += 1

    # Metrics, episode end, reward: the compiled per-robot twin of metrics.accumulate_step,
    # metrics.episode_end and metrics.step_reward (numba cannot call those batched numpy
    # functions on one robot's scalars), operation for operation; tests/test_backends.py holds
    # the twins to the same trajectories, rewards, flags and episode metrics.
    lost = value == 0
    ints[i, st.LINE_LOST_STEPS] = ints[i, st.LINE_LOST_STEPS] + 1 if lost else 0
    abs_lateral = abs(lateral)
    fs[i, st.SUM_LATERAL_SQ] += lateral**2
    fs[i, st.SUM_HEADING_SQ] += heading**2
    fs[i, st.MAX_ABS_LATERAL] = max(fs[i, st.MAX_ABS_LATERAL], abs_lateral)
    ints[i, st.WITHIN_LATERAL] += abs_lateral <= p[st.P_LATERAL_TOLERANCE]
    ints[i, st.WITHIN_HEADING] += abs(heading) <= p[st.P_HEADING_TOLERANCE]
    ints[i, st.LINE_LOST_TOTAL] += lost
    difference = fs[i, st.V_RIGHT] - fs[i, st.V_LEFT]
    fs[i, st.SUM_SPEED_DIFFERENCE_SQ] += difference**2
    ints[i, st.CHANGES] += changed
    done = fs[i, st.PROGRESS] >= fs[i, st.ROUTE_LENGTH] - p[st.P_END_TOLERANCE]
    off = abs_lateral > p[st.P_OFF_ROUTE] or ints[i, st.LINE_LOST_STEPS] > p[st.P_LOST_LIMIT]
    if done:
        ints[i, st.COMPLETED] = 1
    ended = done or off
    out_b[OUT_TERMINATED, i] = ended
    out_b[OUT_TRUNCATED, i] = (not ended) and ints[i, st.STEPS] >= ints[i, st.MAX_STEPS]
    out_b[OUT_OFF_ROUTE, i] = off and not done
    out_b[OUT_COMPLETED, i] = done
    progress_step = min((fs[i, st.PROGRESS] - previous_progress) / (p[st.P_CRUISE] * dt), p[st.P_PROGRESS_CAP])
    # The numpy path's sum, term by term in its order. A charge of weight 0 (the speed and comfort
    # terms by default) is 0 * (a finite value >= 0) = +0.0, and x - (+0.0) is x exactly, -0.0
    # included: it is skipped, with its division (~10 % of a robot-step went to the reward).
    reward = p[st.P_W_PROGRESS] * progress_step
    if p[st.P_W_LATERAL] != 0.0:
        reward -= p[st.P_W_LATERAL] * min(abs_lateral / p[st.P_OFF_ROUTE], 1.0) ** 2
    if p[st.P_W_HEADING] != 0.0:
        reward -= p[st.P_W_HEADING] * 0.5 * (1.0 - math.cos(heading))
    reward = reward + p[st.P_W_COMPLETION] * done - p[st.P_W_OFF_ROUTE] * (off and not done)
    if p[st.P_W_SPEED_TRACKING] != 0.0:
        reward -= p[st.P_W_SPEED_TRACKING] * abs(v - p[st.P_CRUISE]) / p[st.P_CRUISE]
    if p[st.P_W_OVERSPEED] != 0.0:
        reward -= p[st.P_W_OVERSPEED] * max(v - p[st.P_CRUISE], 0.0) / p[st.P_CRUISE]
    if p[st.P_W_COMFORT] != 0.0:
        reward -= p[st.P_W_COMFORT] * (difference / p[st.P_CRUISE]) ** 2
    out_f[OUT_REWARD, i] = reward


def _step(
    duty,
    motor_state,
    bits,
    fs,
    ints,
    seg_f,
    seg_i,
    near_f,
    near_i,
    transition,
    input_gain,
    wheel_gains,
    sensor_lateral,
    noise,
    p,
    out_f,
    out_b,
):
    """One step of every robot, on one thread."""
    for i in range(fs.shape[0]):
        _step_robot(
            i,
            duty,
            i,
            motor_state,
            bits,
            fs,
            ints,
            seg_f,
            seg_i,
            near_f,
            near_i,
            transition,
            input_gain,
            wheel_gains,
            sensor_lateral,
            noise,
            p,
            out_f,
            out_b,
        )


def _step_parallel(
    duty,
    motor_state,
    bits,
    fs,
    ints,
    seg_f,
    seg_i,
    near_f,
    near_i,
    transition,
    input_gain,
    wheel_gains,
    sensor_lateral,
    noise,
    p,
    out_f,
    out_b,
):
    """One step of every robot, split over numba's threads (robots are independent). A function of
    its own, not ``_step`` compiled twice: numba's on-disk cache keys a function's builds by name
    and argument types, not by ``parallel=``, so the two builds of one function overwrote each
    other and a process could load the parallel code as the serial one (a single robot's step then
    waited for the thread pool: ~10x slower on a busy machine)."""
    for i in prange(fs.shape[0]):
        _step_robot(
            i,
            duty,
            i,
            motor_state,
            bits,
            fs,
            ints,
            seg_f,
            seg_i,
            near_f,
            near_i,
            transition,
            input_gain,
            wheel_gains,
            sensor_lateral,
            noise,
            p,
            out_f,
            out_b,
        )


def _reset_robot(
    i,
    k,
    duty,
    noise_row,
    poses,
    progresses,
    segments,
    motor_state,
    bits,
    fs,
    ints,
    seg_f,
    seg_i,
    near_f,
    near_i,
    wheel_gains,
    float_totals,
    int_totals,
    sensor_lateral,
    noise,
    p,
):
    """Place robot ``i`` at placement ``k`` with the duties ``duty`` (left, right) held long enough
    for its motors to be at rest, zero its running totals and observe it (brightness noise
    ``noise[noise_row]``)."""
    fs[i, st.X], fs[i, st.Y], fs[i, st.THETA] = poses[k, 0], poses[k, 1], poses[k, 2]
    fs[i, st.PROGRESS] = progresses[k]
    ints[i, st.SEGMENT] = segments[k]
    fs[i, st.START_X], fs[i, st.START_Y] = poses[k, 0], poses[k, 1]
    for w in range(2):
        fs[i, st.DUTY_LEFT + w] = duty[w]
        drive = _wheel_drive(duty[w], w, i, fs, wheel_gains, p)
        motor_state[i, w, 0] = motor_state[i, w, 1] = motor_state[i, w, 2] = drive
        fs[i, st.V_LEFT + w] = drive * p[st.P_WHEEL_RADIUS]
    for column in float_totals:
        fs[i, column] = 0.0
    for column in int_totals:
        ints[i, column] = 0
    _observe_robot(i, noise_row, bits, fs, ints, seg_f, seg_i, near_f, near_i, sensor_lateral, noise, p)


def _reset(
    indices,
    place,
    poses,
    progresses,
    segments,
    duty,
    motor_state,
    bits,
    fs,
    ints,
    seg_f,
    seg_i,
    near_f,
    near_i,
    wheel_gains,
    float_totals,
    int_totals,
    sensor_lateral,
    noise,
    p,
):
    """Place robots ``indices`` and observe them (the numpy path's ``BatchSimulator.reset`` after its
    placements): robot ``indices[row]`` starts at placement ``place[row]`` (pose ``poses[place]``,
    progress, segment) with duty ``duty[row]`` held long enough for its motors to be at rest
    (``DiscreteMotor.steady_state``: every state the drive), its running totals zeroed."""
    for row in range(indices.shape[0]):
        _reset_robot(
            indices[row],
            place[row],
            duty[row],
            row,
            poses,
            progresses,
            segments,
            motor_state,
            bits,
            fs,
            ints,
            seg_f,
            seg_i,
            near_f,
            near_i,
            wheel_gains,
            float_totals,
            int_totals,
            sensor_lateral,
            noise,
            p,
        )


#: The episode metrics ``_episode_metrics`` writes, by output: float rows, int rows, and the bool
#: (the float rows in the order of ``metrics.METRIC_KEYS``, which the equality test holds).
METRIC_INTS = ("steps", "manoeuvre_changes")
METRIC_FLOATS = tuple(key for key in METRIC_KEYS if key not in (*METRIC_INTS, "completed"))


def metrics_by_key(floats: np.ndarray, counts: np.ndarray, completed: np.ndarray) -> dict[str, np.ndarray]:
    """The metric kernels' outputs (float rows, int rows, the completed flags) as one array per
    metric, in the order of ``metrics.METRIC_KEYS``."""
    rows = dict(zip(METRIC_FLOATS, floats, strict=True))
    rows.update(zip(METRIC_INTS, counts, strict=True), completed=completed)
    return {key: rows[key] for key in METRIC_KEYS}


def _metrics_robot(i, fs, ints, dt, floats, f0, counts, c0):
    """Robot ``i``'s episode metrics into column ``i`` of ``floats`` (rows f0.., METRIC_FLOATS'
    order) and ``counts`` (rows c0.., METRIC_INTS'); returns whether it completed the route."""
    raw_steps = ints[i, st.STEPS]
    steps = float(max(raw_steps, 1))
    time_s = float(raw_steps) * dt
    done = ints[i, st.COMPLETED] != 0
    lateral_mse = fs[i, st.SUM_LATERAL_SQ] / steps
    heading_mse = fs[i, st.SUM_HEADING_SQ] / steps
    values = (
        time_s,
        time_s if done else np.nan,
        fs[i, st.PROGRESS],
        fs[i, st.ROUTE_LENGTH],
        fs[i, st.DISTANCE],
        lateral_mse,
        math.sqrt(lateral_mse),
        heading_mse,
        math.sqrt(heading_mse),
        fs[i, st.MAX_ABS_LATERAL],
        float(ints[i, st.WITHIN_LATERAL]) / steps,
        float(ints[i, st.WITHIN_HEADING]) / steps,
        float(ints[i, st.LINE_LOST_TOTAL]) * dt,
        math.sqrt(fs[i, st.SUM_SPEED_DIFFERENCE_SQ] / steps),
    )
    for k in range(len(values)):
        floats[f0 + k, i] = values[k]
    counts[c0, i], counts[c0 + 1, i] = raw_steps, ints[i, st.CHANGES]
    return done


def _episode_metrics(indices, fs, ints, dt, floats, counts, completed):
    """The compiled twin of ``metrics.episode_metrics_from_totals`` for robots ``indices``, written
    into their columns of ``floats`` (rows: METRIC_FLOATS), ``counts`` (METRIC_INTS) and
    ``completed``, operation for operation (an int count is divided or scaled as a float64, as
    numpy does; tests/test_backends.py holds the twins equal)."""
    for row in range(indices.shape[0]):
        i = indices[row]
        completed[i] = _metrics_robot(i, fs, ints, dt, floats, 0, counts, 0)


def entry_point(kernel, arguments: tuple):
    """``kernel``'s compiled entry for ``arguments``' exact numba types (compiled by ``prepare``).
    A call of it skips numba's dispatch, which types every argument on every call (~2.5 us of a
    single robot's ~10 us step: 17 arguments), and checks nothing: the caller passes arguments of
    these very types (dtype, dimensions, layout, writable and aligned flags) or reads garbage."""
    from numba import typeof

    return kernel.overloads[tuple(typeof(argument) for argument in arguments)].entry_point


def prepare(kernel, arguments: tuple) -> None:
    """Compile (or load from numba's cache) ``kernel`` for ``arguments``' types (a look-up if done).

    The serial builds below go through numba's parallel pipeline without a parallel loop, and
    numba warns, when it compiles such a build, that it found nothing to run in parallel: that is
    the intent here, so that warning is silenced for this compilation only."""
    from numba import typeof
    from numba.core.errors import NumbaPerformanceWarning

    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore",
            message=r"\s*The keyword argument .parallel=True. was specified but no transformation",
            category=NumbaPerformanceWarning,
        )
        kernel.compile(tuple(typeof(argument) for argument in arguments))


if AVAILABLE:
    kernel_cache.install()  # before the first njit(cache=True): numba picks a locator at decoration
    _observe_robot = njit(cache=True, inline="always")(_observe_robot)
    _wheel_drive = njit(cache=True, inline="always")(_wheel_drive)
    _step_robot = njit(cache=True, inline="always")(_step_robot)
    _reset_robot = njit(cache=True, inline="always")(_reset_robot)
    _metrics_robot = njit(cache=True, inline="always")(_metrics_robot)
    # The serial builds too go through numba's parallel pipeline (``parallel=True`` with a plain
    # ``range``: no threads, no parfor): its passes (array analysis, the parfor pre-passes) leave
    # code that ran the step ~1.5x faster than the default pipeline's on this machine (213 -> 138 ns
    # a robot-step; the parallel build on one thread was as much faster for that reason), with the same
    # operations (the tests hold every build to the numpy path). Callers compile them through
    # ``prepare`` (numba's warning that it found nothing to parallelise is the intent here).
    step_kernel = njit(cache=True, parallel=True)(_step)
    step_kernel_parallel = njit(cache=True, parallel=True)(_step_parallel)
    reset_kernel = njit(cache=True, parallel=True)(_reset)
    metrics_kernel = njit(cache=True, parallel=True)(_episode_metrics)
else:  # pragma: no cover
    step_kernel = step_kernel_parallel = reset_kernel = metrics_kernel = None
