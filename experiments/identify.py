"""``linefollow identify LOG``: identify each wheel's motor from a log of PWM duty and wheel speed.

Two kinds of log are read:

* a travel log of this package (:class:`~linefollow_env.wrappers.TravelLog`, CSV or Parquet):
  columns ``t, pwm_left, v_left, pwm_right, v_right`` (speeds in m/s, converted to rad/s with
  the wheel radius of the robot recorded in the log's metadata); row ``k``'s ``pwm`` is the duty
  held during the step that ends at row ``k``'s ``t``;
* a plain CSV from a real robot, header ``t,duty,speed``: ``t`` in s at a constant step,
  ``duty`` in [-1, 1] the PWM duty set at ``t`` and held until the next row, ``speed`` the
  wheel speed measured at ``t`` just before, in rad/s (or m/s with ``--wheel-radius-m R``).

Each wheel is fitted alone (its K and three time constants, each with a 95 % confidence
interval), then both wheels together with shared time constants (what
:class:`~linefollow_env.parameters.MotorParams` holds: one set of time constants, a gain per
wheel as K times a scale); that joint fit goes into the robot file, a JSON file in the format of
``linefollow_env/data/robot_default.json`` (``{"robot": {...}, "identification": {...}}``) with
the rest of the robot taken from the log's metadata, ``--base FILE.json`` or the shipped robot.
Use it as ``RobotParams.from_dict(json.load(f)["robot"])``, ``gym.make(..., robot=...)`` or
``load_scenario(path, robot=...)`` (the base every robot of a scenario file starts from).
The model, fit and assumptions are in :mod:`linefollow_experiments.sysid`.

Example::

    linefollow identify results/logs/route1_manoeuvre5.csv --out results/identify
    linefollow identify my_robot.csv --wheel-radius-m 0.033 --dead-band --saturation
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.parameters import ParameterError, Range, RobotParams, default_robot
from linefollow_env.wrappers import metadata_path

from .cli import Parser
from .sysid import IdentificationError, MotorFit, WheelLog, fitted_speed, identify_motor, simulate_speed

TRAVEL_COLUMNS = ("t", "pwm_left", "v_left", "pwm_right", "v_right")
PLAIN_COLUMNS = ("t", "duty", "speed")
#: Relative spread of the time steps a log may have (a real robot's clock jitters a little).
STEP_TOLERANCE = 1e-3
#: Length of the fitted model's step response drawn in the figure, in slowest time constants.
STEP_PLOT_TIME_CONSTANTS = 6.0
#: Time around the log's largest duty step drawn against the data (s, before and after).
STEP_WINDOW_S = (0.2, 1.0)
#: The wheel radii a robot file may hold (``RobotParams.wheel_radius_m``), hence ``--wheel-radius-m``'s.
WHEEL_RADIUS_RANGE: Range = next(f.metadata["range"] for f in fields(RobotParams) if f.name == "wheel_radius_m")


class LogError(ValueError):
    """A log file cannot be read: the message names the file, the row or column and what is valid."""


# ---------------------------------------------------------------------- reading
def _numbers(path: Path, name: str, values: list[Any]) -> np.ndarray:
    out = np.empty(len(values))
    for i, value in enumerate(values):
        try:
            out[i] = float(value)
        except (TypeError, ValueError):
            raise LogError(f"{path}: column {name!r}, data row {i + 1}: {value!r} is not a number") from None
        if not math.isfinite(out[i]):
            raise LogError(f"{path}: column {name!r}, data row {i + 1}: {value!r} is not a finite number")
    return out


def _step_of(path: Path, t: np.ndarray) -> float:
    if len(t) < 2:
        raise LogError(f"{path}: {len(t)} data rows: expected a time series")
    steps = np.diff(t)
    dt = float(np.median(steps))
    bad = np.flatnonzero(~(np.abs(steps - dt) <= STEP_TOLERANCE * abs(dt)))
    if not dt > 0 or bad.size:
        i = int(bad[0]) if bad.size else 0
        raise LogError(
            f"{path}: column 't' is not a constant step: t[{i}]={t[i]:g}, t[{i + 1}]={t[i + 1]:g} "
            f"(median step {dt:g} s); expected a log sampled at one fixed step"
        )
    # Every t, hence every difference, carries the rounding of its magnitude (1e-14 s at t ~ 100 s), so
    # the median step would change with where the clock started; the mean step over the whole log
    # divides that rounding by the number of steps, leaving dt (and the fit) independent of t[0].
    return float((t[-1] - t[0]) / (len(t) - 1))


def _read_csv(path: Path) -> tuple[list[str], dict[str, list[str]], dict[str, Any]]:
    """Header, columns and metadata of a CSV file: a travel log's sidecar JSON (see
    :func:`linefollow_env.wrappers.metadata_path`) or ``# key: json`` lines in a plain CSV."""
    meta: dict[str, Any] = {}
    sidecar = metadata_path(path)
    if sidecar.is_file():
        try:
            meta.update(json.loads(sidecar.read_text()))
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise LogError(f"{sidecar}: the travel log's metadata is not JSON") from None
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError:
        raise LogError(f"{path}: not a text CSV file") from None
    body = []
    for line in lines:
        if line.startswith("# "):
            key, _, value = line[2:].partition(": ")
            try:
                meta[key] = json.loads(value)
            except json.JSONDecodeError:
                meta[key] = value
        elif line.strip():
            body.append(line)
    if not body:
        raise LogError(f"{path}: no header row: expected columns {list(PLAIN_COLUMNS)} or {list(TRAVEL_COLUMNS)}")
    reader = csv.reader(body)
    header = [h.strip() for h in next(reader)]
    rows = list(reader)
    for i, row in enumerate(rows):
        if len(row) != len(header):
            raise LogError(f"{path}: data row {i + 1} has {len(row)} fields: expected {len(header)} like the header")
    return header, {h: [row[j] for row in rows] for j, h in enumerate(header)}, meta


def read_log(path: str | Path, wheel_radius_m: float | None = None) -> tuple[list[WheelLog], dict[str, Any]]:
    """The wheel logs of a travel log (two wheels) or a plain ``t,duty,speed`` CSV (one), and its metadata.

    Speeds come back in rad/s: a travel log's are divided by the recorded robot's wheel radius
    (or ``wheel_radius_m``), a plain CSV's only when ``wheel_radius_m`` says they are in m/s.
    Raises :class:`LogError` naming the problem.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such log file")
    if path.suffix == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise LogError(f"{path}: reading Parquet needs pyarrow (the [logs] extra)") from None
        table = pq.read_table(path)
        raw = (table.schema.metadata or {}).get(b"linefollow_env")
        meta = json.loads(raw) if raw else {}
        columns: dict[str, list[Any]] = table.to_pydict()
        header = list(columns)
    else:
        header, columns, meta = _read_csv(path)
    if all(c in header for c in TRAVEL_COLUMNS):
        radius = wheel_radius_m or meta.get("robot", {}).get("wheel_radius_m")
        if radius is None:
            raise LogError(
                f"{path}: a travel log without its robot's wheel_radius_m in the metadata: give --wheel-radius-m"
            )
        t = _numbers(path, "t", columns["t"])
        dt = _step_of(path, t)
        # The recorded step is exact; t's differences carry the rounding of k * dt.
        recorded = meta.get("dt_s")
        if isinstance(recorded, (int, float)) and abs(recorded - dt) <= STEP_TOLERANCE * dt:
            dt = float(recorded)
        logs = []
        for side in ("left", "right"):
            pwm = _numbers(path, f"pwm_{side}", columns[f"pwm_{side}"])
            speed = _numbers(path, f"v_{side}", columns[f"v_{side}"]) / radius
            # Row k's pwm acted during the step ending at row k: the duty held after row k is row k+1's.
            logs.append(_wheel(path, side, pwm[1:], speed[:-1], dt))
        return logs, meta
    if all(c in header for c in PLAIN_COLUMNS):
        t = _numbers(path, "t", columns["t"])
        dt = _step_of(path, t)
        speed = _numbers(path, "speed", columns["speed"])
        if wheel_radius_m is not None:
            speed = speed / wheel_radius_m
        return [_wheel(path, "wheel", _numbers(path, "duty", columns["duty"]), speed, dt)], meta
    raise LogError(
        f"{path}: columns {header} are neither a plain log {list(PLAIN_COLUMNS)} nor a travel log "
        f"(with {list(TRAVEL_COLUMNS)})"
    )


def _wheel(path: Path, name: str, duty: np.ndarray, speed: np.ndarray, dt: float) -> WheelLog:
    try:
        return WheelLog(name, duty, speed, dt)
    except IdentificationError as exc:
        raise LogError(f"{path}: {exc}") from None


def read_robot_file(path: str | Path) -> RobotParams:
    """The robot of a robot file (``{"robot": {...}, ...}``, the format of ``robot_default.json``)."""
    path = Path(path)
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise LogError(f"{path}: no such robot file") from None
    except IsADirectoryError:
        raise LogError(f"{path} is a directory: expected a robot file (JSON)") from None
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        why = f"not valid JSON ({exc})" if isinstance(exc, json.JSONDecodeError) else "not UTF-8 JSON text"
        raise LogError(f"{path}: not a robot file: {why}") from None
    if not isinstance(data, dict) or not isinstance(data.get("robot"), dict):
        raise LogError(f"{path}: not a robot file: expected a JSON object with a 'robot' object (robot_default.json's)")
    try:
        return RobotParams.from_dict(data["robot"])
    except ParameterError as exc:
        raise LogError(f"{path}: {exc}") from None


# ---------------------------------------------------------------------- identification
def identify_log(
    logs: list[WheelLog],
    meta: dict[str, Any],
    base: RobotParams | None = None,
    dead_band: bool = False,
    saturation: bool = False,
    wheel_radius_m: float | None = None,
) -> tuple[dict[str, MotorFit], RobotParams]:
    """Per-wheel fits (and the joint one, key ``"joint"``, when there are two wheels) and the identified robot.

    ``wheel_radius_m``: the radius the log's speeds were divided by (``read_log``'s), which the
    identified robot then has; otherwise it keeps the base robot's.
    """
    fits = {log.name: identify_motor([log], dead_band, saturation) for log in logs}
    joint = identify_motor(logs, dead_band, saturation) if len(logs) > 1 else fits[logs[0].name]
    fits["joint"] = joint
    if base is None:
        base = RobotParams.from_dict(meta["robot"]) if "robot" in meta else default_robot()
    changes: dict[str, Any] = {"motor": joint.motor_params(base.motor)}
    if wheel_radius_m is not None:
        # K is in rad/s of that wheel: with another radius the robot would drive at another speed in m/s.
        changes["wheel_radius_m"] = wheel_radius_m
    try:
        return fits, base.with_changes(**changes)
    except ParameterError as exc:
        raise IdentificationError(f"the identified robot is invalid: {exc}") from None


def robot_file(robot: RobotParams, fits: dict[str, MotorFit], source: str, command: str) -> dict[str, Any]:
    return {
        "robot": robot.to_dict(),
        "identification": {"source": source, "command": command, "fits": {k: f.to_dict() for k, f in fits.items()}},
    }


def motor_element(robot: RobotParams) -> str:
    """The robot's motor as a scenario file's ``<motor>`` element (to paste into a ``<robot>``)."""
    m = robot.motor
    pairs = [
        ("gain_rad_s_per_duty", m.gain_rad_s_per_duty),
        *zip(("tau_m_s", "tau_d_s", "tau_e_s"), m.time_constants_s, strict=True),
        ("gain_left_scale", m.gain_left_scale),
        ("gain_right_scale", m.gain_right_scale),
        ("dead_band_duty", m.dead_band),
    ]
    if m.saturation is not None:
        pairs.append(("saturation_duty", m.saturation))
    return "<motor " + " ".join(f'{k}="{float(v)!r}"' for k, v in pairs) + "/>"


def format_fit(name: str, fit: MotorFit) -> str:
    def est(e: Any, scale: float = 1.0, unit: str = "") -> str:
        return f"{e.value * scale:.5g} [{e.low * scale:.5g}, {e.high * scale:.5g}]{unit}"

    gains = ", ".join(f"{w}: {est(g)}" for w, g in zip(fit.wheels, fit.gains_rad_s_per_duty, strict=True))
    taus = ", ".join(est(t, 1e3) for t in fit.time_constants_s)
    lines = [
        f"{name} ({fit.samples} samples at {fit.dt_s:g} s; 95 % intervals):",
        f"  K (rad/s per duty)   {gains}",
        f"  tau_m, tau_d, tau_e  {taus} ms",
        f"  residual RMS         {fit.residual_rms_rad_s:.4g} rad/s",
    ]
    if fit.dead_band:
        lines.append(
            f"  dead band            {fit.dead_band.value:.4g} (between the log's |duty| values "
            f"{fit.dead_band.low:.4g} and {fit.dead_band.high:.4g})"
        )
    if fit.saturation:
        lines.append(f"  saturation           {est(fit.saturation)}")
    lines.extend(f"  note: {n}" for n in fit.notes)
    return "\n".join(lines)


# ---------------------------------------------------------------------- figure
def plot_fit(logs: list[WheelLog], fits: dict[str, MotorFit], path: Path) -> Path:
    """Per wheel: data vs the joint model around the log's largest duty step, and the model's step response."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    joint = fits["joint"]
    fig, axes = plt.subplots(len(logs), 2, figsize=(11, 3.2 * len(logs)), squeeze=False)
    for row, log in zip(axes, logs, strict=True):
        model = fitted_speed(joint, log)
        k = int(np.argmax(np.abs(np.diff(log.duty)))) + 1
        lo = max(k - int(STEP_WINDOW_S[0] / log.dt_s), 0)
        hi = min(k + int(STEP_WINDOW_S[1] / log.dt_s), len(log.duty))
        t = np.arange(lo, hi) * log.dt_s
        ax = row[0]
        ax.plot(t, log.speed_rad_s[lo:hi], ".", ms=3, label="measured")
        ax.plot(t, model[lo:hi], "-", label="model (joint fit)")
        ax.set(
            xlabel="t (s)",
            ylabel="wheel speed (rad/s)",
            title=f"{log.name}: largest duty step, residual RMS {fits[log.name].residual_rms_rad_s:.3g} rad/s",
        )
        twin = ax.twinx()
        twin.step(t, log.duty[lo:hi], where="post", color="grey", alpha=0.5, label="duty")
        twin.set_ylabel("duty")
        ax.legend(loc="best", fontsize=8)
        ax = row[1]
        fit = fits[log.name]
        taus = [e.value for e in fit.time_constants_s]
        n = int(STEP_PLOT_TIME_CONSTANTS * taus[0] / log.dt_s) + 1
        step = np.ones(n)
        for label, f in ((f"{log.name} alone", fit), ("joint", joint)):
            i = f.wheels.index(log.name)
            response = simulate_speed(
                step, f.gains_rad_s_per_duty[i].value, [e.value for e in f.time_constants_s], log.dt_s
            )
            ax.plot(np.arange(n) * log.dt_s, response, "o-" if label == "joint" else "-", ms=3, label=label)
        ax.set(xlabel="t (s)", ylabel="speed (rad/s) per unit duty step", title="fitted step response")
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------- command
def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="linefollow identify",
        description="Identify each wheel's third-order "
        "motor (K, three time constants; optionally dead band and saturation) from a "
        "log of PWM duty and wheel speed, and write a robot file.",
    )
    parser.add_argument("log", help="a travel log (TravelLog CSV/Parquet) or a plain CSV with columns t,duty,speed")
    parser.add_argument(
        "--out", default="results/identify", help="folder for the figure and report (default: results/identify)"
    )
    parser.add_argument("--robot-out", help="robot file to write (default: <out>/robot_identified.json)")
    parser.add_argument(
        "--base",
        help="robot file whose other parameters the identified robot keeps "
        "(default: the log's recorded robot, else the shipped one)",
    )
    parser.add_argument(
        "--wheel-radius-m",
        type=float,
        help=f"wheel radius, {WHEEL_RADIUS_RANGE}: a plain log's speed is then in m/s (a travel log's "
        "recorded radius is used otherwise); the robot file gets this radius",
    )
    parser.add_argument("--dead-band", action="store_true", help="fit the drive's dead band too")
    parser.add_argument("--saturation", action="store_true", help="fit the drive's saturation too")
    parser.add_argument("--no-figure", action="store_true", help="skip the figure (no matplotlib needed)")
    parser.add_argument("--json", action="store_true", help="print the fits as one JSON object")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Print the fits and write the robot file; 0 on success, 2 on bad input or an unidentifiable log."""
    args = build_parser().parse_args(argv)
    try:
        if args.wheel_radius_m is not None and not WHEEL_RADIUS_RANGE.contains(args.wheel_radius_m):
            raise LogError(
                f"--wheel-radius-m={args.wheel_radius_m:g} is invalid: expected {WHEEL_RADIUS_RANGE} "
                "(a robot file's wheel_radius_m)"
            )
        base = read_robot_file(args.base) if args.base else None
        logs, meta = read_log(args.log, args.wheel_radius_m)
        fits, robot = identify_log(logs, meta, base, args.dead_band, args.saturation, args.wheel_radius_m)
    except (LogError, IdentificationError) as exc:
        print(f"linefollow identify: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot_path = Path(args.robot_out) if args.robot_out else out / "robot_identified.json"
    command = "linefollow identify " + " ".join(sys.argv[2:] if argv is None else argv)
    data = robot_file(robot, fits, str(args.log), command)
    robot_path.write_text(json.dumps(data, indent=2) + "\n")
    figure = None if args.no_figure else plot_fit(logs, fits, out / f"{Path(args.log).stem}_fit.png")
    if args.json:
        extra = {"robot_file": str(robot_path), "motor_element": motor_element(robot)}
        print(json.dumps({**data["identification"], **extra, "figure": str(figure) if figure else None}))
    else:
        for name, fit in fits.items():
            if name != "joint" or len(logs) > 1:
                print(format_fit("both wheels, shared time constants" if name == "joint" else name, fit))
        print(f"scenario element: {motor_element(robot)}")
        print(f"robot file: {robot_path}")
        if figure:
            print(f"figure: {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
