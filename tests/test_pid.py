"""The PID baseline: its rule on hand-chosen readings, the lost line, batching, tuning, the shipped gains."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from linefollow_agents.pid import (
    PID_FILE,
    BatchPIDController,
    PIDGains,
    PIDPolicy,
    centroid_table,
    load_pid,
    reading_classes,
    tune_pid,
)
from linefollow_env import BatchSimulator
from linefollow_env.controller import drive
from linefollow_env.parameters import RobotParams
from linefollow_env.scenario import PAPER_ROUTES, resolve_scenario

#: The reference robot: pitch 0.1 m, 8 sensors, cruise duty 0.6, 20 ms steps.
ROBOT = RobotParams()
DT = 0.02


def reading(bits: str) -> int:
    return int(bits, 2)


def duties(gains: PIDGains, readings: list[str]) -> np.ndarray:
    """The duties of one robot reading ``readings`` in turn, ``(len, 2)``."""
    pid = BatchPIDController(1, gains, ROBOT, dt_s=DT)
    return np.array([pid(np.array([reading(r)]))[0] for r in readings])


def test_centroid_of_hand_chosen_readings():
    """Sensor 0 is the leftmost; e = 0.1 m x (mean lit index - 3.5), right positive."""
    table = centroid_table(ROBOT)
    expected = {
        "00011000": 0.0,
        "00010000": -0.05,
        "00001000": 0.05,
        "10000000": -0.35,
        "00000001": 0.35,
        "00000011": 0.30,
        "11000000": -0.30,
        "10000001": 0.0,
        "00111000": -0.05,
        "01110000": -0.15,
    }
    for bits, e in expected.items():
        assert table[reading(bits)] == pytest.approx(e, abs=1e-12), bits
    assert math.isnan(table[0])


def test_proportional_rule_turns_toward_the_line():
    """kp = 1 duty/m. Line 0.3 m right (00000011): u = 0.3, left 0.6 + 0.3, right 0.6 - 0.3 (turns right).
    Line 0.05 m left (00010000): u = -0.05: left 0.55, right 0.65. Centred: cruise on both wheels."""
    out = duties(PIDGains(kp=1.0), ["00000011", "00010000", "00011000"])
    np.testing.assert_allclose(out, [[0.9, 0.3], [0.55, 0.65], [0.6, 0.6]], rtol=0, atol=1e-12)


def test_derivative_and_its_filter_by_hand():
    """kd = 0.1 duty s/m. Centred, then 0.05 m right: de/dt = 0.05 / 0.02 = 2.5 m/s, u = 0.25; no kick
    on the first reading. Filtered (tau = 0.06 s, alpha = 0.02 / 0.08 = 0.25): u = 0.25 x 0.25 = 0.0625,
    then, e constant (quotient 0), the filter decays by 0.75: 0.046875."""
    raw = duties(PIDGains(kp=0.0, kd=0.1), ["00001000", "00011000", "00001000", "00001000"])
    np.testing.assert_allclose(raw[:, 0] - 0.6, [0.0, -0.25, 0.25, 0.0], rtol=0, atol=1e-12)
    filtered = duties(PIDGains(kp=0.0, kd=0.1, derivative_tau_s=0.06), ["00011000", "00001000", "00001000"])
    np.testing.assert_allclose(filtered[:, 0] - 0.6, [0.0, 0.0625, 0.046875], rtol=0, atol=1e-12)


def test_integral_and_its_limit_by_hand():
    """ki = 2 duty/(m s), e = 0.05 m: integral 0.001 m s per step -> u = 0.002, 0.004, 0.006; with
    integral_limit 0.0015 m s the integral stops at 0.0015 -> u = 0.003."""
    out = duties(PIDGains(kp=0.0, ki=2.0), ["00001000"] * 3)
    np.testing.assert_allclose(out[:, 0] - 0.6, [0.002, 0.004, 0.006], rtol=0, atol=1e-12)
    capped = duties(PIDGains(kp=0.0, ki=2.0, integral_limit_m_s=0.0015), ["00001000"] * 3)
    np.testing.assert_allclose(capped[:, 0] - 0.6, [0.002, 0.003, 0.003], rtol=0, atol=1e-12)


def test_lost_line_turns_toward_the_side_last_seen():
    """kp = 1: the lost error is half a pitch beyond the edge sensor, 0.4 m, on the last side seen.
    Before any sighting it drives straight; a centred reading keeps the side it had."""
    out = duties(PIDGains(kp=1.0), ["00000000", "00000011", "00000000", "00011000", "00000000", "11000000", "00000000"])
    u = out[:, 0] - 0.6
    np.testing.assert_allclose(u, [0.0, 0.3, 0.4, 0.0, 0.4, -0.3, -0.4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, 1] - 0.6, -u, rtol=0, atol=1e-12)
    custom = duties(PIDGains(kp=1.0, lost_error_m=0.25), ["10000000", "00000000"])
    assert custom[1, 0] - 0.6 == pytest.approx(-0.25, abs=1e-12)


def test_reading_classes_by_hand():
    """Centred: only sensors 3 and 4 lit (one or both). A branch: the leftmost (-1) or the rightmost
    (+1) sensor lit and not the other (both: a crossing, no side)."""
    centred, branch = reading_classes(ROBOT)
    assert {r for r in range(256) if centred[r]} == {reading("00010000"), reading("00001000"), reading("00011000")}
    sides = {"10000000": -1, "11100000": -1, "00000001": 1, "00000111": 1, "10000001": 0, "11111111": 0}
    for bits, side in {**sides, "00011000": 0, "01000000": 0, "00000000": 0}.items():
        assert branch[reading(bits)] == side, bits


def test_gap_rule_drives_straight_then_turns_toward_the_last_side():
    """gap_straight_s = 0.05: lost after a centred reading, the duties are the cruise duty on both wheels
    for two steps (0.02 s, 0.04 s lost) with the integral held; at 0.06 s the last side's rule turns
    right (the 00000011 sighting; a centred reading keeps its side): u = kp x 0.4 + ki x integral.
    kp = 0.5, ki = 1.
    Lost after an off-centre reading, it turns at once."""
    gains = PIDGains(kp=0.5, ki=1.0, gap_straight_s=0.05)
    pid = BatchPIDController(1, gains, ROBOT, dt_s=DT)
    out = np.array([pid(np.array([reading(r)]))[0] for r in ["00000011", "00011000", *["00000000"] * 3]])
    integral = 0.3 * DT  # 00000011 (e = 0.3 m) once; the centred reading adds 0
    np.testing.assert_allclose(out[1], [0.6 + integral, 0.6 - integral], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out[2:4], [[0.6, 0.6], [0.6, 0.6]])
    u = 0.5 * 0.4 + integral + 0.4 * DT
    np.testing.assert_allclose(out[4], [0.6 + u, 0.6 - u], rtol=0, atol=1e-12)
    off_centre = duties(PIDGains(kp=1.0, gap_straight_s=0.05), ["00001100", "00000000"])
    assert off_centre[1, 0] - 0.6 == pytest.approx(0.4, abs=1e-12)


def test_branch_rule_turns_toward_an_edge_sighting_within_its_memory():
    """branch_memory_s = 0.05, branch_error_m = 2: the rightmost sensor lit, then the line centred, then
    lost 0.04 s after the sighting: u = kp x 2 = 0.2 to the right; at 0.06 s the memory is over and the
    gap rule (the last reading was centred) drives straight. A left sighting turns left; a crossing
    (both edges lit) is no sighting."""
    gains = PIDGains(kp=0.1, gap_straight_s=1.0, branch_memory_s=0.05, branch_error_m=2.0)
    out = duties(gains, ["00000001", "00011000", "00000000", "00000000"])
    np.testing.assert_allclose(out[2:] - 0.6, [[0.2, -0.2], [0.0, 0.0]], rtol=0, atol=1e-12)
    left = duties(gains, ["10000000", "00011000", "00000000"])
    assert left[2, 0] - 0.6 == pytest.approx(-0.2, abs=1e-12)
    crossing = duties(gains, ["10000001", "00011000", "00000000"])
    np.testing.assert_array_equal(crossing[2], [0.6, 0.6])
    default_error = duties(PIDGains(kp=0.1, branch_memory_s=0.05), ["00000001", "00000000"])
    assert default_error[1, 0] - 0.6 == pytest.approx(0.04, abs=1e-12)  # branch_error_m None: lost_error_m


def test_duties_clip_to_the_pwm_range():
    out = duties(PIDGains(kp=10.0), ["00000001", "10000000"])  # u = +-3.5
    np.testing.assert_array_equal(out, [[1.0, -1.0], [-1.0, 1.0]])


def test_per_robot_gains_in_one_batch_equal_separate_controllers():
    gains = [
        PIDGains(kp=1.0, kd=0.05),
        PIDGains(kp=2.0, ki=1.0, derivative_tau_s=0.1, gap_straight_s=0.1, branch_memory_s=0.06),
        PIDGains(kp=0.5, gap_straight_s=0.04, branch_memory_s=0.1, branch_error_m=1.0),
    ]
    batch = BatchPIDController(3, gains, ROBOT, dt_s=DT)
    singles = [BatchPIDController(1, g, ROBOT, dt_s=DT) for g in gains]
    rng = np.random.default_rng(0)
    choices = np.array([0, 0, 0b00011000, 0b00000011, 0b11000000, 0b00100000, 0b00000100, 0b10000000, 0b00000001])
    for _ in range(200):
        readings = rng.choice(choices, size=3)
        together = batch(readings)
        for i, pid in enumerate(singles):
            np.testing.assert_array_equal(together[i], pid(readings[i : i + 1])[0])
    batch.reset(np.array([True, False, False]))
    assert batch.last_side[0] == 0.0 and batch.integral[0] == 0.0


@pytest.mark.parametrize(
    ("field", "value"), [("kp", -1.0), ("kd", math.nan), ("ki", math.inf), ("lost_error_m", 0.0), ("base_duty", 1.5)]
)
def test_bad_gains_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        PIDGains(**{"kp": 1.0, field: value})
    with pytest.raises(ValueError, match="unknown PID gain"):
        PIDGains.from_dict({"kp": 1.0, "kq": 2.0})


def test_the_pid_drives_the_batch_simulator_as_the_vector_env_evaluates():
    """The same controller through the core's drive loop on a BatchSimulator and through evaluate_batch."""
    from linefollow_agents.evaluate import evaluate_batch
    from linefollow_env.parameters import default_robot

    robot = default_robot()
    scenario = resolve_scenario("route3")
    gains = PIDGains(kp=1.5, kd=0.05)
    sim = BatchSimulator(scenario.route, robot, 1, scenario.floor)
    sim.reset(np.arange(1), scenario.start)
    run = drive(sim, BatchPIDController(1, gains, robot), record=("sum_lateral_sq", "steps"))
    expected = evaluate_batch(PIDPolicy(gains, robot), ["route3"], robot)[0]
    assert run.cause[0] == "completed" and expected["completed"]
    assert run.recorded["steps"][0] == expected["steps"]
    assert run.recorded["sum_lateral_sq"][0] / expected["steps"] == pytest.approx(expected["lateral_mse_m2"], rel=1e-12)


def test_tuning_picks_the_feasible_candidate_of_least_lateral_ratio():
    """A two-route, three-candidate search (the lost-line rules at RULE_START, no rule stage) against each
    candidate scored on its own (the comfort limit is loosened to 1.2 so that, on these two gentle
    routes, more than one candidate is feasible: comfort 0.84, 0.92, 1.34)."""
    from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch
    from linefollow_agents.pid import RULE_START, score

    seeds = [900_000, 900_001]
    grid = {"kp": (0.75, 1.5, 3.0), "kd": (0.05,)}
    result = tune_pid(seeds, grid, comfort_limit=1.2, heading_limit=math.inf, rule_seeds=())
    routes = [f"random:{s}" for s in seeds]
    reference = evaluate_batch(HandCodedPolicy(5), routes)
    candidates = [PIDGains(kp=kp, kd=0.05, **RULE_START) for kp in grid["kp"]]  # the rules as the search has them
    alone = [score(g, evaluate_batch(PIDPolicy(g), routes), reference) for g in candidates]
    feasible = [s for s in alone if s["completed"] == 2 and s["comfort_ratio"] <= 1.2]
    assert 1 < len(feasible) < len(alone), alone  # the constraint bites, and there is a choice
    assert result["gains"] == min(feasible, key=lambda s: s["lateral_ratio"])["gains"]
    assert len(result["candidates"]["rows"]) == 3
    assert result["search"]["candidates"] == 3 and result["search"]["feasible"] == len(feasible)


def test_the_rule_stage_picks_the_most_completed_then_the_least_lateral_ratio():
    """Four lost-line rule sets on six competition routes, each scored on its own: the most completed
    wins, ties to the least lateral RMSE ratio on two paper-preset routes."""
    from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch
    from linefollow_agents.pid import score, tune_lost_line_rules
    from linefollow_agents.table_search import make_route

    seeds, paper = range(900_100, 900_106), [900_000, 900_001]
    grid = {"gap_straight_s": (0.0, 1.5), "branch_memory_s": (0.0, 0.6)}
    gains = PIDGains(kp=1.5, kd=0.2, ki=0.5, derivative_tau_s=0.2, branch_error_m=1.0)
    stage = tune_lost_line_rules(gains, seeds, paper, grid)
    routes = [make_route(s, 1.0) for s in seeds]
    reference = evaluate_batch(HandCodedPolicy(5), [f"random:{s}" for s in paper])
    alone = {}
    for gap in grid["gap_straight_s"]:
        for memory in grid["branch_memory_s"]:
            g = PIDGains(**{**gains.to_dict(), "gap_straight_s": gap, "branch_memory_s": memory})
            done = sum(r["completed"] for r in evaluate_batch(PIDPolicy(g), routes))
            lateral = score(g, evaluate_batch(PIDPolicy(g), [f"random:{s}" for s in paper]), reference)["lateral_ratio"]
            alone[(gap, memory)] = (done, lateral)
    assert len({done for done, _ in alone.values()}) > 1, alone  # the routes tell the rules apart
    best = max(alone, key=lambda k: (alone[k][0], -alone[k][1]))
    assert (stage["gains"].gap_straight_s, stage["gains"].branch_memory_s) == best
    rows = {tuple(r[:2]): r[2] for r in stage["record"]["candidates"]["rows"]}
    assert rows == {k: v[0] for k, v in alone.items()}


def test_the_shipped_gains_reproduce_their_recorded_metrics():
    pytest.importorskip("stable_baselines3")  # the evaluation path (agents.evaluate) needs the [train] extra
    from linefollow_agents.evaluate import HELDOUT_SEEDS, paper_route_rows

    record = json.loads(PID_FILE.read_text())
    assert record["search"]["seeds"][1] < HELDOUT_SEEDS.start  # tuned on generated routes, never held-out ones
    rows = paper_route_rows(PIDPolicy(load_pid()))
    assert [r["route"] for r in rows] == list(PAPER_ROUTES)
    for now, recorded in zip(rows, record["paper_routes"], strict=True):
        assert now["completed"] and recorded["completed"]
        for key in (
            "lateral_rmse_m",
            "heading_mse_rad2",
            "rms_wheel_speed_difference_m_s",
            "mean_speed_m_s",
            "time_s",
            "lateral_rmse_ratio_to_manoeuvre5",
        ):
            assert now[key] == pytest.approx(recorded[key], rel=1e-9), (now["route"], key)
    assert record["heldout"]["completed"] == record["heldout"]["n"] == 100


def test_the_shipped_pid_completes_competition_routes_it_was_not_tuned_on():
    """Gaps, dashes, crossings and acute corners: the lost-line rules were chosen on competition-preset
    seeds 900_100.., the 200 held-out ones (1_000_000..) are >= 95 % completed, as are the shipped
    competition tracks; without the rules the same gains complete far fewer."""
    pytest.importorskip("stable_baselines3")
    from linefollow_agents.evaluate import evaluate_batch
    from linefollow_agents.pid import RULE_TUNING_SEEDS
    from linefollow_agents.table_search import HELDOUT_SEEDS, heldout_routes
    from linefollow_env.scenario import COMPETITION_ROUTES

    assert RULE_TUNING_SEEDS[-1] < HELDOUT_SEEDS.start
    gains = load_pid()
    assert gains.gap_straight_s > 0 and gains.branch_memory_s > 0
    routes = heldout_routes("competition", HELDOUT_SEEDS)
    completed = sum(r["completed"] for r in evaluate_batch(PIDPolicy(gains), routes))
    assert completed >= 0.95 * len(routes)
    assert all(r["completed"] for r in evaluate_batch(PIDPolicy(gains), list(COMPETITION_ROUTES)))
    no_rules = PIDGains(**{**gains.to_dict(), "gap_straight_s": 0.0, "branch_memory_s": 0.0})
    assert sum(r["completed"] for r in evaluate_batch(PIDPolicy(no_rules), routes)) < completed - 20


def test_evaluate_cli_runs_the_shipped_pid(capsys):
    pytest.importorskip("stable_baselines3")
    from linefollow_experiments import evaluate_command

    record = json.loads(PID_FILE.read_text())
    assert evaluate_command.main(["--policy", "pid", "--route", "route4", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    recorded = next(r for r in record["paper_routes"] if r["route"] == "route4")
    assert row["policy"] == "pid" and row["lateral_rmse_m"] == pytest.approx(recorded["lateral_rmse_m"], rel=1e-12)
