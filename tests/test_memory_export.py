"""The memory table distilled from a discrete policy with memory (``dqn_manoeuvre5``): its line
classes, its entries against the network in closed loop, the C export through ctypes equal to the
numpy state machine, the shipped files and the deployable bar, and bad files and commands."""

from __future__ import annotations

import ctypes
import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from linefollow_agents.evaluate import (
    POLICIES_DIR,
    SHIPPED_POLICIES,
    LearnedPolicy,
    evaluate_batch,
    load_policy,
    route_rows,
)
from linefollow_agents.export import NotExportableError
from linefollow_agents.memory_export import (
    CENTRED_CLASSES,
    CLASS_READINGS,
    CROSSING,
    NUM_CLASSES,
    CompiledMemoryPolicy,
    LfMemoryState,
    MemoryTable,
    MemoryTablePolicy,
    c_header,
    c_source,
    check_exportable,
    export_c,
    load_memory_table,
    memory_table,
    reading_classes,
    table_record,
)
from linefollow_agents.table_export import compile_table
from linefollow_agents.table_search import heldout_routes, make_route
from linefollow_env.controller import separate_runs
from linefollow_env.generator import RouteGeneratorConfig, random_route
from linefollow_env.jsonio import dumps
from linefollow_env.scenario import PAPER_ROUTES
from linefollow_env.sensors import pack_reading

DQN = POLICIES_DIR / "dqn_manoeuvre5.zip"
needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


def lit(reading: int) -> list[int]:
    return [i for i in range(8) if reading >> (7 - i) & 1]


@pytest.fixture(scope="module")
def dqn():
    return load_policy(DQN, shipped_only=True)


@pytest.fixture(scope="module")
def table(dqn) -> MemoryTable:
    return memory_table(dqn)


def test_line_classes_keep_the_line_position_of_every_single_run_reading() -> None:
    """0 is class 0; one or two adjacent lit sensors are their own class (1 + 8 + 7 = 16); a wider
    run is the class of its central sensors (the same mean position); separate runs are crossings."""
    classes = reading_classes()
    assert NUM_CLASSES == 16 and CLASS_READINGS[0] == 0 and classes[0] == 0
    for reading in range(1, 256):
        if separate_runs(reading) >= 2:
            assert classes[reading] == CROSSING, f"{reading:08b}"
            continue
        canonical = CLASS_READINGS[classes[reading]]
        mine, theirs = lit(reading), lit(canonical)
        assert 1 <= len(theirs) <= 2 and set(theirs) <= set(mine), f"{reading:08b}"
        assert np.mean(mine) == np.mean(theirs), f"{reading:08b}"
        if len(mine) <= 2:
            assert canonical == reading
    assert CLASS_READINGS[classes[0b01111000]] == 0b00110000
    assert CLASS_READINGS[classes[0b11111111]] == 0b00011000
    assert classes[0b11000011] == CROSSING


def drive_recording(dqn, routes: list) -> tuple[list[dict], np.ndarray, np.ndarray]:
    """The DQN's episodes on ``routes`` and, per decision, every robot's features and chosen action
    (shapes (steps, robots, 27) and (steps, robots))."""
    features: list[np.ndarray] = []
    actions: list[np.ndarray] = []
    predict = dqn.predict_features

    def recording(batch: np.ndarray) -> np.ndarray:
        chosen = predict(batch)
        features.append(batch.copy())
        actions.append(np.asarray(chosen).reshape(-1))
        return chosen

    dqn.predict_features = recording
    try:
        metrics = evaluate_batch(dqn, routes)
    finally:
        del dqn.predict_features
    return metrics, np.stack(features), np.stack(actions)


def test_entries_are_the_networks_actions_in_closed_loop(dqn, table: MemoryTable) -> None:
    """Drive the DQN itself on generated routes: at every decision whose current and previous readings
    are line-class readings, its action is the table's entry for (reading, previous, last command)."""
    _, features, chosen = drive_recording(dqn, [make_route(s, None) for s in (11, 12)] + [make_route(13, 1.0)])
    features, chosen = features.reshape(-1, features.shape[-1]), chosen.reshape(-1)
    current, previous = pack_reading(features[:, :8]), pack_reading(features[:, 8:16])
    last = features[:, 16:].argmax(axis=1)
    index = {r: k for k, r in enumerate(CLASS_READINGS)}
    keep = np.array([c in index and p in index for c, p in zip(current, previous, strict=True)])
    assert keep.mean() > 0.95 and len(set(zip(current[keep], previous[keep], last[keep], strict=True))) > 30
    expected = table.next_command[[index[c] for c in current[keep]], [index[p] for p in previous[keep]], last[keep]]
    np.testing.assert_array_equal(expected, chosen[keep])


def test_table_drives_exactly_as_the_network_where_every_reading_is_a_line_class(dqn, table) -> None:
    """On a generated route where the DQN sees only line-class readings, the table's episode is the
    network's, every metric to the last bit; where it sees wider readings they may part."""
    routes = [make_route(s, None) for s in range(20, 26)]
    network, features, _ = drive_recording(dqn, routes)
    readings = pack_reading(features[:, :, :8])  # (steps, routes)
    pure = [i for i in range(len(routes)) if set(readings[: network[i]["steps"], i].tolist()) <= set(CLASS_READINGS)]
    assert pure, "no route with line-class readings only"
    tabled = evaluate_batch(MemoryTablePolicy(table), [routes[i] for i in pure])
    assert repr(tabled) == repr([network[i] for i in pure])


def test_the_lost_line_rule_is_written_into_the_table(dqn, table) -> None:
    """The shipped DQN with ``hold_when_lost``: every class-0 entry repeats the last command, every
    other entry is the plain table's, and where every reading is a line class (reading 0 included)
    the table drives exactly as the network does under the rule."""
    metadata = {**dqn.metadata, "observation": {**dqn.metadata["observation"], "hold_when_lost": True}}
    held = dataclasses.replace(dqn, metadata=metadata)
    assert held.config.hold_when_lost
    rule = memory_table(held)
    commands = table.num_commands
    np.testing.assert_array_equal(rule.next_command[0], np.tile(np.arange(commands), (NUM_CLASSES, 1)))
    np.testing.assert_array_equal(rule.next_command[1:], table.next_command[1:])
    assert np.any(table.next_command[0] != rule.next_command[0])  # the rule changes something
    routes = [make_route(s, None) for s in range(20, 26)]
    network, features, _ = drive_recording(held, routes)
    readings = pack_reading(features[:, :, :8])
    pure = [i for i in range(len(routes)) if set(readings[: network[i]["steps"], i].tolist()) <= set(CLASS_READINGS)]
    assert pure and any(0 in readings[: network[i]["steps"], i] for i in pure), "no pure route that loses the line"
    tabled = evaluate_batch(MemoryTablePolicy(rule), [routes[i] for i in pure])
    assert repr(tabled) == repr([network[i] for i in pure])


def test_the_gap_rule_is_written_into_the_table(dqn, table) -> None:
    """The shipped DQN with both lost-line rules: class-0 entries after a centred class drive straight,
    the others repeat the last command; on generated routes with gaps where every reading is a line
    class the table drives exactly as the network under the rules, the rule firing on some."""
    observation = {**dqn.metadata["observation"], "hold_when_lost": True, "straight_when_lost_centred": True}
    ruled = dataclasses.replace(dqn, metadata={**dqn.metadata, "observation": observation})
    rule = memory_table(ruled)
    commands = np.arange(table.num_commands)
    for p in range(NUM_CLASSES):
        expected = np.full(table.num_commands, table.straight) if p in CENTRED_CLASSES else commands
        np.testing.assert_array_equal(rule.next_command[0, p], expected, err_msg=f"previous {CLASS_READINGS[p]:08b}")
    np.testing.assert_array_equal(rule.next_command[1:], table.next_command[1:])
    assert [f"{CLASS_READINGS[p]:08b}" for p in CENTRED_CLASSES] == ["00001000", "00010000", "00011000"]
    gaps = RouteGeneratorConfig(gap_probability=1.0, gap_length_m=(0.3, 1.0))
    routes = [random_route(np.random.default_rng(s), gaps, name=f"gaps:{s}") for s in range(30, 38)]
    network, features, _ = drive_recording(ruled, routes)
    readings = pack_reading(features[:, :, :8])
    previous = pack_reading(features[:, :, 8:16])
    pure = [i for i in range(len(routes)) if set(readings[: network[i]["steps"], i].tolist()) <= set(CLASS_READINGS)]
    centred = {CLASS_READINGS[p] for p in CENTRED_CLASSES}
    lost_from_middle = (readings == 0) & np.isin(previous, list(centred))
    fired = [i for i in pure if lost_from_middle[: network[i]["steps"], i].any()]
    assert fired, "no pure route where the line is lost from the middle"
    tabled = evaluate_batch(MemoryTablePolicy(rule), [routes[i] for i in pure])
    assert repr(tabled) == repr([network[i] for i in pure])


def test_state_machine_remembers_the_previous_class_and_drives_straight_over_crossings(table) -> None:
    policy = MemoryTablePolicy(table)
    policy.begin(np.array([0b00011000]))
    first = int(policy.act()[0])
    centre, left = CLASS_READINGS.index(0b00011000), CLASS_READINGS.index(0b00110000)
    assert first == table.next_command[centre, 0, table.straight]  # previous: reading 0, as the features' zeros
    policy.observe(np.array([first]), np.array([0b00110000]))
    second = int(policy.act()[0])
    assert second == table.next_command[left, centre, first]
    policy.observe(np.array([second]), np.array([0b11011011]))  # a crossing: straight, memory kept
    assert int(policy.act()[0]) == table.straight
    policy.observe(np.array([table.straight]), np.array([0b01111000]))  # same class as 00110000: no shift
    assert int(policy.act()[0]) == table.next_command[left, centre, table.straight]


@needs_cc
def test_compiled_c_drives_the_simulator_to_the_python_metrics_exactly(tmp_path: Path, table) -> None:
    header, source = export_c(table, tmp_path, "memory_test")
    text = header.read_text()
    assert "uint8_t lf_control(uint8_t reading, lf_state_t *state);" in text
    library = compile_table(source, tmp_path)
    routes = list(PAPER_ROUTES)
    compiled = evaluate_batch(CompiledMemoryPolicy(library, table.action_mode), routes)
    python = evaluate_batch(MemoryTablePolicy(table), routes)
    assert repr(compiled) == repr(python)
    assert len({r["steps"] for r in python}) == 4
    # Random reading streams (crossings, wide runs, lost line) step for step, 8 robots.
    rng = np.random.default_rng(5)
    streams = rng.integers(0, 256, size=(400, 8))
    line = rng.random(streams.shape) < 0.6  # mostly line readings, so the memory shifts often
    streams[line] = rng.choice(CLASS_READINGS, size=int(line.sum()))
    c_policy, py_policy = CompiledMemoryPolicy(library, table.action_mode), MemoryTablePolicy(table)
    c_policy.begin(streams[0])
    py_policy.begin(streams[0])
    for step in range(len(streams)):
        a, b = c_policy.act(), py_policy.act()
        np.testing.assert_array_equal(a, b, err_msg=f"step {step}")
        if step + 1 < len(streams):
            c_policy.observe(a, streams[step + 1])
            py_policy.observe(b, streams[step + 1])
    # A corrupted state restarts instead of reading outside the tables.
    state = LfMemoryState(200, 200, 200)
    command = c_policy.lib.lf_control(0b00011000, ctypes.byref(state))
    assert command == table.next_command[CLASS_READINGS.index(0b00011000), 0, table.straight]


# ---------------------------------------------------------------------- the shipped files
#: Every shipped network with a shipped memory table beside it (``<name>_memory.json``).
SHIPPED_SOURCES = [n for n in SHIPPED_POLICIES if (POLICIES_DIR / f"{n}_memory.json").is_file()]


def test_the_deployable_controllers_are_shipped() -> None:
    assert SHIPPED_SOURCES == ["dqn_manoeuvre5", "dqn_manoeuvre5_gaps"]


@pytest.fixture(scope="module", params=SHIPPED_SOURCES)
def shipped(request) -> tuple[LearnedPolicy, dict]:
    """A shipped network and its shipped memory table's record."""
    network = load_policy(POLICIES_DIR / f"{request.param}.zip", shipped_only=True)
    return network, json.loads((POLICIES_DIR / f"{request.param}_memory.json").read_text())


def test_shipped_table_is_the_distillation_of_the_shipped_network(shipped) -> None:
    network, record = shipped
    loaded = load_memory_table(POLICIES_DIR / f"{record['name']}.json")
    table = memory_table(network)
    np.testing.assert_array_equal(loaded.next_command, table.next_command)
    assert record["table"]["model_sha256"] == network.metadata["sha256"]
    assert record["table"] == json.loads(dumps(table_record(table, network)))
    assert record["table"]["size_bytes"] <= 4096
    # The lost-line rules of the network's observation are in the table: class 0 repeats the last
    # command, or drives straight after a centred class.
    rules = network.config
    held = np.all(loaded.next_command[0] == np.arange(loaded.num_commands), axis=1)  # (previous class,)
    straight = np.all(loaded.next_command[0] == loaded.straight, axis=1)
    centred = np.isin(np.arange(NUM_CLASSES), CENTRED_CLASSES)
    assert np.all(straight[centred]) == rules.straight_when_lost_centred
    assert np.all(held[~centred]) == rules.hold_when_lost


def test_shipped_table_meets_the_deployable_bar_on_re_evaluation(shipped) -> None:
    """The issue's deployable bar: lateral RMSE <= 0.7x the 5-mode's on every paper route (completed,
    at its speed +-5 %) and >= 95 % of the 200 held-out paper-preset routes completed; re-evaluated
    here, equal to the record. (Comfort and heading: far over the 5-mode's; the README says by how much.)"""
    _, record = shipped
    table = load_memory_table(POLICIES_DIR / f"{record['name']}.json")
    policy = MemoryTablePolicy(table, record["name"])
    rows = route_rows(policy, PAPER_ROUTES)
    assert json.loads(dumps(rows)) == record["paper_routes"]
    for row in rows:
        assert row["completed"], row["route"]
        assert row["lateral_rmse_ratio_to_manoeuvre5"] <= 0.7, row["route"]
        assert abs(row["mean_speed_ratio_to_manoeuvre5"] - 1.0) <= 0.05, row["route"]
    heldout = evaluate_batch(policy, heldout_routes("paper"))
    done = sum(r["completed"] for r in heldout)
    assert done >= 0.95 * len(heldout) and done == record["heldout"]["paper"]["completed"]
    assert record["bars"]["lateral_rmse"]["met"] and record["bars"]["heldout_paper"]["met"]


def test_shipped_c_files_are_the_export_of_the_shipped_table(shipped) -> None:
    network, record = shipped
    table = load_memory_table(POLICIES_DIR / f"{record['name']}.json")
    source = f"{network.name} (SHA-256 {network.metadata['sha256']})"
    assert (POLICIES_DIR / record["export"]["c_header"]).read_text() == c_header(table, record["name"], source)
    assert (POLICIES_DIR / record["export"]["c_source"]).read_text() == c_source(record["name"])


def test_evaluate_command_takes_the_shipped_table_by_name(shipped, capsys) -> None:
    from linefollow_experiments.cli import main

    _, record = shipped
    assert main(["evaluate", "--policy", record["name"], "--route", "route2", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    recorded = next(r for r in record["paper_routes"] if r["route"] == "route2")
    assert printed["policy"] == record["name"] and printed["lateral_rmse_m"] == recorded["lateral_rmse_m"]


# ---------------------------------------------------------------------- bad input
def test_policies_without_exactly_this_memory_are_refused() -> None:
    for name, message in (("ppo_steer", "a memory table needs"), ("dqn_manoeuvre5_reading", "a memory table needs")):
        with pytest.raises(NotExportableError, match=message):
            check_exportable(load_policy(POLICIES_DIR / f"{name}.zip", shipped_only=True))


def test_bad_tables_and_files_are_refused(tmp_path: Path, table) -> None:
    with pytest.raises(ValueError, match="expected a manoeuvre mode"):
        MemoryTable(table.next_command, "pwm")
    with pytest.raises(ValueError, match=r"shape \(16, 16, 7\)"):
        MemoryTable(table.next_command[:, :, :7].copy(), "manoeuvre5")
    bad = table.next_command.copy()
    bad[3, 4, 5] = 11
    with pytest.raises(ValueError, match=r"next_command\[3, 4, 5\]=11 is invalid: expected a command 0..10"):
        MemoryTable(bad, "manoeuvre5")
    record = table_record(table)
    cases = {
        "format": ({**record, "format": 2}, "format 2 is invalid"),
        "classes": ({**record, "classes": [0] * 256}, "class map differs"),
        "mode": ({**record, "action_mode": "steer"}, "action_mode='steer' is invalid"),
        "values": ({**record, "next_command": [[[99] * 11] * 16] * 16}, "commands 0..10"),
        "strings": ({**record, "next_command": "x"}, "not integers|shape"),
    }
    for name, (data, message) in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(data))
        with pytest.raises(ValueError, match=message):
            load_memory_table(path)
    (tmp_path / "junk.json").write_bytes(b"\xff\x00")
    with pytest.raises(ValueError, match="not a JSON memory-table file"):
        load_memory_table(tmp_path / "junk.json")
    with pytest.raises(FileNotFoundError, match="no memory-table file"):
        load_memory_table(tmp_path / "missing.json")


def test_export_command_refuses_what_it_cannot_export_in_one_line(tmp_path: Path, capsys) -> None:
    from linefollow_experiments.cli import main

    assert main(["export", "ppo_steer", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("linefollow export: ") and "a memory table needs" in err and "\n" not in err
    assert main(["export", "manoeuvre5", "--out", str(tmp_path)]) == 2
    assert "hand-coded" in capsys.readouterr().err
    (tmp_path / "dqn_manoeuvre5_memory.json").write_text("{}")
    assert main(["export", "dqn_manoeuvre5", "--out", str(tmp_path), "--no-heldout"]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export", "dqn_manoeuvre5", "--out", str(tmp_path), "--no-heldout", "--force"]) == 0
    written = json.loads((tmp_path / "dqn_manoeuvre5_memory.json").read_text())
    assert written["bars"]["lateral_rmse"]["met"] is True and "heldout" not in written
