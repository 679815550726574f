"""Memory layout of the simulator's per-robot state, shared by the numpy path and the numba kernel.

Every per-robot scalar lives in one column of two arrays, ``(N, len(FLOATS))`` float64 and
``(N, len(INTS))`` int64; the simulator's named attributes (``pose``, ``progress_m``, ...) are
views of those columns. The kernel then takes a handful of arrays instead of dozens (numba's
dispatch cost grows with the argument count), and a robot's whole state is two rows.

Short names (the numba kernel, ``accelerated._step``, reads these): ``F`` / ``I`` map a column's
name to its index in ``FLOATS`` / ``INTS``; the upper-case constants (``X``, ``PROGRESS``,
``SUM_LATERAL_SQ``, ...) are those indices. ``SEGMENT_FLOATS`` / ``SEGMENT_INTS`` are the columns
of a packed route segment: ``s0`` its start's arc length, ``length``, ``px, py`` its start
point, ``h0`` the heading at its start, ``tx, ty`` a straight's unit tangent, ``cx, cy`` an arc's
centre, ``radius``, ``turn`` (+1 left (CCW), -1 right), ``phi0`` the angle of the arc's start about
its centre; ``kind`` (0 straight, 1 arc), ``window_lo, window_hi`` the segments near it.
``PARAMS`` are the simulator's scalars, read by the kernel as ``p[P_...]``.
"""

from __future__ import annotations

from typing import Any

FLOATS = (
    "x",
    "y",
    "theta",
    "v_left",
    "v_right",
    "duty_left",
    "duty_right",
    "progress",
    "lateral",
    "heading",
    "distance",
    "sum_lateral_sq",
    "sum_heading_sq",
    "max_abs_lateral",
    "sum_speed_difference_sq",
    "route_length",
    "line_width",
    "line_brightness",
    "ground_brightness",
    "threshold",
    "noise_std",
    "gain_left",
    "gain_right",
    "start_x",
    "start_y",
)
INTS = (
    "segment",
    "reading",
    "steps",
    "line_lost_steps",
    "within_lateral",
    "within_heading",
    "line_lost_total",
    "changes",
    "max_steps",
    "completed",
)
F = {name: index for index, name in enumerate(FLOATS)}
I = {name: index for index, name in enumerate(INTS)}  # noqa: E741 - the int table's name

# Column indices as plain int constants (numba folds module globals into the compiled kernel).
X, Y, THETA, V_LEFT, V_RIGHT, DUTY_LEFT, DUTY_RIGHT = (F[k] for k in FLOATS[:7])
PROGRESS, LATERAL, HEADING, DISTANCE = (F[k] for k in ("progress", "lateral", "heading", "distance"))
SUM_LATERAL_SQ, SUM_HEADING_SQ, MAX_ABS_LATERAL, SUM_SPEED_DIFFERENCE_SQ = (F[k] for k in FLOATS[11:15])
ROUTE_LENGTH, LINE_WIDTH, LINE_BRIGHTNESS, GROUND_BRIGHTNESS, THRESHOLD, NOISE_STD = (F[k] for k in FLOATS[15:21])
GAIN_LEFT, GAIN_RIGHT, START_X, START_Y = (F[k] for k in FLOATS[21:25])
SEGMENT, READING, STEPS, LINE_LOST_STEPS, WITHIN_LATERAL, WITHIN_HEADING = (I[k] for k in INTS[:6])
LINE_LOST_TOTAL, CHANGES, MAX_STEPS, COMPLETED = (I[k] for k in INTS[6:])
#: The float columns the envs report as per-step infos, in ``infos.INFO_FLOAT_KEYS``' order (here,
#: not in infos.py, so that the vector kernel can write them: infos.py imports the simulator).
INFO_COLUMNS = (X, Y, THETA, V_LEFT, V_RIGHT, LATERAL, HEADING, PROGRESS, DISTANCE, DUTY_LEFT, DUTY_RIGHT, ROUTE_LENGTH)

#: The simulator's named views of the state's columns: name -> (table "f" (FLOATS) or "i" (INTS),
#: column) for one column, (table, first, last) for a block of columns.
VIEWS = {
    "pose": ("f", X, THETA),
    "wheel_speed_m_s": ("f", V_LEFT, V_RIGHT),
    "duty": ("f", DUTY_LEFT, DUTY_RIGHT),
    "progress_m": ("f", PROGRESS),
    "lateral_error_m": ("f", LATERAL),
    "heading_error_rad": ("f", HEADING),
    "distance_m": ("f", DISTANCE),
    "route_length_m": ("f", ROUTE_LENGTH),
    "line_width_m": ("f", LINE_WIDTH),
    "line_brightness": ("f", LINE_BRIGHTNESS),
    "ground_brightness": ("f", GROUND_BRIGHTNESS),
    # Per-robot variations of the nominal robot (domain randomisation; nominal by default).
    "threshold": ("f", THRESHOLD),
    "noise_std": ("f", NOISE_STD),
    "wheel_gain_scale": ("f", GAIN_LEFT, GAIN_RIGHT),
    "start_xy": ("f", START_X, START_Y),
    # Running episode metrics.
    "sum_lateral_sq": ("f", SUM_LATERAL_SQ),
    "sum_heading_sq": ("f", SUM_HEADING_SQ),
    "max_abs_lateral_m": ("f", MAX_ABS_LATERAL),
    "sum_speed_difference_sq": ("f", SUM_SPEED_DIFFERENCE_SQ),
    "segment": ("i", SEGMENT),
    "reading": ("i", READING),
    "steps": ("i", STEPS),
    "line_lost_steps": ("i", LINE_LOST_STEPS),
    "steps_within_lateral": ("i", WITHIN_LATERAL),
    "steps_within_heading": ("i", WITHIN_HEADING),
    "steps_line_lost": ("i", LINE_LOST_TOTAL),
    "manoeuvre_changes": ("i", CHANGES),
    "max_steps_per_robot": ("i", MAX_STEPS),
    "completed": ("i", COMPLETED),
}


def column_views(floats: Any, ints: Any) -> dict[str, Any]:
    """:data:`VIEWS` of the state tables ``floats`` ``(N, len(FLOATS))`` and ``ints`` ``(N, len(INTS))``:
    a column as an ``(N,)`` view, a block as ``(N, columns)``."""
    tables = {"f": floats, "i": ints}
    return {
        name: tables[table][:, columns[0]] if len(columns) == 1 else tables[table][:, columns[0] : columns[1] + 1]
        for name, (table, *columns) in VIEWS.items()
    }


#: Packed route segments: float columns and int columns of ``RouteBank.packed()``.
SEGMENT_FLOATS = ("s0", "length", "px", "py", "h0", "tx", "ty", "cx", "cy", "radius", "turn", "phi0")
SEGMENT_INTS = ("kind", "window_lo", "window_hi", "line", "near_lo", "near_hi")
S0, LENGTH, PX, PY, H0, TX, TY, CX, CY, RADIUS, TURN, PHI0 = range(len(SEGMENT_FLOATS))
KIND, WINDOW_LO, WINDOW_HI, LINE, NEAR_LO, NEAR_HI = range(len(SEGMENT_INTS))
#: Bits of a segment's ``line`` column: the line is painted along it (not a gap), and its start or
#: end is a square (butt) end at a gap rather than a round joint with the next piece.
PAINTED, BUTT_START, BUTT_END = 1, 2, 4
#: Far parts of the route near a segment (``RouteBank.packed_near()``): for segment j, rows
#: near_lo[j]..near_hi[j]-1 give a segment index and the arc-length range [s_from, s_to] of it.
NEAR_FLOATS = ("s_from", "s_to")
NEAR_S_FROM, NEAR_S_TO = range(len(NEAR_FLOATS))

#: Scalars of one simulator, packed for the kernel.
PARAMS = (
    "dead_band",
    "saturation",
    "wheel_radius",
    "track_width",
    "dt",
    "window_m",
    "sensor_offset",
    "bright_line",
    "end_tolerance",
    "off_route_lateral",
    "line_lost_limit",
    "lateral_tolerance",
    "heading_tolerance",
    "cruise_speed",
    "w_progress",
    "w_lateral",
    "w_heading",
    "w_completion",
    "w_off_route",
    "progress_cap",
    "w_speed_tracking",
    "w_overspeed",
    "w_comfort",
    "has_gaps",
)
(
    P_DEAD_BAND,
    P_SATURATION,
    P_WHEEL_RADIUS,
    P_TRACK_WIDTH,
    P_DT,
    P_WINDOW,
    P_SENSOR_OFFSET,
    P_BRIGHT_LINE,
    P_END_TOLERANCE,
    P_OFF_ROUTE,
    P_LOST_LIMIT,
    P_LATERAL_TOLERANCE,
    P_HEADING_TOLERANCE,
    P_CRUISE,
    P_W_PROGRESS,
    P_W_LATERAL,
    P_W_HEADING,
    P_W_COMPLETION,
    P_W_OFF_ROUTE,
    P_PROGRESS_CAP,
    P_W_SPEED_TRACKING,
    P_W_OVERSPEED,
    P_W_COMFORT,
    P_HAS_GAPS,
) = range(len(PARAMS))
