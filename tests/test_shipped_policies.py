"""The shipped policies: our own files (hash-checked), their metadata, and they still complete Route-1..4."""

from __future__ import annotations

import json
import os
from typing import Any

import pytest

pytest.importorskip("stable_baselines3")

from linefollow_agents.evaluate import SHIPPED_POLICIES, evaluate_shipped_on_paper_routes, load_policy
from linefollow_agents.train import sha256_of
from linefollow_agents.train_config import HELDOUT_SEED_START, POLICIES_DIR
from linefollow_env.parameters import EpisodeParams, RobotParams, default_robot
from linefollow_env.scenario import PAPER_ROUTES, resolve_scenario

MAX_FILE_BYTES = 1_000_000


@pytest.mark.parametrize("name", SHIPPED_POLICIES)
def test_shipped_files_are_small_hashed_and_documented(name):
    model = POLICIES_DIR / f"{name}.zip"
    meta = json.loads((POLICIES_DIR / f"{name}.json").read_text())
    assert model.stat().st_size < MAX_FILE_BYTES
    assert meta["sha256"] == sha256_of(model)
    assert meta["observation"]["description"]  # what the policy sees
    assert meta["training"]["route_seeds"][1] < HELDOUT_SEED_START  # never the held-out routes
    assert meta["training"]["wall_time_s"] > 0 and meta["training"]["timesteps"] > 0
    assert meta["heldout"]["n"] == 100 and meta["heldout"]["seeds"][0] == HELDOUT_SEED_START
    assert (POLICIES_DIR / f"{name}.toml").is_file()  # its training config


@pytest.mark.parametrize("name", SHIPPED_POLICIES)
def test_shipped_policies_were_trained_for_the_calibrated_robot(name):
    """A policy is tuned to one robot: a recalibration means retraining (see the metadata's command)."""
    meta = json.loads((POLICIES_DIR / f"{name}.json").read_text())
    assert meta["calibrated"]
    assert RobotParams.from_dict(meta["robot"]) == default_robot(), f"robot changed since {name} was trained"


#: Known misses of the shipped policies (strict: the test fails once one is fixed, to update this list).
KNOWN_FAILURES: dict[tuple[str, str], str] = {}
#: The issue's bar: lateral RMS at most this fraction of the 5-manoeuvre mode's on every paper route.
TARGET_RATIO = 0.7
#: ... and at least this many of the 100 held-out generated routes completed.
TARGET_HELDOUT_COMPLETED = 95


def _known(misses: dict[tuple[str, str], str]) -> list[Any]:
    """Every (shipped policy, paper route), the known ``misses`` as strict xfails with their reasons."""
    return [
        pytest.param(n, r, marks=pytest.mark.xfail(reason=misses[n, r], strict=True)) if (n, r) in misses else (n, r)
        for n in SHIPPED_POLICIES
        for r in PAPER_ROUTES
    ]


@pytest.fixture(scope="module")
def shipped_rows():
    return {(r["policy"], r["route"]): r for r in evaluate_shipped_on_paper_routes()}


@pytest.mark.parametrize(("name", "route"), _known(KNOWN_FAILURES))
def test_shipped_policies_complete_the_four_paper_routes(shipped_rows, name, route):
    row = shipped_rows[name, route]
    assert row["completed"], row
    assert row["progress_m"] == pytest.approx(resolve_scenario(route).route.total_length_m, abs=1e-6)
    assert row["time_to_complete_s"] == row["time_s"]
    # An RMS is at most the largest value it averages; the ratio is to the 5-mode's RMS of this row.
    assert 0 < row["lateral_rmse_m"] <= row["max_abs_lateral_m"] < EpisodeParams().off_route_lateral_m
    assert row["heading_rmse_rad"] == pytest.approx(row["heading_mse_rad2"] ** 0.5, rel=1e-12)
    assert row["lateral_rmse_ratio_to_manoeuvre5"] == row["lateral_rmse_m"] / row["manoeuvre5_lateral_rmse_m"]
    # ... and each number is the one recorded in the metadata when the policy was shipped.
    meta = json.loads((POLICIES_DIR / f"{name}.json").read_text())
    recorded = next(r for r in meta["paper_routes"] if r["route"] == route)
    for key in (
        "lateral_rmse_m",
        "heading_mse_rad2",
        "max_abs_lateral_m",
        "time_s",
        "lateral_rmse_ratio_to_manoeuvre5",
    ):
        assert row[key] == pytest.approx(recorded[key], rel=1e-6), key


#: Known misses of the lateral bar (strict: the test fails once one is met, to update this list).
LATERAL_MISSES = {
    ("ppo_pwm", "route2"): "0.72x at the 5-mode's speed (0.59x at 1.6x cruise, before the speed term): the centred "
    "reading's +-0.026 m band again",
    ("ppo_steer", "route2"): "1.04x: inside the centred reading's +-0.026 m band the reading says nothing",
    ("ppo_steer", "route3"): "0.86x: cuts Route-3's 90 deg corners wide at cruise speed (the PID: 0.15x)",
    ("ppo_residual", "route2"): "0.85x (its PID alone: 0.71x): the kept 0.5 M-step candidate's correction costs "
    "Route-2 precision inside the centred reading's band",
}
#: The equal-speed bar: a policy's mean speed within this fraction of the 5-mode's on every paper route.
SPEED_TOLERANCE = 0.05
#: Known misses of the speed bar (strict); none since ppo_pwm trains with the speed-tracking term.
SPEED_MISSES: dict[tuple[str, str], str] = {}


@pytest.mark.parametrize(("name", "route"), _known(LATERAL_MISSES))
def test_shipped_policies_track_the_line_closer_than_the_5_manoeuvre_mode(shipped_rows, name, route):
    """Lateral RMS against the hand-coded 5-manoeuvre mode's, both evaluated now on the same route."""
    row = shipped_rows[name, route]
    assert row["completed"]
    assert row["lateral_rmse_ratio_to_manoeuvre5"] <= TARGET_RATIO, row


@pytest.mark.parametrize(("name", "route"), _known(SPEED_MISSES))
def test_shipped_policies_drive_at_the_5_manoeuvre_modes_speed(shipped_rows, name, route):
    """Time-averaged errors compare only at equal speed: route progress / time within 5 % of the 5-mode's."""
    row = shipped_rows[name, route]
    five = row["manoeuvre5_mean_speed_m_s"]
    assert 0 < row["mean_speed_m_s"] * row["time_s"] <= row["progress_m"] + 1e-9  # progress from the start pose
    assert abs(row["mean_speed_m_s"] / five - 1.0) <= SPEED_TOLERANCE, row


#: LINEFOLLOW_FULL_EVAL=1: re-evaluate all 100 held-out routes of every shipped policy (~1.5 min), not a sample.
FULL_EVAL = os.environ.get("LINEFOLLOW_FULL_EVAL", "0") == "1"
#: The held-out routes re-driven by default: the first ones, and every route the record says failed.
HELDOUT_SAMPLE = 12


@pytest.mark.parametrize("name", SHIPPED_POLICIES)
def test_shipped_policies_complete_the_heldout_routes(name):
    """Generalisation, recomputed on the held-out generated routes (seeds never used in training):
    every route the record says failed fails again and the others complete, on the first
    HELDOUT_SAMPLE routes and every recorded failure (all 100 with LINEFOLLOW_FULL_EVAL=1, also
    checking the recorded count); the record meets the completion bar."""
    from linefollow_agents.evaluate import evaluate_heldout
    from linefollow_agents.train_config import HELDOUT_SEEDS

    meta = json.loads((POLICIES_DIR / f"{name}.json").read_text())["heldout"]
    assert meta["n"] == 100 and meta["seeds"] == [HELDOUT_SEEDS[0], HELDOUT_SEEDS[-1]]
    failed = set(meta["failed_seeds"])
    seeds = list(HELDOUT_SEEDS) if FULL_EVAL else sorted(failed | set(HELDOUT_SEEDS[:HELDOUT_SAMPLE]))
    heldout = evaluate_heldout(load_policy(POLICIES_DIR / f"{name}.zip", shipped_only=True), seeds)
    assert set(heldout["failed_seeds"]) == failed & set(seeds)
    if FULL_EVAL:
        assert heldout["completed"] == meta["completed"]
    assert meta["completed"] == 100 - len(failed) >= TARGET_HELDOUT_COMPLETED, meta["failed_seeds"]


def test_shipped_metadata_records_the_current_evaluation(shipped_rows):
    """The numbers in the metadata are what the files do now (deterministic evaluation)."""
    for name in SHIPPED_POLICIES:
        meta = json.loads((POLICIES_DIR / f"{name}.json").read_text())
        for recorded in meta["paper_routes"]:
            now = shipped_rows[name, recorded["route"]]
            assert now["completed"] == recorded["completed"]
            assert now["lateral_rmse_m"] == pytest.approx(recorded["lateral_rmse_m"], rel=1e-6)


def test_shipped_loading_refuses_a_tampered_file(tmp_path):
    from linefollow_agents.evaluate import UntrustedModelError

    name = SHIPPED_POLICIES[0]
    copy = tmp_path / f"{name}.zip"
    copy.write_bytes((POLICIES_DIR / f"{name}.zip").read_bytes())
    (tmp_path / f"{name}.json").write_text((POLICIES_DIR / f"{name}.json").read_text())
    with pytest.raises(UntrustedModelError):
        load_policy(copy, shipped_only=True)  # a copy outside the package is not "ours"


def test_exported_table_matches_the_shipped_reading_only_policy():
    from linefollow_agents.export import policy_table

    name = "dqn_manoeuvre5_reading"
    policy = load_policy(POLICIES_DIR / f"{name}.zip", shipped_only=True)
    record = json.loads((POLICIES_DIR / f"{name}.table.json").read_text())
    assert record["actions"] == policy_table(policy).tolist()
    assert record["model_sha256"] == policy.metadata["sha256"]
    assert f"LF_PERIOD_MS {round(20 * policy.action_repeat)}" in (POLICIES_DIR / f"{name}.h").read_text()


def test_the_main_jobs_comparison_shows_every_shipped_network():
    # "every shipped policy beside the 3- and 5-mode and the PID": one was missing (the reading-only DQN).
    import inspect

    from linefollow_agents.compare import comparison_rows
    from linefollow_agents.evaluate import COMPARED_POLICIES, REFERENCE_POLICIES

    shipped = {path.stem for path in POLICIES_DIR.glob("*.zip")}
    assert set(COMPARED_POLICIES) == shipped and not set(REFERENCE_POLICIES) & set(SHIPPED_POLICIES)
    assert inspect.signature(comparison_rows).parameters["names"].default == COMPARED_POLICIES
