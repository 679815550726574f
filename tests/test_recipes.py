"""Recipes (``agents/hyperparams/*.toml``) are checked when read: every key, value and size that
would otherwise fail (or fill the memory, or hang) at training is refused at once, in one line
naming the file, the key and the value; ``linefollow train`` refuses flags it would ignore."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import linefollow_agents.train as train_module
from linefollow_agents.observations import MAX_AGE_STEPS, MAX_STACK
from linefollow_agents.train_config import (
    ALGO_ARGS_SET_BY_RUN,
    HYPERPARAMS_DIR,
    MAX_N_ENVS,
    POLICIES_DIR,
    algo_arguments,
    load_config,
)
from linefollow_env.generator import MAX_BATCH_ROUTES
from linefollow_experiments.cli import USAGE_EXIT, main

HEADS = {
    "dqn": 'algo = "dqn"\naction_mode = "manoeuvre5"\ntotal_timesteps = 1000\n',
    "ppo": 'algo = "ppo"\naction_mode = "pwm"\ntotal_timesteps = 1000\n',
}


def recipe(tmp_path: Path, body: str, algo: str = "dqn", name: str = "bad") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(HEADS[algo] + body)
    return path


def refused(path: Path, *phrases: str) -> str:
    with pytest.raises(ValueError) as info:
        load_config(path)
    message = str(info.value)
    assert message.startswith(f"{path.name}: "), message
    assert "\n" not in message
    for phrase in phrases:
        assert phrase in message, (phrase, message)
    return message


@pytest.mark.parametrize(
    "path",
    sorted(HYPERPARAMS_DIR.glob("*.toml")) + sorted(POLICIES_DIR.glob("*.toml")),
    ids=lambda p: f"{p.parent.name}/{p.name}",
)
def test_every_shipped_recipe_still_loads(path):
    config = load_config(path)
    assert config.n_envs <= MAX_N_ENVS and config.observation.stack <= MAX_STACK


def test_n_envs_is_bounded_by_the_route_batch_limit(tmp_path):
    assert MAX_N_ENVS == MAX_BATCH_ROUTES
    refused(recipe(tmp_path, "n_envs = 1_000_000\n"), "n_envs=1000000", f"1..{MAX_BATCH_ROUTES}")
    assert (
        load_config(
            recipe(tmp_path, f"n_envs = {MAX_BATCH_ROUTES}\n[algo_kwargs]\nn_steps = 8\n", "ppo", "edge")
        ).n_envs
        == MAX_BATCH_ROUTES
    )


@pytest.mark.parametrize(
    ("body", "phrases"),
    [
        ("[observation]\nstack = 100000\n", ("observation.stack=100000", f"1..{MAX_STACK}")),
        ("[observation]\nstack = true\n", ("observation.stack=True", "integer")),
        ("[observation]\nage_max = 1_000_000_000\n", ("observation.age_max=1000000000", f"1..{MAX_AGE_STEPS}")),
        ('[observation]\nprevious = "yes"\n', ("observation.previous='yes'", "true or false")),
        ("[observation]\nstak = 2\n", ("['stak']", "stack")),
        ('observation = "stack"\n', ("observation='stack'", "[observation] table")),
    ],
)
def test_observation_sizes_and_switches_are_checked_with_the_field_named(tmp_path, body, phrases):
    refused(recipe(tmp_path, body), *phrases)


@pytest.mark.parametrize(
    ("body", "phrases"),
    [
        ("[episode]\nlateral_wait = 200.0\n", ("episode", "'lateral_wait'", "lateral_weight")),
        ("[episode]\nlateral_weight = nan\n", ("episode.lateral_weight=nan", "[0, 1e+06]")),
        ("[randomize]\nmotor_gain_spread = 5\n", ("randomize.motor_gain_spread=5", "[0, 1)")),
        ("[randomize]\nmotor_gain = 0.1\n", ("randomize", "'motor_gain'", "motor_gain_spread")),
        ("[routes]\ncorner_probabilty = 0.5\n", ("routes", "'corner_probabilty'", "corner_probability")),
        ("[routes]\ncorner_angle_deg = [60.0, 500.0]\n", ("corner_angle_deg", "500.0")),
        ("[shaping]\nlateral_abs_weight = nan\n", ("shaping.lateral_abs_weight=nan", "[0, 1e+06]")),
        ("route_seed_start = 2_000_000\n", ("route_seed_start=2000000", "[0, 1000000)")),
        ('policy = "CnnPolicyy"\n', ("policy='CnnPolicyy'", "MlpPolicy")),
    ],
)
def test_sections_are_checked_through_the_env_parameter_classes(tmp_path, body, phrases):
    refused(recipe(tmp_path, body), *phrases)


def test_a_curriculum_recipe_checks_its_routes_at_both_ends(tmp_path):
    body = "[curriculum]\ndifficulty = [0.0, 1.0]\n[routes]\ngap_length_m = 1e9\n"
    refused(recipe(tmp_path, body, "ppo"), "gap_length_m")


@pytest.mark.parametrize(
    ("algo", "body", "phrases"),
    [
        ("dqn", "[algo_kwargs]\nbogus_kw = 256\n", ("[algo_kwargs] bogus_kw is not a DQN argument", "buffer_size")),
        ("ppo", "[algo_kwargs]\nbuffer_size = 256\n", ("[algo_kwargs] buffer_size is not a PPO argument", "n_epochs")),
        ("ppo", "[algo_kwargs]\nseed = 3\n", ("[algo_kwargs] seed is set by", "top-level 'seed'")),
        ("dqn", '[algo_kwargs]\npolicy = "MlpPolicy"\n', ("[algo_kwargs] policy is set by",)),
        ("dqn", '[algo_kwargs]\ndevice = "cuda"\n', ("[algo_kwargs] device is set by",)),
        ("dqn", "[algo_kwargs]\nlearning_rate = nan\n", ("[algo_kwargs] learning_rate=nan", "finite")),
        ("ppo", "[algo_kwargs]\npolicy_kwargs = { log_std_init = -inf }\n", ("policy_kwargs.log_std_init=-inf",)),
        ("dqn", "[algo_kwargs]\nbuffer_size = 50_000_000_000\n", ("buffer_size=50000000000", "buffer_size <= ")),
        ("dqn", "[algo_kwargs]\nbuffer_size = 0\n", ("buffer_size=0", "integer >= 1")),
        ("ppo", "n_envs = 1000\n[algo_kwargs]\nn_steps = 1_000_000\n", ("n_steps=1000000 x n_envs=1000",)),
        (
            "dqn",
            "[algo_kwargs]\npolicy_kwargs = { net_arch = [100000, 100000] }\n",
            ("policy_kwargs.net_arch=[100000, 100000]", "weights"),
        ),
        ("dqn", '[algo_kwargs]\npolicy_kwargs = { net_arch = ["64"] }\n', ("net_arch=['64']", "layer widths")),
    ],
)
def test_algo_kwargs_are_checked_against_the_sb3_constructor(tmp_path, algo, body, phrases):
    refused(recipe(tmp_path, body, algo), *phrases)


def test_the_allowed_algo_kwargs_exclude_what_the_run_passes():
    import inspect

    from stable_baselines3 import DQN, PPO

    for algo, cls in (("ppo", PPO), ("dqn", DQN)):
        names = algo_arguments(algo)
        assert set(names) == set(inspect.signature(cls.__init__).parameters) - {"self", *ALGO_ARGS_SET_BY_RUN}
        assert {"learning_rate", "policy_kwargs"} <= set(names) and "seed" not in names


def test_wrong_algo_or_action_mode_names_the_file(tmp_path):
    path = tmp_path / "algo.toml"
    path.write_text('algo = "foo"\naction_mode = "pwm"\ntotal_timesteps = 10\n')
    refused(path, "algo='foo'", "['ppo', 'dqn']")
    path.write_text('algo = "dqn"\naction_mode = "pwm"\ntotal_timesteps = 10\n')
    refused(path, "action_mode='pwm'", "manoeuvre5")


@pytest.fixture
def no_training(monkeypatch, tmp_path):
    """``linefollow train`` with the training replaced: a run that got that far would fail the test."""

    def trained(*args, **kwargs):
        raise AssertionError("the command trained instead of refusing its arguments")

    monkeypatch.setattr(train_module, "train", trained)
    monkeypatch.chdir(tmp_path)


def one_line_refusal(argv: list[str], capsys) -> str:
    code = main(argv)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == USAGE_EXIT, (argv, captured.err)
    assert "Traceback" not in captured.err + captured.out
    assert len(lines) == 1 and lines[0].startswith("linefollow train: "), captured.err
    return lines[0]


@pytest.mark.parametrize(
    ("body", "phrases"),
    [
        ("n_envs = 1_000_000\n", ("n_envs=1000000",)),
        ("[observation]\nstack = 100000\n", ("observation.stack=100000",)),
        ("[episode]\nlateral_wait = 200.0\n", ("'lateral_wait'",)),
        ("[algo_kwargs]\nbogus_kw = 256\n", ("bogus_kw is not a DQN argument",)),
        ("[algo_kwargs]\nlearning_rate = nan\n", ("learning_rate=nan",)),
    ],
)
def test_train_refuses_a_bad_recipe_in_one_line(tmp_path, capsys, no_training, body, phrases):
    path = recipe(tmp_path, body)
    line = one_line_refusal(["train", str(path), "--out", str(tmp_path / "out"), "--no-progress"], capsys)
    assert "bad.toml" in line
    for phrase in phrases:
        assert phrase in line, line


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (
            ["dqn_manoeuvre5", "--algo", "ppo", "--action-mode", "pwm"],
            r"--algo ppo --action-mode pwm.*'dqn_manoeuvre5'",
        ),
        (["dqn_manoeuvre5", "--algo", "ppo"], r"--algo ppo .*'dqn_manoeuvre5'"),
        (["dqn_manoeuvre5", "--force"], r"--force only applies with --ship"),
        (["dqn_manoeuvre5", "--ship", "--out", "elsewhere"], r"--ship .*--out 'elsewhere'"),
    ],
)
def test_train_refuses_flags_it_would_ignore(capsys, no_training, argv, pattern):
    line = one_line_refusal(["train", *argv], capsys)
    assert re.search(pattern, line), line
