"""The calibration tool runs, is repeatable with a seed, and checks itself against the env."""

from __future__ import annotations

import json
from importlib import resources

import pytest

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.rollout import rollout
from linefollow_env import LineFollowEnv, RobotParams, default_robot, shipped_robot
from linefollow_env.parameters import SHIPPED_ROBOTS, ParameterError
from linefollow_env.scenario import resolve_scenario
from linefollow_experiments import calibrate, calibrate_command, paper
from linefollow_experiments.cli import main as cli_main
from linefollow_experiments.reproduce import run_all
from linefollow_experiments.text_numbers import text_targets


def run_quick(tmp_path, seed: int, name: str) -> dict:
    path = tmp_path / f"{name}.json"
    assert calibrate_command.main(["--quick", "--seed", str(seed), "--workers", "1", "--json", str(path)]) == 0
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
    from linefollow_experiments.cli import main

    assert main(["calibrate", "--quick", "--json", str(tmp_path / "missing" / "fit.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("linefollow calibrate: --json") and "does not exist" in err and "Traceback" not in err


def test_quick_fit_records_the_texts_numbers_and_the_subsets(tmp_path, capsys):
    record = run_quick(tmp_path, 2, "text")
    capsys.readouterr()
    fit = record["calibration"]
    assert fit["env_check_identical"] is True  # includes the maximum deviations and the approach distances
    assert [row["number"] for row in fit["text_numbers"]] == list(text_targets())
    for row in fit["text_numbers"]:
        assert row["paper"] == text_targets()[row["number"]]
        assert row["ratio"] == pytest.approx(row["ours"] / row["paper"], rel=1e-12)
    assert set(fit["subsets"]) == {"joint", "tables", "text"}
    parts = fit["objective_parts"]
    assert fit["objective"] == pytest.approx(parts["tables"] + fit["text_weight"] * parts["text"] + parts["penalty"])


def test_the_shipped_robot_files_load_by_name_and_hold_their_recorded_numbers():
    """Each shipped robot's recorded cells and text numbers are what `linefollow reproduce` measures with it."""
    assert shipped_robot("default") == default_robot()
    for name in SHIPPED_ROBOTS:
        robot = shipped_robot(name)
        record = json.loads(resources.files("linefollow_env").joinpath(f"data/robot_{name}.json").read_text())
        results = run_all({route: resolve_scenario(route) for route in paper.ROUTES}, robot, progress=False)
        for cell in record["calibration"]["cells"]:
            route, mode = f"route{cell['route']}", f"manoeuvre{cell['mode']}"
            assert float(results[route, mode].metrics[cell["metric"]]) == cell["ours"], (name, cell)
        for row in record["calibration"].get("text_numbers", []):
            if row["number"].startswith("reach_"):
                route, mode = row["number"].split("_")[1:3]
                assert results[route, mode].reach_distance_m == row["ours"], (name, row)


def test_an_unknown_robot_name_is_refused_clearly(capsys):
    with pytest.raises(ParameterError, match="'nope' is invalid: expected one of"):
        shipped_robot("nope")
    assert cli_main(["reproduce", "--robot", "nope", "--no-figures", "--no-learned"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--robot 'nope' is invalid" in err and len(err.splitlines()) == 1
