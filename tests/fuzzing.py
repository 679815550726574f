"""Shared pieces of the property-based suites (tests/test_fuzz_*.py): hostile values and the
invariant every surface must keep.

The invariant: an input is either rejected with the documented exception (``ValueError``, or
its subclass ``ParameterError`` for parameters) whose message names the value and says what is
expected, and then nothing changed; or it is accepted, and every observation, reward and info
value stays finite over the steps that follow. Each test records ``accepted`` or ``rejected``
with hypothesis ``event()`` (``pytest --hypothesis-show-statistics`` prints the counts).
"""

from __future__ import annotations

import math
import os
from collections import Counter
from typing import Any

import numpy as np
from hypothesis import event
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp


class FloatLike:
    """Converts to a float but is not a number."""

    def __float__(self) -> float:
        return 0.5

    def __repr__(self) -> str:
        return "FloatLike()"


class IndexLike:
    """Converts to an index but is not an integer."""

    def __index__(self) -> int:
        return 5

    def __repr__(self) -> str:
        return "IndexLike()"


#: Numbers of every kind: floats anywhere (NaN, inf, subnormal, 1e308), integers far beyond
#: float range, numpy scalars of several widths, bools, complex numbers.
numbers = st.one_of(
    st.floats(),
    st.floats(-3.0, 3.0),
    st.integers(-(10**400), 10**400),
    st.integers(-3, 12),
    st.booleans(),
    st.complex_numbers(max_magnitude=2.0),
    st.floats(width=32).map(np.float32),
    st.integers(-128, 127).map(np.int8),
    st.integers(0, 2**64 - 1).map(np.uint64),
    st.booleans().map(np.bool_),
)
#: Things that are not numbers at all.
junk = st.one_of(
    st.none(),
    st.text(max_size=4),
    st.text(alphabet="0123456789.-e", min_size=1, max_size=5),
    st.just(FloatLike()),
    st.just(IndexLike()),
    st.just(range(2)),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    st.frozensets(st.integers(0, 3), max_size=2).map(set),
    st.just(object()),
)
anything = st.one_of(numbers, junk)
dtypes = st.one_of(
    hnp.integer_dtypes(),
    hnp.unsigned_integer_dtypes(),
    hnp.floating_dtypes(),
    hnp.boolean_dtypes(),
    hnp.complex_number_dtypes(),
    hnp.unicode_string_dtypes(max_len=3),
    st.just(np.dtype(object)),
)


def mostly(plausible: st.SearchStrategy, hostile: st.SearchStrategy, parts: int = 4) -> st.SearchStrategy:
    """``parts`` draws in ``parts + 1`` from ``plausible``, the others from ``hostile`` (a plain
    ``one_of`` would flatten the hostile one's many branches and draw mostly from them)."""
    # The hostile branch is the last: hypothesis favours small integers (0) in its draws.
    return st.integers(0, parts).flatmap(lambda k: hostile if k == parts else plausible)


def arrays(shapes: st.SearchStrategy) -> st.SearchStrategy:
    """Arrays of any dtype and the given shapes (object arrays hold small floats)."""

    def build(dtype: np.dtype) -> st.SearchStrategy:
        elements = st.floats(-2.0, 2.0) if dtype.kind == "O" else None
        return hnp.arrays(dtype, shapes, elements=elements)

    return dtypes.flatmap(build)


def masked(shape: tuple[int, ...]) -> st.SearchStrategy:
    """Masked arrays (their hidden values are out of range: a masked value must never be used)."""
    return hnp.arrays(np.bool_, shape).map(lambda mask: np.ma.masked_array(np.full(shape, 5.0), mask=mask))


def is_real(value: Any) -> bool:
    """The documented notion of a real number: Python/numpy integers and floats, never bools."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def one_line(value: Any) -> str:
    try:
        return " ".join(repr(value).split())
    except ValueError:  # an int too long to print
        return "<an integer"


def assert_names_value(error: Exception, value: Any, prefix: int = 12) -> None:
    """The message shows the start of the value's one-line repr (or names it as an integer)."""
    message = str(error)
    shown = one_line(value)
    assert shown[:prefix] in message or "an integer of" in message, (shown, message)
    assert "expected" in message or "outside" in message, message


def assert_finite(value: Any, where: str = "") -> None:
    """Every number in an observation, reward or info (nested dicts, arrays) is finite."""
    if isinstance(value, dict):
        for key, item in value.items():
            if key == "time_to_complete_s" and value.get("completed") is False:
                # The documented sentinel of an episode that did not complete (metrics module).
                assert math.isnan(item), f"{where}.{key}: {item!r} for an incomplete episode"
                continue
            assert_finite(item, f"{where}.{key}")
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            assert np.isfinite(value).all(), f"{where}: {value!r}"
        elif value.dtype.kind == "O":
            for item in value.ravel():
                if item is not None:
                    assert_finite(item, where)
    elif isinstance(value, (float, np.floating)):
        assert math.isfinite(value), f"{where}: {value!r}"
    elif isinstance(value, (tuple, list)):
        for item in value:
            assert_finite(item, where)


#: Outcomes per fuzz test, counted over every example run (tests/conftest.py prints the table).
OUTCOMES: Counter[tuple[str, str]] = Counter()


def outcome(accepted: bool) -> None:
    """Record an example's outcome: a hypothesis event and the session's count for its test."""
    name = "accepted" if accepted else "rejected with the documented error"
    event(name)
    test = os.environ.get("PYTEST_CURRENT_TEST", "?").split("::")[-1].split(" ")[0]
    OUTCOMES[test, name] += 1
