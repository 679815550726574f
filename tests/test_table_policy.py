"""The memory lookup table: its rules (crossings, lost line, duties), bad input, the search, the C
export driving the simulator through ctypes to the Python metrics exactly, and the shipped file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch
from linefollow_agents.table_export import CompiledTablePolicy, compile_table, export_table
from linefollow_agents.table_policy import (
    DUTY_SCALE,
    LEVELS_PER_SIDE,
    NUM_COMMANDS,
    STRAIGHT,
    TABLE_FILE,
    BatchTableController,
    CommandTable,
    TableParams,
    TablePolicy,
    load_table,
    table_record,
)
from linefollow_agents.table_search import decode, learn_table, score
from linefollow_env import default_robot
from linefollow_env.controller import separate_runs
from linefollow_env.jsonio import dumps
from linefollow_env.scenario import PAPER_ROUTES

PARAMS = TableParams(
    umax=0.35,
    exponent=2.0,
    targets=(0.1, 0.2, 0.35, 0.5, 0.7, 0.85, 1.0),
    smoothing=0.5,
    integral=0.002,
    lost_threshold=3,
    lost_level=6,
)


def reading(bits: str) -> int:
    return int(bits, 2)


def test_crossing_readings_drive_straight_from_any_last_command() -> None:
    """Two or more separate runs of lit sensors (own line and a crossing one) -> level 0, whatever came before."""
    table = CommandTable.build(PARAMS)
    crossings = [r for r in range(256) if separate_runs(r) >= 2]
    assert reading("11011000") in crossings and reading("10000001") in crossings and len(crossings) > 100
    assert (table.next_command[:, crossings] == STRAIGHT).all()
    # 11111111 (square on a crossing line) is one run, balanced (c = 0): it steps toward straight.
    assert reading("11111111") not in crossings
    square = table.next_command[:, reading("11111111")].astype(int) - STRAIGHT
    last = np.arange(NUM_COMMANDS) - STRAIGHT
    assert (np.abs(square) <= np.abs(last)).all() and (np.sign(square) * np.sign(last) >= 0).all()


def test_lost_line_turns_on_toward_the_last_side_or_repeats_a_mild_command() -> None:
    """lost_threshold 3, lost_level 6: a last level of -4 (turning left) -> -6; +7 -> +7 (already
    sharper); +2 and -1 (mild: a gap in a straight) repeat; straight stays straight."""
    table = CommandTable.build(PARAMS)
    lost = table.next_command[:, 0].astype(int) - STRAIGHT
    expected = {-4: -6, 7: 7, 2: 2, -1: -1, 0: 0, 3: 6, -8: -8, -3: -6}
    for last, level in expected.items():
        assert lost[last + STRAIGHT] == level, last
    # The memory: the same reading 0 gives different commands after different last commands.
    assert len(set(lost.tolist())) > 3


def test_the_line_seen_left_turns_left_and_the_rule_is_mirror_symmetric() -> None:
    table = CommandTable.build(PARAMS)
    levels = table.next_command.astype(int) - STRAIGHT
    assert levels[STRAIGHT, reading("10000000")] < 0 < levels[STRAIGHT, reading("00000001")]
    assert levels[STRAIGHT, reading("00011000")] == 0
    mirrored = np.array([int(format(r, "08b")[::-1], 2) for r in range(256)])
    np.testing.assert_array_equal(levels, -levels[::-1][:, mirrored])


def test_the_line_at_the_edge_snaps_to_its_target_at_once() -> None:
    """umax 0.35, targets[-1] = 1: the line under the leftmost sensor (c = -3.5) targets u = -0.35,
    level -8. Smoothing 0.5 from straight steps half way (u = -0.175 plus integral x c = -0.007:
    -0.182, nearest level -6 of u_j = -0.35 (j/8)^2: -0.197); with snap 3 it goes to -8 at once."""
    smooth = int(CommandTable.build(PARAMS).next_command[STRAIGHT, reading("10000000")]) - STRAIGHT
    snapped = CommandTable.build(TableParams(**{**PARAMS.to_dict(), "snap": 3.0}))
    assert smooth == -6
    assert int(snapped.next_command[STRAIGHT, reading("10000000")]) - STRAIGHT == -LEVELS_PER_SIDE
    # Below the snap (c = -2.5, 01000000) the smoothing still applies.
    np.testing.assert_array_equal(
        snapped.next_command[:, reading("01000000")], CommandTable.build(PARAMS).next_command[:, reading("01000000")]
    )


def test_duty_table_is_int16_within_the_pwm_range_and_centred_on_cruise() -> None:
    robot = default_robot()
    table = CommandTable.build(PARAMS, robot)
    assert table.duties.dtype == np.int16 and table.duties.shape == (NUM_COMMANDS, 2)
    cruise = round(robot.manoeuvres.cruise_duty * DUTY_SCALE)
    assert tuple(table.duties[STRAIGHT]) == (cruise, cruise)
    np.testing.assert_array_equal(table.duties, table.duties[::-1, ::-1])  # level -j mirrors level j
    # umax 0.35: the outermost right command is cruise + 0.35 on the left wheel.
    assert table.duties[-1, 0] == round((robot.manoeuvres.cruise_duty + 0.35) * DUTY_SCALE)
    wide = CommandTable.build(TableParams(**{**PARAMS.to_dict(), "umax": 1.0}), robot)
    assert np.abs(wide.duties.astype(int)).max() == DUTY_SCALE  # clipped at duty 1, never beyond
    assert table.size_bytes == NUM_COMMANDS * 256 + NUM_COMMANDS * 4 <= 4500


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"umax": 1.5}, "table.umax=1.5 is invalid"),
        ({"umax": float("nan")}, "table.umax=nan is invalid"),
        ({"exponent": True}, "table.exponent=True is invalid"),
        ({"smoothing": 0.0}, "table.smoothing=0.0 is invalid"),
        ({"integral": -1}, "table.integral=-1 is invalid"),
        ({"targets": (0.5, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)}, "expected non-decreasing fractions"),
        ({"targets": (0.5,)}, "expected 7 fractions of umax"),
        ({"lost_level": 9}, f"table.lost_level=9 is invalid: expected an integer level 0..{LEVELS_PER_SIDE}"),
        ({"lost_threshold": 1.5}, "table.lost_threshold=1.5 is invalid"),
    ],
)
def test_bad_parameters_are_refused_naming_the_value(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        TableParams(**{**PARAMS.to_dict(), **change})


def test_bad_tables_and_files_are_refused(tmp_path: Path) -> None:
    table = CommandTable.build(PARAMS)
    bad = table.next_command.copy()
    bad[2, 5] = NUM_COMMANDS
    with pytest.raises(ValueError, match=rf"next_command\[2\]\[5\]={NUM_COMMANDS} is invalid"):
        CommandTable(bad, table.duties)
    with pytest.raises(ValueError, match="expected \\(17, 2\\) int16"):
        CommandTable(table.next_command, table.duties.astype(np.int32))
    with pytest.raises(ValueError, match="unknown \\['gain'\\]"):
        TableParams.from_dict({**PARAMS.to_dict(), "gain": 1.0})
    with pytest.raises(FileNotFoundError, match="no table file"):
        load_table(tmp_path / "none.json")
    path = tmp_path / "t.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not a JSON table file"):
        load_table(path)
    record = table_record(PARAMS)
    path.write_text(json.dumps({**record, "format": 7}))
    with pytest.raises(ValueError, match="table format 7 is invalid: expected 1"):
        load_table(path)
    edited = json.loads(json.dumps(record))
    edited["next_command"][0][0] = 3
    path.write_text(json.dumps({"table": edited}))
    with pytest.raises(ValueError, match="differs from the one its parameters build"):
        load_table(path)
    path.write_text(json.dumps({"table": record}))
    loaded = load_table(path)
    assert np.array_equal(loaded.next_command, table.next_command) and np.array_equal(loaded.duties, table.duties)


def test_controller_follows_the_table_by_hand() -> None:
    """Two robots, one table: each looks up NEXT[its last][its reading] and drives DUTY[next]."""
    table = CommandTable.build(PARAMS)
    controller = BatchTableController(2, table)
    readings = [(reading("10000000"), reading("00011000")), (0, 0), (reading("00000001"), 0)]
    last = [STRAIGHT, STRAIGHT]
    for step in readings:
        duties = controller(np.array(step))
        for i in range(2):
            last[i] = int(table.next_command[last[i], step[i]])
            np.testing.assert_array_equal(duties[i], table.duties[last[i]] / 32767.0)
    with pytest.raises(ValueError, match="got 3 tables for 2 robots"):
        BatchTableController(2, [table] * 3)


def test_metrics_do_not_depend_on_the_batch() -> None:
    table = CommandTable.build(PARAMS)
    alone = evaluate_batch(TablePolicy(table), ["route2"])
    together = evaluate_batch(TablePolicy([CommandTable.build(decode(np.full(14, 0.3))), table]), ["route1", "route2"])
    assert alone[0] == together[1]


def test_search_is_deterministic_and_scores_against_the_5_mode() -> None:
    first = learn_table(3, generations=1, population=7, routes=2)
    again = learn_table(3, generations=1, population=7, routes=2)
    assert first["params"] == again["params"] and first["training"] == again["training"]
    assert first["search"]["route_seeds"] == [703_000, 703_001]
    # The 5-mode against itself: every ratio 1, no violation.
    rows = evaluate_batch(HandCodedPolicy(5), ["route1", "route4"])
    own = score(rows, rows)
    assert own["lateral_ratio"] == own["heading_ratio"] == own["comfort_ratio"] == own["speed_ratio"] == 1.0
    assert own["objective"] == 1.0
    with pytest.raises(ValueError, match="population=3 is invalid"):
        learn_table(0, population=3)


@pytest.mark.skipif(shutil.which("cc") is None, reason="the C export test needs a C compiler")
def test_compiled_c_drives_the_simulator_to_the_python_metrics_exactly(tmp_path: Path) -> None:
    table = CommandTable.build(PARAMS)
    header, source = export_table(table, tmp_path, "table_test")
    text = header.read_text()
    assert "typedef struct {\n    uint8_t last_command;\n} lf_state_t;" in text
    assert "uint8_t lf_control(uint8_t reading, lf_state_t *state);" in text
    library = compile_table(source, tmp_path)
    routes = list(PAPER_ROUTES)
    compiled = evaluate_batch(CompiledTablePolicy(library), routes)
    python = evaluate_batch(TablePolicy(table), routes)
    # Exactly equal, every metric to the last bit (repr: a NaN, e.g. an unfinished route's time, equals itself).
    assert repr(compiled) == repr(python)
    assert len({r["steps"] for r in python}) == 4
    # Every (last command, reading) pair of the C equals the Python table.
    policy = CompiledTablePolicy(library)
    import ctypes

    from linefollow_agents.table_export import LfState

    state = LfState()
    got = np.zeros_like(table.next_command)
    for last in range(NUM_COMMANDS):
        for r in range(256):
            state.last_command = last
            got[last, r] = policy.lib.lf_control(r, ctypes.byref(state))
    np.testing.assert_array_equal(got, table.next_command)


# ---------------------------------------------------------------------- the shipped table
SHIPPED = json.loads(TABLE_FILE.read_text()) if TABLE_FILE.is_file() else None


@pytest.mark.skipif(SHIPPED is None, reason="no shipped table")
def test_shipped_table_re_evaluates_to_its_record_and_keeps_the_bars_it_claims() -> None:
    """The shipped table's rows on the paper routes are what its file records, and the bars it
    meets there hold: every route completed at the 5-mode's speed (+-5 %) and heading mean square
    at most the 5-mode's on every route. (Lateral <= 0.7x and comfort <= 1x do not hold on every
    route; agents/policies/README.md reports by how much.)"""
    from linefollow_agents.evaluate import route_rows

    assert SHIPPED is not None
    table = load_table(TABLE_FILE)
    rows = route_rows(TablePolicy(table, name=SHIPPED["name"]), PAPER_ROUTES)
    assert json.loads(dumps(rows)) == SHIPPED["paper_routes"]
    for row in rows:
        assert row["completed"], row["route"]
        assert abs(row["mean_speed_ratio_to_manoeuvre5"] - 1.0) <= 0.05, row["route"]
        assert row["heading_mse_ratio_to_manoeuvre5"] <= 1.0, row["route"]


@pytest.mark.skipif(SHIPPED is None, reason="no shipped table")
def test_shipped_table_completes_95_percent_of_the_held_out_paper_preset_routes() -> None:
    """The 200 held-out paper-preset routes (seeds 1_000_000 .. 1_000_199, never trained on): >= 95 %
    completed, as recorded. (The competition preset's 200: recorded, below the bar, as the 5-mode's.)"""
    from linefollow_agents.evaluate import heldout_summary
    from linefollow_agents.table_search import HELDOUT_SEEDS, heldout_routes

    assert SHIPPED is not None
    rows = evaluate_batch(TablePolicy(load_table(TABLE_FILE)), heldout_routes("paper"))
    summary = heldout_summary(SHIPPED["name"], HELDOUT_SEEDS, rows)
    assert summary["completion_rate"] >= 0.95
    assert summary["completed"] == SHIPPED["heldout"]["paper"]["completed"]


@pytest.mark.skipif(SHIPPED is None, reason="no shipped table")
def test_shipped_c_files_are_the_export_of_the_shipped_table(tmp_path: Path) -> None:
    assert SHIPPED is not None
    header, source = export_table(load_table(TABLE_FILE), tmp_path, SHIPPED["name"], source=TABLE_FILE.name)
    for made, name in ((header, SHIPPED["export"]["c_header"]), (source, SHIPPED["export"]["c_source"])):
        assert made.read_text() == (TABLE_FILE.parent / name).read_text(), name


@pytest.mark.skipif(SHIPPED is None, reason="no shipped table")
def test_pareto_figure_draws_the_family_beside_the_baselines(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from linefollow_agents.table_search import summarise
    from linefollow_experiments.table_figures import pareto_figure

    assert SHIPPED is not None
    member = summarise(SHIPPED)
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"members": [member, {**member, "comfort_weight": 2.0}], "shipped": member}))
    path = pareto_figure(tmp_path / "figures", sweep)
    assert path.name == "pareto.png" and path.read_bytes().startswith(b"\x89PNG")
