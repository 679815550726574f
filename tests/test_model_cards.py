"""``linefollow model-cards``: Hugging Face / SB3-style cards for the shipped policies, offline;
the committed cards are what the command writes, and their numbers are the env's."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

pytest.importorskip("stable_baselines3")

from linefollow_agents.evaluate import load_policy
from linefollow_agents.observations import FeatureObservation
from linefollow_agents.train_config import POLICIES_DIR
from linefollow_env.scenario import PAPER_ROUTES
from linefollow_experiments.model_cards import (
    CARD_POLICIES,
    CARD_RANDOMIZE,
    ENV_IDS,
    EPISODES_PER_ROUTE,
    card_text,
    main,
)

CARDS = POLICIES_DIR / "cards"
#: "Keep them small": the replay's size bound.
MAX_VIDEO_BYTES = 400_000
CARD_FILES = ("README.md", "results.json", "env_kwargs.yml", "hyperparams.toml", "replay.mp4")


@pytest.mark.parametrize("name", CARD_POLICIES)
def test_committed_cards_are_complete_and_small(name):
    folder = CARDS / name
    for file in CARD_FILES:
        assert (folder / file).is_file(), file
    video = (folder / "replay.mp4").read_bytes()
    assert 10_000 < len(video) < MAX_VIDEO_BYTES and video[4:8] == b"ftyp"
    results = json.loads((folder / "results.json").read_text())
    assert results["env_id"] in gym.registry and results["n_eval_episodes"] == EPISODES_PER_ROUTE
    assert list(results["per_route"]) == list(PAPER_ROUTES)
    readme = (folder / "README.md").read_text()
    assert readme.startswith("---\nlibrary_name: stable-baselines3\n")
    for route, r in results["per_route"].items():
        assert len(r["episodes"]) == EPISODES_PER_ROUTE
        assert f"| {route} | {r['mean_reward']:.2f} ± {r['std_reward']:.2f} |" in readme
        assert f"value: {r['mean_reward']:.2f} +/- {r['std_reward']:.2f}" in readme
    assert (folder / "hyperparams.toml").read_text() == (POLICIES_DIR / f"{name}.toml").read_text()
    assert json.loads((folder / "env_kwargs.yml").read_text())["randomize"] == CARD_RANDOMIZE


def test_the_command_writes_the_committed_card(tmp_path):
    """`linefollow model-cards --out DIR --policy ppo_pwm`: the committed numbers, the model beside them."""
    pytest.importorskip("moviepy")
    assert main(["--out", str(tmp_path), "--policy", "ppo_pwm"]) == 0
    folder = tmp_path / "ppo_pwm"
    assert (folder / "results.json").read_text() == (CARDS / "ppo_pwm" / "results.json").read_text()
    assert (folder / "ppo_pwm.zip").read_bytes() == (POLICIES_DIR / "ppo_pwm.zip").read_bytes()
    assert load_policy(folder / "ppo_pwm.zip", trust=True).name == "ppo_pwm"  # the copied metadata's hash matches
    assert (folder / "replay.mp4").stat().st_size < MAX_VIDEO_BYTES
    # Committed with --no-model: the same card but for how it loads the model.
    policy = load_policy(POLICIES_DIR / "ppo_pwm.zip", shipped_only=True)
    results = json.loads((folder / "results.json").read_text())
    assert (CARDS / "ppo_pwm" / "README.md").read_text() == card_text(policy, results, with_model=False)
    assert (folder / "README.md").read_text() == card_text(policy, results, with_model=True)


@pytest.mark.parametrize(
    ("name", "route", "seed"),
    [("ppo_pwm", "route2", 3), ("dqn_manoeuvre5", "route1", 7), ("ppo_residual", "route3", 2)],
)
def test_card_episodes_are_single_env_episodes(name, route, seed):
    """One episode of a card, replayed on a single env with the card's env_kwargs and seed."""
    policy = load_policy(POLICIES_DIR / f"{name}.zip", shipped_only=True)
    assert policy.action_repeat == 1
    results = json.loads((CARDS / name / "results.json").read_text())
    expected = results["per_route"][route]["episodes"][seed]
    assert expected["seed"] == seed
    env_kwargs = json.loads((CARDS / name / "env_kwargs.yml").read_text())
    env = gym.make(ENV_IDS[policy.action_mode], route=route, **env_kwargs)
    env = FeatureObservation(env, policy.config)
    features, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        features, reward, terminated, truncated, info = env.step(policy.predict_features(features[None])[0])
        total += reward
        done = terminated or truncated
    # The card ran its 40 episodes as one batch, the network row by row: the single env's numbers exactly.
    tolerance = 1e-12
    assert total == pytest.approx(expected["return"], rel=tolerance)
    assert info["episode_metrics"]["lateral_rmse_m"] == pytest.approx(expected["lateral_rmse_m"], rel=tolerance)
    assert info["is_success"] == expected["completed"]


def test_without_the_render_extra_the_command_says_so(monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "moviepy" else real(name, *a))
    assert main(["--out", "unused", "--policy", "ppo_pwm"]) == 2
    err = capsys.readouterr().err
    assert "moviepy" in err and "pip install 'linefollow-env[render]'" in err and "--no-video" in err
    assert len(err.strip().splitlines()) == 1


def test_a_card_states_the_whole_runs_steps_beside_its_wall_time():
    # The card once said "1,000,000 steps in 2127.9 s": the kept candidate's steps, the 4 M-step run's time.
    meta = json.loads((POLICIES_DIR / "ppo_pwm.json").read_text())
    text = (CARDS / "ppo_pwm" / "README.md").read_text()
    selection = meta["selection"]
    assert f"{selection['trained_timesteps']:,} steps and the selection" in text
    assert f"{meta['training']['wall_time_s']:g} s, the {selection['chosen_steps']:,}-step candidate kept" in text
