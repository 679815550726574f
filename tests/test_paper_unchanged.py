"""The paper's four routes drive exactly as before crossings, gaps and far-part sensing existed.

``tests/data/paper_trajectories.json`` holds, per route, mode and backend, the SHA-256 of every
step's pose, wheel speeds, reading, progress and errors (float64 bytes) of the hand-coded
controller's run, recorded on the code before issue 13 (commit f141d93) by running this file as
a script: ``PYTHONPATH=<checkout of f141d93> python tests/test_paper_unchanged.py --write``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

REFERENCE = Path(__file__).parent / "data" / "paper_trajectories.json"
ROUTES = ("route1", "route2", "route3", "route4")


def _level_of(reading: int, levels: int) -> int:
    """The paper's rule on one or two adjacent sensors (what the paper routes' runs see), written
    out here so the recording does not depend on the controller module under test."""
    grid = {3: (0, 0, 1, 1, 2, 2, 3, 3), 5: (0, 1, 1, 2, 3, 4, 4, 5)}[levels]
    lit = [i for i in range(8) if reading >> (7 - i) & 1]
    c = float(np.mean(lit)) - 3.5
    level = grid[min(int(np.ceil(abs(c) * 2.0 - 0.5)), 7)]
    return -level if c < 0 else level


def trajectory_digest(route: str, levels: int, backend: str, rule=None) -> str:
    """Digest of the run under ``rule`` (reading -> level; default the paper's, written out above)."""
    from linefollow_env import BatchSimulator, default_robot
    from linefollow_env.scenario import resolve_scenario

    scenario = resolve_scenario(route)
    robot = default_robot()
    sim = BatchSimulator(scenario.route, robot, floor=scenario.floor, backend=backend)
    sim.reset(np.array([0]), scenario.start)
    table = robot.manoeuvres
    deltas = np.asarray(table.deltas(levels))
    last = 0
    h = hashlib.sha256()
    for _ in range(sim.max_steps):
        reading = int(sim.reading[0])
        if reading:
            last = (rule or _level_of)(reading, levels)
        delta = 0.0 if last == 0 else float(np.sign(last) * deltas[abs(last) - 1])
        out = sim.step(np.array([[table.cruise_duty + delta, table.cruise_duty - delta]]))
        row = np.concatenate(
            [
                sim.pose[0],
                sim.wheel_speed_m_s[0],
                [sim.progress_m[0], sim.lateral_error_m[0], sim.heading_error_rad[0], sim.reading[0]],
            ]
        )
        h.update(row.astype(np.float64).tobytes())
        if out["terminated"][0] or out["truncated"][0]:
            break
    h.update(str(int(sim.steps[0])).encode())
    return h.hexdigest()


def _cases() -> list[tuple[str, int, str]]:
    return [(route, levels, backend) for route in ROUTES for levels in (3, 5) for backend in ("numpy", "numba")]


@pytest.mark.parametrize(("route", "levels", "backend"), _cases())
def test_paper_route_trajectories_are_bit_identical(route: str, levels: int, backend: str) -> None:
    from linefollow_env import accelerated

    if backend == "numba" and not accelerated.AVAILABLE:
        pytest.skip("numba not installed")
    expected = json.loads(REFERENCE.read_text())[f"{route}/{levels}/{backend}"]
    assert trajectory_digest(route, levels, backend) == expected


@pytest.mark.parametrize("levels", [3, 5])
def test_the_controllers_crossing_rule_never_fires_on_the_paper_routes(levels):
    """The core controller (with its rule for crossings and junctions) drives the paper routes
    exactly as the paper's rule: the readings it treats differently never occur there."""
    from linefollow_env.controller import level_table, separate_runs

    table = level_table(levels)
    seen: list[int] = []

    def core_rule(reading: int, levels: int) -> int:
        seen.append(reading)
        return int(table[reading])

    reference = json.loads(REFERENCE.read_text())
    for route in ROUTES:
        assert trajectory_digest(route, levels, "numpy", core_rule) == reference[f"{route}/{levels}/numpy"], route
    assert seen and all(separate_runs(r) == 1 and r != 0b11111111 for r in seen)
    assert max(bin(r).count("1") for r in seen) >= 3  # wide single runs do occur (corners): the paper's rule


if __name__ == "__main__" and "--write" in sys.argv:
    REFERENCE.write_text(json.dumps({f"{r}/{n}/{b}": trajectory_digest(r, n, b) for r, n, b in _cases()}, indent=1))
    print(REFERENCE.read_text())
