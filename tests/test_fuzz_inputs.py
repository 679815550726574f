"""Property-based tests of what a user hands the envs: actions per mode, reset options, the
vector env's batches (invariant and budget: tests/fuzzing.py, tests/conftest.py)."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from conftest import fuzz_examples
from fuzzing import (
    anything,
    arrays,
    assert_finite,
    assert_names_value,
    is_real,
    junk,
    masked,
    mostly,
    numbers,
    outcome,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from linefollow_env import LineFollowEnv
from linefollow_env.vector import LineFollowVectorEnv

NUM_ENVS = 3
ROUTE_LENGTH_M = 60.0  # route1
OFF_ROUTE_M = 1.0  # EpisodeParams' default off-route bound
STEPS = 5


@cache
def single_env(action_mode: str) -> LineFollowEnv:
    return LineFollowEnv(route="route1", action_mode=action_mode)


@cache
def vector_env(action_mode: str) -> LineFollowVectorEnv:
    return LineFollowVectorEnv(NUM_ENVS, route="route1", action_mode=action_mode)


def snapshot(sim) -> tuple[np.ndarray, ...]:
    return sim.float_state.copy(), sim.int_state.copy(), sim.motor_state.copy(), sim.bits.copy()


def assert_unchanged(before: tuple[np.ndarray, ...], sim) -> None:
    for a, b in zip(before, snapshot(sim), strict=True):
        np.testing.assert_array_equal(b, a)


def step_finite(env, action, steps: int = STEPS) -> None:
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(action)
        assert_finite(obs, "obs")
        assert_finite(np.asarray(reward, dtype=float), "reward")
        assert_finite(info, "info")
        if np.all(terminated | truncated) if isinstance(terminated, np.ndarray) else (terminated or truncated):
            break


def check_step(env, action, valid: bool, check_message) -> None:
    """The invariant of one step: a valid action steps with finite outputs; any other raises a
    ``ValueError`` (``check_message`` checks what it says) and leaves the state as it was."""
    before = snapshot(env.sim)
    outcome(valid)
    if valid:
        step_finite(env, action)
        return
    try:
        env.step(action)
    except ValueError as error:
        assert type(error) is ValueError
        check_message(error)
    else:
        raise AssertionError(f"accepted {action!r}")
    assert_unchanged(before, env.sim)


# ---------------------------------------------------------------------------- single env actions
def pwm_is_valid(action) -> bool:
    """The documented PWM action: two real numbers in [-1, 1] as a list, tuple or (2,) array of real dtype."""
    if type(action) is np.ndarray:
        return (
            action.shape == (2,)
            and action.dtype.kind in "iuf"
            and bool(np.all(np.abs(action.astype(np.float64)) <= 1.0))
        )
    if type(action) in (list, tuple) and len(action) == 2:
        return all(is_real(v) and -1.0 <= v <= 1.0 for v in action)
    return False


valid_pwm = st.one_of(
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2),
    hnp.arrays(np.float32, 2, elements=st.floats(-1.0, 1.0, width=32)),
    hnp.arrays(np.int8, 2, elements=st.integers(-1, 1)),
)
pwm_actions = mostly(
    valid_pwm,
    st.one_of(
        st.lists(anything, min_size=0, max_size=3),
        st.tuples(numbers, numbers),
        arrays(hnp.array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=3)),
        masked((2,)),
        anything,
    ),
    parts=2,
)


@settings(max_examples=fuzz_examples(3.0))
@given(action=pwm_actions)
def test_pwm_actions_are_two_real_duties_or_a_value_error(action):
    env = single_env("pwm")
    env.reset(seed=0)
    check_step(env, action, pwm_is_valid(action), lambda error: assert_names_value(error, action))


def discrete_is_valid(action, n: int) -> bool:
    """An integer (Python or numpy, or a 0-d integer array), not a bool, in [0, n)."""
    if type(action) is np.ndarray:
        return action.shape == () and action.dtype.kind in "iu" and 0 <= action.item() < n
    return isinstance(action, (int, np.integer)) and not isinstance(action, bool) and 0 <= action < n


discrete_actions = mostly(
    st.one_of(
        st.integers(-2, 12),
        st.integers(-2, 12).map(np.int16),
        st.integers(0, 12).map(np.uint8),
        st.integers(-2, 12).map(np.array),
    ),
    st.one_of(arrays(hnp.array_shapes(min_dims=0, max_dims=1, min_side=0, max_side=2)), masked(()), anything),
)


@settings(max_examples=fuzz_examples(2.0))
@given(mode=st.sampled_from(["manoeuvre3", "manoeuvre5"]), action=discrete_actions)
def test_discrete_actions_are_integers_in_the_space_or_a_value_error(mode, action):
    env = single_env(mode)
    env.reset(seed=0)
    valid = discrete_is_valid(action, env.action_space.n)
    check_step(env, action, valid, lambda error: assert_names_value(error, action, prefix=8))


# ---------------------------------------------------------------------------- reset options
OPTION_RANGES = {
    "progress": (0.0, ROUTE_LENGTH_M, False),  # [0, L)
    "lateral_offset": (-OFF_ROUTE_M, OFF_ROUTE_M, True),
    "heading_offset": (-math.pi, math.pi, True),
}


def options_are_valid(options) -> bool:
    if options is None:
        return True
    if not isinstance(options, dict):
        return False
    for key, value in options.items():
        if not (isinstance(key, str) and key in OPTION_RANGES) or not is_real(value):
            return False
        low, high, closed = OPTION_RANGES[key]
        if not (low <= value and (value <= high if closed else value < high)):
            return False
    if "lateral_offset" in options or "heading_offset" in options:
        # Route-1's start turns the robot about its array, ahead of the axle: the axle moves
        # sideways by -offset sin(heading), and must stay within the off-route bound too.
        env = single_env("manoeuvre5")
        heading = options.get("heading_offset", env.scenario.start.heading_offset_rad)
        axle = options.get("lateral_offset", 0.0) - env.robot.sensors.offset_m * math.sin(heading)
        if abs(axle) > OFF_ROUTE_M:
            return False
    return True


option_values = st.one_of(st.floats(-1.5, 1.5), st.floats(-4.0, 4.0), st.floats(-5.0, 65.0), numbers, junk)
option_keys = st.one_of(st.sampled_from(sorted(OPTION_RANGES)), st.text(max_size=3), st.integers(0, 3))
in_range = st.fixed_dictionaries(
    {},
    optional={
        "progress": st.floats(0.0, ROUTE_LENGTH_M, exclude_max=True),
        "lateral_offset": st.floats(-OFF_ROUTE_M, OFF_ROUTE_M),
        "heading_offset": st.floats(-math.pi, math.pi),
    },
)
reset_options = mostly(
    st.one_of(st.none(), in_range),
    st.one_of(
        st.dictionaries(st.sampled_from(sorted(OPTION_RANGES)), option_values, max_size=3),
        st.dictionaries(option_keys, option_values, max_size=3),
        st.lists(st.sampled_from(sorted(OPTION_RANGES)), max_size=2),
        st.sets(st.sampled_from(sorted(OPTION_RANGES)), max_size=2),
        anything,
    ),
    parts=1,
)


@settings(max_examples=fuzz_examples(3.0))
@given(options=reset_options)
def test_reset_options_are_in_range_or_a_value_error(options):
    env = single_env("manoeuvre5")
    valid = options_are_valid(options)
    outcome(valid)
    if valid:
        obs, info = env.reset(seed=0, options=options)
        assert_finite(obs, "obs")
        assert_finite(info, "info")
        step_finite(env, 5)
        return
    try:
        env.reset(seed=0, options=options)
    except ValueError as error:
        assert type(error) is ValueError
        message = str(error)
        assert "option" in message and "expected" in message, message
        if isinstance(options, dict):  # the offending key or value is named
            assert any(repr(k)[:10] in message or f"{k}=" in message for k in options), message
    else:
        raise AssertionError(f"accepted {options!r}")


# ---------------------------------------------------------------------------- vector env batches
def batch_is_valid(actions, action_mode: str) -> bool:
    if isinstance(actions, np.ma.MaskedArray):
        return False
    if isinstance(actions, list):
        try:
            actions = np.asarray(actions)
        except ValueError:
            return False
    if type(actions) is not np.ndarray:
        return False
    if action_mode == "pwm":
        return (
            actions.shape == (NUM_ENVS, 2)
            and actions.dtype.kind in "iuf"
            and bool(np.all(np.abs(actions.astype(np.float64)) <= 1.0))
        )
    return actions.shape == (NUM_ENVS,) and actions.dtype.kind in "iu" and bool(np.all((actions >= 0) & (actions < 11)))


valid_batches = {
    "manoeuvre5": st.one_of(
        hnp.arrays(hnp.integer_dtypes(), NUM_ENVS, elements=st.integers(0, 10)),
        st.lists(st.integers(0, 10), min_size=NUM_ENVS, max_size=NUM_ENVS),
    ),
    "pwm": st.one_of(
        hnp.arrays(hnp.floating_dtypes(), (NUM_ENVS, 2), elements=st.floats(-1.0, 1.0, width=16)),
        hnp.arrays(np.int16, (NUM_ENVS, 2), elements=st.integers(-1, 1)),
    ),
}
hostile_batches = st.one_of(
    arrays(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5)),
    arrays(st.sampled_from([(NUM_ENVS,), (NUM_ENVS, 2), (NUM_ENVS - 1,), (NUM_ENVS + 1, 2), (0,)])),
    st.lists(st.integers(-1, 11), max_size=5),
    st.lists(st.lists(st.floats(-1.5, 1.5), max_size=3), max_size=4),
    masked((NUM_ENVS,)),
    masked((NUM_ENVS, 2)),
    anything,
)


@settings(max_examples=fuzz_examples(3.0))
@given(mode=st.sampled_from(["manoeuvre5", "pwm"]), data=st.data())
def test_vector_batches_are_checked_before_the_kernel_and_leave_the_state_alone(mode, data):
    actions = data.draw(mostly(valid_batches[mode], hostile_batches, parts=1), label="actions")
    envs = vector_env(mode)
    envs.reset(seed=0)

    def says_invalid(error: ValueError) -> None:
        assert "invalid" in str(error) or "outside" in str(error), str(error)

    check_step(envs, actions, batch_is_valid(actions, mode), says_invalid)
