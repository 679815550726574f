"""Strict JSON (RFC 8259) output: linefollow_env.jsonio, and the CLI's --json built on it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from linefollow_env.jsonio import dumps, loads_strict, to_jsonable, write_json


def test_non_finite_numbers_become_null_and_numpy_values_plain():
    value = {
        "nan": float("nan"),
        "inf": np.float32("inf"),
        "neg": -math.inf,
        "ok": np.float64(0.25),
        "n": np.int64(3),
        "flag": np.bool_(True),
        "array": np.array([1.0, np.nan]),
        "tuple": (1, 2),
        "path": Path("a/b"),
        7: None,
    }
    text = dumps(value)
    assert loads_strict(text) == {
        "nan": None,
        "inf": None,
        "neg": None,
        "ok": 0.25,
        "n": 3,
        "flag": True,
        "array": [1.0, None],
        "tuple": [1, 2],
        "path": "a/b",
        "7": None,
    }
    assert "NaN" not in text and "Infinity" not in text


def test_python_json_would_have_written_nan_and_the_strict_parser_refuses_it():
    loose = json.dumps({"x": float("nan"), "y": float("inf")})
    assert loose == '{"x": NaN, "y": Infinity}'
    with pytest.raises(ValueError, match="NaN"):
        loads_strict(loose)
    assert loads_strict(dumps(json.loads(loose))) == {"x": None, "y": None}


def test_unknown_objects_are_refused_unless_a_default_is_given(tmp_path):
    with pytest.raises(TypeError, match="object"):
        to_jsonable(object())
    path = write_json(tmp_path / "x.json", {"o": {1, 2}}, default=sorted)
    assert loads_strict(path.read_text()) == {"o": [1, 2]}


def test_evaluate_json_is_strict_even_with_non_finite_metrics(tmp_path, capsys):
    from linefollow_env import Route, Scenario, StartPose, Straight, save_scenario
    from linefollow_experiments.cli import main

    # A start 0.9 m beside the line, which no sensor sees: the robot never finds it, so the metric
    # time_to_complete_s has no value (Python's json would print NaN).
    lost = Scenario("lost", Route([Straight(5.0)], (0.0, 0.0), 0.0, name="lost"), StartPose(lateral_offset_m=0.9))
    path = save_scenario(lost, tmp_path / "lost.xml")
    assert main(["evaluate", "--policy", "manoeuvre5", "--route", str(path), "--json"]) == 1  # not completed
    text = capsys.readouterr().out
    row = loads_strict(text)
    assert row["completed"] is False and row["time_to_complete_s"] is None
