"""The calibration tool runs, is repeatable with a seed, and checks itself against the env."""

from __future__ import annotations

import re

from linefollow_experiments import calibrate


def run_quick(capsys, seed: int) -> str:
    assert calibrate.main(["--quick", "--seed", str(seed), "--workers", "1"]) == 0
    return capsys.readouterr().out


def test_quick_calibration_is_repeatable_and_matches_the_env(capsys):
    first, second = run_quick(capsys, 3), run_quick(capsys, 3)
    table = re.compile(r"^(I|II)\s+\d\s+\d\s+[\d.]+\s+[\d.]+\s+[\d.]+", re.M)
    assert len(table.findall(first)) == 16  # the 16 cells of Tables I and II are printed
    strip = re.compile(r"wall time.*|\d+(\.\d+)?s/cand|\[\d\d:\d\d.*?\]")
    assert strip.sub("", first) == strip.sub("", second), "same seed, same fit"
    assert "batched metrics identical" in first  # the batched search re-checked through LineFollowEnv
