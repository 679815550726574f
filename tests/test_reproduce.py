"""The main job's pipeline (linefollow reproduce) on a shortened route set, end to end."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import reach_by_loop

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.rollout import rollout
from linefollow_env import LineFollowEnv, Route, Scenario, StartPose, Straight
from linefollow_env.jsonio import loads_strict
from linefollow_env.route import Arc
from linefollow_experiments import paper
from linefollow_experiments.reproduce import reproduce

pytest.importorskip("matplotlib")


def short_routes() -> dict[str, Scenario]:
    """The four paper routes' shapes and starts, a few metres long each."""
    up = math.pi / 2

    def scenario(name, pieces, heading_offset_deg):
        route = Route(pieces, (0.0, 0.0), up, name=name)
        return Scenario(name, route, StartPose(heading_offset_rad=math.radians(heading_offset_deg)))

    return {
        "route1": scenario("route1", [Straight(12.0)], 35.0),
        "route2": scenario("route2", [Straight(3.0), Arc(50.0, -math.radians(8.0)), Straight(3.0)], 0.0),
        "route3": scenario(
            "route3", [Straight(15.0), Arc(0.0, -up), Straight(8.0), Arc(0.0, up), Straight(8.0)], -50.0
        ),
        "route4": scenario("route4", [Straight(6.0), Arc(4.0, -2 * math.pi), Straight(6.0)], -45.0),
    }


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    printed: list[str] = []
    results, rows, claims = reproduce(out, routes=short_routes(), progress=False, echo=printed.append, learned=False)
    return out, results, rows, claims, "\n".join(printed)


def test_the_job_writes_tables_claims_report_figures_and_logs(job):
    out, _, rows, claims, printed = job
    assert len(rows) == 16 and {r["table"] for r in rows} == {"heading", "lateral"}
    stored = json.loads((out / "tables.json").read_text())
    assert len(stored["rows"]) == 16
    assert [c["number"] for c in json.loads((out / "claims.json").read_text())] == [1, 2, 3, 4, 5, 6, 7, 8]
    assert [c.number for c in claims] == [1, 2, 3, 4, 5, 6, 7, 8]
    report = (out / "report.md").read_text()
    assert "Table I" in report and "Table II" in report and "![fig8_heading]" in report
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figures == sorted(
        [
            "fig7a_manoeuvre_profiles.png",
            "fig7b_route3_omega.png",
            "fig8_heading.png",
            "fig9_lateral.png",
            "fig10_wheel_speed_difference.png",
            "trajectories.png",
        ]
    )
    assert all((out / "figures" / name).stat().st_size > 10_000 for name in figures)
    assert len(list((out / "logs").glob("*.csv"))) == 8
    assert "Table I" in printed and "Claims of the paper" in printed
    # After the paper's tables: both hand-coded modes on the four shipped competition tracks.
    competition = json.loads((out / "competition.json").read_text())
    assert [(r["route"], r["mode"]) for r in competition] == [
        (f"competition{k}", mode) for k in (1, 2, 3, 4) for mode in ("manoeuvre3", "manoeuvre5")
    ]
    assert printed.index("Competition tracks") > printed.index("Table II")
    assert "## Competition tracks" in report
    eight = next(r for r in competition if r["route"] == "competition1" and r["mode"] == "manoeuvre5")
    assert eight["completed"] and eight["progress_m"] == pytest.approx(eight["route_length_m"])


def test_every_json_the_job_writes_is_strict(job):
    out = job[0]
    files = sorted(out.rglob("*.json"))
    assert {"tables.json", "claims.json"} <= {p.name for p in files}
    assert any(p.parent.name == "logs" for p in files)  # the travel logs' sidecars
    for path in files:
        loads_strict(path.read_text())  # raises on NaN / Infinity


def test_table_cells_are_the_paper_values_and_our_runs(job):
    _, _, rows, _, _ = job
    scenarios = short_routes()
    for row in rows:
        index = paper.ROUTES.index(row["route"])
        table = paper.HEADING_TABLE if row["table"] == "heading" else paper.LATERAL_TABLE
        assert row["paper"] == table[row["mode"]][index]
        assert row["ratio"] == pytest.approx(row["ours"] / row["paper"])
    # One cell recomputed independently of the job's bookkeeping: a plain rollout of the env.
    env = LineFollowEnv(route=scenarios["route3"], action_mode="manoeuvre5")
    metrics = rollout(env, ManoeuvreController(5)).metrics
    cell = next(r for r in rows if r["route"] == "route3" and r["mode"] == "manoeuvre5" and r["table"] == "lateral")
    assert cell["ours"] == metrics["lateral_rmse_m"] and cell["mse"] == metrics["lateral_mse_m2"]
    assert cell["completed"] is True


def test_the_texts_numbers_are_pass_fail_against_the_papers(job):
    """Claims 5, 6 and 8 are verdicts (not INFO lines), each recomputed here from the runs' traces."""
    _, results, rows, claims, _ = job
    by_number = {c.number: c for c in claims}
    for number in (5, 6, 8):
        assert isinstance(by_number[number].passed, bool)
    tol = paper.TEXT_TOLERANCE
    max3 = [results[r, "manoeuvre3"].trajectory.trace["lateral_error"] for r in paper.ROUTES]
    max5 = [results[r, "manoeuvre5"].trajectory.trace["lateral_error"] for r in paper.ROUTES]
    largest = max(float(np.max(np.abs(t))) for t in max3)
    fraction = min(float(np.max(np.abs(b)) / np.max(np.abs(a))) for a, b in zip(max3, max5, strict=True))
    expected5 = (0.37 / tol <= largest <= 0.37 * tol) and (0.35 / tol <= fraction <= 0.35 * tol)
    assert by_number[5].passed == expected5 and f"{largest:.3f} m" in by_number[5].detail
    expected6 = True
    for (route, mode), target in paper.REACH_DISTANCE_M.items():
        trace = results[route, mode].trajectory.trace
        reach = reach_by_loop(trace["lateral_error"], trace["distance"], 0.15 / 2, paper.REACH_HOLD_M)
        expected6 &= target / tol <= reach <= target * tol
        assert f"{route} {paper.MODE_LABELS[mode]}: {reach:.1f} m" in by_number[6].detail
    assert by_number[6].passed == expected6
    assert by_number[8].passed == all(1 / 1.5 <= row["ratio"] <= 1.5 for row in rows)


def test_figures_share_one_sign_convention_and_plot_against_the_route(job):
    from linefollow_experiments.figures import (
        X_AXES,
        heading_clockwise_deg,
        omega_clockwise_rad_s,
        wheel_speed_difference_right_m_s,
        x_values,
    )

    _, results, _, _, _ = job
    run = results["route3", "manoeuvre5"]
    trace = run.trajectory.trace
    omega = omega_clockwise_rad_s(trace)
    difference = wheel_speed_difference_right_m_s(trace)
    turning = np.abs(omega) > 1e-9
    assert turning.sum() > 100
    # omega = (v_r - v_l) / track (CCW +): a right turn has v_l > v_r, so Fig. 10 and Fig. 7 agree in sign.
    assert np.array_equal(np.sign(difference[turning]), np.sign(omega[turning]))
    # Fig. 8's heading rises in a right turn: its change per step is the clockwise rate (deg).
    heading = heading_clockwise_deg(trace, short_routes()["route3"].route.start_heading_rad)
    assert heading[0] == pytest.approx(50.0)  # the start is turned -50 degrees CCW: 50 degrees clockwise
    np.testing.assert_allclose(np.diff(heading), np.degrees(omega[1:]) * run.trajectory.dt_s, atol=1e-9)
    # The default x axis is the distance along the route; the straight-line one is the labelled option.
    np.testing.assert_array_equal(x_values(run, "route"), trace["progress"])
    assert X_AXES["straight-line"].startswith("straight-line") and "along the route" in X_AXES["route"]
    with pytest.raises(ValueError, match="x_axis='r'"):
        x_values(run, "r")
