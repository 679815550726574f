"""The calibration tool runs, is repeatable with a seed, and checks itself against the env."""

from __future__ import annotations

import json

import pytest

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.rollout import rollout
from linefollow_env import LineFollowEnv, RobotParams
from linefollow_experiments import calibrate, paper


def run_quick(tmp_path, seed: int, name: str) -> dict:
    path = tmp_path / f"{name}.json"
    assert calibrate.main(["--quick", "--seed", str(seed), "--workers", "1", "--json", str(path)]) == 0
    return json.loads(path.read_text())


def test_quick_calibration_is_repeatable_and_matches_the_env(tmp_path, capsys):
    first, second = run_quick(tmp_path, 3, "first"), run_quick(tmp_path, 3, "second")
    capsys.readouterr()
    for fit in (first, second):
        assert fit["calibration"].pop("wall_time_s") >= 0
    assert first == second, "same seed, same fit"
    fit = first["calibration"]
    assert fit["env_check_identical"] is True  # the batched search re-checked through LineFollowEnv
    cells = fit["cells"]
    # The 16 cells of Tables I and II, with the paper's numbers as experiments/paper.py holds them.
    assert sorted((c["table"], c["route"], c["mode"]) for c in cells) == sorted(
        (t, r, m) for t in ("I", "II") for r in (1, 2, 3, 4) for m in (3, 5)
    )
    for c in cells:
        table = paper.HEADING_TABLE if c["table"] == "I" else paper.LATERAL_TABLE
        assert c["paper"] == table[f"manoeuvre{c['mode']}"][c["route"] - 1]
        assert c["ratio"] == pytest.approx(c["ours"] / c["paper"], rel=1e-12)
    assert {c["metric"] for c in cells if c["table"] == "II"} == {fit["lateral_reading"]}


def test_the_written_fit_is_what_the_env_does_with_that_robot(tmp_path, capsys):
    """One cell recomputed here from the JSON's robot, through the single env and the scalar controller."""
    record = run_quick(tmp_path, 5, "fit")
    capsys.readouterr()
    robot = RobotParams.from_dict(record["robot"])
    fit = record["calibration"]
    cell = next(c for c in fit["cells"] if c["table"] == "I" and c["route"] == 1 and c["mode"] == 5)
    env = LineFollowEnv(route=calibrate.scenario("route1", fit["line_width_m"]), action_mode="manoeuvre5", robot=robot)
    assert rollout(env, ManoeuvreController(5)).metrics["heading_mse_rad2"] == cell["ours"]


def test_json_into_a_missing_folder_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        calibrate.main(["--quick", "--json", str(tmp_path / "missing" / "fit.json")])
    assert exit_info.value.code == 2
    assert "--json" in capsys.readouterr().err
