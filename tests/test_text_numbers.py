"""Our readings of the paper's text numbers (experiments/text_numbers.py), against hand-made traces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import reach_by_loop

from linefollow_experiments import paper
from linefollow_experiments.text_numbers import max_deviation, reach_distance_m, text_misfit, text_targets, within


def test_reach_is_where_the_robot_stays_over_the_line():
    distance = 0.1 * np.arange(60)  # 0.1 m per step
    lateral = np.zeros(60)
    lateral[1:20] = 0.3  # leaves the line at once (starts on it, heading off)
    lateral[25:28] = 0.2  # crosses back at step 20, but overshoots again before 1 m
    lateral[28:] = 0.05
    got = reach_distance_m(lateral[:, None], distance[:, None], tolerance_m=0.075, hold_m=1.0)
    assert got.shape == (1,)
    assert got[0] == pytest.approx(2.8)  # step 28: the first stay of >= 1 m
    assert got[0] == reach_by_loop(lateral, distance, 0.075, 1.0)


def test_reach_batched_equals_each_robot_alone_and_never_is_nan():
    rng = np.random.default_rng(4)
    steps, robots = 400, 7
    distance = np.cumsum(rng.uniform(0.0, 0.03, (steps, robots)), axis=0)
    lateral = 0.2 * np.sin(np.linspace(0, 12, steps))[:, None] * rng.uniform(0.2, 1.5, robots)
    lateral[:, 3] = 0.5  # never over the line
    got = reach_distance_m(lateral, distance, 0.075, 0.5)
    for i in range(robots):
        alone = reach_distance_m(lateral[:, i], distance[:, i], 0.075, 0.5)[0]
        expected = reach_by_loop(lateral[:, i], distance[:, i], 0.075, 0.5)
        assert (math.isnan(expected) and math.isnan(got[i]) and math.isnan(alone)) or got[i] == alone == expected
    assert math.isnan(got[3])


def test_reach_rejects_traces_of_different_shapes():
    with pytest.raises(ValueError, match="differ in shape"):
        reach_distance_m(np.zeros((10, 2)), np.zeros((10, 3)), 0.075)


def test_max_deviation_and_the_misfit_of_the_papers_own_numbers():
    max3 = np.array([0.30, 0.05, 0.37, 0.20])
    max5 = np.array([0.12, 0.03, 0.20, 0.07])
    largest, fraction = max_deviation(max3, max5)
    assert largest == 0.37 and fraction == pytest.approx(0.35)  # Route-4: 65 % less
    targets = text_targets()
    assert targets["max_lateral_3mode_m"] == paper.MAX_LATERAL_3MODE_M
    assert text_misfit({k: np.asarray(v) for k, v in targets.items()}) == pytest.approx(0.0)
    doubled = {k: np.asarray(2 * v) for k, v in targets.items()}
    assert text_misfit(doubled) == pytest.approx(len(targets) * math.log(2) ** 2)
    never = dict(targets, reach_route1_manoeuvre3_m=np.nan)
    assert text_misfit(never) > 25  # a run that never reaches the line is far off, not skipped


def test_within_is_a_factor_either_way():
    assert within(0.37 * 1.5, 0.37, 1.5) and within(0.37 / 1.5, 0.37, 1.5)
    assert not within(0.37 * 1.51, 0.37, 1.5) and not within(math.nan, 0.37, 1.5)
