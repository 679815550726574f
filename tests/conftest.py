"""Shared fixtures and small independent helpers for the linefollow-env test suite.

Nothing here calls the package's own formulas to produce expected values: the helpers are
closed forms written out from first principles (partial fractions, circle geometry).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from linefollow_env import BatchSimulator, LineFollowEnv, RobotParams, Route, StartPose, Straight, default_robot
from linefollow_env.parameters import TIME_STEP_S

DT = TIME_STEP_S

# ---------------------------------------------------------------------------- fuzzing budget
#: Hypothesis profiles of the property-based suites (tests/test_fuzz_*.py), chosen by the
#: environment variable LINEFOLLOW_FUZZ: "ci" (default: a bounded, derandomised budget, the same
#: examples every run) or "long" (25x the examples, fresh random ones each run). Each fuzz test
#: takes a share of ``max_examples`` with :func:`fuzz_examples`.
FUZZ_PROFILES = {
    "ci": settings(
        max_examples=100,
        deadline=None,
        derandomize=True,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    ),
    "long": settings(
        max_examples=2500,
        deadline=None,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    ),
}
for _name, _profile in FUZZ_PROFILES.items():
    settings.register_profile(_name, _profile)
FUZZ_PROFILE = os.environ.get("LINEFOLLOW_FUZZ", "ci")
if FUZZ_PROFILE not in FUZZ_PROFILES:
    raise pytest.UsageError(f"LINEFOLLOW_FUZZ={FUZZ_PROFILE!r} is invalid: expected one of {sorted(FUZZ_PROFILES)}")
settings.load_profile(FUZZ_PROFILE)


def pytest_terminal_summary(terminalreporter) -> None:
    """Per fuzz test: examples run and their outcomes (accepted / rejected with the documented error)."""
    import fuzzing

    if not fuzzing.OUTCOMES:
        return
    terminalreporter.section(f"fuzz outcomes (LINEFOLLOW_FUZZ={FUZZ_PROFILE})")
    for test in sorted({test for test, _ in fuzzing.OUTCOMES}):
        accepted = fuzzing.OUTCOMES[test, "accepted"]
        rejected = fuzzing.OUTCOMES[test, "rejected with the documented error"]
        terminalreporter.write_line(f"{test}: {accepted + rejected} examples, {accepted} accepted, {rejected} rejected")


def pytest_sessionfinish(session) -> None:
    """Under pytest-xdist (``make test`` runs one worker per core) a worker hands its fuzz outcomes
    to the controller, which prints the table."""
    workeroutput = getattr(session.config, "workeroutput", None)
    if workeroutput is not None:
        import fuzzing

        workeroutput["fuzz_outcomes"] = [[test, name, count] for (test, name), count in fuzzing.OUTCOMES.items()]


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error) -> None:
    """The controller side of :func:`pytest_sessionfinish` (an xdist hook; unused without xdist)."""
    import fuzzing

    for test, name, count in getattr(node, "workeroutput", {}).get("fuzz_outcomes", []):
        fuzzing.OUTCOMES[test, name] += count


def fuzz_examples(share: float) -> int:
    """Examples for one fuzz test: ``share`` of the loaded profile's budget (at least 10)."""
    return max(10, round(settings.default.max_examples * share))


def reach_by_loop(lateral, distance, tolerance, hold):
    """The approach-distance reading written out step by step (independent of text_numbers.py's
    batched version): the distance travelled at the first step from which every step stays within
    ``tolerance`` until the robot has travelled ``hold`` further; NaN if there is none."""
    for i in range(len(lateral)):
        j = i
        while j < len(lateral) and abs(lateral[j]) <= tolerance:
            if distance[j] - distance[i] >= hold:
                return distance[i]
            j += 1
    return math.nan


def analytic_step_response(t: np.ndarray, gain: float, taus: tuple[float, ...]) -> np.ndarray:
    """Unit-step response of ``gain / prod(tau_i s + 1)`` for distinct ``tau_i``.

    Partial fractions of ``G(s)/s``: the residue at ``s = -1/tau_i`` is
    ``-gain * tau_i^(n-1) / prod_{j != i} (tau_i - tau_j)``, so
    ``y(t) = gain * (1 - sum_i tau_i^(n-1) / prod_{j != i}(tau_i - tau_j) * exp(-t / tau_i))``.
    """
    t = np.asarray(t, dtype=float)
    n = len(taus)
    total = np.zeros_like(t)
    for i, tau_i in enumerate(taus):
        denominator = 1.0
        for j, tau_j in enumerate(taus):
            if j != i:
                denominator *= tau_i - tau_j
        total += tau_i ** (n - 1) / denominator * np.exp(-t / tau_i)
    return gain * (1.0 - total)


def fit_circle(points: np.ndarray) -> tuple[float, float, float]:
    """Algebraic least-squares circle through points ``(P, 2)``: ``(cx, cy, radius)``."""
    x, y = points[:, 0], points[:, 1]
    design = np.column_stack([2.0 * x, 2.0 * y, np.ones_like(x)])
    (cx, cy, c), *_ = np.linalg.lstsq(design, x**2 + y**2, rcond=None)
    return float(cx), float(cy), math.sqrt(c + cx**2 + cy**2)


def eq7_chord_radius(v: float, omega: float, dt: float) -> float:
    """Radius of the circle every eq. (7) point lies on: a chord ``dt v`` subtending ``dt omega``."""
    return dt * v / (2.0 * math.sin(dt * omega / 2.0))


@pytest.fixture(scope="session")
def robot():
    """The shipped (calibrated) robot parameters."""
    return default_robot()


@pytest.fixture(scope="session")
def reference_robot():
    """A robot of fixed, round parameters (the dataclass defaults: K = 20 rad/s, taus 0.10/0.03/0.01 s,
    track 0.40 m, array 0.25 m ahead at 0.10 m pitch, cruise 0.6, deltas 0.04..0.40): for tests whose
    expected numbers are worked out by hand, so that recalibrating the shipped robot cannot move them."""
    return RobotParams()


@pytest.fixture
def straight_route():
    """A factory of straight routes along +x (default 200 m, long enough for the whole chain)."""

    def make(length_m: float = 200.0, heading_rad: float = 0.0) -> Route:
        return Route([Straight(length_m)], start_xy_m=(0.0, 0.0), start_heading_rad=heading_rad, name="straight")

    return make


@pytest.fixture
def make_sim(robot, straight_route):
    """A factory of single-robot simulators reset at a start pose on a route."""

    def make(
        start: StartPose | None = None,
        route: Route | None = None,
        robot_params=None,
        initial_duty: float | None = None,
        floor=None,
    ) -> BatchSimulator:
        sim = BatchSimulator(route or straight_route(), robot_params or robot, 1, floor)
        sim.reset(np.array([0]), start or StartPose(), initial_duty=initial_duty)
        return sim

    return make


@pytest.fixture
def make_env():
    """A factory of unwrapped envs, closed at teardown."""
    envs: list[LineFollowEnv] = []

    def make(route="route1", action_mode="manoeuvre5", **kwargs) -> LineFollowEnv:
        env = LineFollowEnv(route=route, action_mode=action_mode, **kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()
