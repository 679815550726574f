"""Calibrate the robot's free parameters to the paper's numbers (``linefollow calibrate``).

The paper (Bakirci 2023) gives no robot parameters, only numbers: the heading "MSE (rad)" of
Table I and the lateral "MSE (m)" of Table II for routes 1-4 and both manoeuvre modes (16 cells),
and in its text the 3-mode's maximum lateral deviation (0.37 m), the 5-mode's reduction of it
(up to 65 %) and the distances after which the robot reaches the line on Route-1 and Route-3
(text_numbers.py holds our reading of each). This tool fits the parameters below to all of them
at once, and ``--write`` stores the fit in ``linefollow_env/data/robot_default.json`` (the
shipped defaults); ``--json FILE`` writes it elsewhere (the joint fit ships as
``linefollow_env/data/robot_joint_fit.json``: docs/calibration.md says why it is not the default).

Objective (calibration_objective.py)
------------------------------------
``tables + text_weight x text + penalty``: ``tables`` is the sum over the 16 cells of
``log(ours / paper)^2``, ``text`` the same sum over the text's six numbers (``--text-weight``,
default 1: a text number weighs as much as a cell), and ``penalty`` the hinge penalties (in log
units) that make the paper's qualitative claims hold:

1. the 5-manoeuvre mode is below the 3-manoeuvre mode on every route, for both errors;
2. Route-3 is the worst route and Route-2 the best, in both modes, for both errors;
3. lateral error within 0.2 m on routes 1, 2 and 4 in both modes; on Route-3 over 0.2 m in the
   3-mode and within it in the 5-mode (the table value, compared directly);
4. heading (the table value, compared directly) within 0.0262 on every route but Route-3 (and
   over it on Route-3, as the paper's numbers are);
5. ("7" of the brief) the 3-mode makes fewer manoeuvre changes than the 5-mode on every route,
   and the 5-mode has the smaller RMS wheel-speed difference;
6. all eight runs complete their route (otherwise the candidate is rejected).

Every candidate is also scored on the subsets alone (``tables + penalty``, ``text + penalty``):
the search refines each of the three variants in turn, and the record keeps the best of each
(``calibration.subsets``), which shows which numbers pull against which.

Our readings: heading = ``heading_mse_rad2`` (mean of squared heading error). Lateral: either
``lateral_rmse_m`` (Table II read as an RMS in metres) or ``lateral_mse_m2``; every candidate is
scored under both and the better one is shipped (``calibration.lateral_reading``).

Free parameters and their bounds
--------------------------------
=========================  =====================  ================================================
parameter                  bounds                 note
=========================  =====================  ================================================
motor gain K               11.1-40 rad/s/duty     log-uniform; 5 is the nominal floor, but the
                                                  cruise-speed floor below needs K >= 11.1
tau_m (mechanical)         0.03-0.5 s             log-uniform; every pole >= 5 ms matters at 20 ms
tau_d (drive)              0.01-0.1 s             log-uniform
tau_e (electrical)         0.005-0.05 s           log-uniform
track width W              0.15-0.8 m
sensor pitch p             0.05-0.15 m
sensor offset d            0.1-0.5 m              ahead of the axle midpoint
line width w               p <= w < 2p            at most two sensors on the line (paper, II.E)
cruise duty c              0.3-0.9                and cruise speed r K c >= 0.5 m/s (compute cost)
deltas (3 and 5 levels)    0.05 <= top <= 1 - c   strictly increasing, each level 0.25-0.95 of the
                                                  next; cruise +- delta within [-1, 1]
wheel radius r             0.05 m                 fixed
=========================  =====================  ================================================

Route geometry is fixed except Route-2, fitted under two shapes built here in code: a gentle
right-hand curve (10 m, radius 50 m right through 60 deg, 10 m; ``routes/route2_gentle.xml``) and
a gently winding road of the same length and curvature magnitude (radius-50 m arcs of 15 deg
alternating right/left; the shipped ``routes/route2.xml``, chosen by this fit).

Search
------
Seeded (``numpy.random.default_rng(seed)``): first the shipped robot and tables around it
(skipped with ``--from-scratch``), then an outer random search over the physical parameters;
for each physical candidate, one batched simulation per route evaluates many manoeuvre tables at
once (robots share the physics, each gets its own duties; every 3-mode table is paired with every
5-mode table of the same cruise duty; all four reading x Route-2-shape objectives are scored
from the same simulations, for each variant). Then, for each variant in turn (``REFINE_WEIGHTS``
of the refinement budget: joint 65 %, text 25 %, tables 10 %), a (1+lambda) local refinement in
the unit cube of all parameters with step-size adaptation, around that variant's best under its
best lateral reading and Route-2 shape. The batched evaluation reproduces
:class:`~linefollow_env.env.LineFollowEnv` with :class:`~linefollow_agents.manoeuvre.ManoeuvreController`
exactly; the final fit is re-checked with them.

``--budget`` is the number of physical candidates (an integer, reproducible) or minutes (``15m``).
``--line-width 0.15`` fixes the line width to the shipped route files' value instead of fitting it
(the line width is a property of the route files, not of ``robot_default.json``: a fitted width
other than 0.15 m is recorded as ``calibration.line_width_m`` and needs the route files to follow).
A fixed width must be one the bounds above allow (0.05-0.297 m: :func:`line_width_bounds`) and,
unless ``--from-scratch``, one the shipped robot's sensor pitch fits (the search starts from it).
``--workers`` is 1 to the machine's CPU count (the simulations are CPU-bound: more processes
would not be faster).
``--json FILE`` writes the fit in the defaults' layout to FILE (any run, ``--quick`` included).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.rollout import rollout
from linefollow_env.controller import BatchManoeuvreController, drive, manoeuvre_duties
from linefollow_env.env import LineFollowEnv
from linefollow_env.jsonio import dumps
from linefollow_env.metrics import METRIC_INPUTS, episode_metrics_from_totals, time_limit_steps
from linefollow_env.parameters import (
    ManoeuvreTable,
    RobotParams,
)
from linefollow_env.route import Arc, Route, Straight
from linefollow_env.scenario import Scenario, resolve_scenario
from linefollow_env.simulator import BatchSimulator

from . import paper as published
from .calibration_objective import (
    MARGIN,
    MODES,
    PAPER_HEADING,
    PAPER_LATERAL,
    VARIANTS,
    combine,
    constraint_terms,
    objective_parts,
    route_keys,
    text_of,
)
from .calibration_space import (
    PHYS_DIM,
    TABLE3_DIM,
    TABLE5_DIM,
    Physical,
    Tables,
    cruise_from_unit,
    deltas_from_unit,
    physical_from_unit,
    robot_params,
)
from .text_numbers import reach_distance_m, text_targets

ROUTES = published.ROUTES
LATERAL_READINGS = ("lateral_rmse_m", "lateral_mse_m2")
ROUTE2_SHAPES = ("gentle", "winding")
#: Share of the refinement budget per variant of the objective (the random phase is shared by all;
#: each variant refines under the lateral reading and Route-2 shape it scores best with).
REFINE_WEIGHTS = {"joint": 0.65, "text": 0.25, "tables": 0.1}
#: During the search a run is abandoned after this many times its cruise time (+10 s).
SEARCH_PATIENCE = 1.5
#: Placeholder deltas of the mode a robot does not drive (valid for any cruise duty <= 0.9).
DUMMY_3 = (0.01, 0.02, 0.03)
DUMMY_5 = (0.01, 0.02, 0.03, 0.04, 0.05)

# ---------------------------------------------------------------------------- routes
#: The paper's scenarios, read once (before the worker processes fork) so that a run does not
#: depend on the route files staying readable while it lasts.
_BASE_SCENARIOS: dict[str, Scenario] = {}


def base_scenario(name: str) -> Scenario:
    """A shipped paper scenario, read on first use and cached."""
    if name not in _BASE_SCENARIOS:
        _BASE_SCENARIOS[name] = resolve_scenario(name)
    return _BASE_SCENARIOS[name]


#: The two Route-2 shapes the fit chooses between (both 72.36 m long, curvature 1/50 m).
ROUTE2_PIECES = {
    "route2_gentle": (Straight(10.0), Arc(50.0, -math.radians(60.0)), Straight(10.0)),
    "route2_winding": (
        Straight(10.0),
        *(Arc(50.0, sign * math.radians(15.0)) for sign in (-1, 1, -1, 1)),
        Straight(10.0),
    ),
}


def route2_shape(key: str, line_width: float) -> Scenario:
    """Route-2 in one of its two candidate shapes, with the shipped Route-2's start and floor."""
    shipped = base_scenario("route2")
    route = Route(
        list(ROUTE2_PIECES[key]),
        shipped.route.start_xy_m,
        shipped.route.start_heading_rad,
        line_width_m=line_width,
        name=key,
        window_m=shipped.route.window_m,
    )
    return Scenario(key, route, shipped.start, shipped.floor, f"<{key}>")


def scenario(route_key: str, line_width: float) -> Scenario:
    """A paper route (or a Route-2 shape, ``'route2_gentle'``/``'route2_winding'``) with the given line width."""
    if route_key in ROUTE2_PIECES:
        return route2_shape(route_key, line_width)
    sc = base_scenario(route_key)
    r = sc.route
    route = Route(
        r.pieces, r.start_xy_m, r.start_heading_rad, line_width_m=line_width, name=r.name, window_m=r.window_m
    )
    return Scenario(sc.name, route, sc.start, sc.floor, sc.source)


# ---------------------------------------------------------------------------- batched evaluation
METRIC_KEYS = (
    "heading_mse_rad2",
    "lateral_mse_m2",
    "lateral_rmse_m",
    "completed",
    "manoeuvre_changes",
    "rms_wheel_speed_difference_m_s",
    "steps",
    "max_abs_lateral_m",
    "reach_m",
)
#: The routes whose approach distance the text gives (the others' ``reach_m`` is NaN, unused).
REACH_ROUTES = tuple(sorted({route for route, _ in published.REACH_DISTANCE_M}))


#: The simulator's running totals the metrics derive from, kept as each robot's run ended.


def simulate(job: tuple[str, Physical, Tables, Tables, float | None]) -> dict[int, dict[str, np.ndarray]]:
    """Run every 3-mode and 5-mode table of ``job`` on one route; the metrics of each robot.

    Reproduces ``rollout(LineFollowEnv(route, "manoeuvreN", robot), ManoeuvreController(N))``
    for each robot, with the robot's own cruise duty, deltas and time limit. The job's last
    item, when not None, is a search-time limit factor: a robot still driving after that many
    times its route's cruise time (plus the env's margin) is stopped and counts as not completed
    (the env would let it go on to 3x; such a slow run is no fit anyway). The robots drive
    through the core's :func:`~linefollow_env.controller.drive`, as the completion study's do.
    """
    route_key, phys, tables3, tables5, patience = job
    sc = scenario(route_key, phys.line_width)
    m3, m5 = len(tables3.cruise), len(tables5.cruise)
    n = m3 + m5
    cruise = np.concatenate([tables3.cruise, tables5.cruise])
    reference = robot_params(phys, float(np.median(cruise)), DUMMY_3, DUMMY_5)
    sim = BatchSimulator(sc.route, reference, num_robots=n, floor=sc.floor)
    duties = [
        manoeuvre_duties(ManoeuvreTable(float(c), tuple(map(float, d)), DUMMY_5), 3)
        for c, d in zip(tables3.cruise, tables3.deltas, strict=True)
    ]
    duties += [
        manoeuvre_duties(ManoeuvreTable(float(c), DUMMY_3, tuple(map(float, d))), 5)
        for c, d in zip(tables5.cruise, tables5.deltas, strict=True)
    ]
    controller = BatchManoeuvreController(n, [3] * m3 + [5] * m5, duties)
    episode = sim.episode
    if patience is not None:
        episode = dataclasses.replace(episode, time_limit_factor=min(patience, episode.time_limit_factor))
    # Each robot's own time limit (the simulator's is its reference robot's, of the median cruise duty).
    limits = np.array(
        [
            time_limit_steps(
                sc.route.total_length_m,
                robot_params(phys, float(c), DUMMY_3, DUMMY_5).cruise_speed_m_s,
                episode,
                sim.dt_s,
            )
            for c in cruise
        ]
    )
    sim.reset(np.arange(n), sc.start, initial_duty=cruise)
    traces: list[tuple[np.ndarray, np.ndarray]] = [(sim.lateral_error_m.copy(), sim.distance_m.copy())]

    def keep(_: dict[str, np.ndarray]) -> None:
        traces.append((sim.lateral_error_m.copy(), sim.distance_m.copy()))

    run = drive(
        sim, controller, max_steps=limits, record=METRIC_INPUTS, on_step=keep if route_key in REACH_ROUTES else None
    )
    totals = {key: values.astype(float) for key, values in run.recorded.items()}
    derived = episode_metrics_from_totals(totals, sim.dt_s)
    metrics = {key: derived[key] for key in METRIC_KEYS if key != "reach_m"}
    metrics["reach_m"] = np.full(n, np.nan)
    if route_key in REACH_ROUTES:
        lateral, distance = (np.stack(arrays) for arrays in zip(*traces, strict=True))
        # The env's trace ends with the episode: steps after a robot's end do not count.
        lateral[np.arange(len(lateral))[:, None] > run.steps[None, :]] = np.inf
        metrics["reach_m"] = reach_distance_m(lateral, distance, phys.line_width / 2.0)
    return {3: {k: v[:m3] for k, v in metrics.items()}, 5: {k: v[m3:] for k, v in metrics.items()}}


# ---------------------------------------------------------------------------- search state
@dataclass
class Candidate:
    """A full parameter point in the unit cube, its objective and the objective's parts."""

    value: float
    phys_u: np.ndarray
    cruise_u: float
    t3_u: np.ndarray
    t5_u: np.ndarray
    parts: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclass
class Design:
    """One physical candidate's batch: G cruise values x (A 3-mode + B 5-mode) tables each."""

    phys_u: np.ndarray
    cruise_u: np.ndarray  # (G,)
    t3_u: np.ndarray  # (G, A, 3)
    t5_u: np.ndarray  # (G, B, 5)
    fixed_width: float | None = None

    def jobs(self) -> list[tuple[str, Physical, Tables, Tables, float | None]]:
        phys = physical_from_unit(self.phys_u, self.fixed_width)
        g, a, _ = self.t3_u.shape
        b = self.t5_u.shape[1]
        cruise = cruise_from_unit(self.cruise_u, phys)
        c3, c5 = np.repeat(cruise, a), np.repeat(cruise, b)
        tables3 = Tables(c3, deltas_from_unit(self.t3_u.reshape(g * a, TABLE3_DIM), c3))
        tables5 = Tables(c5, deltas_from_unit(self.t5_u.reshape(g * b, TABLE5_DIM), c5))
        keys = ("route1", "route2_gentle", "route2_winding", "route3", "route4")
        return [(key, phys, tables3, tables5, SEARCH_PATIENCE) for key in keys]


def best_of_design(
    design: Design, results: dict[str, dict[int, dict[str, np.ndarray]]], reading: str, shape: str, text_weight: float
) -> dict[str, Candidate]:
    """The best pairing of a design's tables for each variant of the objective (one lateral
    reading and Route-2 shape)."""
    g, a, _ = design.t3_u.shape
    b = design.t5_u.shape[1]
    keys = route_keys(shape)
    best: dict[str, Candidate] = {}
    for gi in range(g):
        m3 = {
            k: np.stack([results[r][3][k][gi * a : (gi + 1) * a] for r in keys], axis=-1)[:, None, :]
            for k in METRIC_KEYS
        }
        m5 = {
            k: np.stack([results[r][5][k][gi * b : (gi + 1) * b] for r in keys], axis=-1)[None, :, :]
            for k in METRIC_KEYS
        }
        parts = objective_parts(m3, m5, reading)
        for variant in VARIANTS:
            values = combine(parts, variant, text_weight)
            i, j = np.unravel_index(int(np.argmin(values)), values.shape)
            if variant not in best or values[i, j] < best[variant].value:
                best[variant] = Candidate(
                    float(values[i, j]),
                    design.phys_u.copy(),
                    float(design.cruise_u[gi]),
                    design.t3_u[gi, i].copy(),
                    design.t5_u[gi, j].copy(),
                    {k: float(v[i, j]) for k, v in parts.items()},
                )
    return best


def random_design(rng: np.random.Generator, g: int, a: int, b: int, fixed_width: float | None) -> Design:
    return Design(
        rng.random(PHYS_DIM), rng.random(g), rng.random((g, a, TABLE3_DIM)), rng.random((g, b, TABLE5_DIM)), fixed_width
    )


def local_design(
    rng: np.random.Generator,
    centre: Candidate,
    sigma: float,
    g: int,
    a: int,
    b: int,
    perturb_phys: bool,
    fixed_width: float | None,
) -> Design:
    """Perturbations around ``centre``; the first cruise value and first tables are the centre's."""
    phys_u = np.clip(centre.phys_u + (sigma * rng.standard_normal(PHYS_DIM) if perturb_phys else 0.0), 0.0, 1.0)
    cruise_u = np.clip(centre.cruise_u + sigma * rng.standard_normal(g), 0.0, 1.0)
    cruise_u[0] = centre.cruise_u
    t3 = np.clip(centre.t3_u + sigma * rng.standard_normal((g, a, TABLE3_DIM)), 0.0, 1.0)
    t5 = np.clip(centre.t5_u + sigma * rng.standard_normal((g, b, TABLE5_DIM)), 0.0, 1.0)
    t3[:, 0], t5[:, 0] = centre.t3_u, centre.t5_u
    return Design(phys_u, cruise_u, t3, t5, fixed_width)


def run_designs(pool: Any, designs: list[Design]) -> list[dict[str, dict[int, dict[str, np.ndarray]]]]:
    """Simulate every design on every route (in parallel); results per design, per route key."""
    jobs = [job for d in designs for job in d.jobs()]
    outputs = pool.map(simulate, jobs, chunksize=1) if pool is not None else [simulate(j) for j in jobs]
    results: list[dict[str, dict[int, dict[str, np.ndarray]]]] = []
    for i in range(len(designs)):
        chunk = outputs[5 * i : 5 * (i + 1)]
        keys = [job[0] for job in jobs[5 * i : 5 * (i + 1)]]
        results.append(dict(zip(keys, chunk, strict=True)))
    return results


# ---------------------------------------------------------------------------- final check and report
def candidate_robot(c: Candidate, fixed_width: float | None = None) -> tuple[RobotParams, Physical]:
    phys = physical_from_unit(c.phys_u, fixed_width)
    cruise = cruise_from_unit(np.array([c.cruise_u]), phys)
    d3 = deltas_from_unit(c.t3_u[None, :], cruise)[0]
    d5 = deltas_from_unit(c.t5_u[None, :], cruise)[0]
    return robot_params(phys, float(cruise[0]), d3, d5), phys


def env_metrics(robot: RobotParams, line_width: float, shape: str) -> dict[tuple[str, int], dict[str, Any]]:
    """The eight runs with the single env and the hand-coded controller (the reference)."""
    out = {}
    for key in route_keys(shape):
        for mode in MODES:
            env = LineFollowEnv(route=scenario(key, line_width), action_mode=f"manoeuvre{mode}", robot=robot)
            trajectory = rollout(env, ManoeuvreController(mode))
            reach = (
                reach_distance_m(trajectory.trace["lateral_error"], trajectory.trace["distance"], line_width / 2.0)[0]
                if key in REACH_ROUTES
                else np.nan
            )
            out[(key, mode)] = {**trajectory.metrics, "reach_m": float(reach)}
    return out


def batched_metrics(robot: RobotParams, phys: Physical, shape: str) -> dict[tuple[str, int], dict[str, Any]]:
    """The eight runs of one robot through the batched evaluation (as the search saw them, without
    the search's patience limit)."""
    metrics: dict[tuple[str, int], dict[str, Any]] = {}
    cruise = np.array([robot.manoeuvres.cruise_duty])
    tables3 = Tables(cruise, np.array([robot.manoeuvres.deltas_3]))
    tables5 = Tables(cruise, np.array([robot.manoeuvres.deltas_5]))
    for key in route_keys(shape):
        res = simulate((key, phys, tables3, tables5, None))
        for mode in MODES:
            metrics[(key, mode)] = {k: v[0] for k, v in res[mode].items()}
    return metrics


def cells_of(metrics: dict[tuple[str, int], dict[str, Any]], reading: str, shape: str) -> list[dict[str, Any]]:
    cells = []
    for table, metric, paper in (("I", "heading_mse_rad2", PAPER_HEADING), ("II", reading, PAPER_LATERAL)):
        for r, key in enumerate(route_keys(shape)):
            for mode in MODES:
                ours = float(metrics[(key, mode)][metric])
                cells.append(
                    {
                        "table": table,
                        "route": r + 1,
                        "mode": mode,
                        "metric": metric,
                        "paper": paper[mode][r],
                        "ours": ours,
                        "ratio": ours / paper[mode][r],
                    }
                )
    return cells


def metric_arrays(metrics: dict[tuple[str, int], dict[str, Any]], shape: str, mode: int) -> dict[str, np.ndarray]:
    return {k: np.array([float(metrics[(key, mode)][k]) for key in route_keys(shape)]) for k in METRIC_KEYS}


def text_rows(metrics: dict[tuple[str, int], dict[str, Any]], shape: str) -> list[dict[str, Any]]:
    """The text's numbers (text_numbers.py's readings): the paper's, ours and the ratio."""
    values = text_of(metric_arrays(metrics, shape, 3), metric_arrays(metrics, shape, 5))
    return [
        {"number": key, "paper": target, "ours": float(values[key]), "ratio": float(values[key]) / target}
        for key, target in text_targets().items()
    ]


def report(
    metrics: dict[tuple[str, int], dict[str, Any]], reading: str, shape: str
) -> tuple[dict[str, float], list[str]]:
    """Print the 16 cells, the text's numbers and the orderings; the objective's parts and the
    list of violated orderings."""
    cells = cells_of(metrics, reading, shape)
    print(f"\n{'table':5} {'route':5} {'mode':4} {'paper':>10} {'ours':>10} {'ratio':>7}  flag")
    for c in cells:
        factor = max(c["ratio"], 1.0 / c["ratio"])
        flag = "" if factor <= 1.5 else (">x1.5" if factor <= 2.0 else ">x2")
        print(
            f"{c['table']:5} {c['route']:<5} {c['mode']:<4} {c['paper']:>10.6f} {c['ours']:>10.6f} "
            f"{c['ratio']:>7.3f}  {flag}"
        )
    m3, m5 = metric_arrays(metrics, shape, 3), metric_arrays(metrics, shape, 5)
    terms = constraint_terms(
        m3["heading_mse_rad2"],
        m5["heading_mse_rad2"],
        m3[reading],
        m5[reading],
        m3["manoeuvre_changes"],
        m5["manoeuvre_changes"],
        m3["rms_wheel_speed_difference_m_s"],
        m5["rms_wheel_speed_difference_m_s"],
    )
    strict = [name for name, _ in terms]
    violated = []
    # Re-check strictly (no margin) for the report.
    for name, value in terms:
        if float(value) > MARGIN + 1e-12:
            violated.append(name)
    completed = all(bool(metrics[(k, m)]["completed"]) for k in route_keys(shape) for m in MODES)
    print(f"\norderings: {len(strict) - len(violated)}/{len(strict)} hold; all 8 runs completed: {completed}")
    for name in violated:
        print(f"  VIOLATED: {name}")
    for mode in MODES:
        arr = metric_arrays(metrics, shape, mode)
        print(
            f"  {mode}-mode manoeuvre changes {arr['manoeuvre_changes'].astype(int).tolist()}, "
            f"rms wheel-speed diff {np.round(arr['rms_wheel_speed_difference_m_s'], 4).tolist()} m/s"
        )
    print(f"\n{'text number':32} {'paper':>8} {'ours':>8} {'ratio':>7}")
    for row in text_rows(metrics, shape):
        flag = "" if max(row["ratio"], 1.0 / row["ratio"]) <= published.TEXT_TOLERANCE else ">tol"
        print(f"{row['number']:32} {row['paper']:>8.3f} {row['ours']:>8.3f} {row['ratio']:>7.3f}  {flag}")
    parts = objective_parts(
        {k: v[None, None, :] for k, v in m3.items()}, {k: v[None, None, :] for k, v in m5.items()}, reading
    )
    return {k: float(v[0, 0]) for k, v in parts.items()}, violated


def fit_text(robot: RobotParams, calibration: dict[str, Any]) -> str:
    """The fit as JSON text: ``{"robot": ..., "calibration": ...}`` (the shipped defaults' layout)."""
    return dumps({"robot": robot.to_dict(), "calibration": calibration}, indent=2) + "\n"


def write_defaults(robot: RobotParams, calibration: dict[str, Any]) -> Path:
    path = Path(__file__).resolve().parent.parent / "linefollow_env" / "data" / "robot_default.json"
    path.write_text(fit_text(robot, calibration))
    return path
