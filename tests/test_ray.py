"""Sweeps, resume, a failing trial, mass evaluation and RLlib on a local Ray with 2 CPUs.

One Ray instance for the module (``ray.init(num_cpus=2)``, shut down at the end). The sweeps
train the DQN recipe for 3000 steps: short enough for a test, long enough that every trial
runs the real training and evaluation (its numbers are compared with the same run in this
process). Skipped only where Ray cannot be installed.
"""

from __future__ import annotations

import json
import os
import signal
from dataclasses import replace

import pytest

ray = pytest.importorskip("ray", reason="Ray is not installed (the [sweep] extra: pip install -e '.[sweep]')")
pytest.importorskip("stable_baselines3", reason="needs the [train] extra")

from ray import tune  # noqa: E402

from linefollow_agents.evaluate import evaluate_heldout, load_policy, resolve_policy  # noqa: E402
from linefollow_agents.sweep import format_table, run_sweep, trial_metrics  # noqa: E402
from linefollow_agents.sweep_config import parse_sweep, trial_config  # noqa: E402
from linefollow_agents.train import sha256_of, train  # noqa: E402
from linefollow_agents.train_config import HELDOUT_SEEDS  # noqa: E402

TIMESTEPS = 3200  # a multiple of the recipe's 16 envs: SB3 counts whole vector steps
GOOD_RATES = [2.5e-4, 5e-4]
#: A learning rate the trial refuses when it builds its config. The sweep file's check refuses it before
#: Ray starts, so the sweep is built past that check: a stand-in for a failure only a trial can see.
BAD_RATE = -1.0


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield
    ray.shutdown()


def _sweep(rates, name, cpus=1):
    return parse_sweep(
        {
            "name": name,
            "recipe": "dqn_manoeuvre5",
            "timesteps": TIMESTEPS,
            "heldout": 2,
            "vary": {"algo_kwargs.learning_rate": rates, "algo_kwargs.learning_starts": [1000]},
            "resources": {"cpus": cpus},
        },
        source=name,
    )


@pytest.fixture(scope="module")
def sweep_with_a_failure(local_ray, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweeps")
    good = _sweep(GOOD_RATES, "with_failure")
    sweep = replace(good, vary={**good.vary, "algo_kwargs.learning_rate": [*GOOD_RATES, BAD_RATE]})
    return run_sweep(sweep, out), out


def test_sweep_runs_every_trial_and_reports_the_projects_evaluation(sweep_with_a_failure, tmp_path):
    outcome, _ = sweep_with_a_failure
    ok = [r for r in outcome.rows if r["status"] == "ok"]
    assert [r["algo_kwargs.learning_rate"] for r in outcome.rows] == sorted([*GOOD_RATES, BAD_RATE])
    assert [r["algo_kwargs.learning_rate"] for r in ok] == GOOD_RATES
    # The trial's numbers are those of the same training and evaluation in this process.
    config = trial_config(
        _sweep(GOOD_RATES, "x").recipe_config,
        {"algo_kwargs.learning_rate": GOOD_RATES[0], "algo_kwargs.learning_starts": 1000},
        TIMESTEPS,
    )
    result = train(config, tmp_path, progress=False, threads=1)
    metrics, _ = trial_metrics(load_policy(result.model_path, trust=True), 2)
    for key, value in metrics.items():
        assert ok[0][key] == value, key
    assert ok[0]["lateral_rmse_ratio_mean"] == pytest.approx(
        sum(ok[0][f"lateral_rmse_ratio_route{i}"] for i in range(1, 5)) / 4, rel=1e-12
    )
    assert ok[0] != ok[1]  # the learning rate changed what was learned
    # Rows, best model and metadata on disk.
    out_dir = outcome.out_dir
    rows = json.loads((out_dir / "trials.json").read_text())["rows"]
    assert rows == outcome.rows and len((out_dir / "trials.csv").read_text().splitlines()) == 1 + 3
    best = min(ok, key=lambda r: r["lateral_rmse_ratio_mean"])
    assert outcome.best == best
    meta = json.loads((out_dir / "best" / "dqn_manoeuvre5.json").read_text())
    assert meta["sweep"]["params"]["algo_kwargs.learning_rate"] == best["algo_kwargs.learning_rate"]
    assert meta["sha256"] == sha256_of(out_dir / "best" / "dqn_manoeuvre5.zip")
    assert meta["training"]["timesteps"] == TIMESTEPS and len(meta["paper_routes"]) == 4
    table = format_table(outcome)
    assert "failed: ValueError:" in table and f"trial {best['trial']}" in table


def test_a_failing_trial_is_reported_and_the_sweep_goes_on(sweep_with_a_failure):
    outcome, _ = sweep_with_a_failure
    (failed,) = outcome.failed
    assert failed["algo_kwargs.learning_rate"] == BAD_RATE and "learning_rate=-1.0 is invalid" in failed["error"]
    assert failed["lateral_rmse_ratio_mean"] is None
    assert sum(r["status"] == "ok" for r in outcome.rows) == 2 and not outcome.interrupted


def test_figures_of_a_sweep(sweep_with_a_failure):

    from linefollow_experiments.sweep_command import draw_figure, pareto_front

    outcome, _ = sweep_with_a_failure
    for figure in ("seeds", "pareto"):
        path = draw_figure(outcome.rows, replace(outcome.sweep, figure=figure), outcome.out_dir)
        assert path.name == f"{figure}.png" and path.stat().st_size > 10_000
    # (1, 3) is beaten by (1, 2); (2, 2) by (1, 2); the front is sorted by x.
    assert pareto_front([(1.0, 3.0), (1.0, 2.0), (2.0, 1.0), (2.0, 2.0), (0.5, 4.0)]) == [4, 1, 2]


class InterruptAfterFirstTrial(tune.Callback):
    """Ctrl-C as a user would press it, once the first trial has finished."""

    def on_trial_complete(self, iteration, trials, trial, **info):
        os.kill(os.getpid(), signal.SIGINT)


def test_interrupted_sweep_resumes_without_redoing_finished_trials(sweep_with_a_failure, capsys):
    first, out = sweep_with_a_failure
    # Two CPUs a trial: one trial at a time, so the second has not finished when Ctrl-C comes.
    sweep = _sweep(GOOD_RATES, "resumed", cpus=2)
    interrupted = run_sweep(sweep, out, callbacks=[InterruptAfterFirstTrial()])
    assert interrupted.interrupted
    done = [r for r in interrupted.rows if r["status"] == "ok"]
    assert len(done) == 1
    # The unfinished trial keeps its row's parameters and number (they once came out blank, sorted first).
    assert sorted(r["algo_kwargs.learning_rate"] for r in interrupted.rows) == sorted(GOOD_RATES)
    numbers = {r["algo_kwargs.learning_rate"]: r["trial"] for r in interrupted.rows}
    started = {t["algo_kwargs.learning_rate"]: t["started_unix"] for t in interrupted.timing}
    capsys.readouterr()
    resumed = run_sweep(sweep, out, resume=True)  # Tune restores the run's own callbacks (printing to stdout)
    assert not resumed.interrupted and [r["status"] for r in resumed.rows] == ["ok", "ok"]
    assert {r["algo_kwargs.learning_rate"]: r["trial"] for r in resumed.rows} == numbers
    printed = capsys.readouterr().out
    assert "[2/2] done" in printed and "[1/2]" not in printed, printed  # the count goes on from the kept trial
    again = {t["algo_kwargs.learning_rate"]: t["started_unix"] for t in resumed.timing}
    finished_rate = done[0]["algo_kwargs.learning_rate"]
    assert again[finished_rate] == started[finished_rate]  # kept, not run again
    # Same trials, same numbers as in the uninterrupted sweep (repeatable: rows depend on parameters only).
    same = {r["algo_kwargs.learning_rate"]: r for r in first.rows if r["status"] == "ok"}
    for row in resumed.rows:
        reference = same[row["algo_kwargs.learning_rate"]]
        assert {k: v for k, v in row.items() if k != "trial"} == {k: v for k, v in reference.items() if k != "trial"}
    with pytest.raises(ValueError, match="differ from the interrupted run"):
        run_sweep(_sweep(GOOD_RATES[:1], "resumed", cpus=2), out, resume=True)


def test_mass_evaluation_on_ray_equals_the_single_process_run(local_ray, capsys, monkeypatch):
    from linefollow_agents import distributed
    from linefollow_experiments.cli import main

    seeds = HELDOUT_SEEDS[:4]
    single = evaluate_heldout(resolve_policy("dqn_manoeuvre5"), seeds)
    assert distributed.evaluate_heldout_ray("dqn_manoeuvre5", seeds, tasks=3) == single  # chunks of 2, 1 and 1 routes
    assert single["n"] == 4 and single["lateral_rmse_m_mean"] > 0
    # The command: from RAY_MIN_ROUTES routes on it goes over Ray, with the same JSON.
    assert main(["evaluate", "--policy", "manoeuvre5", "--heldout", "5", "--json"]) == 0
    local = json.loads(capsys.readouterr().out)
    original, calls = distributed.evaluate_routes_ray, []
    monkeypatch.setattr(distributed, "RAY_MIN_ROUTES", 5)
    monkeypatch.setattr(distributed, "evaluate_routes_ray", lambda *a, **k: calls.append(a) or original(*a, **k))
    assert main(["evaluate", "--policy", "manoeuvre5", "--heldout", "5", "--json"]) == 0
    assert len(calls) == 1 and json.loads(capsys.readouterr().out) == local


def test_rllib_ppo_trains_on_the_registered_env(local_ray):
    pytest.importorskip("ray.rllib", reason="RLlib's needs (the [sweep] extra)")
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import ENV_CREATOR, _global_registry

    from linefollow_agents.rllib import ENV_ID, make_env, register

    assert register() == ENV_ID and _global_registry.contains(ENV_CREATOR, ENV_ID)
    env = make_env({"route": "route2", "action_mode": "pwm", "episode": {"lateral_weight": 3.0}})
    assert env.unwrapped.sim.episode.lateral_weight == 3.0 and env.action_space.shape == (2,)
    obs, _ = env.reset(seed=0)
    assert obs.dtype.name == "float32" and obs.shape == (8,) and env.observation_space.contains(obs)
    env.close()
    config = (
        PPOConfig()
        .environment(ENV_ID, env_config={"route": "route1", "action_mode": "manoeuvre5"})
        .env_runners(num_env_runners=0, rollout_fragment_length=100)
        .training(train_batch_size=200, minibatch_size=100, num_epochs=1)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        for _ in range(2):
            result = algo.train()
    finally:
        algo.stop()
    assert result["training_iteration"] == 2
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 400


def test_a_trial_is_evaluated_on_as_many_heldout_routes_as_asked_past_the_first_100():
    """``heldout`` above the 100 of HELDOUT_SEEDS takes the seeds after them (it was cut to 100)."""
    policy = resolve_policy("manoeuvre5")
    metrics, sections = trial_metrics(policy, 103)
    summary = sections["heldout"]
    assert summary["n"] == 103 and summary["seeds"] == [HELDOUT_SEEDS.start, HELDOUT_SEEDS.start + 102]
    seeds = range(HELDOUT_SEEDS.start, HELDOUT_SEEDS.start + 103)
    assert summary == evaluate_heldout(policy, seeds)
    assert metrics["heldout_completion"] == summary["completion_rate"]
