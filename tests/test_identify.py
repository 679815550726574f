"""``linefollow identify``: the motor model comes back from the simulator's own logs.

The logs are written by :class:`~linefollow_env.wrappers.TravelLog` around the env driven in
PWM mode by a PRBS-like duty on each wheel (the episode's end conditions widened so the robot
may wander off the line); measurement noise is added to the logged speeds here. The truth is
the robot the env ran, so nothing here uses the identification's own model to make numbers.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import fields
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import linefollow_env  # noqa: F401  (registers the ids)
from linefollow_env import EpisodeParams, MotorParams, RobotParams, load_scenario
from linefollow_env.motor import DiscreteMotor
from linefollow_env.parameters import MAX_WHEEL_SPEED_M_S, Range
from linefollow_env.scenario import paper_route_path, parse_scenario
from linefollow_env.wrappers import TravelLog
from linefollow_experiments.identify import main, read_log, read_robot_file
from linefollow_experiments.sysid import IdentificationError, WheelLog, identify_motor, prbs_duty

STEPS = 3000
#: Speed noise (rad/s): 0.2 % of full speed, about an encoder's resolution at 20 ms.
NOISE_RAD_S = 0.04
TOLERANCE = 0.02
#: The widest episode bounds the parameter ranges allow, so the excitation runs its full length.
WANDER = EpisodeParams(off_route_lateral_m=10.0, line_lost_timeout_s=3600.0)


def simulator_log(directory: Path, robot: RobotParams, seed: int, levels: float | None = None) -> Path:
    """A travel log of ``robot`` under independent PRBS duties on both wheels (levels rounded to ``levels``)."""
    env = TravelLog(
        gym.make("LineFollow-v0", route="route1", action_mode="pwm", robot=robot, episode=WANDER),
        directory,
        file_format="csv",
    )
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    duty = np.stack([prbs_duty(rng, STEPS, -1.0, 1.0, 5) for _ in range(2)], axis=1)
    if levels:
        duty = np.round(duty / levels) * levels
    for k in range(STEPS):
        _, _, terminated, truncated, _ = env.step(duty[k].astype(np.float32))
        assert not (terminated or truncated)
    env.close()
    return env.paths[0]


def motor_speeds(motor: MotorParams, duty: np.ndarray) -> np.ndarray:
    """The simulator's motor (left wheel) from rest under ``duty``: speed (rad/s) at each step's start."""
    discrete = DiscreteMotor.from_params(motor, 0.02)
    state, speeds = np.zeros((1, 2, 3)), []
    for u in duty:
        speeds.append(state[0, 0, 2])
        discrete.step(state, np.array([[u, u]]), out=state)
    return np.array(speeds)


def noisy(logs: list[WheelLog], seed: int) -> list[WheelLog]:
    rng = np.random.default_rng(seed)
    return [
        WheelLog(w.name, w.duty, w.speed_rad_s + rng.normal(0.0, NOISE_RAD_S, w.speed_rad_s.shape), w.dt_s)
        for w in logs
    ]


def relative_errors(motor: MotorParams, truth: MotorParams) -> list[float]:
    pairs = [
        (motor.gain_rad_s_per_duty * motor.gain_left_scale, truth.gain_rad_s_per_duty * truth.gain_left_scale),
        (motor.gain_rad_s_per_duty * motor.gain_right_scale, truth.gain_rad_s_per_duty * truth.gain_right_scale),
        *zip(motor.time_constants_s, truth.time_constants_s, strict=True),
    ]
    return [abs(a / b - 1.0) for a, b in pairs]


#: Mismatched wheels, so the joint fit's two gains are tested apart.
TRUTH = RobotParams(
    motor=MotorParams(
        gain_rad_s_per_duty=20.0, time_constants_s=(0.10, 0.03, 0.01), gain_left_scale=1.04, gain_right_scale=0.97
    )
)


@pytest.fixture(scope="module")
def travel_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return simulator_log(tmp_path_factory.mktemp("logs"), TRUTH, seed=3)


def test_noise_free_travel_log_gives_the_simulated_motor_exactly(travel_log: Path) -> None:
    logs, meta = read_log(travel_log)
    assert [w.name for w in logs] == ["left", "right"] and meta["robot"]["wheel_radius_m"] == TRUTH.wheel_radius_m
    fit = identify_motor(logs)
    assert max(relative_errors(fit.motor_params(), TRUTH.motor)) < 1e-8
    assert fit.residual_rms_rad_s < 1e-9


def test_noisy_log_gives_each_parameter_within_2_percent(travel_log: Path) -> None:
    logs = noisy(read_log(travel_log)[0], seed=5)
    joint = identify_motor(logs)
    assert max(relative_errors(joint.motor_params(), TRUTH.motor)) < TOLERANCE
    # The residual is the noise (the model is exact), and the intervals say the fit is that precise.
    assert joint.residual_rms_rad_s == pytest.approx(NOISE_RAD_S, rel=0.05)
    for estimate in (*joint.gains_rad_s_per_duty, *joint.time_constants_s):
        assert estimate.relative_half_width < TOLERANCE
    for wheel, scale in ((logs[0], TRUTH.motor.gain_left_scale), (logs[1], TRUTH.motor.gain_right_scale)):
        alone = identify_motor([wheel])
        assert alone.gains_rad_s_per_duty[0].value == pytest.approx(20.0 * scale, rel=TOLERANCE)
        for tau, true_tau in zip(alone.time_constants_s, TRUTH.motor.time_constants_s, strict=True):
            assert tau.value == pytest.approx(true_tau, rel=TOLERANCE)


def test_dead_band_and_saturation_are_identified(tmp_path: Path) -> None:
    truth = RobotParams(
        motor=MotorParams(gain_rad_s_per_duty=20.0, time_constants_s=(0.10, 0.03, 0.01), dead_band=0.1, saturation=0.8)
    )
    # Duties on a 0.02 grid, as a PWM register's are: the dead band is then located between two levels
    # (the actions are float32, hence the 1e-6 below).
    logs = noisy(read_log(simulator_log(tmp_path, truth, seed=4, levels=0.02))[0], seed=6)
    fit = identify_motor(logs, fit_dead_band=True, fit_saturation=True)
    assert fit.dead_band is not None and fit.saturation is not None
    assert fit.dead_band.low <= 0.1 <= fit.dead_band.high and fit.dead_band.high - fit.dead_band.low <= 0.02 + 1e-6
    assert fit.saturation.value == pytest.approx(0.8, rel=TOLERANCE)
    assert max(relative_errors(fit.motor_params(), truth.motor)) < TOLERANCE
    # Without them the model is wrong, and the residual shows it.
    assert identify_motor(logs).residual_rms_rad_s > 5 * fit.residual_rms_rad_s


def test_constant_duty_and_short_logs_are_refused_by_name() -> None:
    speed = np.zeros(500)
    with pytest.raises(IdentificationError, match=r"duty is constant \(0.5 throughout\): no excitation"):
        identify_motor([WheelLog("left", np.full(500, 0.5), speed, 0.02)])
    with pytest.raises(IdentificationError, match="too short: 40 samples"):
        identify_motor([WheelLog("left", prbs_duty(np.random.default_rng(0), 40, -1, 1, 3), speed[:40], 0.02)])
    steps = np.where(np.arange(500) < 250, 0.2, 0.7)  # one step: some excitation, too little
    with pytest.raises(IdentificationError, match="changes only 1 times"):
        identify_motor([WheelLog("left", steps, speed, 0.02)])
    # Slow steps under heavy noise: the fast time constants are lost in it, and the fit says so.
    rng = np.random.default_rng(0)
    slow = np.repeat(rng.uniform(-1.0, 1.0, 14), 30)[:400]
    speed = motor_speeds(TRUTH.motor, slow) + rng.normal(0.0, 1.0, 400)
    with pytest.raises(IdentificationError, match=r"the log does not identify tau_\d: .* expected more varied"):
        identify_motor([WheelLog("left", slow, speed, 0.02)])


def write_plain(path: Path, t: np.ndarray, duty: np.ndarray, speed: np.ndarray) -> Path:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t", "duty", "speed"])
        writer.writerows(zip(t.tolist(), duty.tolist(), speed.tolist(), strict=True))
    return path


def test_plain_csv_through_the_command_writes_a_robot_file_that_round_trips(
    travel_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    left = noisy(read_log(travel_log)[0], seed=7)[0]
    # A real robot's convention: speed in m/s measured at t, duty set at t.
    radius = 0.033
    plain = write_plain(tmp_path / "robot.csv", np.arange(len(left.duty)) * 0.02, left.duty, left.speed_rad_s * radius)
    robot_path = tmp_path / "robot.json"
    code = main(
        [
            str(plain),
            "--out",
            str(tmp_path / "out"),
            "--robot-out",
            str(robot_path),
            "--wheel-radius-m",
            str(radius),
            "--json",
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert Path(report["figure"]).is_file() and Path(report["figure"]).stat().st_size > 0
    robot = read_robot_file(robot_path)
    data = json.loads(robot_path.read_text())
    assert RobotParams.from_dict(data["robot"]) == robot
    assert robot.motor.gain_rad_s_per_duty == pytest.approx(20.0 * TRUTH.motor.gain_left_scale, rel=TOLERANCE)
    for tau, true_tau in zip(robot.motor.time_constants_s, TRUTH.motor.time_constants_s, strict=True):
        assert tau == pytest.approx(true_tau, rel=TOLERANCE)
    # The env and a scenario file take it: the scenario's robot starts from it.
    env = gym.make("LineFollow-v0", route="route1", robot=robot)
    assert env.unwrapped.robot == robot
    env.close()
    scenario = load_scenario(paper_route_path("route1"), robot=robot)
    assert scenario.robots[0].params.motor == robot.motor
    # Or inline: the printed <motor> element in a scenario file's <robot> gives the same motor.
    text = (
        '<scenario format_version="2"><route><start x_m="0" y_m="0" heading_deg="90"/><straight length_m="10"/>'
        f"</route><robot>{report['motor_element']}</robot></scenario>"
    )
    assert parse_scenario(text).robots[0].params.motor == robot.motor


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such log file"),
        ("time,pwm,rpm\n0,0.1,3\n", "are neither a plain log ['t', 'duty', 'speed']"),
        ("t,duty,speed\n0,0.1,3\n0.02,fast,3\n", "column 'duty', data row 2: 'fast' is not a number"),
        ("t,duty,speed\n0,0.1,3\n0.02,0.2\n", "data row 2 has 2 fields"),
        ("t,duty,speed\n0,0.5,3\n0.02,1.5,3\n", "duty of sample 1 is 1.5: expected a PWM duty in [-1, 1]"),
        ("t,duty,speed\n0,0.1,3\n0.02,0.2,3\n0.05,0.2,3\n", "column 't' is not a constant step"),
        ("t,duty,speed\n" + "".join(f"{0.02 * k},0.5,{k}\n" for k in range(300)), "duty is constant"),
    ],
)
def test_command_bad_input_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, message: str
) -> None:
    path = tmp_path / "log.csv"
    if content is not None:
        path.write_text(content)
    assert main([str(path), "--out", str(tmp_path / "out"), "--no-figure"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("linefollow identify: ") and message in err


def test_parquet_travel_log_reads_as_its_csv(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    paths = {}
    for file_format in ("csv", "parquet"):
        env = TravelLog(
            gym.make("LineFollow-v0", route="route1", action_mode="pwm", robot=TRUTH, episode=WANDER),
            tmp_path / file_format,
            file_format=file_format,
        )
        env.reset(seed=0)
        duty = prbs_duty(np.random.default_rng(0), 200, -1.0, 1.0, 5)
        for u in duty:
            env.step(np.array([u, -u], dtype=np.float32))
        env.close()
        paths[file_format] = env.paths[0]
    (csv_logs, csv_meta), (pq_logs, pq_meta) = read_log(paths["csv"]), read_log(paths["parquet"])
    assert csv_meta["robot"] == pq_meta["robot"]
    for a, b in zip(csv_logs, pq_logs, strict=True):
        assert a.name == b.name and a.dt_s == b.dt_s
        np.testing.assert_allclose(a.duty, b.duty, rtol=0, atol=1e-15)
        np.testing.assert_allclose(a.speed_rad_s, b.speed_rad_s, rtol=1e-15)


def field_range(params: type, name: str) -> Range:
    """The valid values of one parameter field, as its parameter module declares them."""
    return next(f.metadata["range"] for f in fields(params) if f.name == name)


def test_wheel_radius_given_is_the_robot_files_and_an_invalid_one_is_refused(
    travel_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    left = read_log(travel_log)[0][0]  # noise-free, so the fit is exact
    true_gain = TRUTH.motor.gain_rad_s_per_duty * TRUTH.motor.gain_left_scale
    t = np.arange(len(left.duty)) * left.dt_s

    def run(radius: float | str, name: str) -> tuple[int, Path]:
        # The speeds a wheel of ``radius`` runs at, in m/s, as a real robot's log has them.
        plain = write_plain(tmp_path / f"{name}.csv", t, left.duty, left.speed_rad_s * float(radius))
        robot_path = tmp_path / f"{name}.json"
        args = [str(plain), "--out", str(tmp_path / "out"), "--robot-out", str(robot_path), "--no-figure"]
        return main([*args, "--wheel-radius-m", str(radius)]), robot_path

    radius = 0.033  # the README's example; the base robot's is another
    assert radius != TRUTH.wheel_radius_m
    code, robot_path = run(radius, "small")
    assert code == 0
    robot = read_robot_file(robot_path)
    assert robot.wheel_radius_m == radius
    # Driven from the file, the robot's wheels run at the logged m/s per duty.
    assert robot.wheel_radius_m * robot.motor.gain_rad_s_per_duty == pytest.approx(radius * true_gain, rel=1e-8)
    capsys.readouterr()

    valid = field_range(RobotParams, "wheel_radius_m")
    for bad in ("3", "1e300", f"{valid.low / 2:g}", "-0.033", "nan", "inf"):
        code, robot_path = run(bad, "bad")
        err = capsys.readouterr().err
        assert code == 2 and not robot_path.exists(), bad
        assert err.count("\n") == 1 and err.startswith("linefollow identify: --wheel-radius-m="), err
        assert f"{float(bad):g}" in err and str(valid) in err, err

    # In range, but that wheel at the identified gain would pass the top wheel speed a robot may have.
    assert valid.high * true_gain > MAX_WHEEL_SPEED_M_S
    code, robot_path = run(valid.high, "large")
    err = capsys.readouterr().err
    assert code == 2 and not robot_path.exists()
    assert err.count("\n") == 1 and "robot.wheel_radius_m=" in err, err


#: Where a log's clock may start: at 0, as a microcontroller's after reset, or hours into a run.
START_TIMES_S = (0.0, 1.0, 10.0, 100.0, -100.0, 1000.0)


def shifted_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], duty: np.ndarray, speed: np.ndarray
) -> list[tuple[int, str, str]]:
    """``(exit code, stdout, stderr)`` of the command on the same plain log with its clock started at each t0."""
    runs = []
    for k, t0 in enumerate(START_TIMES_S):
        plain = write_plain(tmp_path / f"t0_{k}.csv", t0 + np.arange(len(duty)) * 0.02, duty, speed)
        code = main([str(plain), "--out", str(tmp_path / f"out_{k}"), "--no-figure", "--json"])
        runs.append((code, *capsys.readouterr()))
    return runs


def test_the_verdict_on_a_first_order_motor_does_not_depend_on_where_the_clock_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Two of the three time constants at the shortest the simulator takes: a first-order motor, whose
    # log cannot tell those two apart; at some t0 the old fit passed them as known to 0 s.
    shortest = field_range(MotorParams, "time_constants_s").low
    motor = MotorParams(gain_rad_s_per_duty=33.0, time_constants_s=(0.09, shortest, shortest))
    rng = np.random.default_rng(3)
    duty = prbs_duty(rng, 1500, -1.0, 1.0, 5)
    speed = motor_speeds(motor, duty) + rng.normal(0.0, NOISE_RAD_S / 4, len(duty))
    verdicts = set()
    for code, out, err in shifted_runs(tmp_path, capsys, duty, speed):
        assert code == 2 and out == "" and err.count("\n") == 1, (code, err)
        verdicts.add(re.sub(r": [-+.e\d]+ \+- .*", "", err.strip()))
    assert verdicts == {"linefollow identify: the log does not identify tau_2"}


def test_the_fit_does_not_depend_on_where_the_clock_starts(
    travel_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    left = noisy(read_log(travel_log)[0], seed=7)[0]
    runs = shifted_runs(tmp_path, capsys, left.duty, left.speed_rad_s)
    assert all(code == 0 for code, _, _ in runs), runs
    fits = [json.loads(out)["fits"]["joint"] for _, out, _ in runs]
    first = fits[0]
    assert first["gain_rad_s_per_duty"][0]["value"] == pytest.approx(
        TRUTH.motor.gain_rad_s_per_duty * TRUTH.motor.gain_left_scale, rel=TOLERANCE
    )
    # dt may still differ in its last bit or two between clocks, and the optimiser stops within ~1e-7 of
    # the optimum; both are a few thousandths of the intervals' width (~1e-3 of each value).
    for fit in fits[1:]:
        assert fit["dt_s"] == pytest.approx(first["dt_s"], rel=1e-14)
        for key in ("gain_rad_s_per_duty", "time_constants_s"):
            for a, b in zip(fit[key], first[key], strict=True):
                assert [a["value"], a["low"], a["high"]] == pytest.approx([b["value"], b["low"], b["high"]], rel=1e-6)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("garbage{", "not a robot file: not valid JSON"),
        ("[1, 2]", "expected a JSON object with a 'robot' object"),
        ("{}", "expected a JSON object with a 'robot' object"),
        ('{"robot": {"trackwidth_m": 0.6}}', r"unknown robot key\(s\) \['trackwidth_m'\]: expected any of \['track_w"),
        ('{"robot": {"motor": {"gain": 3}}}', r"unknown robot.motor key\(s\) \['gain'\]: expected any of"),
        ('{"robot": {"motor": null}}', "robot.motor=None is invalid"),
    ],
)
def test_a_bad_robot_file_is_named_with_what_is_wrong(tmp_path, text, message):
    from linefollow_experiments.identify import LogError, read_robot_file

    path = tmp_path / "robot.json"
    path.write_text(text)
    with pytest.raises(LogError, match=rf"^{re.escape(str(path))}: .*{message}") as info:
        read_robot_file(path)
    assert "Error(" not in str(info.value), "a Python exception's repr is no message"
    with pytest.raises(LogError, match="is a directory"):
        read_robot_file(tmp_path)
