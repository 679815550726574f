"""The README's code that a new user copies: it runs and gives what the evaluation command gives."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def _block(marker: str) -> str:
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    (block,) = [b for b in blocks if marker in b]
    return block


def test_watching_a_shipped_policy_runs_as_written_and_matches_evaluate(capsys):
    pytest.importorskip("stable_baselines3")
    code = _block("FeatureObservation")
    assert 'render_mode="human"' in code
    namespace: dict = {}
    exec(code.replace('render_mode="human"', "render_mode=None"), namespace)  # headless, otherwise as written
    info = namespace["info"]
    from linefollow_agents.evaluate import evaluate_routes, resolve_policy

    (row,) = evaluate_routes(resolve_policy("ppo_pwm", shipped_only=True), ["route3"])
    assert info["is_success"] is True and row["completed"]
    assert info["episode_metrics"]["lateral_rmse_m"] == row["lateral_rmse_m"]  # the same run, bit for bit
    assert capsys.readouterr().out.startswith("True ")
