"""Firmware in the loop: C controllers (``linefollow_controller.h``) run in the simulator through ctypes.

See :mod:`linefollow_agents.firmware.host` and ``docs/firmware.md``; ``manoeuvre5.c`` is the
paper's 5-manoeuvre mode in C.
"""

from .host import (
    DEFAULT_BUDGET_S,
    EXAMPLE_CONTROLLER,
    HEADER,
    ControllerError,
    FirmwareError,
    FirmwarePolicy,
    FirmwareProcess,
    compile_controller,
    run_firmware,
)

__all__ = [
    "DEFAULT_BUDGET_S",
    "EXAMPLE_CONTROLLER",
    "HEADER",
    "ControllerError",
    "FirmwareError",
    "FirmwarePolicy",
    "FirmwareProcess",
    "compile_controller",
    "run_firmware",
]
