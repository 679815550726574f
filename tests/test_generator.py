"""Procedural routes: valid, never self-touching, deterministic, followable."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from linefollow_env import default_robot
from linefollow_env.generator import RouteGeneratorConfig, completion_study, random_route
from linefollow_env.geometry import route_self_contacts
from linefollow_env.scenario import CLEARANCE_MARGIN_M, load_scenario, save_scenario


@pytest.fixture(scope="module")
def thousand():
    return [random_route(np.random.default_rng(seed)) for seed in range(1000)]


def test_thousand_routes_are_valid_and_never_touch_themselves(thousand):
    scenarios = thousand
    config = RouteGeneratorConfig().resolve(default_robot())
    lo, hi = config.total_length_m
    for scenario in scenarios:
        route = scenario.route
        assert lo - 1e-9 <= route.total_length_m <= hi + 1e-9
        assert route_self_contacts(route, route.line_width_m + CLEARANCE_MARGIN_M) == []
        assert route.line_width_m >= default_robot().sensors.pitch_m
        first = scenario.route_spec[0]
        assert first.tag == "straight" and first.length_m >= config.lead_in_m
        assert scenario.route_spec[-1].tag == "straight"


def test_generator_rules_hold(thousand):
    scenarios = thousand
    c = RouteGeneratorConfig().resolve()
    corners = 0
    for scenario in scenarios:
        specs = scenario.route_spec
        for i, spec in enumerate(specs):
            if spec.tag == "arc":
                assert c.arc_radius_m[0] <= spec.radius_m <= c.arc_radius_m[1]
            if spec.tag == "corner":
                corners += 1
                assert c.corner_angle_deg[0] <= spec.angle_deg <= c.corner_angle_deg[1] <= 90  # the paper preset
                for neighbour in (specs[i - 1], specs[i + 1]):
                    assert neighbour.tag == "straight" and neighbour.length_m >= c.corner_straight_m
    assert corners > 50  # corners do occur


def test_same_seed_same_route_and_different_seeds_differ():
    a = random_route(np.random.default_rng(42))
    b = random_route(np.random.default_rng(42))
    c = random_route(np.random.default_rng(43))
    assert a == b and a.route.pieces == b.route.pieces
    assert a != c


def test_a_generated_route_saves_and_loads_equal(tmp_path):
    scenario = random_route(np.random.default_rng(7))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_scenario(save_scenario(scenario, tmp_path / "random.xml")) == scenario


def test_defaults_follow_the_robot_geometry():
    robot = default_robot()
    bigger = robot.with_changes(sensors=robot.sensors.__class__(pitch_m=0.2, offset_m=0.5))
    small, large = RouteGeneratorConfig().resolve(robot), RouteGeneratorConfig().resolve(bigger)
    assert large.arc_radius_m[0] > small.arc_radius_m[0]
    assert large.line_width_m == pytest.approx(0.3)
    route = random_route(np.random.default_rng(0), robot=bigger)
    assert route.route.line_width_m == pytest.approx(0.3)


def test_bad_configuration_is_named():
    with pytest.raises(ValueError, match="corner_angle_deg"):
        RouteGeneratorConfig(corner_angle_deg=(30.0, 160.0)).resolve()  # at most 150 (CORNER_MAX_DEG)


def test_the_five_manoeuvre_controller_completes_at_least_95_percent():
    study = completion_study(100, seed=0)
    assert study["rate"] >= 0.95, study["failures"]
    assert sum(study["causes"].values()) == 100


@pytest.mark.parametrize("n", ["0", "-3", "x", "100001", "1000000000"])
def test_the_completion_study_command_refuses_a_route_count_out_of_its_range(n, capsys):
    """All routes run at once in one batch (~30 KB each): N is bounded so a mistyped one fails at once."""
    from linefollow_env.generator import MAX_BATCH_ROUTES
    from linefollow_env.generator.__main__ import main

    assert MAX_BATCH_ROUTES == 100_000
    with pytest.raises(SystemExit) as stop:
        main([n])
    assert stop.value.code == 2
    assert f"N={n!r} is invalid: expected an integer 1..100000 (routes)" in capsys.readouterr().err


def test_bad_generator_inputs_are_named_at_once():
    import gymnasium as gym

    from linefollow_env.generator import RouteGeneratorConfig, random_route
    from linefollow_env.parameters import ParameterError

    for value in (-5, (-5.0, 10.0), (1e7, 2e7), (20.0, 10.0)):
        with pytest.raises(ParameterError, match=r"route_config.total_length_m=.* is invalid"):
            RouteGeneratorConfig(total_length_m=value)
    for rng in (7, None, "seed"):
        with pytest.raises(TypeError, match=r"rng=.* is invalid: expected a numpy Generator"):
            random_route(rng)
    with pytest.raises(ValueError, match=r"route_config is for generated routes \(route='random'\), got route='route1"):
        gym.make("LineFollow-v0", route="route1", route_config="competition")
