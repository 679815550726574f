"""The native vector env's whole step in one numba call (``NEXT_STEP`` autoreset, plain ground).

Each robot, in one pass over the batch: reset if its episode ended at the previous step (the
``NEXT_STEP`` autoreset, instead of its step), else stepped and, if its episode has just ended
by the env's own rules, its episode metrics written. The vector env did these in three kernel
calls with ~250 us of numpy and Python around them at N = 4096 (resets, the metrics' spread,
their masks); here they are the same per-robot functions of ``accelerated.py`` (``_step_robot``,
``_reset_robot``, ``_metrics_robot``), so the trajectories are the same operations
(``tests/test_vector.py`` holds this path to a ``SyncVectorEnv`` of single envs, bit for bit).

The per-step infos' state columns (``state.INFO_COLUMNS``), the reading and ``line_lost`` are written
into outputs of their own by each robot's thread as it ends its part: at N = 16384 a copy of
the whole state for them cost ~220 us a step on one thread, after the kernel.

The episode-end outputs come zeroed (Gymnasium's info batching: zeros where a key is absent) and
only the robots that ended are written: writing the zeros here cost more than ``np.zeros``.
"""

from __future__ import annotations

from . import accelerated
from . import state as st
from .accelerated import (
    OUT_COMPLETED,
    OUT_OMEGA,
    OUT_REWARD,
    OUT_TERMINATED,
    OUT_TRUNCATED,
    _metrics_robot,
    _reset_robot,
    _step_robot,
    prange,
)

#: Bool output rows after the step kernel's four (terminated, truncated, off_route, completed):
#: whether the robot resets at the next step (terminated or truncated, the time limit included),
#: and the info ``line_lost`` (its reading is 0).
B_OVER, B_LINE_LOST = 4, 5
BOOL_ROWS = 6
#: Rows of the episode-end bool output (zeros but where an episode ended by the env's rules):
#: is_success, the ended mask, the metrics' ``completed``.
E_SUCCESS, E_ENDED, E_COMPLETED = 0, 1, 2
END_ROWS = 3


def _valid_rows(duty, duty_rows):
    """Whether every robot's duty row is a row of ``duty`` (checked before any state changes)."""
    size = duty.shape[0]
    for i in range(duty_rows.shape[0]):  # noqa: SIM110 - a loop numba compiles (not a generator)
        if duty_rows[i] < 0 or duty_rows[i] >= size:
            return False
    return True


def _write_infos(i, fs, ints, info, out_b, readings):
    """Robot ``i``'s per-step infos after its step or reset: its state's info columns into row ``i``
    of ``info`` (a robot's row, not a row per column: N = 16384 puts a column's rows 128 KB apart,
    and the 12 stores of a robot into 12 such rows fell into one L1 cache set: the kernel took
    ~450 us longer, more than the copy it replaced), its reading into ``readings`` and whether it is
    0 into ``out_b``."""
    for c in range(len(st.INFO_COLUMNS)):
        info[i, c] = fs[i, st.INFO_COLUMNS[c]]
    readings[i] = ints[i, st.READING]
    out_b[B_LINE_LOST, i] = ints[i, st.READING] == 0


def _robot(
    i,
    duty,
    d,
    k,
    poses,
    progresses,
    segments,
    reset_duty,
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
    float_totals,
    int_totals,
    sensor_lateral,
    noise,
    p,
    time_limit,
    out_f,
    out_b,
    metric_floats,
    counts,
    flags,
):
    """Robot ``i``'s part of the vector step: its reset at placement ``k`` if ``k >= 0`` (its
    episode ended at the last step), else its step under ``duty[d]``; ``noise``: its brightness
    noise's table (the reset's or the step's). Returns 1 if its episode ended by the env's rules
    (a function of at most 30 arguments: CPython passes more as ``*args``, which numba cannot inline)."""
    ended = False
    if k >= 0:  # the NEXT_STEP autoreset: this step is its reset (reward 0, not ended)
        _reset_robot(
            i,
            k,
            reset_duty,
            i,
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
        out_f[OUT_REWARD, i] = 0.0
        out_f[OUT_OMEGA, i] = 0.0
        for row in range(OUT_COMPLETED + 1):
            out_b[row, i] = False
    else:
        _step_robot(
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
        )
        ended = out_b[OUT_TERMINATED, i] or out_b[OUT_TRUNCATED, i]
        if time_limit > 0 and ints[i, st.STEPS] >= time_limit:  # as gymnasium's TimeLimit wrapper
            out_b[OUT_TRUNCATED, i] = True
    out_b[B_OVER, i] = out_b[OUT_TERMINATED, i] or out_b[OUT_TRUNCATED, i]
    if not ended:
        return 0
    flags[E_COMPLETED, i] = _metrics_robot(i, fs, ints, p[st.P_DT], metric_floats, 0, counts, 0)
    flags[E_SUCCESS, i] = out_b[OUT_COMPLETED, i]
    flags[E_ENDED, i] = True
    return 1


def _vector_step(
    duty,
    duty_rows,
    pending,
    place,
    poses,
    progresses,
    segments,
    reset_duty,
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
    float_totals,
    int_totals,
    sensor_lateral,
    noise,
    reset_noise,
    p,
    time_limit,
    out_f,
    out_b,
    info,
    readings,
    metric_floats,
    counts,
    flags,
):
    """The vector step of every robot, on one thread: the number of episodes ended by the env's
    rules, or -1 (nothing done) if a duty row is not a row of ``duty``. ``metric_floats``
    (METRIC_FLOATS, N), ``counts`` (METRIC_INTS, N), ``flags`` (END_ROWS, N): the episode-end outputs,
    zeroed; ``out_f`` (2, N), ``out_b`` (BOOL_ROWS, N), ``info`` (N, len(state.INFO_COLUMNS)),
    ``readings`` (N,): the step's outputs and infos (separate arguments, not a tuple: numba's
    parallel pipeline lost writes into a tuple's arrays)."""
    if not _valid_rows(duty, duty_rows):
        return -1
    ended = 0
    for i in range(fs.shape[0]):
        k = place[i] if pending[i] else -1
        ended += _robot(
            i,
            duty,
            duty_rows[i],
            k,
            poses,
            progresses,
            segments,
            reset_duty,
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
            float_totals,
            int_totals,
            sensor_lateral,
            reset_noise if k >= 0 else noise,
            p,
            time_limit,
            out_f,
            out_b,
            metric_floats,
            counts,
            flags,
        )
        _write_infos(i, fs, ints, info, out_b, readings)
    return ended


def _vector_step_parallel(
    duty,
    duty_rows,
    pending,
    place,
    poses,
    progresses,
    segments,
    reset_duty,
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
    float_totals,
    int_totals,
    sensor_lateral,
    noise,
    reset_noise,
    p,
    time_limit,
    out_f,
    out_b,
    info,
    readings,
    metric_floats,
    counts,
    flags,
):
    """:func:`_vector_step` split over numba's threads (a function of its own: see
    ``accelerated._step_parallel``)."""
    if not _valid_rows(duty, duty_rows):
        return -1
    ended = 0
    for i in prange(fs.shape[0]):
        k = place[i] if pending[i] else -1
        ended += _robot(
            i,
            duty,
            duty_rows[i],
            k,
            poses,
            progresses,
            segments,
            reset_duty,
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
            float_totals,
            int_totals,
            sensor_lateral,
            reset_noise if k >= 0 else noise,
            p,
            time_limit,
            out_f,
            out_b,
            metric_floats,
            counts,
            flags,
        )
        _write_infos(i, fs, ints, info, out_b, readings)
    return ended


if accelerated.AVAILABLE:
    njit = accelerated.njit
    _valid_rows = njit(cache=True)(_valid_rows)
    _robot = njit(cache=True, inline="always")(_robot)
    _write_infos = njit(cache=True, inline="always")(_write_infos)
    # Both through numba's parallel pipeline, as accelerated.step_kernel (faster code, same operations).
    vector_step_kernel = njit(cache=True, parallel=True)(_vector_step)
    vector_step_kernel_parallel = njit(cache=True, parallel=True)(_vector_step_parallel)
else:  # pragma: no cover
    vector_step_kernel = vector_step_kernel_parallel = None
