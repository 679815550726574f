"""The ``linefollow`` command line: bad input gives one line on stderr and exit code 2, never a traceback.

Every subcommand is run in-process through :func:`linefollow_experiments.cli.main` (what the
console script calls) with bad arguments; the closed-pipe case runs the real console script.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from linefollow_experiments import cli
from linefollow_experiments.cli import CliError, main

SPHINX_MARKUP = re.compile(r":[a-z]+:`|``")


def _bad_cases(tmp: Path) -> list[tuple[list[str], str]]:
    """(argv, a phrase the one line must contain: the value or what is wrong)."""
    malformed = tmp / "malformed.xml"
    malformed.write_text("<scenario><route")
    dtd = tmp / "dtd.xml"
    dtd.write_text('<?xml version="1.0"?>\n<!DOCTYPE s [<!ENTITY a "b">]>\n<scenario>&a;</scenario>\n')
    bad_toml = tmp / "bad.toml"
    bad_toml.write_text('algo = "ppo"\nx = [\n')
    missing_key = tmp / "missing.toml"
    missing_key.write_text('algo = "ppo"\naction_mode = "pwm"\n')
    a_file = tmp / "a_file"
    a_file.write_text("")
    unwritable = str(a_file / "sub")  # a folder below a file: no one can create it, not even root
    return [
        ([], "required"),
        (["nosuchcommand"], "nosuchcommand"),
        (["view", "nonexist.xml"], "nonexist.xml"),
        (["view", str(malformed)], "not well-formed"),
        (["view", str(tmp)], "directory"),
        (["view", "/etc/passwd"], "/etc/passwd"),
        (["view", str(dtd)], "DTD"),
        (["view", "no_such_example"], "no_such_example"),
        (["view", "route1", "--out", unwritable + "/x.png"], "does not exist"),
        (["view", "route1", "--out", str(tmp)], str(tmp)),
        (["view", "route1", "--dpi", "0"], "0 is out of range"),
        (["view", "route1", "--dpi", "100000"], "100000 is out of range"),
        (["view", "route1", "--dpi", "x"], "'x'"),
        (["play", "--route", "nope"], "nope: neither a shipped scenario"),
        (["play", "--mode", "fast"], "'fast'"),
        (["train", "nonexist"], "'nonexist'"),
        (["train"], "--algo"),
        (["train", str(bad_toml)], "not a valid TOML"),
        (["train", str(missing_key)], "total_timesteps"),
        (["train", "ppo_pwm", "--seed", "-1"], "-1 is out of range"),
        (["train", "ppo_pwm", "--threads", "0"], "0 is out of range"),
        (["train", "ppo_pwm", "--out", unwritable], "cannot create"),
        (["train", "ppo_pwm", "--timesteps", "0"], "0 is out of range"),
        (["train", "ppo_pwm", "--timesteps", "-5"], "-5 is out of range"),
        (["evaluate"], "--policy"),
        (["evaluate", "--policy", "nonexist.zip"], "nonexist"),
        (
            ["evaluate", "--policy", "manoeuvre5", "--heldout", "-100"],
            "-100 is out of range: expected an integer 1..100000",
        ),
        (["evaluate", "--policy", "manoeuvre5", "--heldout", "-99"], "-99 is out of range"),
        (["evaluate", "--policy", "manoeuvre5", "--heldout", "0"], "0 is out of range"),
        (["evaluate", "--policy", "manoeuvre5", "--route", "random:-1"], "SEED=-1"),
        (["evaluate", "--policy", "manoeuvre5", "--route", "random:x"], "random:x"),
        (["evaluate", "--policy", "manoeuvre5", "--route", "nope.xml"], "nope.xml"),
        (["evaluate", "--policy", "manoeuvre5", "--randomize", "foo=1"], "unknown key 'foo'"),
        (["evaluate", "--policy", "manoeuvre5", "--randomize", "motor_gain_spread"], "expected KEY=VALUE"),
        (["evaluate", "--policy", "manoeuvre5", "--randomize", "motor_gain_spread=x"], "'x' is not a number"),
        (
            ["evaluate", "--policy", "manoeuvre5", "--randomize", "motor_gain_spread=1.5"],
            "motor_gain_spread=1.5 is invalid",
        ),
        (["evaluate", "--policy", "manoeuvre5", "--randomize", "motor_gain_spread=0"], "every spread is 0"),
        (["evaluate", "--policy", "manoeuvre5", "--randomize", "actuator_latency_steps_max=1.5"], "not an integer"),
        (
            [
                "evaluate",
                "--policy",
                "manoeuvre5",
                "--randomize",
                "motor_gain_spread=0.1",
                "--randomize",
                "motor_gain_spread=0.2",
            ],
            "given twice",
        ),
        (["evaluate", "--policy", "manoeuvre5", "--episodes", "3"], "--episodes needs --randomize"),
        (
            ["evaluate", "--policy", "manoeuvre5", "--randomize", "motor_gain_spread=0.1", "--episodes", "0"],
            "0 is out of range",
        ),
        (["evaluate", "--policy", "manoeuvre5", "--randomize", "motor_gain_spread=0.1", "--heldout", "3"], "not both"),
        (["reproduce", "--out", unwritable], "cannot create"),
        (["reproduce", "--bogus"], "--bogus"),
        (["reproduce", "--figure-axis", "r"], "'r'"),
        (["calibrate", "--seed", "-1"], "-1 is out of range"),
        (["calibrate", "--budget", "lots"], "'lots'"),
        (["calibrate", "--random-share", "2"], "--random-share: 2 is out of range"),
        (["calibrate", "--workers", "0"], "0 is out of range"),
        (["tune-pid", "--routes", "0"], "0 is out of range"),
        (["tune-pid", "--routes", "33"], "33 is out of range"),
        (["tune-pid"], "--force"),
        (["tune-pid", "--out", str(tmp)], "expected a .json"),
        (["tune-pid", "--out", unwritable + "/pid.json"], "cannot create"),
        (["tune-observer", "--routes", "0"], "0 is out of range"),
        (["tune-observer", "--routes", "33"], "33 is out of range"),
        (["tune-observer"], "--force"),
        (["tune-observer", "--out", str(tmp)], "expected a .json"),
        (["learning-curve", str(tmp), "--out", str(tmp / "c.png")], "no checkpoint files"),
        (["learning-curve", str(tmp / "nowhere"), "--out", str(tmp / "c.png")], "no such folder"),
        (["learning-curve", str(tmp), "--out", str(tmp / "c.txt")], "expected a .png"),
        (["learning-curve", str(tmp), "--routes", "21"], "21 is out of range"),
        (["learning-curve", str(tmp), "--final", str(tmp / "none.zip")], "none.zip"),
        (["learn-table", "--seed", "100"], "100 is out of range"),
        (["learn-table"], "--force"),
        (["learn-table", "--out", str(tmp)], "expected a .json"),
        (["learn-table", "--comfort-weight", "nan"], "nan is invalid"),
        (["learn-table", "--comfort-limit", "-1"], "-1 is invalid"),
        (["learn-table", "--summarise", str(tmp / "none.json"), "--out", str(tmp / "s.json")], "none.json"),
        (["learn-table", "--compare", "--summarise", "a.json", "--out", str(tmp / "s.json")], "two jobs"),
        (["learn-table", "--compare", "--seed", "3", "--out", str(tmp / "s.json")], "--seed would be ignored"),
        (["learn-table", "--summarise", "a.json", "--generations", "5", "--no-heldout"], "--generations, --no-heldout"),
        (["export"], "policy"),
        (["export", "nosuch"], "is not a shipped learned policy"),
        (["export", "ppo_pwm", "--out", str(tmp)], "a memory table needs"),
        (["export", "dqn_manoeuvre5"], "--force"),
        (["export", "dqn_manoeuvre5", "--name", "1x", "--out", str(tmp)], "C identifier"),
        (
            ["export", "dqn_manoeuvre5_reading", "--name", "foo", "--out", str(tmp)],
            "--name 'foo' is for a memory table",
        ),
        (["export", str(tmp / "none.zip")], "none.zip"),
        (["sweep"], "config"),
        (["sweep", "ppo_pwm_seeds", "--timesteps", "0"], "0 is out of range"),
        (["sweep", "ppo_pwm_seeds", "--num-cpus", "0"], "0 is out of range"),
        (["sweep", "ppo_pwm_seeds", "--heldout", "-1"], "-1 is out of range"),
        (["benchmark", "--repeats", "0"], "0 is out of range"),
        (["benchmark", "--gym-seconds", "nan"], "--gym-seconds: nan is out of range: expected a finite number > 0 s"),
        (["benchmark", "--gym-seconds", "-1"], "-1 is out of range"),
        (["calibrate", "--random-share", "nan"], "nan is out of range: expected a finite number in [0, 1]"),
        (["calibrate", "--random-share", "x"], "--random-share: 'x' is not a number"),
        (["calibrate", "--line-width", "0"], "--line-width: 0 is out of range: expected a finite number > 0 m"),
        (["benchmark", "--out", str(tmp)], "expected a .json"),
        (["benchmark", "--out", unwritable + "/b.json"], "cannot create"),
        (["sil", str(tmp / "missing.c"), "--route", "route1"], "missing.c"),
        (["sil", "/etc/passwd", "--route", "route1"], "expected a C source file named"),
        (["identify", str(tmp / "missing.csv")], "missing.csv"),
        (["model-cards", "--policy", "nope"], "'nope'"),
    ]


def test_every_subcommand_answers_bad_arguments_with_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cases = _bad_cases(tmp_path)
    assert {argv[0] for argv, _ in cases if argv} >= {*cli.FORWARDED, "reproduce"}
    for argv, phrase in cases:
        code = main(argv)
        captured = capsys.readouterr()
        lines = [line for line in captured.err.splitlines() if line.strip()]
        assert code == cli.USAGE_EXIT, (argv, code, captured.err)
        assert "Traceback" not in captured.err + captured.out, argv
        assert len(lines) == 1, (argv, captured.err)
        assert lines[0].startswith("linefollow"), (argv, lines)
        assert phrase in lines[0], (argv, phrase, lines[0])
    assert not list(tmp_path.glob("*.png")), "a refused view wrote a file"


def test_missing_extra_names_the_pip_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pygame", None)  # as if the [render] extra were not installed
    assert main(["play"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "linefollow play: this needs pygame, which is not installed: pip install 'linefollow-env[render]'"


def test_debug_shows_the_exception_instead(tmp_path):
    with pytest.raises(CliError, match="out of range"):
        main(["view", "route1", "--dpi", "0", "--debug"])
    from linefollow_env.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="is a directory"):
        main(["--debug", "view", str(tmp_path)])


def test_a_bug_is_not_hidden(monkeypatch):
    def broken(argv):
        raise KeyError("internal")

    monkeypatch.setattr("linefollow_experiments.view_scenario.main", broken)
    with pytest.raises(KeyError):
        main(["view", "route1"])


def test_closed_pipe_is_quiet(tmp_path):
    """``linefollow evaluate --json | head -c0``: the reader is gone before the JSON is written."""
    script = Path(sys.executable).parent / "linefollow"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "linefollow_experiments.cli"]
    process = subprocess.Popen(
        [*command, "evaluate", "--policy", "manoeuvre5", "--route", "route1", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
    )
    process.stdout.close()
    err = process.stderr.read().decode()
    process.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert err == ""
    assert process.returncode == 1  # the Python docs' recipe: stdout to devnull, exit status 1


def _help_of(argv: list[str], capsys, monkeypatch) -> tuple[str, list]:
    seen: list = []
    original = cli.Parser.print_help

    def record(self, file=None):
        seen.append(self)
        original(self, file)

    monkeypatch.setattr(cli.Parser, "print_help", record)
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
    return capsys.readouterr().out, seen


@pytest.mark.parametrize("command", [None, "reproduce", *cli.FORWARDED])
def test_help_is_plain_text_with_defaults(command, capsys, monkeypatch):
    # No wrapping: argparse breaks long defaults (paths) at hyphens, which would depend on the checkout's folder.
    monkeypatch.setenv("COLUMNS", "10000")
    text, parsers = _help_of([command, "--help"] if command else ["--help"], capsys, monkeypatch)
    assert not SPHINX_MARKUP.search(text), SPHINX_MARKUP.search(text)
    assert len(parsers) == 1
    flat = " ".join(text.split())
    shown = 0
    for action in parsers[0]._actions:
        if action.default not in (None, False) and action.option_strings and action.help != "==SUPPRESS==":
            if action.default == "==SUPPRESS==":
                continue
            assert f"(default: {action.default})" in flat, (command, action.dest)
            shown += 1
    assert shown or command in (None, "evaluate"), f"{command}: no option with a default shown"


def test_plain_strips_rest_markup():
    assert cli.plain("see :class:`~a.b.LineFollowEnv`, :data:`DUTY_STEP` and ``x``") == (
        "see LineFollowEnv, DUTY_STEP and x"
    )


def test_benchmark_says_met_or_not_met_beside_each_target():
    from linefollow_experiments.benchmark import TARGETS, format_results, target_checks

    def spread(value):
        return {"median": value, "min": value, "max": value}

    results = {
        "single": {
            "CartPole-v1": spread(100.0),
            "LineFollowPWM-v0": {**spread(80.0), "ratio": 0.8},
            "LineFollowManoeuvre5-v0": {**spread(40.0), "ratio": 0.4},
        },
        "reset_ms": {"route1": spread(0.5), "route2": spread(1.5)},
        "vector": {
            4096: {
                "ours": spread(1.0),
                "CartPoleVectorEnv": spread(2.0),
                "ratio": 0.5,
                "parallel_share": 0.75,
                "episode_ends_per_robot_step": 0.0081,
                "CartPoleVectorEnv_episode_ends_per_robot_step": 0.045,
            },
            16384: {
                "ours": spread(11e6),
                "CartPoleVectorEnv": spread(20e6),
                "ratio": 0.55,
                "parallel_share": 1.0,
                "episode_ends_per_robot_step": 0.008,
                "CartPoleVectorEnv_episode_ends_per_robot_step": 0.044,
            },
        },
        "route_length": {
            "50m": {"robot_steps_per_s": spread(10.0)},
            "10km": {"route_length_m": 10_000.0, "robot_steps_per_s": spread(9.0)},
            "cost_ratio": 1.1,
        },
        "bytes_per_robot_16384": 2000.0,
        "sb3": None,
    }
    assert (TARGETS["single_step_ratio"], TARGETS["reset_ms"], TARGETS["vector_4096_ratio"]) == (0.7, 1.0, 0.5)
    assert TARGETS["vector_16384_rate"] == 12e6
    checks = target_checks(results)
    assert {name: c["met"] for name, c in checks.items()} == {
        "single LineFollowPWM-v0 ratio": True,
        "single LineFollowManoeuvre5-v0 ratio": False,
        "reset route1 ms": True,
        "reset route2 ms": False,
        "vector N=4096 ratio": True,
        "vector N=16384 robot-steps/s": False,
        "route length cost ratio": True,
        "memory bytes per robot": False,
    }
    text = format_results(results)
    lines = text.splitlines()
    assert any("LineFollowPWM-v0" in line and "target >= 0.7: met)" in line for line in lines)
    assert any("N=4096" in line and "2 threads in 75% of steps" in line for line in lines)
    assert any("N=4096" in line and "per 1000 robot-steps: ours 8.1, CartPole 45.0" in line for line in lines)
    assert any("N=16384" in line and "target >= 1.2e+07: NOT met" in line for line in lines)
    assert any("LineFollowManoeuvre5-v0" in line and "NOT met" in line for line in lines)
    assert any("route2" in line and "target <= 1: NOT met" in line for line in lines)
    assert any("memory per robot" in line and "NOT met" in line for line in lines)
    assert lines[-1] == f"targets met: {sum(c['met'] for c in checks.values())} of {len(checks)}"


def test_the_benchmark_times_vector_envs_with_episodes_ending_at_their_steady_rate():
    """The untimed steps before the timing outlast an episode under random actions, so resets run in
    the timed steps: CartPole's random-action episodes last ~22 steps (Gymnasium's docs), ours on
    Route-3 end at least once within the warm-up for most robots."""
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    from linefollow_env import LineFollowVectorEnv
    from linefollow_experiments.benchmark import COUNTED_STEPS, STEADY_STATE_STEPS, vector_rate

    assert COUNTED_STEPS < STEADY_STATE_STEPS
    ours, cartpole = {}, {}
    env = LineFollowVectorEnv(64, route="route3")
    run = vector_rate(env, 64, True, ours)
    assert env.sim.steps.max() < STEADY_STATE_STEPS  # every robot has been reset since the first reset
    assert 1 / STEADY_STATE_STEPS < ours["episode_ends_per_robot_step"] < 0.5
    vector_rate(CartPoleVectorEnv(64), 64, True, cartpole)
    assert 1 / 40 < cartpole["episode_ends_per_robot_step"] < 1 / 12
    assert run() > 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--steps", "-5"], "argument --steps: -5 is out of range: expected an integer >= 0"),
        (["--steps", "x"], "'x' is not an integer"),
        (["--route", "nosuch"], "nosuch: neither a shipped scenario nor an existing file"),
    ],
)
def test_the_docs_frames_script_refuses_bad_arguments_in_one_line(argv, message, capsys):
    from linefollow_experiments.docs_frames import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m linefollow_experiments.docs_frames: ") and message in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_ctrl_c_stops_without_a_traceback(monkeypatch, capsys):
    def interrupted(argv):
        raise KeyboardInterrupt

    monkeypatch.setattr("linefollow_experiments.view_scenario.main", interrupted)
    assert main(["view", "route1"]) == cli.INTERRUPTED_EXIT
    assert "Traceback" not in capsys.readouterr().err


def test_outputs_are_tried_before_any_work(tmp_path, capsys):
    # os.access says yes to root for /proc, where nothing can be created: the file itself is tried.
    for target in ("/proc/linefollow-test.json", "/proc/linefollow-test/x.json"):
        with pytest.raises(CliError, match=r"not writable|cannot create its folder"):
            cli.writable_file(target, suffix=".json", make_folder=True)
    with pytest.raises(CliError, match="cannot create the folder"):
        cli.writable_dir("/proc/linefollow-test")
    with pytest.raises(CliError, match="cannot write into the folder"):
        cli.writable_dir("/proc/self")  # a folder that exists, where no file can be made
    existing = tmp_path / "kept.json"
    existing.write_text("{}")
    assert cli.writable_file(existing, suffix=".json") == existing and existing.read_text() == "{}"
    fresh = tmp_path / "new" / "out.json"
    assert cli.writable_file(fresh, suffix=".json", make_folder=True) == fresh and not fresh.exists()
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    with pytest.raises(CliError, match="is a file: give a folder"):
        cli.writable_dir(a_file)
    assert main(["benchmark", "--quick", "--out", "/proc/linefollow-test.json"]) == 2
    assert "not writable" in capsys.readouterr().err


def test_help_shows_zero_defaults_once():
    parser = cli.Parser(prog="x", formatter_class=cli.HelpFormatter)
    parser.add_argument("--seed", type=int, default=0, help="a seed")
    parser.add_argument("--weight", type=float, default=0.0, help="a weight")
    parser.add_argument("--out", default="here", help="a folder (default: here)")
    parser.add_argument("--flag", action="store_true", help="a flag")
    text = parser.format_help()
    assert "a seed (default: 0)" in text and "a weight (default: 0.0)" in text
    assert text.count("(default: here)") == 1 and "a flag (default" not in text
