"""What the paper reports: Tables I and II, and the thresholds its claims use."""

from __future__ import annotations

ROUTES = ("route1", "route2", "route3", "route4")
MODES = ("manoeuvre3", "manoeuvre5")
MODE_LABELS = {"manoeuvre3": "3-manoeuvre", "manoeuvre5": "5-manoeuvre"}

#: Table I, "the average heading errors", "Mean Square Error (rad)".
HEADING_TABLE = {
    "manoeuvre3": (0.005662, 0.000459, 0.086536, 0.012396),
    "manoeuvre5": (0.004379, 0.000151, 0.051023, 0.008152),
}
#: Table II, "the average lateral deviation errors", "Mean Square Error (m)".
LATERAL_TABLE = {
    "manoeuvre3": (0.07327, 0.02999, 0.20415, 0.08672),
    "manoeuvre5": (0.04282, 0.01483, 0.14176, 0.05286),
}

#: Our metric compared with each table. Table I's values are means of squared heading errors
#: (rad^2; the paper writes "rad"). Table II's "MSE (m)" values behave as an RMS in metres (the
#: calibration's evidence, docs/calibration.md), so we compare them with our lateral RMSE.
HEADING_METRIC = "heading_mse_rad2"
LATERAL_METRIC = "lateral_rmse_m"

LATERAL_LIMIT_M = 0.2  # "lateral deviations of up to 0.2 metres ... are considered acceptable"
HEADING_LIMIT = 0.0262  # "maximum heading error of 1.5 degrees (0.0262 radians)", compared with Table I
MAX_LATERAL_3MODE_M = 0.37  # "lateral deviations of up to 0.37 metres" (3-manoeuvre mode)
MAX_LATERAL_REDUCTION = 0.65  # "up to 65 % less lateral deviation" (5-manoeuvre mode)
#: Distance (m) after which the robot reaches the line, as the paper describes Fig. 8.
REACH_DISTANCE_M = {
    ("route1", "manoeuvre3"): 4.0,
    ("route1", "manoeuvre5"): 2.0,
    ("route3", "manoeuvre3"): 6.0,
    ("route3", "manoeuvre5"): 3.0,
}

# Our readings of the text's numbers (docs/calibration.md, "The text's numbers"):
#: "reaches the line": the axle midpoint over the painted line, |e_y| <= half the line width, and
#: staying over it for this far travelled (so that crossing the line on an overshoot does not count).
REACH_HOLD_M = 1.0
#: Tolerance of every number the text gives (a factor either way), as for the table cells' target.
TEXT_TOLERANCE = 1.5
#: Tolerance of a table cell in the checklist (the calibration's target).
CELL_TOLERANCE = 1.5
