"""Learning curves: every checkpoint of a run evaluated on the fixed held-out routes, each point
equal to a plain evaluation of that checkpoint."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from test_training_contract import tiny_config

from linefollow_agents.evaluate import evaluate_batch, load_policy
from linefollow_agents.learning_curve import CURVE_SEEDS, checkpoint_files, curve_point, learning_curve
from linefollow_agents.train import train
from linefollow_agents.train_config import HELDOUT_SEEDS
from linefollow_experiments.cli import main as cli_main


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    train(tiny_config(), out, total_timesteps=768, checkpoint_every=256, progress=False)
    return out


def test_the_curve_routes_are_held_out_and_fixed():
    assert list(CURVE_SEEDS) == list(HELDOUT_SEEDS)[:20]


def test_each_point_is_the_checkpoints_own_evaluation(run):
    curve = learning_curve(run, CURVE_SEEDS[:3], trust=True)
    assert [p["steps"] for p in curve["points"]] == [256, 512, 768]
    assert curve["policy"] == "tiny_ppo" and curve["seeds"] == [CURVE_SEEDS[0], CURVE_SEEDS[2]]
    for point, (steps, path) in zip(curve["points"], checkpoint_files(run), strict=True):
        rows = evaluate_batch(load_policy(path, trust=True), [f"random:{s}" for s in CURVE_SEEDS[:3]])
        assert point["mean_return"] == np.mean([r["episode_return"] for r in rows])
        done = [r["lateral_rmse_m"] for r in rows if r["completed"]]
        assert point["completion_rate"] == len(done) / 3
        assert point["lateral_rmse_m_mean"] == (np.mean(done) if done else pytest.approx(float("nan"), nan_ok=True))
        assert point["steps"] == steps


def test_curve_point_averages_return_over_all_routes_and_rmse_over_completed_ones():
    rows = [
        {"episode_return": 10.0, "completed": True, "lateral_rmse_m": 0.02},
        {"episode_return": -30.0, "completed": False, "lateral_rmse_m": 0.5},
        {"episode_return": 20.0, "completed": True, "lateral_rmse_m": 0.04},
    ]
    point = curve_point(100, rows)
    assert point == {"steps": 100, "mean_return": 0.0, "completion_rate": 2 / 3, "lateral_rmse_m_mean": 0.03}


def test_the_command_writes_the_png_and_json_and_refuses_untrusted_or_empty_runs(run, tmp_path, capsys):
    out = tmp_path / "curve.png"
    assert cli_main(["learning-curve", str(run), "--routes", "2", "--out", str(out), "--json", "--trust"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    points = json.loads(out.with_suffix(".json").read_text())["points"]
    assert [p["steps"] for p in points] == [256, 512, 768]
    capsys.readouterr()
    assert cli_main(["learning-curve", str(run), "--routes", "2", "--out", str(out)]) == 2
    assert "--trust" in capsys.readouterr().err
    assert cli_main(["learning-curve", str(tmp_path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no checkpoint files" in err and "--checkpoint-every" in err
    assert cli_main(["learning-curve", str(run), "--routes", "0", "--out", str(out)]) == 2
    assert "--routes" in capsys.readouterr().err
    # A file where the run's folder or its final .zip belongs: named, one line (a .txt --final was a traceback).
    text = tmp_path / "notarun.txt"
    text.write_text("x")
    for argv, message in (
        ([str(text)], "is a file: give the run's folder"),
        ([str(run), "--trust", "--final", str(text)], "expected the run's final model, a .zip file"),
    ):
        assert cli_main(["learning-curve", *argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err


def test_the_kept_candidate_is_read_from_the_models_metadata(tmp_path):
    from linefollow_experiments.learning_curve_command import _selected_steps

    model = tmp_path / "m.zip"
    assert _selected_steps(model) is None  # no metadata beside it
    for metadata, expected in (
        ({"selection": {"chosen_steps": 1500000}}, 1500000),
        ({"selection": {"chosen_steps": "1500000"}}, None),
        ({"selection": {"chosen_steps": True}}, None),
        ({"training": {}}, None),
        ([1, 2], None),
    ):
        model.with_suffix(".json").write_text(json.dumps(metadata))
        assert _selected_steps(model) == expected
    model.with_suffix(".json").write_text("{not json")
    assert _selected_steps(model) is None
