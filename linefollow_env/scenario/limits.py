"""Size limits of a scenario file: what each bounds, its value and when the loader checks it.

A scenario file is untrusted input; :mod:`.safe_xml` enforces the parse-time limits and
:mod:`.reader` the rest. :func:`limits_markdown` renders the table ``docs/scenario_schema.md`` and
``docs/security.md`` embed.
"""

from __future__ import annotations

from dataclasses import dataclass


def number_text(value: float | None) -> str:
    """Shortest text that reads back as the same float (``60`` rather than ``60.0``)."""
    if value is None:
        return ""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


# ---------------------------------------------------------------------- size limits
# A scenario file is untrusted input: every size that costs memory or time when loaded (or when
# simulated) has a limit, checked before anything of that size is built. The values admit every
# shipped scenario and generated route with a wide margin (the paper's routes are 70-110 m; a
# competition course of 60 m at 8x scale is 480 m) and keep the largest accepted file's load
# under a second and 200 MB (tests/test_scenario_limits.py).
MAX_FILE_BYTES = 1_000_000
#: Element nesting (a valid file needs 4: scenario/route/polyline/point); counted while parsing.
MAX_NESTING_DEPTH = 8
#: Elements in a file, counted while parsing (the largest valid file has about 7 600).
MAX_ELEMENTS = 10_000
#: Route pieces plus polyline points plus gaps (each point is a straight, and maybe a corner; each
#: gap of a dashed line's ``count`` splits a piece once more).
MAX_ROUTE_PARTS = 5_000
#: The route's total length (m): it is sampled every few centimetres to check self-contact.
MAX_ROUTE_LENGTH_M = 2_000.0
MAX_ROBOTS = 100
MAX_OBJECTS = 1_000
MAX_GROUND_PATCHES = 1_000
#: |x_m|, |y_m| of every point a file gives (starts, polyline points, shapes).
MAX_COORDINATE_M = 10_000.0
#: Arc radii (m); an arc's length is also bounded by the route length.
MAX_RADIUS_M = 1_000.0
#: Lengths, widths and radii of obstacles, ground patches and footprints (m).
MAX_SIZE_M = 1_000.0
MAX_LINE_WIDTH_M = 1.0
#: Every heading and heading offset, degrees either way (one turn).
MAX_HEADING_DEG = 360.0
MIN_TIME_STEP_S = 1e-4
MAX_TIME_STEP_S = 1.0
MIN_NOISE_CELL_M = 0.01
MAX_NOISE_SEED = 2**32 - 1


@dataclass(frozen=True)
class Limit:
    """One documented limit: its value, what it bounds, and when the loader checks it."""

    name: str
    value: str
    bounds: str
    checked: str


def _n(value: float) -> str:
    """A limit's value for the docs: ``20 000``, ``0.0001``."""
    if float(value).is_integer():
        return f"{int(value):,}".replace(",", " ")
    return number_text(value)


#: The limits table of ``docs/scenario_schema.md`` and ``docs/security.md``. Attribute ranges
#: are also in the element tables below; exceeding any limit is a ScenarioError naming it.
LIMITS: tuple[Limit, ...] = (
    Limit("file size", f"{_n(MAX_FILE_BYTES)} bytes", "the whole file", "before parsing (at most this much is read)"),
    Limit(
        "nesting depth",
        f"{MAX_NESTING_DEPTH} elements",
        "elements inside elements (a valid file needs 4)",
        "while parsing, at the first element too deep",
    ),
    Limit("elements", _n(MAX_ELEMENTS), "elements in the file", "while parsing, at the first element too many"),
    Limit(
        "route parts",
        _n(MAX_ROUTE_PARTS),
        "route pieces, polyline points and gaps (each of a `<gap count>`)",
        "before the route is built",
    ),
    Limit(
        "route length",
        f"{_n(MAX_ROUTE_LENGTH_M)} m",
        "the route's total length (also each straight's)",
        "before the self-contact check samples it",
    ),
    Limit("robots", _n(MAX_ROBOTS), "`<robot>` elements", "before any robot is built"),
    Limit("obstacles", _n(MAX_OBJECTS), "`<rectangle>` and `<circle>` in `<objects>`", "before any is built"),
    Limit(
        "ground patches", _n(MAX_GROUND_PATCHES), "`<rectangle>` and `<circle>` in `<ground>`", "before any is built"
    ),
    Limit("coordinates", f"±{_n(MAX_COORDINATE_M)} m", "every `x_m`, `y_m`", "when the value is read"),
    Limit("arc radius", f"{_n(MAX_RADIUS_M)} m", "`<arc radius_m>`", "when the value is read"),
    Limit(
        "sizes",
        f"{_n(MAX_SIZE_M)} m",
        "lengths, widths, radii of obstacles, patches, footprints; noise cells",
        "when the value is read",
    ),
    Limit("line width", f"{_n(MAX_LINE_WIDTH_M)} m", "`<route line_width_m>`", "when the value is read"),
    Limit(
        "headings", f"±{_n(MAX_HEADING_DEG)} deg", "every `heading_deg`, `heading_offset_deg`", "when the value is read"
    ),
    Limit(
        "time step",
        f"{_n(MIN_TIME_STEP_S)} .. {_n(MAX_TIME_STEP_S)} s",
        "`<simulation time_step_s>`",
        "when the value is read",
    ),
    Limit(
        "noise",
        f"cell >= {_n(MIN_NOISE_CELL_M)} m, seed <= {_n(MAX_NOISE_SEED)}",
        "`<noise cell_m, seed>`",
        "when the value is read",
    ),
    Limit(
        "robot properties",
        "their parameter ranges",
        "`<robot>`, `<motor>`, `<sensors>`, `<manoeuvres>`",
        "by RobotParams (linefollow_env.parameters) when the robot is built",
    ),
)


def limits_markdown() -> str:
    """The :data:`LIMITS` table (also in ``docs/security.md``)."""
    lines = ["| limit | value | bounds | checked |", "|---|---|---|---|"]
    lines += [f"| {limit.name} | {limit.value} | {limit.bounds} | {limit.checked} |" for limit in LIMITS]
    return "\n".join(lines) + "\n"
