"""Training and evaluation commands: smoke runs of PPO and DQN, repeatability, features, CLI, trust."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch

from linefollow_agents.evaluate import (
    HandCodedPolicy,
    UntrustedModelError,
    evaluate_routes,
    load_policy,
    resolve_route,
)
from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_agents.observations import FeatureBuilder, FeatureObservation, FeatureVecEnv, ObservationConfig
from linefollow_agents.rollout import rollout
from linefollow_agents.train import train
from linefollow_agents.train_config import (
    ALGO_ACTION_MODES,
    HELDOUT_SEED_START,
    HYPERPARAMS_DIR,
    TrainConfig,
    load_config,
)
from linefollow_agents.training_env import RandomRouteVecEnv
from linefollow_env.env import LineFollowEnv
from linefollow_env.jsonio import loads_strict
from linefollow_env.parameters import default_robot
from linefollow_experiments import evaluate_command as evaluate_cli
from linefollow_experiments import train_command as train_cli
from linefollow_experiments.cli import CliError
from linefollow_experiments.cli import main as cli_main

FULL = ObservationConfig(stack=3, previous=True, age=True, last_action=True, wheel_speeds=True)


def tiny(
    algo: str, action_mode: str, observation: ObservationConfig = FULL, action_repeat: int = 1, **algo_kwargs
) -> TrainConfig:
    """A config small enough for a test: few envs, small nets, short rollouts."""
    kwargs = {
        "ppo": {"n_steps": 64, "batch_size": 128, "n_epochs": 2},
        "dqn": {"learning_starts": 200, "buffer_size": 5000, "batch_size": 32, "train_freq": 1},
    }[algo]
    kwargs = {**kwargs, "policy_kwargs": {"net_arch": [16, 16]}, **algo_kwargs}
    return TrainConfig(
        name=f"{algo}_{action_mode}_test",
        algo=algo,
        action_mode=action_mode,
        total_timesteps=2048,
        n_envs=4,
        action_repeat=action_repeat,
        observation=observation,
        episode={"lateral_weight": 20.0},
        shaping={"lateral_abs_weight": 1.0},
        randomize={"start_heading_rad": 0.8},
        routes={"corner_probability": 0.5},
        algo_kwargs=kwargs,
    )


def test_every_algo_and_action_mode_has_a_hyperparameter_file():
    files = {p.stem for p in HYPERPARAMS_DIR.glob("*.toml")}
    for algo, modes in ALGO_ACTION_MODES.items():
        for mode in modes:
            assert f"{algo}_{mode}" in files
            config = load_config(f"{algo}_{mode}")
            assert (config.algo, config.action_mode) == (algo, mode)
            assert config.route_seed_start < HELDOUT_SEED_START


@pytest.mark.parametrize(("algo", "action_mode", "repeat"), [("ppo", "pwm", 1), ("dqn", "manoeuvre5", 3)])
def test_short_training_run_saves_a_model_that_evaluates(tmp_path, algo, action_mode, repeat):
    result = train(tiny(algo, action_mode, action_repeat=repeat), tmp_path, progress=False)
    meta = json.loads(result.metadata_path.read_text())
    assert meta["training"]["timesteps"] >= 2048
    assert meta["observation"]["size"] == FULL.size(action_mode)
    assert meta["training"]["route_seeds"][1] < HELDOUT_SEED_START
    assert meta["training"]["env_steps"] == meta["training"]["timesteps"] * repeat
    policy = load_policy(result.model_path, trust=True)
    assert policy.action_repeat == repeat
    route = resolve_route("random:1000000")
    metrics = evaluate_routes(policy, [route])[0]
    for key in (
        "lateral_rmse_m",
        "heading_mse_rad2",
        "max_abs_lateral_m",
        "completed",
        "time_s",
        "rms_wheel_speed_difference_m_s",
    ):
        assert key in metrics


@pytest.mark.parametrize("name", ["ppo_pwm", "dqn_manoeuvre5"])
def test_shipped_hyperparameter_files_train_as_written(tmp_path, name):
    """The shipped policies' own files (n-step DQN, capped progress, their features), briefly."""
    config = load_config(name)
    if config.algo == "dqn":  # start learning within the short run; everything else as in the file
        config.algo_kwargs = {**config.algo_kwargs, "learning_starts": 256, "buffer_size": 10_000}
    if config.selection is not None:  # the selection runs as written, on 2 of its validation routes (40: ~2 min)
        config.selection = replace(config.selection, routes=2)
    result = train(config, tmp_path, total_timesteps=config.n_envs * 256, progress=False)
    meta = json.loads(result.metadata_path.read_text())
    assert meta["config"]["episode"] == config.episode and meta["config"]["shaping"] == config.shaping
    assert meta["observation"]["size"] == config.observation.size(config.action_mode)
    assert result.model.num_timesteps >= config.n_envs * 256
    if config.algo == "dqn":
        assert result.model.n_steps == config.algo_kwargs.get("n_steps", 1)
        assert result.model._n_updates > 0


def _params(model) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in model.policy.parameters()]


@pytest.mark.parametrize("algo", ["ppo", "dqn"])
def test_same_seed_gives_the_same_model(tmp_path, algo):
    mode = "pwm" if algo == "ppo" else "manoeuvre3"
    first = train(tiny(algo, mode), tmp_path / "a", total_timesteps=1024, progress=False)
    second = train(tiny(algo, mode), tmp_path / "b", total_timesteps=1024, progress=False)
    other = train(tiny(algo, mode), tmp_path / "c", total_timesteps=1024, seed=1, progress=False)
    for a, b in zip(_params(first.model), _params(second.model), strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, c) for a, c in zip(_params(first.model), _params(other.model), strict=True))
    assert torch.get_num_threads() == 1


def test_training_routes_are_generated_never_paper_or_heldout():
    env = RandomRouteVecEnv(3, action_mode="manoeuvre5")
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(3000):
        env.step(rng.integers(0, 11, size=3))
    names = [s.name for s in env.venv.scenarios]
    assert all(name.startswith("random:") and int(name.split(":")[1]) < HELDOUT_SEED_START for name in names)
    assert env.routes_used > 3  # random actions leave the route: new episodes got new routes


def test_a_curriculum_generates_route_k_at_its_difficulty():
    """[curriculum] difficulty = [0, 1] over 4 routes: the run's routes 0..5 are the generated routes of
    their seeds under competition(0, 0.25, 0.5, 0.75, 1, 1), the [routes] fields over each."""
    from dataclasses import replace

    from linefollow_agents.training_env import generated_route
    from linefollow_env.generator import RouteGeneratorConfig

    data = {"name": "c", "algo": "ppo", "action_mode": "pwm", "total_timesteps": 1, "route_seed_start": 10}
    data |= {"routes": {"corner_probability": 0.5}, "curriculum": {"difficulty": [0.0, 1.0], "routes": 4}}
    config = TrainConfig.from_dict(data)
    env = RandomRouteVecEnv(2, config.route_config_of, config.route_seed_start, action_mode="pwm")
    drawn = [env.venv.scenarios[0], env.venv.scenarios[1]] + [env._new_route() for _ in range(4)]
    for k, (scenario, d) in enumerate(zip(drawn, (0.0, 0.25, 0.5, 0.75, 1.0, 1.0), strict=True)):
        expected = replace(RouteGeneratorConfig.competition(d), corner_probability=0.5)
        assert config.route_config_of(k) == expected
        assert scenario.route_spec == generated_route(10 + k, expected).route_spec, k
    assert drawn[0].route_spec != generated_route(10, RouteGeneratorConfig.competition(1.0)).route_spec
    assert config.generator_config == config.route_config_of(4)  # the last routes' config
    assert TrainConfig.from_dict(config.to_dict()).curriculum == config.curriculum


@pytest.mark.parametrize(
    ("curriculum", "message"),
    [
        ({"difficulty": [0.0, 1.5]}, "difficulty=[0.0, 1.5] is invalid"),
        ({"difficulty": [0.5]}, "expected [start, end]"),
        ({"routes": 0}, "routes=0 is invalid"),
        ({"route": 5}, "unknown [curriculum] key(s) ['route']"),
    ],
)
def test_a_bad_curriculum_names_the_value(curriculum, message):
    data = {"name": "c", "algo": "ppo", "action_mode": "pwm", "total_timesteps": 1, "curriculum": curriculum}
    with pytest.raises(ValueError, match=re.escape(message)):
        TrainConfig.from_dict(data, source="c.toml")


def test_feature_vec_env_matches_the_single_env_wrapper():
    """Batch features (training) == single-env features (a robot's loop), terminal observations too."""
    from linefollow_agents.sb3 import LineFollowSB3VecEnv

    kwargs = {"route": "route3", "action_mode": "manoeuvre5", "observation_mode": "reading+speeds"}
    vec = FeatureVecEnv(LineFollowSB3VecEnv(1, **kwargs), FULL, "manoeuvre5")
    single = FeatureObservation(LineFollowEnv(**kwargs), FULL)
    vec.seed(0)
    np.testing.assert_array_equal(vec.reset()[0], single.reset(seed=0)[0])
    rng = np.random.default_rng(0)
    ended = False
    for _ in range(400):
        action = int(rng.integers(0, 11))
        obs, _, done, infos = vec.step(np.array([action]))
        features, *_ = single.step(action)
        if done[0]:
            np.testing.assert_array_equal(infos[0]["terminal_observation"], features)
            ended = True
            break
        np.testing.assert_array_equal(obs[0], features)
    assert ended


def test_feature_builder_layout():
    builder = FeatureBuilder(FULL, "manoeuvre5", 1)
    bits = np.zeros((1, 8), dtype=np.int8)
    bits[0, 3:5] = 1
    cruise = default_robot().cruise_speed_m_s
    obs = {"reading": bits, "wheel_speeds": np.full((1, 2), cruise, dtype=np.float32)}
    f = builder.reset(obs)
    assert f.shape == (1, FULL.size("manoeuvre5")) == (1, 3 * 8 + 8 + 1 + 11 + 2)
    assert f[0, 24 + 8 + 1 + 5] == 1.0  # the start command: straight (index 5)
    np.testing.assert_allclose(f[0, -2:], 1.0, rtol=1e-6)  # speeds / cruise
    assert ObservationConfig().reading_only and not FULL.reading_only


def test_edge_feature_remembers_the_last_outermost_sighting_and_its_age():
    """``edge``: (side, min(steps since, age_max) / age_max) of the last reading that lit one outermost
    sensor alone; both outermost sensors lit (a crossing) is no sighting; none yet: (0, 1)."""
    config = ObservationConfig(edge=True, age_max=4)
    builder = FeatureBuilder(config, "manoeuvre5", 2)
    assert config.size("manoeuvre5") == 8 + 2

    def bits(*readings: str) -> np.ndarray:
        return np.array([[int(c) for c in r] for r in readings], dtype=np.int8)

    f = builder.reset(bits("00011000", "00000011"))
    np.testing.assert_array_equal(f[:, -2:], [[0.0, 1.0], [1.0, 0.0]])
    seen = [("00000000", "10000001"), ("11000000", "00011000"), ("00011000", "00000000"), ("00000000", "00000000")]
    expected = [
        [[0.0, 1.0], [1.0, 0.25]],
        [[-1.0, 0.0], [1.0, 0.5]],
        [[-1.0, 0.25], [1.0, 0.75]],
        [[-1.0, 0.5], [1.0, 1.0]],
    ]
    for (left, right), want in zip(seen, expected, strict=True):
        f = builder.step(np.array([5, 5]), bits(left, right))
        np.testing.assert_array_equal(f[:, -2:], want)
    builder.reset(bits("00000000", "00000000"), np.array([0]))
    np.testing.assert_array_equal(builder.features()[:, -2:], [[0.0, 1.0], [1.0, 1.0]])


def test_hand_coded_evaluation_equals_rollout():
    env = LineFollowEnv(route="route3", action_mode="manoeuvre5")
    expected = rollout(env, ManoeuvreController(5)).metrics
    got = evaluate_routes(HandCodedPolicy(5), ["route3"])[0]
    assert {k: got[k] for k in expected} == expected


def test_evaluate_cli_prints_one_json_object(capsys):
    assert evaluate_cli.main(["--policy", "manoeuvre3", "--route", "random:1000001", "--json"]) == 0
    row = loads_strict(capsys.readouterr().out)
    assert row["policy"] == "manoeuvre3" and row["route"] == "random:1000001" and row["completed"]
    with pytest.raises(CliError, match="no_such_policy"):
        evaluate_cli.main(["--policy", "no_such_policy.zip", "--json"])
    assert cli_main(["evaluate", "--policy", "no_such_policy.zip", "--json"]) == 2


def test_cli_help(capsys):
    for main in (train_cli.main, evaluate_cli.main):
        with pytest.raises(SystemExit) as exit_info:
            main(["--help"])
        assert exit_info.value.code == 0
    assert "--tensorboard" in capsys.readouterr().out


def test_untrusted_model_files_are_refused(tmp_path):
    result = train(tiny("ppo", "manoeuvre3"), tmp_path, total_timesteps=256, progress=False)
    with pytest.raises(UntrustedModelError, match="not a shipped policy"):
        load_policy(result.model_path, shipped_only=True)
    with pytest.raises(UntrustedModelError, match="--trust"):
        load_policy(result.model_path)  # our own fresh file, but nothing says so: not trusted
    with pytest.raises(UntrustedModelError, match="not a shipped policy"):
        load_policy(result.model_path, shipped_only=True, trust=True)
    data = result.model_path.read_bytes()
    result.model_path.write_bytes(data + b"\0")
    with pytest.raises(UntrustedModelError, match="SHA-256"):
        load_policy(result.model_path, trust=True)


def test_steer_rate_shaping_charges_each_change_of_the_turn_once():
    """The shaped reward is the env's minus w (change of duty difference / cruise duty)^2, from the actions alone."""
    robot = default_robot()
    cruise, hardest = robot.manoeuvres.cruise_duty, robot.manoeuvres.deltas(5)[-1]
    plain = RandomRouteVecEnv(2, route_seed_start=3, action_mode="steer")
    shaped = RandomRouteVecEnv(2, route_seed_start=3, action_mode="steer", steer_rate_weight=4.0)
    plain.seed(0)
    shaped.seed(0)
    plain.reset()
    shaped.reset()
    steering = [(0.0, 0.0), (0.5, -0.2), (0.5, -0.2), (-0.5, 0.3), (0.0, 0.3)]
    previous = np.zeros(2)
    for step in steering:
        actions = np.array(step, dtype=np.float32).reshape(2, 1)
        r_plain = plain.step(actions)[1]
        r_shaped = shaped.step(actions)[1]
        now = np.asarray(step, dtype=np.float32).astype(np.float64)
        expected = 4.0 * ((2 * hardest * (now - previous)) / cruise) ** 2
        np.testing.assert_allclose(r_plain - r_shaped, expected, rtol=1e-5, atol=1e-6)
        previous = now
    assert (r_plain - r_shaped)[0] > 0.5  # the last step changed env 0's turn: it was charged


@pytest.mark.parametrize("seed", [-1, 2**32, 2**40, True, 1.5])
def test_a_recipe_seed_sb3_cannot_take_is_refused(seed):
    # SB3 seeds numpy's legacy generator (32-bit unsigned): a larger seed failed inside numpy at training.
    data = {"name": "c", "algo": "ppo", "action_mode": "pwm", "total_timesteps": 1, "seed": seed}
    with pytest.raises(ValueError, match=re.escape(f"seed={seed!r} is invalid: expected an integer 0..4294967295")):
        TrainConfig.from_dict(data, source="c.toml")


def test_the_cli_seed_range_is_the_recipes():
    from linefollow_agents.train_config import MAX_SEED
    from linefollow_experiments.train_command import SEED_RANGE

    assert (
        SEED_RANGE == (0, MAX_SEED)
        and TrainConfig.from_dict(
            {"name": "c", "algo": "ppo", "action_mode": "pwm", "total_timesteps": 1, "seed": MAX_SEED}, source="c.toml"
        ).seed
        == MAX_SEED
    )


@pytest.mark.parametrize(
    ("algo", "kwargs", "message"),
    [
        # Each was a traceback inside SB3 or torch at the run's start (or, gamma = 2, NaN weights).
        ("ppo", {"learning_rate": "fast"}, "learning_rate='fast' is invalid: expected a real number in (0, inf]"),
        ("ppo", {"learning_rate": -0.001}, "learning_rate=-0.001 is invalid: expected a real number in (0, inf]"),
        ("ppo", {"gamma": 2.0}, "gamma=2.0 is invalid: expected a real number in [0, 1]"),
        ("ppo", {"gae_lambda": -1}, "gae_lambda=-1 is invalid: expected a real number in [0, 1]"),
        ("ppo", {"batch_size": 1}, "batch_size=1 is invalid: expected an integer in [2, inf]"),
        ("ppo", {"n_epochs": 0}, "n_epochs=0 is invalid: expected an integer in [1, inf]"),
        ("ppo", {"normalize_advantage": 1}, "normalize_advantage=1 is invalid: expected true or false"),
        ("ppo", {"policy_kwargs": {"activation_fn": "relu"}}, "takes a Python class (default Tanh)"),
        ("ppo", {"policy_kwargs": {"foo": 1}}, "policy_kwargs.foo is not an argument of ActorCriticPolicy"),
        ("ppo", {"policy_kwargs": {"log_std_init": "x"}}, "log_std_init='x' is invalid: expected a number"),
        ("ppo", {"policy_kwargs": {"optimizer_kwargs": {"bogus": 1}}}, "['bogus']: not arguments of Adam"),
        ("dqn", {"train_freq": 0}, "train_freq=0 is invalid"),
        ("dqn", {"train_freq": "x"}, "train_freq='x' is invalid"),
        ("dqn", {"batch_size": 0}, "batch_size=0 is invalid: expected an integer in [1, inf]"),
        ("dqn", {"exploration_final_eps": 1.5}, "exploration_final_eps=1.5 is invalid"),
    ],
)
def test_sb3_argument_values_are_checked_in_the_recipe(algo, kwargs, message):
    mode = "pwm" if algo == "ppo" else "manoeuvre5"
    data = {"name": "c", "algo": algo, "action_mode": mode, "total_timesteps": 1, "algo_kwargs": kwargs}
    with pytest.raises(ValueError, match=re.escape(message)):
        TrainConfig.from_dict(data, source="c.toml")
    # A value in range is taken as it is.
    assert TrainConfig.from_dict({**data, "algo_kwargs": {"gamma": 0.95}}, source="c.toml").algo_kwargs == {
        "gamma": 0.95
    }


def test_a_file_that_is_not_toml_is_named_as_such(tmp_path):
    text = tmp_path / "recipe.txt"
    text.write_text("algo = 'ppo'\n")
    with pytest.raises(FileNotFoundError, match=r"recipe.txt' is not a hyper-parameter file \(a .toml file\)"):
        load_config(text)
