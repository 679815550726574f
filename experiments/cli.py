"""The ``linefollow`` command: one subcommand per job (listed by ``linefollow --help``; each takes ``--help``).

Errors at the command line have one mechanism: a subcommand raises :class:`CliError` (or its
parser rejects an argument, or the core raises its documented ``ValueError`` / ``ScenarioError``,
or an optional extra is missing), and :func:`main` prints one line ``linefollow <command>: <what>``
on stderr and returns 2. ``--debug`` anywhere on the line shows the traceback instead.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path

#: Exit code of every bad-input error (argparse's own), and of a run stopped by Ctrl-C.
USAGE_EXIT = 2
INTERRUPTED_EXIT = 130

#: Optional dependency -> the extra that brings it (for "what to do" in a missing-module error).
EXTRA_OF_MODULE = {
    "pygame": "render",
    "moviepy": "render",
    "matplotlib": "experiments",
    "tqdm": "experiments",
    "numba": "fast",
    "torch": "train",
    "stable_baselines3": "train",
    "pyarrow": "logs",
    "tensorboard": "tensorboard",
}


class CliError(Exception):
    """A bad input at the command line; the message says what, where and what to do."""


class HelpFormatter(argparse.HelpFormatter):
    """Descriptions wrapped paragraph by paragraph, but lists and indented examples kept line by
    line; every option's default shown."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = []
        for paragraph in text.strip("\n").split("\n\n"):
            lines = paragraph.splitlines()
            if any(line.startswith((" ", "*", "-")) for line in lines):
                paragraphs.append("\n".join(indent + line for line in lines))
            else:
                words = " ".join(lines)
                paragraphs.append(textwrap.fill(words, width, initial_indent=indent, subsequent_indent=indent))
        return "\n\n".join(paragraphs)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        # By identity: a default of 0 or 0.0 equals False, and is a default worth showing.
        unset = action.default is None or action.default is False or action.default is argparse.SUPPRESS
        shown = not unset and "%(default)" not in text and "(default:" not in text
        if shown and (action.option_strings or action.nargs in ("?", "*")):
            text += " (default: %(default)s)"
        return text


def plain(text: str | None) -> str | None:
    """Docstring text as plain text for ``--help``: reST roles and literals (``:class:`~a.B```, double
    backquotes) become their bare names."""
    if text is None:
        return None
    text = re.sub(
        r":[a-z]+:`~?([^`<]*?)(?:\s*<[^>]*>)?`",
        lambda m: m.group(1).split(".")[-1] if m.group(0).split("`")[1].startswith("~") else m.group(1),
        text,
    )
    return text.replace("``", "").replace("::\n", ":\n")


class Parser(argparse.ArgumentParser):
    """argparse with :class:`HelpFormatter`, plain-text help, and errors as :class:`CliError` (one line, exit 2)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        if "description" in kwargs:
            kwargs["description"] = plain(kwargs["description"])  # type: ignore[arg-type]
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    def add_argument(self, *args: object, **kwargs: object) -> argparse.Action:  # type: ignore[override]
        if isinstance(kwargs.get("help"), str):
            kwargs["help"] = plain(kwargs["help"])  # type: ignore[arg-type]
        return super().add_argument(*args, **kwargs)  # type: ignore[arg-type]

    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError(f"{message} (see {self.prog} --help)")


def int_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``[low, high]`` (no upper bound when ``high`` is None)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (high is not None and value > high):
            valid = f"{low}..{high}" if high is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"{value} is out of range: expected an integer {valid}")
        return value

    parse.__name__ = "integer"
    return parse


def float_in(low: float, high: float = math.inf, low_open: bool = False, unit: str = "") -> Callable[[str], float]:
    """An argparse ``type``: a finite number in ``[low, high]`` (``(low, high]`` when ``low_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(value) and (value > low if low_open else value >= low) and value <= high):
            if high == math.inf:
                valid = f"{'>' if low_open else '>='} {low:g}"
            else:
                valid = f"in {'(' if low_open else '['}{low:g}, {high:g}]"
            raise argparse.ArgumentTypeError(f"{text} is out of range: expected a finite number {valid}{unit}")
        return value

    parse.__name__ = "number"
    return parse


def writable_dir(path: str | Path, option: str = "--out", make: bool = True) -> Path:
    """``path`` as a folder we can write into (created if missing), else :class:`CliError`, before any
    work: a file is made in it and removed (``os.access`` says yes to root in ``/proc``). With
    ``make=False`` nothing is created: a missing folder's nearest existing parent is tried instead."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise CliError(f"{option} {str(path)!r} is a file: give a folder")
    if not make:
        parent = folder.absolute()
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise CliError(f"{option} {str(path)!r}: cannot create the folder ({parent} is a file)")
        folder = parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(
            f"{option} {str(path)!r}: cannot create the folder ({exc.strerror}); give a folder you can write to"
        ) from None
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise CliError(
            f"{option} {str(path)!r}: cannot write into the folder ({exc.strerror}); give a folder you can write to"
        ) from None
    return Path(path)


def writable_file(
    path: str | Path, option: str = "--out", suffix: str | None = None, make_folder: bool = False
) -> Path:
    """``path`` as a file we may create or replace (its folder must exist, or is made with
    ``make_folder``), else :class:`CliError`, found before any work: the file is opened for
    appending (created and removed if it was not there)."""
    out = Path(path)
    if suffix is not None and out.suffix.lower() != suffix:
        raise CliError(f"{option} {str(path)!r}: expected a {suffix} file name")
    if out.is_dir():
        raise CliError(f"{option} {str(path)!r} is a folder: give a file name")
    parent = out.parent if str(out.parent) else Path(".")
    if make_folder:
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CliError(f"{option} {str(path)!r}: cannot create its folder ({exc.strerror})") from None
    if not parent.is_dir():
        raise CliError(f"{option} {str(path)!r}: the folder {str(parent)!r} does not exist")
    existed = out.exists()
    try:
        with out.open("a"):  # appends nothing: an existing file is left as it is
            pass
    except OSError as exc:
        raise CliError(f"{option} {str(path)!r}: not writable ({exc.strerror}); give a path you can write to") from None
    if not existed:
        out.unlink()
    return out


def describe_error(exc: BaseException) -> str | None:
    """The one line for an expected error (bad input, missing extra, file system), None for a bug."""
    from gymnasium.error import DependencyNotInstalled

    from linefollow_env.scenario import ScenarioError

    if isinstance(exc, (CliError, ScenarioError, DependencyNotInstalled, ValueError)):
        return str(exc)
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        top = exc.name.split(".")[0]
        if top in EXTRA_OF_MODULE:
            extra = EXTRA_OF_MODULE[top]
            return f"this needs {top}, which is not installed: pip install 'linefollow-env[{extra}]'"
        return None
    if isinstance(exc, OSError) and exc.strerror:
        where = f": {exc.filename}" if exc.filename else ""
        return f"{exc.strerror}{where}"
    return None


def _silence_stdout() -> None:
    """After a closed pipe (``... --json | head``): point stdout at devnull so the exit flush stays quiet."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


def run(prog: str, func: Callable[[list[str]], int], argv: Sequence[str], debug: bool = False) -> int:
    """``func(argv)`` with the command line's error handling: one line on stderr and exit 2 for bad input."""
    try:
        code = int(func(list(argv)))
        sys.stdout.flush()
        return code
    except KeyboardInterrupt:
        if debug:
            raise
        print(file=sys.stderr)
        return INTERRUPTED_EXIT  # Ctrl-C: stopped by the user, no traceback (the shell's 128 + SIGINT)
    except BrokenPipeError:
        # The reader went away (e.g. head): nothing more to say; the Python docs' recipe (signal module notes).
        _silence_stdout()
        return 1
    except Exception as exc:
        message = describe_error(exc)
        if message is None or debug:
            raise
        print(f"{prog}: {message}", file=sys.stderr)
        return USAGE_EXIT


def _reproduce(args: argparse.Namespace) -> int:
    from linefollow_env.parameters import SHIPPED_ROBOTS, shipped_robot

    from .reproduce import reproduce

    if args.robot not in SHIPPED_ROBOTS:
        raise CliError(f"--robot {args.robot!r} is invalid: expected one of {list(SHIPPED_ROBOTS)}")
    _, rows, _ = reproduce(
        writable_dir(args.out),
        robot=shipped_robot(args.robot),
        figures=not args.no_figures,
        progress=not args.no_progress,
        learned=not args.no_learned,
        figure_axis=args.figure_axis,
    )
    return 0 if all(row["completed"] for row in rows if row["mode"] == "manoeuvre5") else 1


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="linefollow",
        description="linefollow-env: the line-following robot of Bakirci (2023) as a Gymnasium environment.",
    )
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error (anywhere on the line)")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce",
        help="run both hand-coded modes on the paper's four routes and compare with Tables I and II",
        description="Reproduce the paper's Tables I and II, check its "
        "claims, draw Figures 7-10 and write a report under the results folder.",
    )
    rep.add_argument("--out", default="results", help="results folder")
    rep.add_argument("--no-figures", action="store_true", help="skip the figures (no matplotlib needed)")
    rep.add_argument(
        "--figure-axis",
        choices=("route", "straight-line"),
        default="route",
        help="x axis of Figs. 8-10: distance along the route, or straight-line distance from the start",
    )
    rep.add_argument("--no-progress", action="store_true", help="no progress bar")
    rep.add_argument("--no-learned", action="store_true", help="skip the shipped learned policies' table")
    rep.add_argument(
        "--robot",
        default="default",
        help="a shipped robot by name: default (the calibrated "
        "robot, tables only) or joint_fit (tables and the text's numbers; docs/calibration.md)",
    )
    rep.set_defaults(func=_reproduce)
    # Listed for --help only: main() hands these to their own modules before parsing.
    sub.add_parser("calibrate", help="fit the robot's free parameters to the paper's tables")
    sub.add_parser("play", help="drive the robot by keyboard (needs the [render] extra)")
    sub.add_parser("benchmark", help="speed against CartPole and Gymnasium's vector envs (prints a table)")
    sub.add_parser("view", help="draw a scenario file (route, start poses, objects) to a PNG")
    sub.add_parser("train", help="train PPO or DQN on generated routes (needs the [train] extra)")
    sub.add_parser("evaluate", help="evaluate a policy (learned or hand-coded) on a route; --json prints metrics")
    sub.add_parser("tune-pid", help="grid-search the PID baseline's gains on generated routes")
    sub.add_parser("tune-observer", help="grid-search the observer baseline on generated routes")
    sub.add_parser("learning-curve", help="a training run's checkpoints on fixed held-out routes, as a PNG")
    sub.add_parser("learn-table", help="learn the memory lookup-table controller on generated routes; exports C")
    sub.add_parser("export", help="export a discrete policy as a lookup table and C (reading-only or with memory)")
    sub.add_parser("sweep", help="seed studies and sweeps of training runs on Ray Tune (needs the [sweep] extra)")
    sub.add_parser("identify", help="identify the wheel motors from a log of duty and speed; writes a robot file")
    sub.add_parser("sil", help="run a C controller in the simulator (firmware in the loop); evaluate's metrics")
    sub.add_parser("model-cards", help="write a Hugging Face / SB3-style model card per shipped policy")
    return parser


#: Subcommands with their own argparse (so their --help is theirs): module under experiments/.
FORWARDED = {
    "calibrate": "calibrate_command",
    "play": "play",
    "benchmark": "benchmark",
    "view": "view_scenario",
    "train": "train_command",
    "evaluate": "evaluate_command",
    "tune-pid": "tune_pid_command",
    "tune-observer": "tune_observer_command",
    "learning-curve": "learning_curve_command",
    "learn-table": "learn_table_command",
    "export": "export_command",
    "sweep": "sweep_command",
    "identify": "identify",
    "sil": "sil",
    "model-cards": "model_cards",
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    argv = [arg for arg in argv if arg != "--debug"]
    if argv and argv[0] in FORWARDED:
        from importlib import import_module

        def forwarded(rest: list[str]) -> int:
            return int(import_module(f"linefollow_experiments.{FORWARDED[argv[0]]}").main(rest))

        return run(f"linefollow {argv[0]}", forwarded, argv[1:], debug)

    def top(rest: list[str]) -> int:
        args = build_parser().parse_args(rest)
        return int(args.func(args))

    prog = f"linefollow {argv[0]}" if argv and not argv[0].startswith("-") else "linefollow"
    return run(prog, top, argv, debug)


def module_main(command: str) -> int:
    """``python -m linefollow_experiments.<module> ...``: the same as ``linefollow <command> ...``."""
    return main([command, *sys.argv[1:]])


if __name__ == "__main__":
    sys.exit(main())
