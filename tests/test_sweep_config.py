"""Sweep files and the ``linefollow sweep`` / ``evaluate --address`` command lines' bad input (no Ray started).

Every bad sweep file must give one line on stderr naming the file and the field, exit code 2,
no traceback, and start nothing: no Ray instance, no results folder.
"""

from __future__ import annotations

import socket

import pytest

from linefollow_agents.sweep_config import (
    SWEEPS_DIR,
    SweepError,
    load_sweep,
    parse_sweep,
    trial_config,
)
from linefollow_agents.train_config import load_config

pytest.importorskip("stable_baselines3", reason="needs the [train] extra")

GOOD = """
recipe = "dqn_manoeuvre5"
timesteps = 3000
[vary]
seed = [0, 1]
"""


def test_shipped_sweep_files_parse_and_name_their_studies():
    names = sorted(p.stem for p in SWEEPS_DIR.glob("*.toml"))
    assert names == ["dqn_manoeuvre5_seeds", "ppo_pwm_comfort", "ppo_pwm_seeds"]
    for name in ("ppo_pwm_seeds", "dqn_manoeuvre5_seeds"):
        sweep = load_sweep(name)
        assert sweep.vary == {"seed": [0, 1, 2, 3, 4]} and sweep.n_trials == 5 and sweep.cpus == 1.0
        assert sweep.figure == "seeds" and sweep.heldout == 100 and sweep.timesteps is None
    comfort = load_sweep("ppo_pwm_comfort")
    assert list(comfort.vary) == ["episode.comfort_weight"] and comfort.figure == "pareto"
    assert trial_config(comfort.recipe_config, comfort.grid()[-1]).episode_params.comfort_weight == 16.0


def test_grid_is_every_combination_in_file_order_and_trial_configs_apply_every_section():
    sweep = parse_sweep({"recipe": "ppo_pwm", "vary": {"seed": [3, 4], "episode.lateral_weight": [10.0, 20.0, 30.0]}})
    grid = sweep.grid()
    assert len(grid) == sweep.n_trials == 6
    assert grid[0] == {"seed": 3, "episode.lateral_weight": 10.0} and grid[-1] == {
        "seed": 4,
        "episode.lateral_weight": 30.0,
    }
    recipe = load_config("ppo_pwm")
    params = {
        "seed": 7,
        "episode.lateral_weight": 12.5,
        "algo_kwargs.learning_rate": 1e-4,
        "observation.stack": 2,
        "randomize.motor_gain_spread": 0.1,
        "routes.corner_probability": 0.1,
    }
    config = trial_config(recipe, params, timesteps=1234)
    assert config.seed == 7 and config.total_timesteps == 1234
    assert config.episode_params.lateral_weight == 12.5 and config.episode_params.heading_weight == 1.0  # recipe's kept
    assert config.algo_kwargs["learning_rate"] == 1e-4 and config.algo_kwargs["n_steps"] == 256
    assert config.observation.stack == 2 and config.randomize["motor_gain_spread"] == 0.1
    assert config.generator_config.corner_probability == 0.1
    assert recipe.episode["lateral_weight"] == 200.0  # the recipe itself is not touched


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('recipe = "no_such_recipe"\n[vary]\nseed = [0]\n', "recipe"),
        ('recipe = "ppo_pwm"\n[vary]\n"episode.no_such_weight" = [1.0]\n', "vary.episode.no_such_weight"),
        ('recipe = "ppo_pwm"\n[vary]\nno_such_field = [1]\n', "vary.no_such_field"),
        ('recipe = "ppo_pwm"\n[vary]\n"algo_kwargs.no_such_kwarg" = [1]\n', "vary.algo_kwargs.no_such_kwarg"),
        ('recipe = "ppo_pwm"\n[vary]\n', "vary"),
        ('recipe = "ppo_pwm"\n', "vary"),
        ('recipe = "ppo_pwm"\n[vary]\nseed = []\n', "vary.seed"),
        ('recipe = "ppo_pwm"\n[vary]\nseed = [0]\n[resources]\ncpus = -1\n', "resources.cpus"),
        ('recipe = "ppo_pwm"\n[vary]\nseed = [0]\n[resources]\ncpus = 0\n', "resources.cpus"),
        ('recipe = "ppo_pwm"\n[vary]\n"episode.lateral_weight" = [-1.0]\n', "vary.episode.lateral_weight"),
        ('recipe = "ppo_pwm"\n[vary]\nseed = [0]\n[report]\nbest = "no_metric"\n', "report.best"),
        ('recipe = "ppo_pwm"\n[vary]\nseed = [0]\n[report]\nmetrics = ["no_metric"]\n', "report.metrics"),
        ('recipe = "ppo_pwm"\nsearch = "bayes"\n[vary]\nseed = [0]\n', "search"),
        ('recipe = "ppo_pwm"\n[vary]\nseed = { uniform = [0, 1] }\n', "vary.seed"),
        (
            'recipe = "ppo_pwm"\nsearch = "random"\n[vary]\n"episode.lateral_weight" = { loguniform = [0, 1] }\n',
            "vary.episode.lateral_weight",
        ),
        ('recipe = "ppo_pwm"\ntimesteps = 0\n[vary]\nseed = [0]\n', "timesteps"),
        ('recipe = "ppo_pwm"\nheldout = 100001\n[vary]\nseed = [0]\n', "heldout"),
        ('recipe = "ppo_pwm"\nsurprise = 1\n[vary]\nseed = [0]\n', "surprise"),
        # Values a check of the bounds alone let through (every trial then failed, after Ray started):
        ('recipe = "ppo_pwm"\nsearch = "random"\n[vary]\nn_envs = { uniform = [1, 4] }\n', "vary.n_envs"),
        (
            'recipe = "ppo_pwm"\n[vary]\n"algo_kwargs.learning_rate" = [1e-4, "fast"]\n',
            "vary.algo_kwargs.learning_rate",
        ),
        ('recipe = "ppo_pwm"\n[vary]\n"algo_kwargs.learning_rate" = [-0.001]\n', "vary.algo_kwargs.learning_rate"),
        ('recipe = "ppo_pwm"\n[vary]\n"algo_kwargs.batch_size" = [0]\n', "vary.algo_kwargs.batch_size"),
        ('recipe = "ppo_pwm"\n[vary]\n"algo_kwargs.gamma" = [5.0]\n', "vary.algo_kwargs.gamma"),
        ('recipe = "ppo_pwm"\nheldout = 0\n[vary]\nseed = [0]\n[report]\nbest = "heldout_completion"\n', "report.best"),
        # The name is the results folder: never a path out of --out.
        ('name = "../escaped"\nrecipe = "ppo_pwm"\n[vary]\nseed = [0]\n', "name"),
        ('name = ""\nrecipe = "ppo_pwm"\n[vary]\nseed = [0]\n', "name"),
        ('name = "/tmp/abs"\nrecipe = "ppo_pwm"\n[vary]\nseed = [0]\n', "name"),
        ('recipe = "ppo_pwm"\ntimesteps = 100000000000000000000\n[vary]\nseed = [0]\n', "timesteps"),
        ('recipe = "ppo_pwm"\nsearch = "random"\nsamples = 10001\n[vary]\nseed = [0, 1]\n', "samples"),
        ('recipe = "ppo_pwm"\n[vary]\nseed = [0, 1]\n[report]\nmetrics = "paper_completed"\n', "report.metrics"),
        (
            'recipe = "ppo_pwm"\n[vary]\nseed = [0]\n[report]\nmetrics = ["paper_completed", "paper_completed"]\n',
            "report.metrics",
        ),
        ('recipe = "ppo_pwm"\nvary = [1, 2]\n', "vary"),
        ('recipe = "ppo_pwm"\nseed = 3\n[vary]\nseed = [0]\n', ": seed: only for search = 'random'"),
        ('recipe = "ppo_pwm"\n[vary]\nepisode.lateral_weight = [1.0, 2.0]\n', "vary.episode"),
    ],
)
def test_bad_sweep_file_names_file_and_field_exits_2_and_starts_nothing(tmp_path, capsys, text, field):
    from linefollow_experiments.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SweepError, match=field.replace(".", r"\.")):
        load_sweep(path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and field in err and "Traceback" not in err, err
    assert captured.out == "" and not out.exists()
    _assert_no_ray()


def _assert_no_ray() -> None:
    ray = pytest.importorskip("ray")
    assert not ray.is_initialized()


def _closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]  # free once closed: nothing listens there


@pytest.mark.parametrize("address", ["ray://127.0.0.1:{port}", "127.0.0.1:{port}", "not a host", "ray://host:99999"])
def test_unreachable_or_malformed_address_exits_2_naming_it(tmp_path, capsys, address):
    pytest.importorskip("ray", reason="Ray is not installed (the [sweep] extra)")
    from linefollow_experiments.cli import main

    address = address.format(port=_closed_port())
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--address", address, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert len(captured.err.strip().splitlines()) == 1 and address in captured.err, captured.err
    assert captured.out == "" and not out.exists()
    assert main(["evaluate", "--policy", "manoeuvre5", "--heldout", "3", "--address", address]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and address in err and "Traceback" not in err, err
    _assert_no_ray()


def test_address_auto_without_a_cluster_exits_2(tmp_path, capsys, monkeypatch):
    ray = pytest.importorskip("ray", reason="Ray is not installed (the [sweep] extra)")
    from linefollow_experiments.cli import main

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    try:  # the check only means something when no cluster runs on this machine
        ray.init(address="auto", logging_level="ERROR")
    except ConnectionError:
        pass
    else:
        ray.shutdown()
        pytest.skip("a Ray cluster is running on this machine")
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    assert main(["sweep", str(path), "--address", "auto", "--out", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    assert len(captured.err.strip().splitlines()) == 1 and "'auto'" in captured.err, captured.err
    assert captured.out == "" and not (tmp_path / "out").exists()
    _assert_no_ray()


def test_a_grid_past_the_trial_limit_is_refused_before_its_values_are_checked():
    from linefollow_agents.sweep_config import MAX_TRIALS

    data = {
        "recipe": "ppo_pwm",
        "vary": {"seed": list(range(100)), "n_envs": list(range(1, 101)), "action_repeat": [1, 2]},
    }
    with pytest.raises(SweepError, match=f"vary: 20000 trials: expected at most {MAX_TRIALS}"):
        parse_sweep(data)


def test_the_dotted_key_mistake_says_to_quote_the_path():
    with pytest.raises(SweepError, match=r'quote the path: "episode.lateral_weight" = \[...\]'):
        parse_sweep({"recipe": "ppo_pwm", "vary": {"episode": {"lateral_weight": [1.0, 2.0]}}})


def test_bad_command_line_values_exit_2(tmp_path, capsys):
    from linefollow_experiments.cli import main

    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    for extra in (
        ["--timesteps", "0"],
        ["--heldout", "-1"],
        ["--heldout", "100001"],
        ["--num-cpus", "0"],
        ["--num-cpus", "2", "--address", "auto"],
    ):
        assert main(["sweep", str(path), "--out", str(tmp_path / "out"), *extra]) == 2, extra
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml" in capsys.readouterr().err
    assert main(["evaluate", "--policy", "manoeuvre5", "--address", "auto"]) == 2  # --address needs --heldout
    assert "--heldout" in capsys.readouterr().err
    for n in ("0", "-5", "100001"):  # all routes in one batch at most MAX_BATCH_ROUTES (~30 KB each)
        assert main(["evaluate", "--policy", "manoeuvre5", "--heldout", n]) == 2
        assert f"--heldout: {n} is out of range: expected an integer 1..100000" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_main_job_and_the_core_never_import_ray():
    import subprocess
    import sys

    code = (
        "import sys, linefollow_env, linefollow_experiments.reproduce, linefollow_agents.evaluate, "
        "linefollow_agents.train; print(sorted(m for m in sys.modules if m.split('.')[0] == 'ray'))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]", result.stdout


def test_random_search_space_is_seeded_and_within_bounds():
    """The distributions Tune draws from (what BasicVariantGenerator(random_state=seed) resolves)."""
    pytest.importorskip("ray", reason="Ray is not installed (the [sweep] extra)")
    from ray.tune.search.sample import _BackwardsCompatibleNumpyRng
    from ray.tune.search.variant_generator import generate_variants

    from linefollow_agents.sweep import param_space

    data = {
        "recipe": "ppo_pwm",
        "search": "random",
        "samples": 4,
        "seed": 3,
        "vary": {
            "algo_kwargs.learning_rate": {"loguniform": [1e-4, 1e-3]},
            "seed": {"randint": [0, 100]},
            "episode.lateral_weight": [50.0, 200.0],
        },
    }
    sweep = parse_sweep(data)
    assert sweep.n_trials == 4

    def draws(seed):
        rng = _BackwardsCompatibleNumpyRng(seed)
        return [
            next(generate_variants({"config": param_space(sweep)}, random_state=rng))[1]["config"] for _ in range(4)
        ]

    first = draws(3)
    assert first == draws(3) and first != draws(4)
    for config in first:
        assert 1e-4 <= config["algo_kwargs.learning_rate"] <= 1e-3 and 0 <= config["seed"] <= 100
        assert config["episode.lateral_weight"] in (50.0, 200.0)
    # randint = [low, high] includes high, as the file format says (Tune's own randint leaves it out).
    both = parse_sweep({"recipe": "ppo_pwm", "search": "random", "samples": 40, "vary": {"seed": {"randint": [0, 1]}}})
    rng = _BackwardsCompatibleNumpyRng(0)
    seeds = {
        next(generate_variants({"config": param_space(both)}, random_state=rng))[1]["config"]["seed"] for _ in range(40)
    }
    assert seeds == {0, 1}


def test_what_needs_no_ray_is_refused_before_it_starts(tmp_path, capsys):
    from linefollow_experiments.cli import main

    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    greedy = tmp_path / "greedy.toml"
    greedy.write_text(GOOD + "[resources]\ncpus = 64\n")
    (tmp_path / "a_file").write_text("")
    for argv, message in (
        ([str(good), "--out", "/proc/no_such/x"], "cannot write into the folder"),
        ([str(good), "--out", str(tmp_path / "a_file")], "is a file: give a folder"),
        ([str(greedy), "--out", str(tmp_path / "o1")], "64 CPUs per trial, but a local Ray has"),
        ([str(good), "--out", str(tmp_path / "o2"), "--resume"], "no interrupted sweep to resume here"),
    ):
        assert main(["sweep", *argv]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err
        _assert_no_ray()


def test_the_resume_hint_repeats_the_overrides():
    from linefollow_experiments.sweep_command import build_parser, resume_command

    args = build_parser().parse_args(["my sweep.toml", "--out", "/tmp/s", "--timesteps", "2000", "--heldout", "5"])
    assert resume_command(args) == "linefollow sweep 'my sweep.toml' --resume --out /tmp/s --timesteps 2000 --heldout 5"
    args = build_parser().parse_args(["ppo_pwm_seeds", "--address", "auto"])
    assert resume_command(args) == "linefollow sweep ppo_pwm_seeds --resume --address auto"
