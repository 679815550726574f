"""The kernel's cheaper sensor test against the exact nearest-point search, reading for reading.

The numba kernel decides whether a sensor is over the painted line by ``_sees_line`` (early exit,
squared distances, ``atan2`` only inside an arc's radial band) after ``_within_reach`` has passed
over the segments out of the whole array's reach. These tests hold that decision to the exact one,
``_nearest(...)[0] <= half width`` (the search the kernel used before, and the numpy path's), on
points placed at the line's edge to the last bits, and step by step on whole runs: the paper's
routes and generated routes (paper and competition presets: arcs, corners, crossings, gaps), the
numba simulator's readings equal to the numpy reference path's at every step. The normal suite
runs a few dozen generated routes; ``LINEFOLLOW_FULL_TRACKS=1`` runs 1000 of each preset.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from linefollow_env import BatchSimulator, default_robot
from linefollow_env.controller import manoeuvre_duties
from linefollow_env.generator import RouteGeneratorConfig, random_route
from linefollow_env.route import RouteBank
from linefollow_env.scenario import resolve_scenario

pytest.importorskip("numba")
from linefollow_env import segment_search

PAPER_ROUTES = ("route1", "route2", "route3", "route4")
#: Generated routes per preset: all 1000 with LINEFOLLOW_FULL_TRACKS=1, else a modest sample.
GENERATED = 1000 if os.environ.get("LINEFOLLOW_FULL_TRACKS") == "1" else 24
#: Offsets from the line's edge (m) of the probe points: at the edge to the last bits, and near it.
EDGE_OFFSETS = (0.0, 1e-17, -1e-17, 1e-15, -1e-15, 1e-12, -1e-12, 1e-10, -1e-10, 1e-9, -1e-9, 2e-9, -2e-9, 1e-3, -1e-3)


def generated_scenarios(preset: str, count: int) -> list:
    config = RouteGeneratorConfig.coerce(preset)
    return [random_route(np.random.default_rng(seed), config) for seed in range(count)]


def probe_points(route, rng, count=400):
    """Points at and near the painted line's edges (both sides), along the whole route, and a
    few across it: (x, y, progress used for the window, segment hint)."""
    half_width = 0.5 * route.line_width_m
    s = rng.uniform(0.0, route.total_length_m, count)
    points = []
    for k, progress in enumerate(s):
        x, y, tangent = (float(v) for v in route.point_at(progress))
        nx, ny = -math.sin(tangent), math.cos(tangent)
        offset = EDGE_OFFSETS[k % len(EDGE_OFFSETS)]
        side = 1.0 if k % 2 else -1.0
        lateral = side * (half_width + offset) if k % 5 else rng.uniform(-3 * half_width, 3 * half_width)
        points.append((x + lateral * nx, y + lateral * ny, progress, int(route.segment_at(progress))))
    return points


def check_points(route, rng) -> int:
    """``_sees_line`` (plain and painted) against ``_nearest`` (plain and painted) at probe points; returns
    how many points the exact search put within the half width (so a test can see both answers occur)."""
    seg_f, seg_i, _, _ = RouteBank([route]).packed()
    half_width = 0.5 * route.line_width_m
    window = route.window_m
    inside = 0
    for x, y, progress, hint in probe_points(route, rng):
        lo, hi = int(route.window_lo[hint]), int(route.window_hi[hint])
        s_from, s_to = progress - window, progress + window
        exact = segment_search._nearest(x, y, lo, hi, s_from, s_to, seg_f, seg_i)[0] <= half_width
        fast = segment_search._sees_line(x, y, lo, hi, s_from, s_to, seg_f, seg_i, half_width)
        assert fast == exact, (route.name, x, y, progress)
        exact_painted = segment_search._nearest_painted(x, y, lo, hi, s_from, s_to, seg_f, seg_i)[0] <= half_width
        fast_painted = segment_search._sees_line_painted(x, y, lo, hi, s_from, s_to, seg_f, seg_i, half_width)
        assert fast_painted == exact_painted, (route.name, x, y, progress)
        inside += exact
        # The reach filter passes over a segment only where no point within the reach can see it.
        for j in range(lo, hi + 1):
            reach = half_width + 0.05 + segment_search.SEES_SLACK_M
            if not segment_search._within_reach(x, y, j, s_from, s_to, seg_f, seg_i, reach):
                for angle in np.linspace(0.0, 2.0 * math.pi, 9)[:-1]:
                    px, py = x + 0.05 * math.cos(angle), y + 0.05 * math.sin(angle)
                    assert not segment_search._sees_line(px, py, j, j, s_from, s_to, seg_f, seg_i, half_width)
    return inside


@pytest.mark.parametrize("name", PAPER_ROUTES)
def test_sensor_test_equals_the_exact_search_at_the_line_edge_on_paper_routes(name):
    inside = check_points(resolve_scenario(name).route, np.random.default_rng(0))
    assert 0 < inside < 400


@pytest.mark.parametrize("preset", ["paper", "competition"])
def test_sensor_test_equals_the_exact_search_at_the_line_edge_on_generated_routes(preset):
    rng = np.random.default_rng(1)
    for scenario in generated_scenarios(preset, min(GENERATED, 24)):
        check_points(scenario.route, rng)


def readings_step_by_step(scenarios, steps=250, seed=0):
    """Step a numba and a numpy simulator (one robot per route) under the same random manoeuvre
    duties; assert the readings and bits are equal at every step. Returns how many robot-steps
    saw the line under some but not all sensors (the readings that the edge decides)."""
    robot = default_robot()
    sims = {}
    for backend in ("numpy", "numba"):
        sim = BatchSimulator(
            [s.route for s in scenarios], robot, len(scenarios), [s.floor for s in scenarios], backend=backend
        )
        sim.reset(np.arange(len(scenarios)), [s.start for s in scenarios])
        sims[backend] = sim
    table = manoeuvre_duties(robot.manoeuvres, 5)
    rng = np.random.default_rng(seed)
    partial = 0
    np.testing.assert_array_equal(sims["numba"].bits, sims["numpy"].bits)
    for step in range(steps):
        # Mostly straight on, sometimes a hard turn: robots stay near the line and also cross its edges.
        duties = table[np.clip(5 + rng.integers(-2, 3, len(scenarios)) * (rng.random(len(scenarios)) < 0.3), 0, 10)]
        for sim in sims.values():
            sim.step(np.ascontiguousarray(duties))
        fast, exact = sims["numba"], sims["numpy"]
        assert np.array_equal(fast.bits, exact.bits), f"step {step}: readings differ"
        np.testing.assert_array_equal(fast.reading, exact.reading)
        np.testing.assert_array_equal(fast.float_state, exact.float_state)
        partial += int(np.count_nonzero((exact.reading != 0) & (exact.reading != 255)))
    return partial


@pytest.mark.parametrize("name", PAPER_ROUTES)
def test_kernel_readings_equal_the_exact_path_step_by_step_on_paper_routes(name):
    scenario = resolve_scenario(name)
    assert readings_step_by_step([scenario] * 16) > 0


@pytest.mark.parametrize("preset", ["paper", "competition"])
def test_kernel_readings_equal_the_exact_path_step_by_step_on_generated_routes(preset):
    scenarios = generated_scenarios(preset, GENERATED)
    for start in range(0, len(scenarios), 250):
        assert readings_step_by_step(scenarios[start : start + 250], seed=start) > 0


def test_nearest_search_equals_the_search_that_measures_every_segment():
    """The kernel's nearest-segment search passes over segments certainly farther than the nearest
    so far (squared distances, arcs' radial bands); the result -- distance, arc length and segment,
    the first of equals -- is the full search's, to the bit: at the line's edges, across the route
    up to a metre off, at points equidistant from a corner's two straights, on paper and generated routes."""
    from numba import njit

    full = njit(segment_search._make_nearest(False, look_past=False))
    full_painted = njit(segment_search._make_nearest(True, look_past=False))
    rng = np.random.default_rng(7)
    routes = [resolve_scenario(name).route for name in PAPER_ROUTES]
    routes += [s.route for preset in ("paper", "competition") for s in generated_scenarios(preset, 12)]
    passed_over = 0
    for route in routes:
        bank = RouteBank([route])
        seg_f, seg_i = bank.packed()[:2]
        points = probe_points(route, rng, count=300)
        for progress in rng.uniform(0.0, route.total_length_m, 300):  # up to a metre off the line
            x, y, _ = (float(v) for v in route.point_at(progress))
            dx, dy = rng.uniform(-1.0, 1.0, 2)
            points.append((x + dx, y + dy, progress, int(route.segment_at(progress))))
        for j in range(len(seg_f) - 1):  # on the bisector of each joint: as far from both pieces (ties)
            joint = float(seg_f[j + 1, segment_search.st.S0])
            x, y, after = (float(v) for v in route.point_at(joint))
            before = float(route.point_at(max(joint - 1e-6, 0.0))[2])
            bx, by = math.cos(after) - math.cos(before), math.sin(after) - math.sin(before)
            norm = math.hypot(bx, by)
            if norm < 1e-9:  # no corner
                continue
            for distance in (0.01, 0.1, 0.5, -0.1):
                points.append((x + distance * bx / norm, y + distance * by / norm, joint, j))
        for x, y, progress, hint in points:
            lo, hi = seg_i[hint, segment_search.st.WINDOW_LO], seg_i[hint, segment_search.st.WINDOW_HI]
            s_from, s_to = progress - bank.window_m, progress + bank.window_m
            for search, reference in ((segment_search._nearest, full), (segment_search._nearest_painted, full_painted)):
                got = search(x, y, lo, hi, s_from, s_to, seg_f, seg_i)
                expected = reference(x, y, lo, hi, s_from, s_to, seg_f, seg_i)
                assert got == expected, (route.name, x, y, got, expected)
            passed_over += hi > lo
    assert passed_over > 1000  # windows of more than one segment: there was something to pass over
