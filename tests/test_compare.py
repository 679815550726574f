"""The comparison table: the baselines beside the 5-manoeuvre mode, ratios and speed from the rows' own numbers."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")

from linefollow_agents.compare import baseline_rows, format_comparison, markdown_comparison
from linefollow_agents.evaluate import COMPARISON_ROUTES, RATIO_KEYS
from linefollow_env.env import LineFollowEnv
from linefollow_env.scenario import COMPETITION_ROUTES, PAPER_ROUTES, resolve_scenario


@pytest.fixture(scope="module")
def rows():
    return baseline_rows(routes=PAPER_ROUTES)


def test_every_baseline_has_a_row_per_paper_route(rows):
    assert [(r["policy"], r["route"]) for r in rows] == [
        (p, route) for p in ("manoeuvre3", "manoeuvre5", "pid", "observer") for route in PAPER_ROUTES
    ]


def test_ratios_are_to_the_5_mode_on_the_same_route_and_speed_is_progress_over_time(rows):
    five = {r["route"]: r for r in rows if r["policy"] == "manoeuvre5"}
    for row in rows:
        for key, label in RATIO_KEYS.items():
            assert row[f"{label}_ratio_to_manoeuvre5"] == row[key] / five[row["route"]][key]
        length = resolve_scenario(row["route"]).route.total_length_m
        assert row["completed"] and row["progress_m"] == pytest.approx(length, abs=1e-6)
        start_m = LineFollowEnv(route=row["route"]).reset(seed=0)[1]["progress"]  # the axle starts behind the array
        assert row["mean_speed_m_s"] == pytest.approx((length - start_m) / row["time_s"], rel=1e-9)
    assert all(five[r][f"{label}_ratio_to_manoeuvre5"] == 1.0 for r in five for label in RATIO_KEYS.values())


def test_both_formats_show_every_row_with_its_speed(rows):
    text, markdown = format_comparison(rows), markdown_comparison(rows)
    assert len(text.splitlines()) == 2 + len(rows) and len(markdown.splitlines()) == 2 + len(rows)
    for row in rows:
        assert f"{row['mean_speed_m_s']:.3f}" in text and f"{row['mean_speed_m_s']:.3f}" in markdown
    assert "speed (m/s)" in text and "| pid | route2 |" in markdown


def test_the_default_comparison_covers_the_competition_tracks_with_the_5_modes_completion():
    assert (*PAPER_ROUTES, *COMPETITION_ROUTES) == COMPARISON_ROUTES
    rows = baseline_rows(routes=COMPETITION_ROUTES[:2], pid=False)
    assert [(r["policy"], r["route"]) for r in rows] == [
        (p, route) for p in ("manoeuvre3", "manoeuvre5") for route in COMPETITION_ROUTES[:2]
    ]
    five = {r["route"]: r for r in rows if r["policy"] == "manoeuvre5"}
    for row in rows:
        assert row["manoeuvre5_completed"] == five[row["route"]]["completed"]
        assert row["lateral_rmse_ratio_to_manoeuvre5"] == row["lateral_rmse_m"] / five[row["route"]]["lateral_rmse_m"]
