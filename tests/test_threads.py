"""The kernel's thread choice (threads.ThreadChoice): results independent of the build, and the
choice following the load (with a fake clock: the builds' times are set, not measured)."""

from __future__ import annotations

import os
import types

import numpy as np
import pytest

from linefollow_env import BatchSimulator, default_robot
from linefollow_env.scenario import resolve_scenario

pytest.importorskip("numba")
from linefollow_env import accelerated, threads


@pytest.fixture
def policy():
    """Set ThreadChoice.policy for one test and put "auto" back after it."""

    def set_policy(value):
        threads.ThreadChoice.policy = value

    yield set_policy
    threads.ThreadChoice.policy = "auto"


def test_serial_and_parallel_builds_give_the_same_state_bit_for_bit(policy):
    if accelerated.get_num_threads() < 2:
        pytest.skip("one numba thread: the parallel build would run serially")
    n = threads.PARALLEL_MIN_ROBOTS
    scenario = resolve_scenario("route3")
    duties = np.random.default_rng(3).uniform(-1.0, 1.0, (150, n, 2))  # robots leave the route: resets
    states = {}
    for build in ("serial", "parallel"):
        policy(build)
        sim = BatchSimulator(scenario.route, default_robot(), n, scenario.floor)
        sim.reset(np.arange(n), scenario.start)
        flags = []
        for duty in duties:
            out = sim.step(duty)
            ended = np.flatnonzero(out["terminated"] | out["truncated"])
            if ended.size:
                sim.reset(ended, scenario.start)
            flags.append(np.stack([out["reward"], out["omega"], out["terminated"]]))
        assert sim.threads.calls_on[threads.PARALLEL if build == "parallel" else threads.SERIAL] == 150
        states[build] = (sim.float_state.copy(), sim.int_state.copy(), sim.motor_state.copy(), np.array(flags))
    for serial, parallel in zip(states["serial"], states["parallel"], strict=True):
        np.testing.assert_array_equal(serial, parallel)
    assert np.ptp(states["serial"][0][:, 0]) > 0.01, "the robots must differ for the test to mean anything"


#: In the fake below, a parallel call this many calls after the last one finds its threads asleep.
COLD_AFTER_CALLS = 4


class FakeBuilds:
    """Both kernel builds as stand-ins that advance a fake clock by the time set for each."""

    def __init__(self, monkeypatch):
        self.now = 0.0
        self.cost = {threads.SERIAL: 1.0, threads.PARALLEL: 0.5}
        monkeypatch.setattr(threads, "time", types.SimpleNamespace(perf_counter=lambda: self.now))
        monkeypatch.setattr(accelerated, "get_num_threads", lambda: 2)
        monkeypatch.setattr(accelerated, "step_kernel", lambda *a: self.spend(threads.SERIAL))
        monkeypatch.setattr(accelerated, "step_kernel_parallel", lambda *a: self.spend(threads.PARALLEL))

    def spend(self, build):
        self.now += self.cost[build]

    def run(self, choice, calls):
        """Calls on each build over ``calls`` runs of ``choice``."""
        before = list(choice.calls_on)
        for _ in range(calls):
            choice.run(())
        return [after - start for after, start in zip(choice.calls_on, before, strict=True)]


def test_thread_choice_takes_the_parallel_build_when_it_is_faster(monkeypatch):
    builds = FakeBuilds(monkeypatch)
    choice = threads.ThreadChoice()
    serial, _ = builds.run(choice, 1000)
    # two first runs, then rare trials of THREAD_TRIAL_CALLS calls each
    assert serial <= 2 + threads.THREAD_TRIAL_CALLS * (1000 // threads.THREAD_PROBE_MAX + 6)
    assert choice.use == threads.PARALLEL


def test_thread_choice_comes_back_to_two_threads_soon_after_a_slow_start(monkeypatch):
    # The parallel build's first timings are slow (another job held the second core), then the
    # machine is idle: a single trial brings the choice back (an averaged figure once needed many).
    builds = FakeBuilds(monkeypatch)
    choice = threads.ThreadChoice()
    builds.cost[threads.PARALLEL] = 10.0
    builds.run(choice, 300)  # serial chosen, trials ever rarer
    assert choice.use == threads.SERIAL
    builds.cost[threads.PARALLEL] = 0.5
    builds.run(choice, choice.interval + 1)  # up to the next trial
    assert choice.use == threads.PARALLEL
    _, parallel = builds.run(choice, 200)
    assert parallel >= 200 - 200 // threads.THREAD_PROBE_EVERY - 1


def test_thread_choice_leaves_the_parallel_build_when_the_load_comes(monkeypatch):
    builds = FakeBuilds(monkeypatch)
    choice = threads.ThreadChoice()
    builds.run(choice, 100)
    assert choice.use == threads.PARALLEL
    builds.cost[threads.PARALLEL] = 10.0  # another job takes the second core
    builds.run(choice, 2)
    assert choice.use == threads.SERIAL
    # On the busy machine, the trials of the slow build stay rare: a few percent of the calls
    # (THREAD_TRIAL_CALLS timed calls each, after one that wakes the worker threads, untimed).
    _, parallel = builds.run(choice, 10_000)
    assert parallel <= (1 + threads.THREAD_TRIAL_CALLS) * (10_000 // threads.THREAD_PROBE_MAX + 8)


def test_a_parallel_trial_is_timed_on_its_second_call(monkeypatch):
    # After a run of serial calls the first parallel one is slow (threads asleep, their cache cold);
    # the trial must judge the build by the call after it, or the choice stays serial for good.
    builds = FakeBuilds(monkeypatch)
    choice = threads.ThreadChoice()
    since_parallel = [COLD_AFTER_CALLS]

    def spend(build):
        cold = build == threads.PARALLEL and since_parallel[0] >= COLD_AFTER_CALLS
        builds.now += 10.0 if cold else builds.cost[build]
        since_parallel[0] = 0 if build == threads.PARALLEL else since_parallel[0] + 1

    builds.spend = spend
    builds.run(choice, 2)  # the serial build timed: 1.0
    builds.cost[threads.PARALLEL] = 10.0  # ... and a slow start of the parallel one: serial chosen
    builds.run(choice, 2)
    assert choice.use == threads.SERIAL
    builds.cost[threads.PARALLEL] = 0.5  # the machine is idle again; threads asleep by the trial
    builds.run(choice, choice.interval + 1)
    assert choice.use == threads.PARALLEL
    _, parallel = builds.run(choice, 300)
    assert parallel >= 300 - 300 // threads.THREAD_PROBE_EVERY - 1


def test_one_slow_call_in_a_trial_does_not_decide(monkeypatch):
    # Serial in use after a slow start; the machine idle again, but the trial's first timed parallel
    # call falls on a moment's load (5x its time). The trial's median decides: two threads taken at
    # once, not the serial build kept for the next, doubled interval.
    builds = FakeBuilds(monkeypatch)
    choice = threads.ThreadChoice()
    builds.cost[threads.PARALLEL] = 10.0
    builds.run(choice, 4)
    assert choice.use == threads.SERIAL
    builds.cost[threads.PARALLEL] = 0.5
    parallel_calls = [0]

    def spend(build):
        if build == threads.PARALLEL:
            parallel_calls[0] += 1  # the first wakes the threads (untimed), the second is timed
        slow = build == threads.PARALLEL and parallel_calls[0] == 2
        builds.now += 2.5 if slow else builds.cost[build]

    builds.spend = spend
    builds.run(choice, choice.interval + 1 + threads.THREAD_TRIAL_CALLS)
    assert parallel_calls[0] >= 1 + threads.THREAD_TRIAL_CALLS and choice.use == threads.PARALLEL


def test_thread_choice_rejects_an_unknown_policy(policy):
    policy("fastest")
    with pytest.raises(ValueError, match="policy='fastest' is invalid"):
        threads.ThreadChoice().run(())


def test_serial_and_parallel_builds_of_the_vector_step_give_the_same_outputs(policy):
    # The vector env's one-call step (vector_kernel.py) in both builds: every output and the state.
    if accelerated.get_num_threads() < 2:
        pytest.skip("one numba thread: the parallel build would run serially")
    from linefollow_env import LineFollowVectorEnv

    n = threads.PARALLEL_MIN_ROBOTS
    actions = np.random.default_rng(4).integers(0, 11, (150, n))  # robots leave the route: resets
    runs = {}
    for build in ("serial", "parallel"):
        policy(build)
        env = LineFollowVectorEnv(n, route="route3", max_episode_steps=100)
        env.reset(seed=0)
        outputs = [env.step(batch)[:4] for batch in actions]
        assert env.sim.threads.calls_on[threads.PARALLEL if build == "parallel" else threads.SERIAL] == 150
        runs[build] = ([np.stack(out[1:]) for out in outputs], env.sim.float_state.copy(), env.sim.int_state.copy())
    serial, parallel = runs["serial"], runs["parallel"]
    for a, b in zip(serial[0], parallel[0], strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(serial[1], parallel[1])
    np.testing.assert_array_equal(serial[2], parallel[2])
    assert sum(int(out[1:].sum()) for out in serial[0]) > n, "too few episode ends to exercise the resets"


def test_load_tbb_keeps_a_chosen_layer_and_falls_back_without_a_usable_library(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_THREADING_LAYER", raising=False)
    assert threads.load_tbb(str(tmp_path)) is False  # no tbb wheel under this prefix: numba's default order
    library = tmp_path / threads.TBB_LIBRARIES[0]
    library.parent.mkdir(parents=True)
    library.write_bytes(b"not a shared library")
    assert threads.load_tbb(str(tmp_path)) is False  # unloadable: numba takes its next layer
    for layer in ("omp", "workqueue", "OMP"):
        monkeypatch.setenv("NUMBA_THREADING_LAYER", layer)
        assert threads.load_tbb() is False  # the user's choice of a layer without TBB stands, wheel or not
    monkeypatch.setenv("NUMBA_THREADING_LAYER", "tbb")
    assert threads.load_tbb(str(tmp_path)) is False  # chosen, but unloadable here: numba names what it misses


@pytest.mark.parametrize("layer", ["tbb", "threadsafe"])
def test_a_layer_choice_that_takes_tbb_runs_the_parallel_step_on_it(layer, tmp_path):
    """``NUMBA_THREADING_LAYER=tbb`` once found no TBB (load_tbb skipped every chosen layer) and the
    first parallel step raised "No threading layer could be loaded"; the same for the groups that
    take TBB first."""
    import subprocess
    import sys
    from pathlib import Path

    if not (Path(sys.prefix) / threads.TBB_LIBRARIES[0]).is_file():
        pytest.skip("the tbb wheel is not installed")
    script = (
        "import numba, numpy as np\n"
        "from linefollow_env import threads\n"
        "from linefollow_env import BatchSimulator, default_robot\n"
        "from linefollow_env.scenario import resolve_scenario\n"
        "threads.ThreadChoice.policy = 'parallel'\n"
        "n = threads.PARALLEL_MIN_ROBOTS\n"
        "scenario = resolve_scenario('route3')\n"
        "sim = BatchSimulator(scenario.route, default_robot(), n, scenario.floor)\n"
        "sim.reset(np.arange(n), scenario.start)\n"
        "sim.step(np.full((n, 2), 0.5))\n"
        "assert sim.threads.calls_on[threads.PARALLEL] == 1\n"
        "print(numba.threading_layer())\n"
    )
    environment = {**os.environ, "NUMBA_THREADING_LAYER": layer}
    done = subprocess.run([sys.executable, "-c", script], env=environment, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[-1] == "tbb"


def test_the_tbb_layer_runs_the_parallel_build_when_the_wheel_is_installed(policy):
    import sys
    from pathlib import Path

    import numba

    if os.environ.get("NUMBA_THREADING_LAYER", "default") != "default":
        pytest.skip("a threading layer was chosen for this run")
    if not (Path(sys.prefix) / threads.TBB_LIBRARIES[0]).is_file():
        pytest.skip("the tbb wheel is not installed: numba runs its OpenMP layer")
    policy("parallel")
    n = threads.PARALLEL_MIN_ROBOTS
    scenario = resolve_scenario("route3")
    sim = BatchSimulator(scenario.route, default_robot(), n, scenario.floor)
    sim.reset(np.arange(n), scenario.start)
    sim.step(np.full((n, 2), 0.5))
    assert sim.threads.calls_on[threads.PARALLEL] == 1
    assert numba.threading_layer() == "tbb"
