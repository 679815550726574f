"""Several robots as a PettingZoo ParallelEnv: PettingZoo's own API and seed tests, per-agent
equivalence with the single env, collisions in infos."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

with warnings.catch_warnings():  # pettingzoo.test imports its example envs through a deprecated path
    warnings.simplefilter("ignore", DeprecationWarning)
    from pettingzoo.test import parallel_api_test, parallel_seed_test
from test_scene import scene_text  # a 30 m straight with robots and objects, collisions on

from linefollow_agents.manoeuvre import ManoeuvreController
from linefollow_env import LineFollowEnv
from linefollow_env.multiagent import LineFollowParallelEnv, parallel_env
from linefollow_env.parameters import ParameterError
from linefollow_env.scenario import Collisions, ScenarioError, example_path, load_scenario, parse_scenario

MODES = [("manoeuvre5", "reading"), ("pwm", "reading+speeds"), ("manoeuvre3", "index")]


@pytest.mark.parametrize(("action_mode", "observation_mode"), MODES)
def test_pettingzoo_parallel_api_test(action_mode, observation_mode):
    env = parallel_env(action_mode=action_mode, observation_mode=observation_mode)
    parallel_api_test(env, num_cycles=3000)  # long enough for every agent's episode to end


@pytest.mark.parametrize(("action_mode", "observation_mode"), MODES[:2])
def test_pettingzoo_parallel_seed_test(action_mode, observation_mode):
    parallel_seed_test(lambda: parallel_env(action_mode=action_mode, observation_mode=observation_mode))


def test_agents_are_the_scenarios_robots_with_the_single_envs_spaces():
    env = parallel_env(action_mode="pwm", observation_mode="reading+speeds")
    scenario = load_scenario(example_path("two_robots"))
    assert env.possible_agents == ["robot_0", "robot_1"]
    obs, infos = env.reset(seed=0)
    assert env.agents == env.possible_agents
    for i, agent in enumerate(env.possible_agents):
        alone = dataclasses.replace(scenario, robots=(scenario.robots[i],), start=scenario.robots[i].start)
        single = LineFollowEnv(route=alone, action_mode="pwm", observation_mode="reading+speeds")
        assert env.observation_space(agent) == single.observation_space
        assert env.action_space(agent) == single.action_space
        assert infos[agent]["name"] == scenario.robots[i].name
        assert obs[agent] in env.observation_space(agent)


def _without_collisions(path):
    scenario = load_scenario(path)
    return dataclasses.replace(scenario, collisions=Collisions(robots=False, objects=False))


@pytest.mark.parametrize("action_mode", ["manoeuvre5", "pwm"])
def test_each_agent_is_the_single_env_step_for_step(action_mode):
    """Without collisions every agent sees, earns and ends exactly as a single env of its robot."""
    scenario = _without_collisions(example_path("two_robots"))
    env = LineFollowParallelEnv(scenario, action_mode=action_mode)
    singles = {}
    for i, agent in enumerate(env.possible_agents):
        alone = dataclasses.replace(scenario, robots=(scenario.robots[i],), start=scenario.robots[i].start)
        singles[agent] = LineFollowEnv(route=alone, action_mode=action_mode)
    obs, infos = env.reset(seed=3)
    single_obs = {}
    for agent, single in singles.items():
        single_obs[agent], info = single.reset(seed=3)
        np.testing.assert_array_equal(obs[agent], single_obs[agent])
        assert {k: infos[agent][k] for k in info} == info
    controllers = {a: ManoeuvreController(5) for a in env.possible_agents}
    rng = np.random.default_rng(0)
    offset = dict.fromkeys(env.possible_agents, 0.0)
    ended = set()
    for _ in range(5000):
        if not env.agents:
            break
        if action_mode == "pwm":  # steer towards the line, with noise: varied actions, on the line
            actions = {}
            for a in env.agents:
                lit = np.flatnonzero(single_obs[a])
                offset[a] = lit.mean() - 3.5 if lit.size else offset[a]
                cruise = singles[a].robot.manoeuvres.cruise_duty
                duty = np.array([cruise + 0.08 * offset[a], cruise - 0.08 * offset[a]]) + rng.normal(0, 0.03, 2)
                actions[a] = np.clip(duty, -1, 1).astype(np.float32)
        else:
            actions = {a: controllers[a].act(single_obs[a]) for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)
        assert set(obs) == set(actions)
        for agent, action in actions.items():
            o, r, te, tr, info = singles[agent].step(action)
            single_obs[agent] = o
            np.testing.assert_array_equal(obs[agent], o)
            assert rewards[agent] == r
            assert (terminations[agent], truncations[agent]) == (te, tr)
            assert infos[agent]["collision"] is False
            if te or tr:
                metrics = info.pop("episode_metrics")
                none = [k for k, v in infos[agent]["episode_metrics"].items() if v is None]
                assert none == ([] if metrics["completed"] else ["time_to_complete_s"])
                assert all(np.isnan(metrics[k]) for k in none)
                assert {k: infos[agent]["episode_metrics"][k] for k in metrics if k not in none} == {
                    k: v for k, v in metrics.items() if k not in none
                }
                ended.add(agent)
            assert {k: infos[agent][k] for k in info} == info
    assert ended == set(env.possible_agents) and not env.agents
    if action_mode == "manoeuvre5":  # the 5-manoeuvre mode completes the example route
        assert all(single.sim.episode_metrics(0)["completed"] for single in singles.values())


def test_a_collision_between_robots_is_reported_in_both_infos():
    robots = '<robot name="ahead"><start progress_m="5"/></robot><robot name="behind"><start progress_m="0"/></robot>'
    env = LineFollowParallelEnv(parse_scenario(scene_text(robots)), action_mode="pwm")
    env.reset(seed=0)
    stop, drive = np.zeros(2, np.float32), np.full(2, 0.6, np.float32)
    for step in range(1000):  # noqa: B007 - the step count is checked below
        _, rewards, terminations, truncations, infos = env.step({"robot_0": stop, "robot_1": drive})
        if any(info["collision"] for info in infos.values()):
            break
    else:
        pytest.fail("no collision")
    # Footprints: "behind"'s front met "ahead"'s rear, 5 m apart at the start.
    body = env.scene.scenario.robots[0].body
    gap = infos["robot_0"]["x"] - body.rear_m - (infos["robot_1"]["x"] + body.length_m - body.rear_m)
    assert -0.6 * 0.02 - 1e-9 <= gap <= 0.0
    assert step > 0
    for agent, other in (("robot_0", "behind"), ("robot_1", "ahead")):
        assert infos[agent]["collision"] and infos[agent]["collided_with"] == other
        assert terminations[agent] and not truncations[agent]
        assert not infos[agent]["is_success"]
        assert infos[agent]["episode_metrics"]["collision"]
        assert infos[agent]["episode_metrics"]["collided_with"] == other
        assert rewards[agent] < -env.scene.episode.off_route_penalty + 2.0  # the penalty, less a step's progress
    assert env.agents == []


def test_a_collision_with_an_obstacle_names_it():
    cone = '<circle name="cone" x_m="4" y_m="0" radius_m="0.3"/>'
    robots = '<robot name="a"><start progress_m="0"/></robot><robot name="b"><start progress_m="10"/></robot>'
    env = LineFollowParallelEnv(parse_scenario(scene_text(robots, cone)))
    obs, infos = env.reset(seed=0)
    controllers = {a: ManoeuvreController(5) for a in env.agents}
    while "robot_0" in env.agents:
        obs, _, terminations, _, infos = env.step({a: controllers[a].act(obs[a]) for a in env.agents})
    assert infos["robot_0"]["collided_with"] == "cone" and terminations["robot_0"]
    assert env.agents == ["robot_1"]  # the other robot drives on
    assert not infos["robot_1"]["collision"]


def test_bad_actions_and_arguments_are_named():
    env = parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="robot_7"):
        env.step({"robot_0": 5, "robot_1": 5, "robot_7": 5})
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \['robot_1'\]"):
        env.step({"robot_0": 5})
    with pytest.raises(ValueError, match="outside Discrete"):
        env.step({"robot_0": 11, "robot_1": 5})
    # The agent whose action it is, named (the decoder alone had said "env 0" for any agent's).
    with pytest.raises(ValueError, match=r"^robot_1: action 2\.5 is invalid"):
        env.step({"robot_0": 5, "robot_1": 2.5})
    pwm = parallel_env(action_mode="pwm")
    pwm.reset(seed=0)
    with pytest.raises(ValueError, match=r"^robot_1: action .* is outside the duty range"):
        pwm.step({"robot_0": np.array([0.5, 0.5]), "robot_1": np.array([3.0, 0.5])})
    with pytest.raises(ValueError, match="unknown"):
        env.observation_space("robot_9")
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(render_mode="human")
    with pytest.raises(ScenarioError, match=r"expected one of \[.*'two_robots'"):
        parallel_env(scenario="nope")
    with pytest.raises(ParameterError, match="unknown episode key"):
        parallel_env(episode={"off_route": 0.5})
    # An episode as a dict, as the single env takes one: its bound ends the episode sooner.
    near = parallel_env(episode={"off_route_lateral_m": 0.3})
    assert near.scene.episode.off_route_lateral_m == 0.3


def test_missing_pettingzoo_names_the_extra(monkeypatch):
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['pettingzoo'] = None\n"
        "try:\n    import linefollow_env.multiagent\nexcept ModuleNotFoundError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "[multi]" in out and "pip install" in out


def test_the_parallel_env_steps_after_reset_and_seeds_each_agent_as_its_single_env(tmp_path):
    from gymnasium.error import ResetNeeded

    env = parallel_env()
    with pytest.raises(ResetNeeded, match="before reset"):
        env.step({"robot_0": 5, "robot_1": 5})
    path = tmp_path / "noisy.xml"
    path.write_text(
        '<scenario name="noisy" format_version="2"><route><start x_m="0" y_m="0" heading_deg="90"/>'
        '<straight length_m="30"/></route><robot name="a"><sensors noise_std="0.3"/></robot></scenario>'
    )
    agents, single = parallel_env(scenario=str(path)), LineFollowEnv(route=str(path))
    ours = [agents.reset(seed=4)[0]["robot_0"]]
    theirs = [single.reset(seed=4)[0]]
    for _ in range(100):
        ours.append(agents.step({"robot_0": 5})[0]["robot_0"])
        theirs.append(single.step(5)[0])
    np.testing.assert_array_equal(np.array(ours), np.array(theirs))
    assert len({tuple(row) for row in theirs}) > 2, "the noise must change the readings"
