"""``linefollow calibrate`` refuses bad --workers and --line-width up front: one line, exit 2, nothing run.

Each refusal is checked before any work: forking a pool or simulating a design raises
:class:`StartedError` here, which would escape the command line's error handling as a bug.
"""

from __future__ import annotations

import os

import pytest

from linefollow_env import default_robot
from linefollow_experiments import calibrate, calibrate_command, cli
from linefollow_experiments.calibration_space import PHYSICAL_BOUNDS


class StartedError(Exception):
    """The run got past its argument checks (a pool was forked or a design simulated)."""


@pytest.fixture
def no_work(monkeypatch):
    """Forking a pool or simulating a design raises :class:`StartedError`."""

    def refuse(*args, **kwargs):
        raise StartedError(args)

    monkeypatch.setattr(calibrate_command.mp, "get_context", refuse)
    monkeypatch.setattr(calibrate, "run_designs", refuse)
    monkeypatch.setattr(calibrate, "simulate", refuse)


def refused(argv: list[str], capsys) -> str:
    """The one line ``linefollow calibrate ...`` prints on stderr for ``argv``, checking exit 2."""
    code = cli.main(["calibrate", *argv])
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == cli.USAGE_EXIT, (argv, code, captured.err)
    assert "Traceback" not in captured.err + captured.out, argv
    assert len(lines) == 1, (argv, captured.err)
    assert lines[0].startswith("linefollow calibrate: "), lines
    assert len(lines[0]) < 300, lines[0]  # no dump of a robot or a unit point
    return lines[0]


def started(argv: list[str], capsys) -> None:
    """``linefollow calibrate ...`` accepts ``argv``: it gets as far as forking or simulating."""
    with pytest.raises(StartedError):
        cli.main(["calibrate", *argv])
    capsys.readouterr()  # (a progress bar may have started)


def test_workers_is_bounded_by_the_cpu_count_before_anything_forks(tmp_path, capsys, monkeypatch, no_work):
    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    out = tmp_path / "fit.json"
    for value in ("100000", "4", "0"):
        line = refused(["--workers", value, "--no-check", "--json", str(out)], capsys)
        assert f"--workers: {value} is out of range: expected an integer 1..3" in line, line
    assert not out.exists()
    started(["--workers", "3", "--quick", "--no-check"], capsys)  # the CPU count itself is accepted


def test_workers_help_shows_the_range_and_a_default_within_it(capsys, monkeypatch):
    for cpus, default in ((8, 2), (1, 1), (None, 1)):
        monkeypatch.setattr(os, "cpu_count", lambda cpus=cpus: cpus)
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["calibrate", "--help"])
        assert exit_info.value.code == 0
        text = " ".join(capsys.readouterr().out.split())
        assert (
            f"--workers WORKERS parallel processes, 1..{cpus or 1} (this machine's CPU count) (default: {default})"
            in (text)
        ), text


def _bounds(name: str) -> tuple[float, float]:
    return next((lo, hi) for key, lo, hi, _ in PHYSICAL_BOUNDS if key == name)


def test_line_width_is_checked_against_the_calibration_bounds_up_front(tmp_path, capsys, no_work):
    (pitch_lo, pitch_hi), (ratio_lo, ratio_hi) = _bounds("pitch"), _bounds("width_ratio")
    low, high = pitch_lo * ratio_lo, pitch_hi * ratio_hi
    expected = f"is out of range: expected a finite number in [{low:g}, {high:g}] m"
    out = tmp_path / "fit.json"
    too_wide, too_narrow = f"{high * 1.01:g}", f"{low * 0.99:g}"
    for value, extra in (
        ("100", []),
        ("1e300", []),
        ("1e300", ["--from-scratch", "--workers", "1"]),
        (too_wide, ["--from-scratch", "--workers", "1"]),
        (too_narrow, ["--quick", "--workers", "1"]),
    ):
        line = refused(["--line-width", value, *extra, "--no-check", "--json", str(out)], capsys)
        assert f"--line-width: {value} {expected}" in line, line
        assert "robot" not in line and "unit point" not in line and "pitch_m" not in line, line
    assert not out.exists()
    for value in (f"{low!r}", f"{high!r}"):  # the bounds themselves are accepted
        started(["--line-width", value, "--from-scratch", "--workers", "1", "--no-check"], capsys)


def test_line_width_must_fit_the_shipped_robot_the_search_starts_from(tmp_path, capsys, no_work):
    pitch = default_robot().sensors.pitch_m
    ratio_lo, ratio_hi = _bounds("width_ratio")
    out = tmp_path / "fit.json"
    for width in (pitch * ratio_lo * 0.99, pitch * ratio_hi * 1.01):
        line = refused(["--line-width", f"{width:g}", "--workers", "1", "--json", str(out)], capsys)
        assert f"--line-width {width:g} does not fit the shipped robot" in line, line
        assert f"[{pitch * ratio_lo:.4g}, {pitch * ratio_hi:.4g}] m" in line and "--from-scratch" in line, line
        started(["--line-width", f"{width:g}", "--from-scratch", "--workers", "1"], capsys)  # from scratch: fine
    assert not out.exists()
