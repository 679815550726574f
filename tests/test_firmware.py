"""Firmware in the loop: C controllers compiled with ``cc`` drive the simulator through a child process.

The example controller (the paper's 5-manoeuvre mode as a switch on the reading) must give the
Python 5-mode's metrics exactly; faulty controllers (a crash at step 100, a NaN, a budget
overrun, an out-of-range level, an error code, a hang) must be reported with their step while
the host carries on.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch, evaluate_routes
from linefollow_agents.firmware import (
    EXAMPLE_CONTROLLER,
    ControllerError,
    FirmwareError,
    FirmwareProcess,
    compile_controller,
    run_firmware,
)
from linefollow_env import default_robot
from linefollow_env.controller import level_table
from linefollow_env.scenario import PAPER_ROUTES
from linefollow_experiments.sil import main as sil_main

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="firmware in the loop needs a C compiler")

ROBOT = default_robot()
CONFIG = (0.02, ROBOT.wheel_radius_m, ROBOT.track_width_m, ROBOT.manoeuvres.cruise_duty)
PREAMBLE = '#include <math.h>\n#include <stdint.h>\n#include <time.h>\n#include "linefollow_controller.h"\n'


def controller(tmp_path: Path, name: str, body: str, kind: str = "LF_OUTPUT_LEVEL5") -> Path:
    """A C controller whose lf_step runs ``body`` (``input``, ``output`` in scope) and returns 0."""
    source = tmp_path / f"{name}.c"
    source.write_text(
        PREAMBLE + "static int32_t the_state;\n"
        f"void *lf_init(const lf_config *c, int32_t *kind) {{ (void)c; *kind = {kind}; return &the_state; }}\n"
        "int32_t lf_step(void *state, const lf_input *input, lf_output *output) {\n"
        f"    (void)state;\n{body}\n    return 0;\n}}\n"
    )
    return source


def without_host_keys(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("policy", "max_step_cpu_ms")}


def test_c_5_mode_equals_the_python_5_mode_exactly_on_the_paper_routes() -> None:
    # Equality, not timing: a 1 s budget, as one step in ~20,000 took 75 ms of the child's CPU time on a
    # loaded 2-core CI machine (the budget's own tests drive a controller that overruns it).
    rows = run_firmware(EXAMPLE_CONTROLLER, PAPER_ROUTES, budget_s=1.0)
    expected = evaluate_routes(HandCodedPolicy(5), PAPER_ROUTES)
    assert [without_host_keys(r) for r in rows] == [without_host_keys(r) for r in expected]
    assert all(r["completed"] for r in rows) and all(r["policy"] == "sil:manoeuvre5.c" for r in rows)


def test_c_5_mode_switch_gives_the_python_rule_for_every_reading(tmp_path: Path) -> None:
    table = level_table(5)
    library = compile_controller(EXAMPLE_CONTROLLER, tmp_path)
    with FirmwareProcess(library, CONFIG) as process:
        assert process.action_mode == "manoeuvre5"
        step = 0
        for reading in range(1, 256):
            (level,) = process.step(step, reading, step * 0.02, (0.0, 0.0))
            assert level == table[reading], f"reading {reading:08b}"
            # 00000000 (line lost) repeats the last command.
            (lost,) = process.step(step + 1, 0, (step + 1) * 0.02, (0.0, 0.0))
            assert lost == level
            step += 2


def test_pwm_controller_sees_reading_speeds_and_time(tmp_path: Path) -> None:
    """A PWM controller using the time and the encoder speeds matches the same law written in Python."""
    body = (
        "    double base = input->time_s < 1.0 ? 0.3 : 0.5;\n"
        "    double turn = (input->reading & 0xF0u) ? 0.05 : ((input->reading & 0x0Fu) ? -0.05 : 0.0);\n"
        "    double damp = 0.1 * (input->wheel_speed_left_m_s - input->wheel_speed_right_m_s);\n"
        "    output->duty_left = base - turn - damp;\n    output->duty_right = base + turn + damp;"
    )
    source = controller(tmp_path, "pwm_law", body, kind="LF_OUTPUT_DUTY")

    class PythonLaw:
        name, action_mode, observation_mode = "law", "pwm", "reading+speeds"

        def begin(self, observation: dict) -> None:
            self.obs, self.step = observation, 0

        def act(self) -> np.ndarray:
            bits = self.obs["reading"][0]
            left, right = (float(v) for v in self.obs["wheel_speeds"][0])
            base = 0.3 if self.step * 0.02 < 1.0 else 0.5
            turn = 0.05 if bits[:4].any() else (-0.05 if bits[4:].any() else 0.0)
            damp = 0.1 * (left - right)
            return np.array([[base - turn - damp, base + turn + damp]])

        def observe(self, actions: np.ndarray, observation: dict) -> None:
            self.obs, self.step = observation, self.step + 1

    (row,) = run_firmware(source, ["route2"], budget_s=1.0)  # equality, not timing (see above)
    (expected,) = evaluate_batch(PythonLaw(), ["route2"])
    assert without_host_keys(row) == {"route": "route2", **expected}


@pytest.mark.parametrize(
    ("name", "body", "kind", "step", "message"),
    [
        (
            "segfault",
            "    if (input->step == 100) { volatile int *p = 0; *p = 1; }\n    output->level = 0;",
            "LF_OUTPUT_LEVEL5",
            100,
            "crashed with SIGSEGV in lf_step",
        ),
        (
            "nan",
            "    output->duty_left = input->step == 50 ? NAN : 0.5;\n    output->duty_right = 0.5;",
            "LF_OUTPUT_DUTY",
            50,
            "duty_left is NaN",
        ),
        (
            "range",
            "    output->duty_left = 0.5;\n    output->duty_right = input->step == 20 ? 1.5 : 0.5;",
            "LF_OUTPUT_DUTY",
            20,
            "duty_right=1.5 is outside the PWM duty range [-1, 1]",
        ),
        ("level", "    output->level = input->step == 10 ? 9 : 0;", "LF_OUTPUT_LEVEL5", 10, "level 9 is outside -5..5"),
        ("unset", "    if (input->step != 7) output->level = 0;", "LF_OUTPUT_LEVEL3", 7, "left output->level unset"),
        (
            "budget",
            "    if (input->step == 30) { clock_t t0 = clock(); while (clock() - t0 < CLOCKS_PER_SEC / 20) {} }\n"
            "    output->level = 0;",
            "LF_OUTPUT_LEVEL5",
            30,
            "of CPU time, over the budget of 5 ms per step",
        ),
    ],
)
def test_faults_are_reported_with_their_step_and_the_host_survives(
    tmp_path: Path, name: str, body: str, kind: str, step: int, message: str
) -> None:
    source = controller(tmp_path, name, body, kind)
    with pytest.raises(ControllerError, match="route1") as info:
        run_firmware(source, ["route1"], budget_s=5e-3)
    assert info.value.step == step and message in str(info.value) and str(info.value).startswith(f"step {step}: ")
    if name == "segfault":  # the simulator's process is intact: the next controller runs in it
        library = compile_controller(EXAMPLE_CONTROLLER, tmp_path)
        with FirmwareProcess(library, CONFIG) as process:
            assert process.step(0, 0b00010000, 0.0, (1.0, 1.0)) == (-1,)


def test_error_code_and_hang_are_reported(tmp_path: Path) -> None:
    failing = tmp_path / "failing.c"
    failing.write_text(
        PREAMBLE + "static int32_t s;\n"
        "void *lf_init(const lf_config *c, int32_t *kind) { (void)c; *kind = LF_OUTPUT_LEVEL5; return &s; }\n"
        "int32_t lf_step(void *state, const lf_input *in, lf_output *out) {\n"
        "    (void)state; out->level = 0; return in->step == 3 ? 42 : 0; }\n"
    )
    with pytest.raises(ControllerError, match=r"^step 3: lf_step returned error code 42"):
        run_firmware(failing, ["route1"])
    hang = controller(tmp_path, "hang", "    if (input->step == 5) { for (;;) {} }\n    output->level = 0;")
    with pytest.raises(ControllerError, match=r"^step 5: lf_step did not answer within 2 s \(a hang\)"):
        run_firmware(hang, ["route1"], hang_timeout_s=2.0)


def test_bad_controllers_are_refused_before_running(tmp_path: Path) -> None:
    with pytest.raises(FirmwareError, match="no such controller source file"):
        run_firmware(tmp_path / "missing.c", ["route1"])
    broken = tmp_path / "broken.c"
    broken.write_text("int lf_step(void) { return x; }\n")
    with pytest.raises(FirmwareError, match=r"broken.c: compiling failed: .*error"):
        run_firmware(broken, ["route1"])
    no_init = tmp_path / "no_init.c"
    no_init.write_text("int lf_step(void) { return 0; }\n")
    with pytest.raises(FirmwareError, match="does not define lf_init and lf_step"):
        run_firmware(no_init, ["route1"])
    refusing = tmp_path / "refusing.c"
    refusing.write_text(
        PREAMBLE + "void *lf_init(const lf_config *c, int32_t *k) { (void)c; *k = LF_OUTPUT_LEVEL5; return 0; }\n"
        "int32_t lf_step(void *s, const lf_input *i, lf_output *o) { (void)s; (void)i; (void)o; return 0; }\n"
    )
    with pytest.raises(FirmwareError, match="lf_init returned NULL"):
        run_firmware(refusing, ["route1"])


def test_command_prints_evaluates_json_and_reports_faults_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from linefollow_experiments.evaluate_command import main as evaluate_main

    assert sil_main([str(EXAMPLE_CONTROLLER), "--route", "route4", "--json", "--budget-ms", "1000"]) == 0
    ours = json.loads(capsys.readouterr().out)
    assert evaluate_main(["--policy", "manoeuvre5", "--route", "route4", "--json"]) == 0
    theirs = json.loads(capsys.readouterr().out)
    assert without_host_keys(ours) == without_host_keys(theirs) and ours["max_step_cpu_ms"] > 0
    crash = controller(
        tmp_path, "crash", "    if (input->step == 100) { volatile int *p = 0; *p = 1; }\n    output->level = 0;"
    )
    assert sil_main([str(crash)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "step 100: the controller crashed with SIGSEGV" in err
    for argv, message in (
        ([str(tmp_path / "none.c")], "no such controller source file"),
        ([str(EXAMPLE_CONTROLLER), "--route", "route9"], "route9"),
        ([str(EXAMPLE_CONTROLLER), "--budget-ms", "nan"], "--budget-ms=nan is invalid"),
    ):
        assert sil_main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("linefollow sil: ") and message in err


def test_command_runs_a_robot_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--robot takes a robot file (the format linefollow identify writes): the run is that robot's."""
    import dataclasses

    robot = dataclasses.replace(ROBOT, track_width_m=0.5)
    path = tmp_path / "robot.json"
    path.write_text(json.dumps({"robot": robot.to_dict()}))
    argv = [str(EXAMPLE_CONTROLLER), "--route", "route2", "--robot", str(path), "--json", "--budget-ms", "1000"]
    assert sil_main(argv) == 0
    ours = json.loads(capsys.readouterr().out)
    (expected,) = evaluate_routes(HandCodedPolicy(5), ["route2"], robot)
    assert without_host_keys(ours) == without_host_keys(expected)
    assert ours["lateral_rmse_m"] != evaluate_routes(HandCodedPolicy(5), ["route2"])[0]["lateral_rmse_m"]


def test_a_controller_source_that_is_no_c_file_is_named(tmp_path):
    with pytest.raises(FirmwareError, match="is a directory: expected a controller's C source file"):
        compile_controller(tmp_path, tmp_path)
    text = tmp_path / "controller.txt"  # cc would read another suffix as a linker script
    text.write_text("int x;\n")
    with pytest.raises(FirmwareError, match=r"controller.txt: expected a C source file named \*.c"):
        compile_controller(text, tmp_path)


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_a_controller_without_its_functions_is_named_by_its_source(tmp_path):
    source = tmp_path / "empty.c"
    source.write_text("int unused;\n")
    with pytest.raises(FirmwareError, match=rf"^{source}: the library does not define lf_init and lf_step"):
        run_firmware(source, ["route1"])
