"""The child process of firmware in the loop: loads the controller's shared library and steps it.

Run by :class:`linefollow_agents.firmware.host.FirmwareProcess` as
``python .../_child.py LIBRARY FD_IN FD_OUT`` (as a script, so it imports nothing of the package). It imports only the
standard library (a quick start) and speaks fixed-size little-endian records over two pipes:

* request ``INIT`` = the :c:type:`lf_config` fields, reply ``(status, output_kind, 0, 0, 0)``;
* request ``STEP`` = ``(reading, step, time_s, v_left, v_right)``, reply
  ``(status, level, duty_left, duty_right, cpu_ns)`` where ``cpu_ns`` is the CPU time of the
  ``lf_step`` call (this thread's, so the host's load does not count against the controller).

A crash of the controller kills this process only; the host sees the pipe close and the signal.
Anything the controller prints goes to the log file the host gave as this process's output.
"""

from __future__ import annotations

import ctypes
import os
import struct
import sys
import time

INIT = struct.Struct("<dddd")
STEP = struct.Struct("<IIddd")
REPLY = struct.Struct("<iiddq")
#: Reply statuses (the host's :data:`~linefollow_agents.firmware.host.STATUS_TEXT` words them).
OK, STEP_ERROR, INIT_NULL, NO_SYMBOL, LOAD_FAILED = 0, 1, 2, 3, 4
#: lf_step's output before each call: a controller that leaves it unset returns NaN / this level.
UNSET_LEVEL = -(2**31)


class Config(ctypes.Structure):
    _fields_ = [
        ("dt_s", ctypes.c_double),
        ("wheel_radius_m", ctypes.c_double),
        ("track_width_m", ctypes.c_double),
        ("cruise_duty", ctypes.c_double),
    ]


class Input(ctypes.Structure):
    _fields_ = [
        ("reading", ctypes.c_uint8),
        ("step", ctypes.c_uint32),
        ("time_s", ctypes.c_double),
        ("wheel_speed_left_m_s", ctypes.c_double),
        ("wheel_speed_right_m_s", ctypes.c_double),
    ]


class Output(ctypes.Structure):
    _fields_ = [("duty_left", ctypes.c_double), ("duty_right", ctypes.c_double), ("level", ctypes.c_int32)]


def _read_exact(fd: int, size: int) -> bytes:
    data = b""
    while len(data) < size:
        chunk = os.read(fd, size - len(data))
        if not chunk:
            return b""
        data += chunk
    return data


def _reply(fd: int, status: int, level: int = 0, left: float = 0.0, right: float = 0.0, cpu_ns: int = 0) -> None:
    os.write(fd, REPLY.pack(status, level, left, right, cpu_ns))


def main(library: str, fd_in: int, fd_out: int) -> int:
    request = _read_exact(fd_in, INIT.size)
    if not request:
        return 0
    try:
        lib = ctypes.CDLL(library)
    except OSError as exc:
        print(f"loading {library} failed: {exc}", file=sys.stderr, flush=True)
        _reply(fd_out, LOAD_FAILED)
        return 1
    for name in ("lf_init", "lf_step"):
        if not hasattr(lib, name):
            print(f"the controller defines no function {name}", file=sys.stderr, flush=True)
            _reply(fd_out, NO_SYMBOL)
            return 1
    lib.lf_init.restype = ctypes.c_void_p
    lib.lf_init.argtypes = [ctypes.POINTER(Config), ctypes.POINTER(ctypes.c_int32)]
    lib.lf_step.restype = ctypes.c_int32
    lib.lf_step.argtypes = [ctypes.c_void_p, ctypes.POINTER(Input), ctypes.POINTER(Output)]
    config = Config(*INIT.unpack(request))
    kind = ctypes.c_int32(UNSET_LEVEL)
    state = lib.lf_init(ctypes.byref(config), ctypes.byref(kind))
    if not state:
        _reply(fd_out, INIT_NULL, kind.value)
        return 1
    _reply(fd_out, OK, kind.value)
    step_function, inputs, output = lib.lf_step, Input(), Output()
    inputs_ref, output_ref = ctypes.byref(inputs), ctypes.byref(output)
    clock = time.thread_time_ns
    while True:
        request = _read_exact(fd_in, STEP.size)
        if not request:
            return 0
        (inputs.reading, inputs.step, inputs.time_s, inputs.wheel_speed_left_m_s, inputs.wheel_speed_right_m_s) = (
            STEP.unpack(request)
        )
        output.duty_left = output.duty_right = float("nan")
        output.level = UNSET_LEVEL
        start = clock()
        status = step_function(state, inputs_ref, output_ref)
        cpu_ns = clock() - start
        _reply(
            fd_out,
            OK if status == 0 else STEP_ERROR,
            output.level if status == 0 else status,
            output.duty_left,
            output.duty_right,
            cpu_ns,
        )


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3])))
