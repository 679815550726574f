"""``linefollow export``: a discrete policy as firmware (C header, and C source for a memory table).

Examples::

    linefollow export dqn_manoeuvre5 --force          # redo agents/policies/dqn_manoeuvre5_memory.{json,h,c}
    linefollow export dqn_manoeuvre5_gaps --force     # the same, its lost-line rules in the class-0 entries
    linefollow export dqn_manoeuvre5_reading --force  # redo its 256-entry table (.h, .table.json)
    linefollow export runs/dqn/model.zip --trust --out runs/dqn

What can be exported, and how:

* a policy that sees the reading alone (``ObservationConfig()``): the 256-entry table of
  :mod:`linefollow_agents.export` (``<name>.h``, ``<name>.table.json``);
* a policy that sees the reading, the last different reading and its last command, deciding every
  step (``previous = true, last_action = true``): the finite-state memory table of
  :mod:`linefollow_agents.memory_export` (``<name>_memory.h`` / ``.c`` / ``.json``; the JSON holds
  the table, its rows on the paper and competition routes beside the 5-manoeuvre mode, its
  completion on 200 held-out routes of each preset and the issue's bars).

Anything else (stacks, timers, encoder speeds, PWM actions) has no table of a few KB; the command
says why and exits 2.
"""

from __future__ import annotations

import sys

from linefollow_env.action_modes import ACTION_MODES
from linefollow_env.jsonio import dumps

from .cli import CliError, Parser, writable_dir

DEFAULT_NAME = "{policy}_memory"


def build_parser() -> Parser:
    parser = Parser(
        prog="linefollow export",
        description="Export a discrete policy as a lookup table a microcontroller runs: the 256-entry table of a "
        "reading-only policy, or the memory table (reading, last different reading, last command) with its C "
        "controller and its evaluation.",
    )
    parser.add_argument("policy", help="a shipped policy's name (dqn_manoeuvre5) or a model .zip (with --trust)")
    parser.add_argument("--out", help="folder for the files (default: the model's folder)")
    parser.add_argument(
        "--name", default=DEFAULT_NAME, help="file and C name of a memory table ({policy}: the policy's name)"
    )
    parser.add_argument("--trust", action="store_true", help="load a model file that is not a shipped policy")
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    parser.add_argument("--no-heldout", action="store_true", help="memory table: skip the 2 x 200 held-out routes")
    return parser


def check_policy_name(spec: str) -> None:
    """A bare name (no folder, no ``.zip``) must be a shipped learned policy's, else :class:`CliError`
    naming the positional ``policy`` and listing what export takes (a path is checked on loading)."""
    from pathlib import Path

    from linefollow_agents.evaluate import controller_names, learned_policy_names, shipped_metadata

    learned = learned_policy_names()
    if Path(spec).name != spec or spec.endswith(".zip") or spec in learned:
        return

    def discrete(name: str) -> bool:
        try:
            return bool(ACTION_MODES.get(shipped_metadata(name).get("action_mode"), 0))
        except (OSError, ValueError, AttributeError, TypeError):
            return False

    names = [name for name in learned if discrete(name)] or learned
    takes = f"export takes a shipped discrete policy {names} or a path to a model .zip (e.g. ./model.zip, with --trust)"
    if spec in controller_names():
        kind = "an exported lookup table" if spec.endswith("_memory") else "a hand-coded controller"
        raise CliError(f"policy {spec!r} is {kind}, not a learned policy: {takes}")
    raise CliError(f"policy {spec!r} is not a shipped learned policy: {takes}")


def main(argv: list[str] | None = None) -> int:
    """Export; print what was written (and a memory table's bars). Returns 0 (bad input: CliError)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    from linefollow_agents.evaluate import LearnedPolicy, UntrustedModelError, resolve_policy
    from linefollow_agents.export import NotExportableError, export_policy
    from linefollow_agents.memory_export import check_exportable, export_memory_policy
    from linefollow_agents.table_export import check_c_name

    check_policy_name(args.policy)
    try:
        policy = resolve_policy(args.policy, trust=args.trust)
    except (ValueError, FileNotFoundError, UntrustedModelError) as exc:
        raise CliError(str(exc)) from None
    if not isinstance(policy, LearnedPolicy):
        raise CliError(f"{args.policy!r} is a hand-coded controller: expected a learned policy (a model .zip)")
    out = writable_dir(args.out if args.out else policy.path.parent)
    if policy.config.reading_only:
        if args.name != DEFAULT_NAME:  # the 256-entry table's files carry the policy's name
            raise CliError(
                f"--name {args.name!r} is for a memory table: a reading-only policy exports as {policy.name}.h"
            )
        names = [f"{policy.name}.h", f"{policy.name}.table.json"]
    else:
        try:
            check_exportable(policy)
        except NotExportableError as exc:
            raise CliError(f"{exc}; reading-only policies export as a 256-entry table") from None
        try:
            name = check_c_name(args.name.replace("{policy}", policy.name))
        except ValueError as exc:
            raise CliError(f"--{exc}") from None
        names = [f"{name}.{suffix}" for suffix in ("h", "c", "json")]
    existing = [n for n in names if (out / n).exists()]
    if existing and not args.force:
        raise CliError(f"{', '.join(str(out / n) for n in existing)} exist(s): give --force to overwrite")
    if policy.config.reading_only:
        try:
            paths = export_policy(policy, out)
        except NotExportableError as exc:
            raise CliError(str(exc)) from None
        print("wrote " + ", ".join(str(p) for p in paths))
        return 0
    record = export_memory_policy(
        policy, out, name, heldout=not args.no_heldout, command="linefollow export " + " ".join(argv)
    )
    print("wrote " + ", ".join(str(out / n) for n in names))
    print(dumps({"size_bytes": record["table"]["size_bytes"], "bars": record["bars"]}, indent=2))
    return 0


if __name__ == "__main__":
    from .cli import module_main

    raise SystemExit(module_main("export"))
