"""Firmware in the loop: a C controller, compiled with the system's ``cc``, drives the simulated robot.

The controller implements ``linefollow_controller.h`` (shipped beside this module; the interface
is documented there and in ``docs/firmware.md``). :func:`compile_controller` builds it into a
shared library; :class:`FirmwareProcess` loads that library in a child process
(``python .../linefollow_agents/firmware/_child.py``) and exchanges one fixed-size record per
control step with it over two pipes, so a controller that crashes kills only the child: the
host reports the step and the signal and goes on. :class:`FirmwarePolicy` is the controller as
a policy of :func:`linefollow_agents.evaluate.evaluate_batch`, so its metrics are computed
exactly as ``linefollow evaluate`` computes every other policy's.

Faults, each raised as :class:`ControllerError` with the step number: the child dies (a crash:
signal named), ``lf_step`` returns non-zero, leaves its output unset, returns a NaN or
out-of-range command, spends more CPU time in one call than the budget, or does not answer
within :data:`HANG_TIMEOUT_S` (a hang: the child is killed).
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.parameters import RobotParams, default_robot
from linefollow_env.scenario import Scenario
from linefollow_env.sensors import pack_reading

from . import _child

FIRMWARE_DIR = Path(__file__).resolve().parent
HEADER = FIRMWARE_DIR / "linefollow_controller.h"
#: The paper's 5-manoeuvre mode in C (a switch on the reading).
EXAMPLE_CONTROLLER = FIRMWARE_DIR / "manoeuvre5.c"
#: Compiler flags: C99 as a microcontroller toolchain would take it, position-independent for ctypes.
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-shared", "-fPIC")
#: Default CPU-time budget of one lf_step call (s): a small microcontroller's share of a 20 ms step.
DEFAULT_BUDGET_S = 1e-3
#: Wall time the host waits for one step's answer before calling the controller hung (s).
HANG_TIMEOUT_S = 10.0
#: lf_init's output kinds (``LF_OUTPUT_*``) -> the env's action mode.
OUTPUT_KINDS = {0: "pwm", 3: "manoeuvre3", 5: "manoeuvre5"}
STATUS_TEXT = {
    _child.INIT_NULL: "lf_init returned NULL (the controller refused to start)",
    _child.NO_SYMBOL: "the library does not define lf_init and lf_step",
    _child.LOAD_FAILED: "the library could not be loaded",
}


class FirmwareError(RuntimeError):
    """The controller cannot be built or started: compile error, missing function, refused init."""


class ControllerError(RuntimeError):
    """The controller failed at a step: crash, error code, NaN or out-of-range command, budget overrun, hang."""

    def __init__(self, step: int, message: str) -> None:
        super().__init__(f"step {step}: {message}")
        self.step = step
        self.reason = message


def compile_controller(
    source: str | Path, out_dir: str | Path, compiler: str = "cc", warnings_as_errors: bool = False
) -> Path:
    """Compile ``source`` against the shipped header into ``out_dir/<stem>.so``; raises :class:`FirmwareError`.
    ``warnings_as_errors``: add ``-Werror`` (for C this project writes itself, e.g. an exported table)."""
    source = Path(source)
    if source.is_dir():
        raise FirmwareError(f"{source} is a directory: expected a controller's C source file (.c)")
    if not source.is_file():
        raise FirmwareError(f"{source}: no such controller source file")
    if source.suffix != ".c":  # the compiler would take another name for a linker script or an object
        raise FirmwareError(f"{source}: expected a C source file named *.c")
    if shutil.which(compiler) is None:
        raise FirmwareError(f"no C compiler {compiler!r} on PATH: firmware in the loop needs one")
    library = Path(out_dir) / f"{source.stem}.so"
    flags = (*CFLAGS, "-Werror") if warnings_as_errors else CFLAGS
    command = [compiler, *flags, f"-I{FIRMWARE_DIR}", "-o", str(library), str(source), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        errors = [line for line in result.stderr.splitlines() if "error" in line] or result.stderr.splitlines()
        first = errors[0].strip() if errors else f"exit code {result.returncode}"
        raise FirmwareError(f"{source}: compiling failed: {first}")
    return library


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(-code).name
    except ValueError:
        return f"signal {-code}"


class FirmwareProcess:
    """The compiled controller running in a child process; one instance per run (its state is fresh)."""

    def __init__(
        self,
        library: str | Path,
        config: tuple[float, float, float, float],
        budget_s: float = DEFAULT_BUDGET_S,
        hang_timeout_s: float = HANG_TIMEOUT_S,
    ) -> None:
        if not (math.isfinite(budget_s) and budget_s > 0):
            raise ValueError(f"budget_s={budget_s!r} is invalid: expected a CPU time > 0 s")
        self.budget_s = budget_s
        self.hang_timeout_s = hang_timeout_s
        self.max_cpu_s = 0.0
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 (lives as long as the child; closed by close())
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        # The child runs as a plain script (not ``-m``): it imports only the standard library, not
        # this package and numpy, so it starts in a few tens of milliseconds.
        self._process = subprocess.Popen(
            [sys.executable, _child.__file__, str(library), str(to_child_r), str(from_child_w)],
            pass_fds=(to_child_r, from_child_w),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=self._log,
        )
        os.close(to_child_r)
        os.close(from_child_w)
        status, kind, *_ = self._exchange(_child.INIT.pack(*config), step=-1)
        if status != _child.OK:
            detail = self.child_output()
            self.close()
            raise FirmwareError(STATUS_TEXT.get(status, f"status {status}") + (f": {detail}" if detail else ""))
        if kind not in OUTPUT_KINDS:
            self.close()
            raise FirmwareError(
                f"lf_init set output_kind={kind}: expected one of {sorted(OUTPUT_KINDS)} "
                "(LF_OUTPUT_DUTY, LF_OUTPUT_LEVEL3, LF_OUTPUT_LEVEL5)"
            )
        self.action_mode = OUTPUT_KINDS[kind]

    def child_output(self) -> str:
        """The last line the child (the controller's prints, a loader error) wrote, if any."""
        self._log.seek(0)
        lines = self._log.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else ""

    def _exchange(self, request: bytes, step: int) -> tuple[Any, ...]:
        where = "lf_init" if step < 0 else "lf_step"
        try:
            os.write(self._to_child, request)
        except BrokenPipeError:
            raise self._died(step, where) from None
        reply = b""
        while len(reply) < _child.REPLY.size:
            ready, _, _ = select.select([self._from_child], [], [], self.hang_timeout_s)
            if not ready:
                self._process.kill()
                self._process.wait()
                raise ControllerError(
                    step,
                    f"{where} did not answer within {self.hang_timeout_s:g} s (a hang); the controller was stopped",
                )
            chunk = os.read(self._from_child, _child.REPLY.size - len(reply))
            if not chunk:
                raise self._died(step, where)
            reply += chunk
        return _child.REPLY.unpack(reply)

    def _died(self, step: int, where: str) -> ControllerError | FirmwareError:
        code = self._process.wait()
        what = f"crashed with {_signal_name(code)}" if code < 0 else f"exited with code {code}"
        detail = self.child_output()
        message = f"the controller {what} in {where}" + (f" ({detail})" if detail else "")
        return ControllerError(step, message) if step >= 0 else FirmwareError(message)

    def step(self, step: int, reading: int, time_s: float, speeds_m_s: tuple[float, float]) -> tuple[Any, ...]:
        """One ``lf_step``: the level (manoeuvre modes) or the two duties (PWM), checked."""
        status, level, left, right, cpu_ns = self._exchange(
            _child.STEP.pack(reading, step, time_s, speeds_m_s[0], speeds_m_s[1]), step
        )
        if status != _child.OK:
            raise ControllerError(step, f"lf_step returned error code {level}")
        cpu_s = cpu_ns * 1e-9
        self.max_cpu_s = max(self.max_cpu_s, cpu_s)
        if cpu_s > self.budget_s:
            raise ControllerError(
                step,
                f"lf_step took {cpu_s * 1e3:.3g} ms of CPU time, over the budget of "
                f"{self.budget_s * 1e3:g} ms per step",
            )
        if self.action_mode == "pwm":
            for name, duty in (("duty_left", left), ("duty_right", right)):
                if math.isnan(duty):
                    raise ControllerError(step, f"{name} is NaN (unset or invalid): expected a PWM duty in [-1, 1]")
                if not -1.0 <= duty <= 1.0:
                    raise ControllerError(step, f"{name}={duty!r} is outside the PWM duty range [-1, 1]")
            return (left, right)
        levels = int(self.action_mode[-1])
        if level == _child.UNSET_LEVEL:
            raise ControllerError(step, f"lf_step left output->level unset: expected a level in -{levels}..{levels}")
        if not -levels <= level <= levels:
            raise ControllerError(step, f"level {level} is outside -{levels}..{levels} of the {levels}-manoeuvre mode")
        return (level,)

    def close(self) -> None:
        for fd in (self._to_child, self._from_child):
            with contextlib.suppress(OSError):  # already closed
                os.close(fd)
        try:
            self._process.wait(timeout=self.hang_timeout_s)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._log.close()

    def __enter__(self) -> FirmwareProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FirmwarePolicy:
    """A running C controller as a batch policy of one robot for :func:`~linefollow_agents.evaluate.evaluate_batch`.

    It sees what the robot knows (``reading+speeds``: the reading and the encoder speeds, as the
    env's float32 observation) and the time ``step * dt``.
    """

    observation_mode = "reading+speeds"

    def __init__(self, process: FirmwareProcess, name: str, dt_s: float) -> None:
        self.process = process
        self.name = name
        self.action_mode = process.action_mode
        self.dt_s = dt_s
        self._step = 0
        self._observation: dict[str, np.ndarray] = {}

    def begin(self, observation: dict[str, np.ndarray]) -> None:
        if len(observation["reading"]) != 1:
            raise ValueError("a FirmwarePolicy drives one robot: run one route at a time")
        self._observation = observation
        self._step = 0

    def act(self) -> np.ndarray:
        reading = int(pack_reading(np.asarray(self._observation["reading"][0])))
        left, right = (float(v) for v in self._observation["wheel_speeds"][0])
        command = self.process.step(self._step, reading, self._step * self.dt_s, (left, right))
        if self.action_mode == "pwm":
            return np.array([command], dtype=np.float64)
        return np.array([command[0] + int(self.action_mode[-1])], dtype=np.int64)

    def observe(self, actions: np.ndarray, observation: dict[str, np.ndarray]) -> None:
        self._observation = observation
        self._step += 1


def run_firmware(
    source: str | Path,
    routes: Sequence[str | Path | Scenario],
    robot: RobotParams | None = None,
    budget_s: float = DEFAULT_BUDGET_S,
    hang_timeout_s: float = HANG_TIMEOUT_S,
) -> list[dict[str, Any]]:
    """Compile ``source`` and run it on each route (a fresh child per route): rows as ``evaluate_routes``'.

    Each row also has ``max_step_cpu_ms``. Raises :class:`FirmwareError` (cannot build or start)
    or :class:`ControllerError` (with the route in its message) when the controller fails.
    """
    from linefollow_agents.evaluate import evaluate_routes, resolve_route, route_label

    robot = robot or default_robot()
    rows = []
    with tempfile.TemporaryDirectory(prefix="linefollow_sil_") as build:
        library = compile_controller(source, build)
        for spec in routes:
            scenario = resolve_route(spec, robot)
            config = (scenario.time_step_s, robot.wheel_radius_m, robot.track_width_m, robot.manoeuvres.cruise_duty)
            try:
                process = FirmwareProcess(library, config, budget_s, hang_timeout_s)
            except FirmwareError as exc:  # it knows the library, not the source the user named
                raise FirmwareError(f"{source}: {exc}") from None
            with process:
                policy = FirmwarePolicy(process, f"sil:{Path(source).name}", scenario.time_step_s)
                try:
                    (row,) = evaluate_routes(policy, [scenario], robot)
                except ControllerError as fault:
                    raise ControllerError(fault.step, f"{fault.reason} (route {route_label(spec)})") from None
                row["route"] = route_label(spec)
                row["max_step_cpu_ms"] = process.max_cpu_s * 1e3
            rows.append(row)
    return rows
