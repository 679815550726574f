"""What a training run and an evaluation promise: batch-independent metrics, exact step counts,
evaluable checkpoints, the full command line recorded, shipped files kept unless forced."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch

from linefollow_agents.evaluate import evaluate_routes, greedy_network, load_policy, resolve_policy
from linefollow_agents.train import rounded_timesteps, sha256_of, train
from linefollow_agents.train_config import POLICIES_DIR, TrainConfig
from linefollow_experiments import evaluate_command as evaluate_cli
from linefollow_experiments import train_command as train_cli
from linefollow_experiments.cli import main as cli_main

#: A recipe small enough for a test (PPO: 4 envs x 64 steps = 256 timesteps per rollout).
TINY_TOML = """
algo = "ppo"
action_mode = "pwm"
total_timesteps = 256
n_envs = 4
[observation]
stack = 2
last_action = true
wheel_speeds = true
[algo_kwargs]
n_steps = 64
batch_size = 128
n_epochs = 1
policy_kwargs = { net_arch = [8, 8] }
"""


def tiny_config(algo: str = "ppo") -> TrainConfig:
    if algo == "ppo":
        kwargs = {"n_steps": 64, "batch_size": 128, "n_epochs": 1, "policy_kwargs": {"net_arch": [8, 8]}}
        return TrainConfig(
            name="tiny_ppo", algo="ppo", action_mode="pwm", total_timesteps=256, n_envs=4, algo_kwargs=kwargs
        )
    kwargs = {
        "learning_starts": 100,
        "buffer_size": 2000,
        "batch_size": 32,
        "train_freq": 3,
        "policy_kwargs": {"net_arch": [8, 8]},
    }
    return TrainConfig(
        name="tiny_dqn", algo="dqn", action_mode="manoeuvre5", total_timesteps=256, n_envs=4, algo_kwargs=kwargs
    )


# ---------------------------------------------------------------------- evaluation
@pytest.mark.parametrize("name", ["ppo_pwm", "dqn_manoeuvre5"])
def test_a_routes_metrics_do_not_depend_on_the_routes_beside_it(name):
    """The issue's case: ppo_pwm on Route-3 alone and beside other routes (batched network calls
    used to give heading MSE 0.009274 alone and 0.008944 beside Routes 1, 2, 4)."""
    policy = resolve_policy(name)
    alone = evaluate_routes(policy, ["route3"])[0]
    beside = evaluate_routes(resolve_policy(name), ["route1", "route3", "random:1000000", "route2"])[1]
    assert beside["route"] == alone["route"] == "route3"
    assert beside == alone  # every metric, exactly


def test_the_fast_gaussian_actor_equals_sb3s_own_greedy_action():
    policy = load_policy(POLICIES_DIR / "ppo_pwm.zip", shipped_only=True).model.policy
    rows = torch.as_tensor(np.random.default_rng(0).uniform(-1, 2, size=(64, 45)).astype(np.float32))
    network = greedy_network(policy)
    with torch.inference_mode():
        for k in range(len(rows)):
            assert torch.equal(network(rows[k : k + 1]), policy._predict(rows[k : k + 1], deterministic=True))


# ---------------------------------------------------------------------- training
@pytest.mark.parametrize(("algo", "requested", "expected"), [("ppo", 300, 512), ("ppo", 256, 256), ("dqn", 301, 312)])
def test_timesteps_are_rounded_up_to_whole_rollouts_and_trained_exactly(tmp_path, capsys, algo, requested, expected):
    """PPO collects 64 steps x 4 envs = 256 per rollout; the DQN 3 (train_freq) x 4 = 12 per round."""
    config = tiny_config(algo)
    assert rounded_timesteps(config, requested) == expected
    result = train(config, tmp_path, total_timesteps=requested, progress=True)
    assert result.model.num_timesteps == expected
    training = result.metadata["training"]
    assert (training["requested_timesteps"], training["timesteps"]) == (requested, expected)
    bar = capsys.readouterr().err.strip().splitlines()[-1]
    assert "100%" in bar and f"{expected}/{expected}" in bar.replace(".0", ""), bar


@pytest.mark.parametrize("bad", [0, -5, 2.5, True, 10**10 + 1, 10**20])
def test_bad_timesteps_are_refused(bad):
    with pytest.raises(ValueError, match="total_timesteps"):
        rounded_timesteps(tiny_config(), bad)


def test_checkpoints_carry_metadata_and_evaluate(tmp_path, capsys):
    result = train(tiny_config(), tmp_path, total_timesteps=768, checkpoint_every=256, progress=False)
    checkpoints = sorted((tmp_path / "checkpoints").glob("*.zip"))
    assert [p.name for p in checkpoints] == [f"tiny_ppo_{n}_steps.zip" for n in (256, 512, 768)]
    for path in checkpoints:
        meta = json.loads(path.with_suffix(".json").read_text())
        assert meta["sha256"] == sha256_of(path) and meta["checkpoint_of"] == "tiny_ppo"
        assert meta["training"]["timesteps"] == int(path.stem.split("_")[-2])
    assert result.metadata["training"]["timesteps"] == 768
    # Our own checkpoint, but a model file outside the shipped folder: it needs --trust.
    assert cli_main(["evaluate", "--policy", str(checkpoints[0]), "--route", "random:1000000", "--json"]) == 2
    assert "--trust" in capsys.readouterr().err
    code = evaluate_cli.main(["--policy", str(checkpoints[0]), "--trust", "--route", "random:1000000", "--json"])
    row = json.loads(capsys.readouterr().out)
    assert code == (0 if row["completed"] else 1)
    assert row["policy"] == "tiny_ppo_256_steps" and row["route"] == "random:1000000" and row["steps"] > 0


def test_the_cli_records_its_full_command_line(tmp_path, capsys):
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY_TOML)
    argv = [
        str(recipe),
        "--out",
        str(tmp_path / "out"),
        "--timesteps",
        "200",
        "--seed",
        "3",
        "--no-progress",
        "--no-eval",
        "--checkpoint-every",
        "256",
    ]
    assert train_cli.main(argv) == 0
    meta = json.loads((tmp_path / "out" / "tiny.json").read_text())
    assert meta["training"]["command"] == shlex.join(["linefollow", "train", *argv])
    assert meta["training"]["timesteps"] == 256 and meta["config"]["seed"] == 3
    capsys.readouterr()


def _stand_in_policies(tmp_path, monkeypatch):
    """A policies folder holding an older ``tiny.zip``, in place of the real one; and the tiny recipe."""
    import linefollow_agents.train_config as train_config

    folder = tmp_path / "policies"
    folder.mkdir()
    (folder / "tiny.zip").write_bytes(b"an older model")
    monkeypatch.setattr(train_config, "POLICIES_DIR", folder)
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY_TOML)
    return folder, recipe


def test_ship_refuses_to_overwrite_a_shipped_policy_without_force(tmp_path, monkeypatch, capsys):
    shipped = POLICIES_DIR / "ppo_pwm.zip"
    before = sha256_of(shipped)
    assert cli_main(["train", "ppo_pwm", "--ship", "--timesteps", "256", "--no-progress", "--no-eval"]) == 2
    err = capsys.readouterr().err
    assert "--force" in err and "ppo_pwm.zip" in err and len(err.strip().splitlines()) == 1
    assert sha256_of(shipped) == before
    # With --force it overwrites: shown on a stand-in policies folder, never the real one.
    folder, recipe = _stand_in_policies(tmp_path, monkeypatch)
    assert cli_main(["train", str(recipe), "--ship", "--no-progress", "--no-eval"]) == 2
    assert (folder / "tiny.zip").read_bytes() == b"an older model"
    assert train_cli.main([str(recipe), "--ship", "--force", "--no-progress", "--no-eval"]) == 0
    assert load_policy(folder / "tiny.zip", trust=True).metadata["training"]["timesteps"] == 256
    assert (folder / "tiny.toml").read_text() == TINY_TOML
    assert sha256_of(shipped) == before


def test_training_keeps_torch_on_its_threads_once_the_kernel_starts_numbas(tmp_path):
    # A fresh process: numba's OpenMP threads start with the env's first kernel call, and they set
    # the process's OpenMP thread count to all cores, which torch shares (2x-10x slower updates).
    script = f"""
import torch
from linefollow_agents.train import train
from linefollow_agents.train_config import TrainConfig
config = TrainConfig(name="t", algo="ppo", action_mode="steer", total_timesteps=128, n_envs=2,
                     algo_kwargs={{"n_steps": 64, "batch_size": 64, "n_epochs": 1}})
train(config, {str(tmp_path)!r}, progress=False, threads=1)
print(torch.get_num_threads())
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "1"


def test_a_scenario_files_robot_drives_its_route_in_evaluation(tmp_path):
    # A file's <robot> is the robot gym.make drives on it: evaluation must drive the same, beside
    # routes of the shipped robot in the same call, unless a robot is given for all.
    import gymnasium as gym

    from linefollow_agents.manoeuvre import ManoeuvreController
    from linefollow_agents.rollout import rollout
    from linefollow_env import default_robot

    slow = tmp_path / "slow.xml"
    slow.write_text(
        '<scenario name="slow" format_version="2"><route><start x_m="0" y_m="0" heading_deg="90"/>'
        '<straight length_m="20"/></route><robot name="slow"><manoeuvres cruise_duty="0.3"/></robot></scenario>'
    )
    policy = resolve_policy("manoeuvre5")
    rows = evaluate_routes(policy, [str(slow), "route1"])
    env = gym.make("LineFollowManoeuvre5-v0", route=str(slow))
    reference = rollout(env, ManoeuvreController(5), seed=0)
    assert rows[0]["time_s"] == reference.metrics["time_s"] and rows[0]["steps"] == reference.metrics["steps"]
    assert rows[1] == evaluate_routes(policy, ["route1"])[0]
    shipped = evaluate_routes(policy, [str(slow)], default_robot())[0]
    assert shipped["time_s"] < 0.7 * rows[0]["time_s"], "the shipped robot is faster: given for all, it drives"


def test_the_cli_timesteps_range_is_the_recipes():
    from linefollow_agents.train_config import MAX_TIMESTEPS
    from linefollow_experiments.train_command import TIMESTEPS_RANGE

    assert TIMESTEPS_RANGE == (1, MAX_TIMESTEPS)


def test_out_into_the_policies_folder_takes_ship(tmp_path, monkeypatch, capsys):
    # --out agents/policies without --ship once replaced a shipped model with no word (and no --force).
    folder, recipe = _stand_in_policies(tmp_path, monkeypatch)
    for out in (str(folder), str(folder) + "/", str(tmp_path / "." / "policies")):
        assert cli_main(["train", str(recipe), "--out", out, "--no-progress", "--no-eval"]) == 2
        err = capsys.readouterr().err
        assert "shipped policies' folder" in err and "--ship" in err and len(err.strip().splitlines()) == 1, err
    assert (folder / "tiny.zip").read_bytes() == b"an older model"
