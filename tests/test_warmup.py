"""``python -m linefollow_env.warmup``: what it accepts (the compiling itself is what ``make test`` runs first)."""

from __future__ import annotations

import pytest

from linefollow_env import warmup


def test_unknown_part_and_jobs_are_refused_naming_the_choices(capsys) -> None:
    with pytest.raises(ValueError, match=r"part='all' is invalid: expected one of \['serial', 'parallel'\]"):
        warmup.warm("all")
    with pytest.raises(SystemExit) as exit_info:
        warmup.main(["--jobs", "3"])
    assert exit_info.value.code == 2
    assert "invalid choice: 3 (choose from 1, 2)" in capsys.readouterr().err


def test_the_parallel_part_drives_enough_robots_for_the_parallel_builds_and_restores_the_choice(monkeypatch) -> None:
    from linefollow_env import threads

    assert warmup.PARALLEL_ROBOTS >= threads.PARALLEL_MIN_ROBOTS
    seen = []
    original = threads.ThreadChoice.run

    def spy(self, arguments, kernels=None):
        seen.append(self.policy)
        return original(self, arguments, kernels)

    monkeypatch.setattr(threads.ThreadChoice, "run", spy)
    monkeypatch.setattr(warmup, "STEPS", 2)
    warmup.warm("parallel")
    assert seen and set(seen) == {"parallel"} and threads.ThreadChoice.policy == "auto"
