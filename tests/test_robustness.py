"""Randomised evaluation (linefollow_agents.robustness): the same robots for both controllers,
each episode its own route's alone, the spreads really applied, named errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch
from linefollow_agents.observer import ObserverPolicy, load_observer
from linefollow_agents.robustness import MAX_EPISODES, evaluate_randomized, randomization_keys
from linefollow_env.randomization import DomainRandomization

SPREAD = {"motor_gain_spread": 0.05}


def test_the_5_mode_against_itself_is_one_on_every_robot():
    """Ratios pair episode k of the policy with episode k of the 5-mode: the 5-mode against itself
    gives exactly 1 on every randomised robot (a pairing off by one seed would not)."""
    (row,) = evaluate_randomized(HandCodedPolicy(5), ["route4"], SPREAD, episodes=3)
    assert row["episodes"] == row["completed"] == row["manoeuvre5_completed"] == row["compared"] == 3
    for key in ("lateral_rmse", "heading_mse", "rms_wheel_speed_difference", "mean_speed"):
        for name in ("median", "min", "max"):
            assert row[f"{key}_ratio_to_manoeuvre5_{name}"] == 1.0


def test_each_episode_is_its_route_and_seed_alone():
    """The summary's medians and ratios equal those computed from one-route evaluations, each with its
    own seed, of the policy and the 5-mode (no batch neighbour changes an episode)."""
    policy = ObserverPolicy(load_observer())
    rows = evaluate_randomized(policy, ["route2", "route4"], SPREAD, episodes=3, first_seed=5)
    for row, route in zip(rows, ["route2", "route4"], strict=True):
        assert row["seeds"] == [5, 7]
        mine = [evaluate_batch(policy, [route], randomize=SPREAD, seeds=[s])[0] for s in (5, 6, 7)]
        theirs = [evaluate_batch(HandCodedPolicy(5), [route], randomize=SPREAD, seeds=[s])[0] for s in (5, 6, 7)]
        assert row["median_lateral_rmse_m"] == float(np.median([m["lateral_rmse_m"] for m in mine]))
        ratios = [m["heading_mse_rad2"] / t["heading_mse_rad2"] for m, t in zip(mine, theirs, strict=True)]
        assert row["heading_mse_ratio_to_manoeuvre5_median"] == float(np.median(ratios))
        assert row["heading_mse_ratio_to_manoeuvre5_min"] == min(ratios)
        assert row["heading_mse_ratio_to_manoeuvre5_max"] == max(ratios)


def test_the_spread_changes_the_robots():
    """Unequal wheel gains make a robot drive differently from the nominal one and from the other
    episodes: the 5-mode's errors differ episode to episode and from the nominal episode's."""
    nominal = evaluate_batch(HandCodedPolicy(5), ["route2"])[0]["lateral_rmse_m"]
    varied = [
        evaluate_batch(HandCodedPolicy(5), ["route2"], randomize={"motor_gain_spread": 0.1}, seeds=[s])[0]
        for s in range(3)
    ]
    values = [v["lateral_rmse_m"] for v in varied]
    assert len(set(values)) == 3 and nominal not in values
    assert all(math.isfinite(v) for v in values)


def test_keys_and_their_types_are_the_randomisations():
    keys = randomization_keys()
    assert set(keys) == {f for f in DomainRandomization.__dataclass_fields__}
    assert keys["motor_gain_spread"] is float and keys["actuator_latency_steps_max"] is int


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"episodes": 0}, "episodes=0 is invalid"),
        ({"episodes": MAX_EPISODES + 1}, f"expected an integer 1..{MAX_EPISODES}"),
        ({"episodes": True}, "episodes=True"),
        ({"first_seed": -1}, "first_seed=-1"),
        ({"randomize": {"motor_gain_spread": 0.0}}, "sets no spread"),
        ({"randomize": {"wheel_slip": 0.1}}, "wheel_slip"),
        ({"randomize": {"motor_gain_spread": 1.0}}, r"motor_gain_spread=1(\.0)? is invalid"),
        ({"routes": []}, "no routes"),
        ({"routes": ["route1"] * 11, "episodes": MAX_EPISODES}, "11 routes x 1000 episodes = 11000 episodes"),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    arguments = {"routes": ["route1"], "randomize": SPREAD, "episodes": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        evaluate_randomized(HandCodedPolicy(5), **arguments)


def test_cli_prints_the_randomised_comparison(capsys):
    from linefollow_experiments import evaluate_command

    code = evaluate_command.main(
        [
            "--policy",
            "manoeuvre5",
            "--route",
            "route4",
            "--randomize",
            "motor_gain_spread=0.05",
            "--episodes",
            "2",
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["randomize"] == SPREAD and out["episodes"] == 2
    (row,) = out["routes"]
    assert row["route"] == "route4" and row["completed"] == 2 and row["lateral_rmse_ratio_to_manoeuvre5_median"] == 1.0
