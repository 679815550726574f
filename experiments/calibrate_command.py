"""``linefollow calibrate``: the search over the robot's free parameters and its command line.

What is fitted, the objective and the search's phases are :mod:`linefollow_experiments.calibrate`'s
(its module docstring is this command's ``--help``); this module drives them: phase 0 around the
shipped robot, random designs, then local refinement of each objective variant, in parallel
processes, and writes the record (``--json``, ``--write``).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from linefollow_env.parameters import LINE_WIDTH_M, default_robot

from . import calibrate as fit
from .calibration_space import line_width_bounds, unit_of_robot


def parse_budget(text: str) -> tuple[int | None, float | None]:
    """``'120'`` -> 120 physical candidates; ``'15m'`` -> 15 minutes."""
    try:
        evaluations, minutes = (None, float(text[:-1])) if text.endswith("m") else (int(text), None)
    except ValueError:
        evaluations = minutes = None
    if not ((evaluations is not None and evaluations >= 1) or (minutes is not None and 0 < minutes < math.inf)):
        raise ValueError(
            f"--budget {text!r} is invalid: expected a number of candidates >= 1 (600) or positive minutes (15m)"
        )
    return evaluations, minutes


# ---------------------------------------------------------------------------- main
def _same(a: Any, b: Any) -> bool:
    """Bit-for-bit equality of two metric values (NaN equals NaN: a run that never reaches the line)."""
    a, b = float(a), float(b)
    return a == b or (math.isnan(a) and math.isnan(b))


def line_width_in(low: float, high: float) -> Callable[[str], float]:
    """An argparse ``type``: a line width (m) in ``[low, high]`` (``calibration_space.line_width_bounds``)."""
    from .cli import float_in

    positive = float_in(0.0, low_open=True, unit=" m")

    def parse(text: str) -> float:
        value = positive(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"{text} is out of range: expected a finite number in [{low:g}, {high:g}] m "
                "(the calibration's pitch and width-ratio bounds)"
            )
        return value

    parse.__name__ = "number"
    return parse


def main(argv: list[str] | None = None) -> int:
    from .cli import CliError, Parser, float_in, int_in, writable_file

    # The simulations are CPU-bound numpy: a process per CPU is the most that helps.
    max_workers = os.cpu_count() or 1
    width_low, width_high = line_width_bounds()

    parser = Parser(prog="linefollow calibrate", description=fit.__doc__.split("\n\n")[0].replace("``", ""))
    parser.add_argument("--seed", type=int_in(0), default=0, help="random seed")
    parser.add_argument("--budget", default="600", help="physical candidates (e.g. 600) or minutes (e.g. 15m)")
    parser.add_argument(
        "--random-share", type=float_in(0.0, 1.0), default=0.3, help="share of the budget spent on random search, 0..1"
    )
    parser.add_argument(
        "--workers",
        type=int_in(1, max_workers),
        default=min(2, max_workers),
        help=f"parallel processes, 1..{max_workers} (this machine's CPU count)",
    )
    parser.add_argument(
        "--text-weight",
        type=float,
        default=1.0,
        help="weight of the text's numbers against the table cells in the joint objective "
        "(1: each of the six text numbers counts as much as a cell)",
    )
    parser.add_argument(
        "--from-scratch",
        action="store_true",
        help="do not start the search from the shipped robot (linefollow_env/data/robot_default.json)",
    )
    parser.add_argument(
        "--write",
        action="store_true",
        help="write the fit into the shipped defaults (linefollow_env/data/robot_default.json)",
    )
    parser.add_argument(
        "--json",
        metavar="FILE",
        help="also write the fit (robot, the 16 cells, orderings, "
        "re-check) to FILE as JSON, as --write would (also with --quick)",
    )
    parser.add_argument(
        "--line-width",
        type=line_width_in(width_low, width_high),
        default=None,
        help=f"fix the line width (m, {width_low:g}..{width_high:g}, e.g. 0.15 of the shipped route files) instead "
        "of fitting it; unless --from-scratch, also within 1-1.98 of the shipped robot's sensor pitch",
    )
    parser.add_argument("--quick", action="store_true", help="a tiny smoke run (well under a minute)")
    parser.add_argument("--no-check", action="store_true", help="skip the single-env re-check of the fit")
    args = parser.parse_args(argv)
    if args.json is not None:
        writable_file(args.json, "--json", suffix=".json")
    if not (math.isfinite(args.text_weight) and args.text_weight >= 0.0):
        parser.error(f"--text-weight {args.text_weight!r} is invalid: expected a finite number >= 0")
    evaluations, minutes = parse_budget(args.budget)
    if args.line_width is not None and not args.from_scratch and not args.quick:
        # Phase 0 starts from the shipped robot: its sensor pitch must fit the fixed line width.
        pitch = default_robot().sensors.pitch_m
        low, high = line_width_bounds(pitch)
        if not low <= args.line_width <= high:
            raise CliError(
                f"--line-width {args.line_width:g} does not fit the shipped robot the search starts from: "
                f"its sensor pitch {pitch:.4g} m allows [{low:.4g}, {high:.4g}] m; add --from-scratch to search "
                "without it"
            )
    started = time.monotonic()
    rng = np.random.default_rng(args.seed)
    if args.quick:
        minutes = None
    g, a, b = (1, 3, 3) if args.quick else (4, 16, 16)
    per_batch = 1 if args.quick else 4
    if args.quick:
        evaluations = 3

    def remaining(spent: int, share: float, t0: float) -> bool:
        if minutes is not None:
            return time.monotonic() - t0 < share * minutes * 60.0
        assert evaluations is not None
        return spent < max(1, round(share * evaluations))

    combos = [(r, s) for r in fit.LATERAL_READINGS for s in fit.ROUTE2_SHAPES]
    best: dict[tuple[str, str, str], fit.Candidate] = {}
    for name in fit.ROUTES:
        fit.base_scenario(name)
    pool = mp.get_context("fork").Pool(args.workers) if args.workers > 1 else None
    try:
        try:
            from tqdm import tqdm
        except ImportError:  # pragma: no cover - tqdm is an experiments extra
            tqdm = None

        def consider(designs: list[fit.Design], results: list[dict[str, Any]]) -> None:
            for d, res in zip(designs, results, strict=True):
                for combo in combos:
                    for variant, cand in fit.best_of_design(d, res, *combo, args.text_weight).items():
                        key = (*combo, variant)
                        if key not in best or cand.value < best[key].value:
                            best[key] = cand

        def leader(variant: str) -> tuple[str, str]:
            return min(combos, key=lambda c: best[(*c, variant)].value)

        def status() -> str:
            return " ".join(f"{v}={best[(*leader(v), v)].value:.3f}" for v in fit.VARIANTS if (*combos[0], v) in best)

        # Phase 0: the shipped robot and tables around it (unless --from-scratch).
        if not args.from_scratch and not args.quick:
            width = args.line_width if args.line_width is not None else LINE_WIDTH_M
            phys_u, cruise_u, t3_u, t5_u = unit_of_robot(default_robot(), width, args.line_width)
            shipped = fit.Candidate(math.inf, phys_u, cruise_u, t3_u, t5_u)
            batch = [fit.local_design(rng, shipped, 0.05, g, a, b, False, args.line_width)]
            consider(batch, fit.run_designs(pool, batch))
        # Phase 1: random physical candidates, batched random tables.
        spent = 0
        t_phase = time.monotonic()
        bar = tqdm(desc="random search", unit="cand") if tqdm else None
        while remaining(spent, args.random_share, t_phase) or not best:
            batch = [fit.random_design(rng, g, a, b, args.line_width) for _ in range(per_batch)]
            consider(batch, fit.run_designs(pool, batch))
            spent += len(batch)
            if bar is not None:
                bar.update(len(batch))
                bar.set_postfix_str(status())
        if bar is not None:
            bar.close()
        # Phase 2: local refinement of each variant, under its best reading and Route-2 shape.
        for variant in fit.VARIANTS:
            share = (1.0 - args.random_share) * fit.REFINE_WEIGHTS[variant]
            sigma = 0.1
            refined = 0
            t_phase = time.monotonic()
            bar = tqdm(desc=f"refine {variant}", unit="cand") if tqdm else None
            while remaining(refined, share, t_phase) or refined == 0:
                centre = best[(*leader(variant), variant)]
                before = centre.value
                batch = [fit.local_design(rng, centre, sigma, g, a, b, True, args.line_width) for _ in range(per_batch)]
                consider(batch, fit.run_designs(pool, batch))
                refined += len(batch)
                improved = best[(*leader(variant), variant)].value < before - 1e-9
                sigma = min(0.3, sigma * 1.3) if improved else max(0.01, sigma * 0.85)
                if bar is not None:
                    bar.update(len(batch))
                    bar.set_postfix_str(f"sigma={sigma:.3f} " + status())
            if bar is not None:
                bar.close()
    finally:
        if pool is not None:
            pool.close()
            pool.join()

    print("\nbest objective (batched evaluation) per lateral reading, Route-2 shape and variant:")
    for key in sorted(best):
        print(
            f"  {key[0]:15} {key[1]:8} {key[2]:7} {best[key].value:.4f}  "
            + " ".join(f"{k}={v:.3f}" for k, v in best[key].parts.items())
        )
    reading, shape = leader("joint")
    subsets = {}
    for variant in fit.VARIANTS:
        robot, phys = fit.candidate_robot(best[(reading, shape, variant)], args.line_width)
        metrics = fit.batched_metrics(robot, phys, shape)
        print(f"\n===== best of variant {variant!r} (reading {reading}, Route-2 {shape})")
        parts, violated = fit.report(metrics, reading, shape)
        subsets[variant] = {
            "robot": robot.to_dict(),
            "parts": parts,
            "violated_orderings": violated,
            "cells": fit.cells_of(metrics, reading, shape),
            "text_numbers": fit.text_rows(metrics, shape),
        }
    chosen = best[(reading, shape, "joint")]
    robot, phys = fit.candidate_robot(chosen, args.line_width)
    print(f"\nchosen: lateral reading {reading}, Route-2 shape {shape}, joint objective {chosen.value:.4f}")
    print(fit.dumps({"robot": robot.to_dict(), "line_width_m": phys.line_width}, indent=1))
    metrics = fit.batched_metrics(robot, phys, shape)
    parts, violated = fit.report(metrics, reading, shape)
    exact = None
    if not args.no_check:
        reference = fit.env_metrics(robot, phys.line_width, shape)
        exact = all(_same(reference[k][m], metrics[k][m]) for k in reference for m in fit.METRIC_KEYS)
        print(f"\nsingle-env re-check: batched metrics {'identical' if exact else 'DIFFER'}")
        if not exact:
            for k in reference:
                for m in fit.METRIC_KEYS:
                    if not _same(reference[k][m], metrics[k][m]):
                        print(f"  {k} {m}: env {reference[k][m]} batched {metrics[k][m]}")
    elapsed = time.monotonic() - started
    print(f"\nwall time {elapsed:.0f} s")
    command = (
        f"linefollow calibrate --seed {args.seed} --budget {args.budget} --random-share {args.random_share:g} "
        f"--text-weight {args.text_weight:g}"
    )
    if args.line_width is not None:
        command += f" --line-width {args.line_width}"
    command += f" --workers {args.workers}" + " --from-scratch" * args.from_scratch + " --quick" * args.quick
    command += " --write" * args.write  # (--json FILE is where the record goes, not part of the fit)
    calibration = {
        "seed": args.seed,
        "objective": float(fit.combine({k: np.asarray(v) for k, v in parts.items()}, "joint", args.text_weight)),
        "objective_parts": parts,
        "text_weight": args.text_weight,
        "lateral_reading": reading,
        "route2_shape": shape,
        "line_width_m": phys.line_width,
        "best_objective_per_reading": {
            r: min(best[(r, s, "joint")].value for s in fit.ROUTE2_SHAPES) for r in fit.LATERAL_READINGS
        },
        "best_objective_per_route2_shape": {s: best[(reading, s, "joint")].value for s in fit.ROUTE2_SHAPES},
        "violated_orderings": violated,
        "env_check_identical": exact,
        "cells": fit.cells_of(metrics, reading, shape),
        "text_numbers": fit.text_rows(metrics, shape),
        "subsets": subsets,
        "command": command,
        "wall_time_s": round(elapsed, 1),
    }
    if args.json:
        path = Path(args.json)
        path.write_text(fit.fit_text(robot, calibration))
        print(f"wrote {path}")
    if args.write:
        if args.quick:
            print("--quick: not writing the defaults (a smoke run is not a fit)")
        else:
            print(f"wrote {fit.write_defaults(robot, calibration)}")
            if shape != "winding":
                print(
                    f"note: the fit prefers Route-2 {shape}; the shipped routes/route2.xml is the winding road "
                    "(routes/route2_gentle.xml holds the other shape)"
                )
    return 0


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("calibrate"))
