"""The native vector env, held step for step to a SyncVectorEnv of single envs.

In the style of Gymnasium's ``test_cartpole_vector_equiv``: observations, rewards,
terminations, truncations and infos (with their masks, ``final_obs`` and ``final_info``) must be
bit-identical, in both autoreset modes, with per-env routes and episodes short enough that every
env ends and restarts several times.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import linefollow_env
from linefollow_env import LineFollowEnv, LineFollowVectorEnv
from linefollow_env.parameters import EpisodeParams

#: Episodes of ~0.7-2 s so the 400 steps below see many ends and resets.
SHORT = EpisodeParams(time_limit_factor=0.01, time_limit_margin_s=0.5, line_lost_timeout_s=0.4)
ROUTES = ["route1", "route3", "route4"]


def assert_same(a, b, path=""):
    if isinstance(a, dict):
        assert set(a) == set(b), (path, sorted(set(a) ^ set(b)))
        for key in a:
            assert_same(a[key], b[key], f"{path}/{key}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    else:
        assert np.asarray(a).dtype == np.asarray(b).dtype, (path, np.asarray(a).dtype, np.asarray(b).dtype)
        np.testing.assert_equal(np.asarray(a), np.asarray(b), err_msg=path)


def random_actions(rng, action_mode, n):
    if action_mode == "pwm":
        return rng.uniform(-1.0, 1.0, size=(n, 2)).astype(np.float32)
    return rng.integers(0, 11 if action_mode == "manoeuvre5" else 7, size=n)


@pytest.mark.parametrize("autoreset_mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize(
    ("action_mode", "observation_mode"), [("manoeuvre5", "reading"), ("pwm", "reading+speeds"), ("manoeuvre3", "index")]
)
def test_vector_env_equals_sync_vector_env(autoreset_mode, action_mode, observation_mode):
    kwargs = {"action_mode": action_mode, "observation_mode": observation_mode, "episode": SHORT}
    ends = assert_equals_sync_vector_env(kwargs, autoreset_mode, seed=11, steps=400, action_mode=action_mode)
    assert ends >= 2 * len(ROUTES), "episodes too long to exercise the autoreset"


def assert_equals_sync_vector_env(kwargs, autoreset_mode, seed, steps, action_mode="manoeuvre5", action_seed=0):
    """A native vector env and a SyncVectorEnv of single envs on ROUTES with ``kwargs``, the same
    random actions: every output equal, bit for bit. Returns the count of episode ends seen."""
    vec = LineFollowVectorEnv(len(ROUTES), route=ROUTES, autoreset_mode=autoreset_mode, **kwargs)
    sync = SyncVectorEnv([lambda r=r: LineFollowEnv(route=r, **kwargs) for r in ROUTES], autoreset_mode=autoreset_mode)
    for a, b in zip(vec.reset(seed=seed), sync.reset(seed=seed), strict=True):
        assert_same(a, b, "reset")
    rng = np.random.default_rng(action_seed)
    ends = 0
    for step in range(steps):
        actions = random_actions(rng, action_mode, len(ROUTES))
        ours, theirs = vec.step(actions), sync.step(actions)
        for name, a, b in zip(("obs", "reward", "terminated", "truncated", "info"), ours, theirs, strict=True):
            assert_same(a, b, f"step {step} {name}")
        ends += int(np.sum(ours[2] | ours[3]))
    return ends


def test_make_vec_builds_the_native_vector_env():
    env = gym.make_vec("LineFollowManoeuvre5-v0", num_envs=4, vectorization_mode="vector_entry_point", route="route2")
    assert isinstance(env.unwrapped, LineFollowVectorEnv)
    assert env.unwrapped.max_episode_steps == linefollow_env.MAX_EPISODE_STEPS
    observations, infos = env.reset(seed=0)
    assert observations.shape == (4, 8) and observations.dtype == np.int8
    np.testing.assert_array_equal(observations, np.tile([0, 0, 0, 1, 1, 0, 0, 0], (4, 1)))
    assert infos["_x"].all() and infos["reading"].tolist() == [0b00011000] * 4
    observations, rewards, terminated, truncated, infos = env.step(np.full(4, 5))
    assert rewards.shape == (4,) and not terminated.any() and not truncated.any()


def test_max_episode_steps_truncates_like_time_limit():
    vec = LineFollowVectorEnv(2, route="route1", max_episode_steps=3, autoreset_mode="SameStep")
    single = gym.wrappers.TimeLimit(LineFollowEnv(route="route1"), max_episode_steps=3)
    vec.reset(seed=0)
    single.reset(seed=0)
    for _ in range(3):
        *_, truncated, infos = vec.step(np.array([5, 5]))
        *_, single_truncated, _ = single.step(5)
    assert truncated.all() and single_truncated
    assert "is_success" not in infos["final_info"], "a time-limit end is not the env's own end"


def test_reset_mask_resets_only_the_masked_envs():
    vec = LineFollowVectorEnv(3, route="route1")
    vec.reset(seed=0)
    for _ in range(20):
        vec.step(np.array([5, 8, 2]))
    moved = vec.sim.progress_m.copy()
    _, infos = vec.reset(options={"reset_mask": np.array([False, True, False])})
    assert infos["_x"].tolist() == [False, True, False]
    assert vec.sim.progress_m[0] == moved[0] and vec.sim.progress_m[2] == moved[2]
    assert vec.sim.steps.tolist() == [20, 0, 20]
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.array([1, 0, 0])})


@pytest.mark.parametrize(
    ("action_mode", "actions", "message"),
    [
        ("manoeuvre5", np.array([5, 11]), "outside Discrete\\(11\\)"),
        ("manoeuvre5", np.array([5.0, 1.0]), "integers"),
        ("pwm", np.array([[0.5, 0.5], [np.nan, 0.1]]), "NaN"),
        ("pwm", np.array([[0.5, 1.5], [0.1, 0.1]]), "outside the duty range"),
        ("pwm", np.array([0.5, 0.5]), "shape"),
    ],
)
def test_invalid_batched_actions_raise(action_mode, actions, message):
    vec = LineFollowVectorEnv(2, route="route1", action_mode=action_mode)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        vec.step(actions)


def test_per_env_routes_and_route_count_check():
    vec = LineFollowVectorEnv(2, route=["route1", "route4"])
    _, infos = vec.reset(seed=0)
    assert infos["route_length"].tolist() == pytest.approx([60.0, 50.0 + 20.0 * np.pi])
    with pytest.raises(ValueError, match="routes for num_envs"):
        LineFollowVectorEnv(3, route=["route1", "route4"])


STRAIGHT = '<route><start x_m="0" y_m="0" heading_deg="90"/><straight length_m="60"/></route>'


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('<simulation time_step_s="0.01"/>', r"route\[1\] \('other'\) has time_step_s=0.01 but route\[0\]"),
        ('<robot name="s" wheel_radius_m="0.03"/>', r"route\[1\] \('other'\) describes another robot.*wheel_radius_m"),
    ],
)
def test_per_env_scenarios_of_another_time_step_or_robot_are_refused(tmp_path, extra, message):
    # One batched simulator has one time step and one robot model: a scenario that asks for
    # another is named, not run with env 0's (its single env would drive it otherwise).
    if extra.startswith("<simulation"):
        text = f'<scenario name="other" format_version="2">{extra}{STRAIGHT}</scenario>'
    else:
        text = f'<scenario name="other" format_version="2">{STRAIGHT}{extra}</scenario>'
    path = tmp_path / "other.xml"
    path.write_text(text)
    same = tmp_path / "same.xml"
    same.write_text(f'<scenario name="same" format_version="2">{STRAIGHT}</scenario>')
    LineFollowVectorEnv(2, route=[str(same), str(same)])  # one robot, one time step: accepted
    with pytest.raises(ValueError, match=message):
        LineFollowVectorEnv(2, route=[str(same), str(path)])
    if "robot" in extra:  # one robot given for all: the files' robots are not used
        env = LineFollowVectorEnv(2, route=[str(same), str(path)], robot=linefollow_env.default_robot())
        assert env.robot == linefollow_env.default_robot()


def test_render_returns_one_frame_per_env(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    vec = LineFollowVectorEnv(3, route=ROUTES, render_mode="rgb_array")
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 3 and all(frame.shape == (480, 640, 3) for frame in frames)
    assert not np.array_equal(frames[0], frames[1]), "different routes must look different"


@pytest.mark.parametrize("autoreset_mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_random_routes_per_env_equal_sync_vector_env(autoreset_mode):
    kwargs = {"route": "random", "episode": SHORT, "randomize": {"start_heading_rad": 0.3, "motor_gain_spread": 0.05}}
    vec = LineFollowVectorEnv(3, autoreset_mode=autoreset_mode, **kwargs)
    sync = SyncVectorEnv([lambda: LineFollowEnv(**kwargs) for _ in range(3)], autoreset_mode=autoreset_mode)
    for a, b in zip(vec.reset(seed=5), sync.reset(seed=5), strict=True):
        assert_same(a, b, "reset")
    lengths = set(vec.sim.route_length_m.tolist())
    assert len(lengths) == 3, "each env draws its own route"
    rng = np.random.default_rng(2)
    for step in range(300):
        actions = rng.integers(0, 11, size=3)
        for name, a, b in zip(
            ("obs", "reward", "terminated", "truncated", "info"), vec.step(actions), sync.step(actions), strict=True
        ):
            assert_same(a, b, f"step {step} {name}")
    assert set(vec.sim.route_length_m.tolist()) != lengths, "autoreset draws new routes"


def test_random_route_env_is_seeded():
    a, b = LineFollowEnv(route="random"), LineFollowEnv(route="random")
    assert a.reset(seed=3)[1] == b.reset(seed=3)[1]
    assert a.scenario == b.scenario
    first = a.scenario.route.total_length_m
    a.reset()
    assert a.scenario.route.total_length_m != first


def noisy_robot(noise_std):
    robot = linefollow_env.default_robot()
    return dataclasses.replace(robot, sensors=dataclasses.replace(robot.sensors, noise_std=noise_std))


def vector_run(backend, route, noise_std, steps=300, **kwargs):
    """Every reset and step output of a 3-env vector env under random manoeuvre actions."""
    env = LineFollowVectorEnv(3, route=route, backend=backend, robot=noisy_robot(noise_std), episode=SHORT, **kwargs)
    outputs = [env.reset(seed=5)]
    rng = np.random.default_rng(1)
    for _ in range(steps):
        outputs.append(env.step(rng.integers(0, 11, 3)))
    return env, outputs


@pytest.mark.parametrize("route", [ROUTES, "route3"])
@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_the_one_call_step_equals_the_general_path(route, noise_std):
    # The numba backend steps NEXT_STEP envs in one kernel call (vector_kernel.py); the numpy
    # backend takes the general path (step, resets, infos, metrics in turn): bit for bit the same,
    # with per-env and shared routes, sensor noise (drawn in the same order) and a time limit.
    pytest.importorskip("numba")
    fast, ours = vector_run("numba", route, noise_std, max_episode_steps=40)
    reference, theirs = vector_run("numpy", route, noise_std, max_episode_steps=40)
    assert fast.sim.can_step_autoreset and not reference.sim.can_step_autoreset
    ends = 0
    for step, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"step {step} output {k}")
        ends += int(np.sum(a[2] | a[3])) if len(a) == 5 else 0
    assert ends >= 6, "episodes too long to exercise the autoreset"


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_an_action_out_of_range_changes_nothing_in_the_one_call_step(noise_std):
    pytest.importorskip("numba")
    env, _ = vector_run("numba", "route3", noise_std, steps=5)
    state = env.sim.float_state.copy()
    generators = [env.env_rng(i).bit_generator.state for i in range(env.num_envs)]
    for bad in (np.array([0, 11, 0]), np.array([-1, 0, 0]), np.array([0, 0, 2**63], dtype=np.uint64)):
        with pytest.raises(ValueError, match=r"outside Discrete\(11\)"):
            env.step(bad)
    np.testing.assert_array_equal(env.sim.float_state, state)
    assert [env.env_rng(i).bit_generator.state for i in range(env.num_envs)] == generators, "no noise drawn"


NOISES = [{"robot": noisy_robot(0.3)}, {"randomize": {"sensor_noise_std_max": 0.4, "start_heading_rad": 0.2}}]


@pytest.mark.parametrize("autoreset_mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("noise", NOISES, ids=["robot_noise", "randomized_noise"])
def test_sensor_noise_equals_sync_vector_env(autoreset_mode, noise):
    # Each robot draws its noise from its own env's generator, as its single env does: a noisy
    # run is still the SyncVectorEnv's, bit for bit, through the resets of both autoreset modes.
    ends = assert_equals_sync_vector_env({"episode": SHORT, **noise}, autoreset_mode, seed=3, steps=300, action_seed=4)
    assert ends >= len(ROUTES), "episodes too long to exercise the autoreset"


def _noisy_readings(num_envs, seed, steps=200):
    env = LineFollowVectorEnv(num_envs, route="route3", randomize={"sensor_noise_std_max": 0.4})
    readings = [env.reset(seed=seed)[0]]
    readings += [env.step(np.full(num_envs, 5))[0] for _ in range(steps)]
    return np.array(readings)


def test_noisy_runs_do_not_depend_on_the_batch_and_seed_lists_repeat():
    alone, beside = _noisy_readings(1, 0), _noisy_readings(3, 0)
    quiet = LineFollowVectorEnv(1, route="route3")  # constant actions: the same motion, without noise
    clean = np.array([quiet.reset(seed=0)[0]] + [quiet.step(np.full(1, 5))[0] for _ in range(200)])
    assert (alone != clean).any(axis=-1).sum() > 10, "the noise must change readings"
    np.testing.assert_array_equal(alone[:, 0], beside[:, 0])
    # A list of seeds (what SB3's adapter passes) seeds every env's noise: the same list, the same run.
    np.testing.assert_array_equal(_noisy_readings(3, [0, 1, 2]), _noisy_readings(3, [0, 1, 2]))
    np.testing.assert_array_equal(_noisy_readings(3, [0, 1, 2]), beside)


@pytest.mark.parametrize(
    ("seed", "message"),
    [
        (["a", "b", "c"], r"seed\[0\]='a' is invalid"),
        ([1, -1, 3], r"seed\[1\]=-1 is invalid"),
        ([1.5, 2, 3], r"seed\[0\]=1.5 is invalid"),
        ([True, 2, 3], r"seed\[0\]=True is invalid"),
        ([1, 2], "got 2 seeds for num_envs=3"),
        (1.5, "seed=1.5 is invalid"),
        (-4, "seed=-4 is invalid"),
        ("7", "seed='7' is invalid"),
    ],
)
def test_bad_seeds_are_named_before_anything_is_reset(seed, message):
    for route in ("route1", "random"):
        vec = LineFollowVectorEnv(3, route=route)
        with pytest.raises(ValueError, match=message):
            vec.reset(seed=seed)
    vec = LineFollowVectorEnv(3, route="random")
    first = vec.reset(seed=[np.int64(4), None, 6])[1]["route_length"]
    assert vec.reset(seed=[4, 5, 6])[1]["route_length"][[0, 2]].tolist() == first[[0, 2]].tolist()


def test_max_episode_steps_takes_numpy_integers_not_bools():
    assert LineFollowVectorEnv(2, max_episode_steps=np.int64(5)).max_episode_steps == 5
    with pytest.raises(ValueError, match="max_episode_steps=True is invalid"):
        LineFollowVectorEnv(2, max_episode_steps=True)
