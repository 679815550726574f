"""``linefollow learn-table``: learn the memory lookup table on generated routes, evaluate it, export its C.

Examples::

    linefollow learn-table --force                          # redo the shipped agents/policies/table_memory.json
    linefollow learn-table --seed 3 --out runs/seed3.json   # another search seed
    linefollow learn-table --comfort-weight 1 --comfort-limit inf --out runs/w1.json
    linefollow learn-table --summarise runs/w*.json --out agents/policies/table_sweep.json --force
    linefollow learn-table --compare --out agents/policies/table_comparison.json --force

The search (:func:`linefollow_agents.table_search.learn_table`): the cross-entropy method over
the table's parameters (:class:`~linefollow_agents.table_policy.TableParams`), every
generation's candidates driving all the training routes in one batched run; routes generated
only (search seed s: seeds 700_000 + 1000 s ..; a mix of the paper and competition presets).
The file records the table (parameters and the built table), the search, the table's rows on
the paper and competition routes beside the 5-manoeuvre mode and its completion on 200 held-out
routes of each preset (seeds 1_000_000 .. 1_000_199); ``<out>.h`` and ``<out>.c`` beside it
are the firmware (:mod:`linefollow_agents.table_export`).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from linefollow_env.jsonio import write_json

from .cli import CliError, Parser, int_in, writable_file


def non_negative(text: str) -> float:
    """An argparse ``type``: a number >= 0 or ``inf``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if math.isnan(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text} is invalid: expected a number >= 0 (or inf)")
    return value


#: The search's own options (``--summarise`` and ``--compare`` run none).
SEARCH_OPTIONS = ("seed", "comfort_weight", "comfort_limit", "generations", "population", "routes", "no_heldout")


def build_parser() -> Parser:
    from linefollow_agents.table_policy import TABLE_FILE
    from linefollow_agents.table_search import COMFORT_LIMIT, COMFORT_WEIGHT, GENERATIONS, POPULATION, ROUTES_PER_SEARCH

    parser = Parser(
        prog="linefollow learn-table",
        description="Learn the memory lookup-table controller (next command of the last command and the reading) "
        "by a cross-entropy search on generated routes, evaluate it beside the 5-manoeuvre mode and export it as C.",
    )
    parser.add_argument("--out", default=str(TABLE_FILE), help="result file (.json); the C files go beside it")
    parser.add_argument("--seed", type=int_in(0, 99), default=0, help="search seed (also picks the training routes)")
    parser.add_argument(
        "--comfort-weight",
        type=non_negative,
        default=COMFORT_WEIGHT,
        help="objective = lateral ratio + this x comfort ratio (+ penalties)",
    )
    parser.add_argument(
        "--comfort-limit",
        type=non_negative,
        default=COMFORT_LIMIT,
        help="constraint: comfort (RMS wheel-speed difference) ratio to the 5-mode at most this (inf: none)",
    )
    parser.add_argument("--generations", type=int_in(1, 1000), default=GENERATIONS, help="search generations")
    parser.add_argument("--population", type=int_in(6, 1000), default=POPULATION, help="candidates per generation")
    parser.add_argument("--routes", type=int_in(1, 1000), default=ROUTES_PER_SEARCH, help="training routes")
    parser.add_argument("--no-heldout", action="store_true", help="skip the 2 x 200 held-out routes")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--force", action="store_true", help="overwrite an existing result file")
    parser.add_argument(
        "--summarise",
        nargs="+",
        metavar="RESULT",
        help="no search: summarise these result files (a seed table or a comfort-weight sweep) into --out, "
        "beside the shipped table's summary",
    )
    parser.add_argument(
        "--compare",
        action="store_true",
        help="no search: the shipped table beside the 3-mode, the 5-mode and the PID on the paper and "
        "competition routes and 2 x 200 held-out routes, into --out; prints the tables",
    )
    return parser


def compare_file(out: Path, argv: list[str]) -> int:
    """``--compare``: :func:`~linefollow_agents.table_search.comparison` of the shipped table, written and printed."""
    from linefollow_agents.compare import markdown_comparison
    from linefollow_agents.table_policy import TABLE_FILE, TablePolicy, load_table
    from linefollow_agents.table_search import comparison

    result = comparison(TablePolicy(load_table(TABLE_FILE), name=TABLE_FILE.stem))
    result["command"] = "linefollow learn-table " + " ".join(argv)
    write_json(out, result, indent=1)
    print(markdown_comparison(result["rows"]))
    print()
    print("| controller | held-out paper preset (200) | held-out competition preset (200) |")
    print("|---|---:|---:|")
    for name, held in result["heldout"].items():
        print(f"| {name} | {held['paper']['completion_rate']:.1%} | {held['competition']['completion_rate']:.1%} |")
    return 0


def summarise_files(paths: list[str], out: Path, argv: list[str]) -> int:
    """``--summarise``: the members' summaries (:func:`~linefollow_agents.table_search.summarise`) in one file."""
    import json

    from linefollow_agents.table_policy import TABLE_FILE
    from linefollow_agents.table_search import summarise

    members = []
    for path in paths:
        try:
            record = json.loads(Path(path).read_text())
            members.append(summarise(record))
        except FileNotFoundError:
            raise CliError(f"--summarise {path!r}: no such file") from None
        except json.JSONDecodeError as exc:
            raise CliError(f"--summarise {path!r}: not JSON ({exc})") from None
        except (KeyError, TypeError, AttributeError):
            raise CliError(
                f"--summarise {path!r}: not a learn-table result file (one is written by learn-table --out FILE)"
            ) from None
    shipped = summarise(json.loads(TABLE_FILE.read_text())) if TABLE_FILE.is_file() else None
    summary = {"members": members, "shipped": shipped, "command": "linefollow learn-table " + " ".join(argv)}
    write_json(out, summary, indent=1)
    for m in members:
        bars = m["bars"]
        print(
            f"seed {m['seed']} w {m['comfort_weight']:g}: "
            + ", ".join(f"{k} {v['worst']:.3f}" for k, v in bars.items() if isinstance(v, dict) and "worst" in v)
            + "".join(f", {k} {v['completion']:.3f}" for k, v in bars.items() if k.startswith("heldout"))
        )
    return 0


def _bar(total: int, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm comes with the [experiments] extra; the command runs without it too
        return None
    return tqdm(total=total, unit="gen", desc="learn-table")


def main(argv: list[str] | None = None) -> int:
    """Search, evaluate, write the file and its C; print a summary. Returns 0 (bad input: CliError)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.summarise and args.compare:
        raise CliError("--summarise and --compare are two jobs: give one of them")
    job = "--summarise" if args.summarise else "--compare" if args.compare else None
    ignored = [f"--{o.replace('_', '-')}" for o in SEARCH_OPTIONS if getattr(args, o) != parser.get_default(o)]
    if job and ignored:
        raise CliError(f"{job} runs no search, so {', '.join(ignored)} would be ignored: give them without {job}")
    from linefollow_agents.evaluate import route_rows
    from linefollow_agents.table_export import export_table
    from linefollow_agents.table_policy import CommandTable, TableParams, TablePolicy, table_record
    from linefollow_agents.table_search import heldout_completion, learn_table
    from linefollow_env.scenario import COMPETITION_ROUTES, PAPER_ROUTES

    out = writable_file(args.out, suffix=".json", make_folder=True)
    if out.exists() and not args.force:
        raise CliError(f"{out} exists: give --force to overwrite it (or --out FILE)")
    if args.summarise:
        return summarise_files(args.summarise, out, argv)
    if args.compare:
        return compare_file(out, argv)
    name = out.stem if out.stem.isidentifier() else "table_memory"
    bar = _bar(args.generations, not args.no_progress)

    def progress(generation: int, record: dict[str, Any]) -> None:
        if bar is not None:
            bar.set_postfix(best=record["best_so_far"], lateral=record["lateral_ratio"], refresh=False)
            bar.update(1)

    try:
        result = learn_table(
            args.seed,
            comfort_weight=args.comfort_weight,
            comfort_limit=args.comfort_limit,
            generations=args.generations,
            population=args.population,
            routes=args.routes,
            on_generation=progress,
        )
    finally:
        if bar is not None:
            bar.close()
    params = TableParams.from_dict(result["params"])
    table = CommandTable.build(params)
    policy = TablePolicy(table, name=name)
    record: dict[str, Any] = {
        "name": name,
        "table": table_record(params),
        "training": result["training"],
        "found_in_generation": result["found_in_generation"],
        "search": result["search"],
        "paper_routes": route_rows(policy, PAPER_ROUTES),
        "competition_routes": route_rows(policy, COMPETITION_ROUTES),
    }
    if not args.no_heldout:
        record["heldout"] = heldout_completion(policy)
    header, source = export_table(table, out.parent, name, source=out.name)
    record["export"] = {"c_header": header.name, "c_source": source.name}
    record["command"] = "linefollow learn-table " + " ".join(argv)
    write_json(out, record, indent=1)
    summary = {
        "params": result["params"],
        "training": result["training"],
        "paper_routes": {
            r["route"]: {
                k: round(r[f"{k}_ratio_to_manoeuvre5"], 3)
                for k in ("lateral_rmse", "heading_mse", "rms_wheel_speed_difference", "mean_speed")
            }
            for r in record["paper_routes"]
        },
        "heldout_completion": {k: v["completion_rate"] for k, v in record.get("heldout", {}).items()},
        "wall_s": result["search"]["wall_s"],
    }
    from linefollow_env.jsonio import dumps

    print(dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("learn-table"))
