"""Model selection (``[selection]``): a run ships the candidate best on the validation routes,
whose seeds no other route set uses; a bad ``[selection]`` table is refused by name."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch, load_policy
from linefollow_agents.selection import VALIDATION_SEED_START, select_checkpoint, validation_routes
from linefollow_agents.table_search import HELDOUT_SEEDS as TABLE_HELDOUT_SEEDS
from linefollow_agents.table_search import SCORE_KEYS, TRAINING_SEED_START, score
from linefollow_agents.train import train
from linefollow_agents.train_config import HELDOUT_SEED_START, POLICIES_DIR, SelectionConfig, TrainConfig, load_config
from linefollow_experiments.cli import main as cli_main

ROUTES = 3


def tiny_config(every: int) -> TrainConfig:
    return TrainConfig(
        name="tiny_sel",
        algo="ppo",
        action_mode="steer",
        total_timesteps=1024,
        n_envs=4,
        selection=SelectionConfig(every=every, routes=ROUTES),
        algo_kwargs={"n_steps": 64, "batch_size": 128, "n_epochs": 1, "policy_kwargs": {"net_arch": [8, 8]}},
    )


def _weights(model) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in model.policy.parameters()]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("selection")
    # The same cadence as the user's checkpoints, so each candidate is also on disk to compare with.
    result = train(tiny_config(256), out, checkpoint_every=256, progress=False)
    return out, result


def test_the_run_ships_the_candidate_with_the_lowest_validation_objective(run):
    out, result = run
    record = result.metadata["selection"]
    steps = [c["steps"] for c in record["candidates"]]
    assert steps == [256, 512, 768, 1024] and record["trained_timesteps"] == 1024
    # A few thousand steps complete no validation route: no ratio, objective None (JSON's inf).
    objectives = [math.inf if c["objective"] is None else c["objective"] for c in record["candidates"]]
    completed = [c["completed"] for c in record["candidates"]]
    chosen = steps[min(range(len(steps)), key=lambda k: (objectives[k], -completed[k], k))]
    assert record["chosen_steps"] == chosen
    assert result.metadata["training"]["timesteps"] == chosen
    # The shipped file holds that checkpoint's network ...
    from stable_baselines3 import PPO

    shipped = PPO.load(out / "tiny_sel.zip", device="cpu")
    saved = PPO.load(out / "checkpoints" / f"tiny_sel_{chosen}_steps.zip", device="cpu")
    for a, b in zip(_weights(shipped), _weights(saved), strict=True):
        np.testing.assert_array_equal(a, b)
    # ... and driving the validation routes again gives the objective the record holds.
    routes = validation_routes(ROUTES)
    rows = evaluate_batch(load_policy(out / "tiny_sel.zip", trust=True), routes)
    again = score(rows, evaluate_batch(HandCodedPolicy(5), routes), both_completed=True)
    assert again["objective"] == pytest.approx(min(objectives), rel=1e-12)
    assert json.loads((out / "tiny_sel.json").read_text())["selection"] == record


def test_selection_keeps_the_candidate_best_on_the_validation_routes(run):
    """Candidates that complete validation routes (the shipped policies) against one that completes
    none (the tiny run's): the lowest finite objective wins, and re-scoring gives each recorded one."""
    out, _ = run
    routes = validation_routes(ROUTES)
    reference = evaluate_batch(HandCodedPolicy(5), routes)
    files = [(1, POLICIES_DIR / "ppo_steer.zip"), (2, out / "checkpoints" / "tiny_sel_256_steps.zip")]
    files.append((3, POLICIES_DIR / "ppo_pwm.zip"))
    record = select_checkpoint(files, ROUTES)
    expected = [
        score(evaluate_batch(load_policy(f, trust=True), routes), reference, both_completed=True) for _, f in files
    ]
    for entry, again in zip(record["candidates"], expected, strict=True):
        assert entry["completed"] == again["completed"]
        assert entry["objective"] == (None if again["objective"] == math.inf else again["objective"])
    assert record["candidates"][1]["objective"] is None
    finite = [(e["objective"], e["steps"]) for e in record["candidates"] if e["objective"] is not None]
    assert len(finite) == 2 and record["chosen_steps"] == min(finite)[1]


def test_equal_candidates_keep_the_earliest(run):
    out, _ = run
    path = out / "checkpoints" / "tiny_sel_256_steps.zip"
    record = select_checkpoint([(100, path), (200, path)], ROUTES)
    first, second = record["candidates"]
    assert first["objective"] == second["objective"] and record["chosen_steps"] == 100


def test_validation_routes_use_seeds_of_their_own():
    routes = validation_routes(10)
    seeds = [int(r.name.split(":")[1]) for r in routes]
    assert seeds == list(range(VALIDATION_SEED_START, VALIDATION_SEED_START + 10))
    for seed in seeds:  # never a training, held-out or table-search route
        assert seed >= HELDOUT_SEED_START and seed not in TABLE_HELDOUT_SEEDS
        assert not TRAINING_SEED_START <= seed < HELDOUT_SEED_START
    presets = {r.name.split(":")[0] for r in routes}
    assert presets == {"paper", "competition0.5", "competition1"}
    again = validation_routes(10)
    for a, b in zip(routes, again, strict=True):
        np.testing.assert_array_equal(a.route.px, b.route.px)
        np.testing.assert_array_equal(a.route.length, b.route.length)


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"every": 0}, "every=0"),
        ({"every": True}, "every=True"),
        ({"every": 2.5}, "every=2.5"),
        ({"every": 100, "routes": 0}, "routes=0"),
        ({"every": 100, "routes": 1001}, "routes=1001"),
        ({"routes": 5}, "needs 'every'"),
        ({"every": 100, "folds": 2}, "folds"),
        (5, "selection=5"),
    ],
)
def test_a_bad_selection_table_is_refused_by_name(table, match):
    data = {"name": "x", "algo": "ppo", "action_mode": "steer", "total_timesteps": 10, "selection": table}
    with pytest.raises(ValueError, match=match):
        TrainConfig.from_dict(data)


def test_the_shipped_steer_recipe_selects_and_the_cli_refuses_a_bad_table(tmp_path, capsys):
    config = load_config("ppo_steer")
    assert config.selection == SelectionConfig(every=500_000, routes=40)
    assert TrainConfig.from_dict(config.to_dict()).selection == config.selection
    bad = tmp_path / "bad.toml"
    bad.write_text('algo = "ppo"\naction_mode = "steer"\ntotal_timesteps = 10\n[selection]\nevery = -3\n')
    assert cli_main(["train", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("linefollow train:") and "every=-3" in err and "Traceback" not in err


def test_the_shipped_steer_policy_is_the_best_candidate_of_its_run():
    metadata = json.loads((POLICIES_DIR / "ppo_steer.json").read_text())
    record = metadata["selection"]
    objectives = [c["objective"] for c in record["candidates"]]
    assert record["chosen_steps"] == record["candidates"][int(np.argmin(objectives))]["steps"]
    assert metadata["training"]["timesteps"] == record["chosen_steps"] <= record["trained_timesteps"]
    assert record["validation_seeds"] == [VALIDATION_SEED_START, VALIDATION_SEED_START + record["routes"] - 1]


def _row(completed: bool, lateral_m: float, heading_mse: float, steps: int = 100) -> dict:
    return {
        "completed": completed,
        "steps": steps,
        "lateral_mse_m2": lateral_m**2,
        "lateral_rmse_m": lateral_m,
        "heading_mse_rad2": heading_mse,
        "rms_wheel_speed_difference_m_s": 0.1,
        "mean_speed_m_s": 0.6,
        "progress_m": 0.6 * steps * 0.02,
        "time_s": steps * 0.02,
    }


def test_selection_scores_only_the_routes_both_complete():
    """Three routes the 5-mode completes at lateral 0.02 m, heading 1e-3. The candidate: two at half
    its lateral error and its heading, one failed while circling (heading 3.0 rad^2). Over the routes
    both complete: lateral 0.5, no violation, + FAIL_PENALTY (2) for the failure = 2.5. Over all three,
    the failed route's heading makes the pooled heading ratio (1e-3 + 1e-3 + 3) / 3e-3 ~ 1000."""
    reference = [_row(True, 0.02, 1e-3) for _ in range(3)]
    rows = [_row(True, 0.01, 1e-3), _row(True, 0.01, 1e-3), _row(False, 0.5, 3.0)]
    fair = score(rows, reference, both_completed=True)
    assert fair["completed"] == 2
    assert fair["lateral_ratio_route_mean"] == pytest.approx(0.5, rel=1e-12)
    assert fair["violation"] == 0.0 and fair["route_violation"] == 0.0
    assert fair["objective"] == pytest.approx(2.5, rel=1e-12)
    unfair = score(rows, reference)
    assert unfair["heading_ratio"] == pytest.approx((2e-3 + 3.0) / 3e-3, rel=1e-12)
    assert unfair["objective"] > 1000 * fair["objective"]
    # A candidate that completes nothing the 5-mode completes has no ratio at all: inf, never chosen.
    none = score([_row(False, 0.5, 3.0)] * 3, reference, both_completed=True)
    assert none["objective"] == math.inf and none["completed"] == 0
    # Both kinds of result carry the same keys, the ones SCORE_KEYS names for the no-ratio case.
    assert list(none) == list(fair) == ["completed", "routes", *SCORE_KEYS]
