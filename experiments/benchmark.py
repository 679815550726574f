"""``linefollow benchmark``: speed against Gymnasium's own envs, measured in one process.

Prints a table of medians (with the spread over repetitions) and ratios, and writes it as JSON:

* single-env ``step`` rate through ``gym.make`` for each action mode vs ``CartPole-v1``;
* ``reset`` time on each paper route;
* the native vector env's robot-steps/s at N = 1 .. 16384 vs ``CartPoleVectorEnv``, with one
  constant action and with random valid actions: for both envs alike, ``RANDOM_BATCHES`` batches
  drawn before the timing from the env's own seeded ``action_space.sample()`` and cycled through,
  so neither env's time holds any sampling (robots leave the route and the env's autoresets are
  counted in the time, as CartPole's are);
* all vector figures from ``STEADY_STATE_STEPS`` untimed steps after the reset on, so that
  episodes end and reset at their steady rate in the timed steps (printed per 1000 robot-steps);
* thread scaling at N = 4096 and 16384 (random actions): the kernel on one numba thread, on all
  of them, and the automatic choice between the two that the env makes (``ThreadChoice``);
* per-step cost on a ~10 km route vs a 50 m route (N = 1024);
* SB3 PPO training throughput (fps) through our adapter vs ``DummyVecEnv`` of single envs
  (skipped without the ``[train]`` extra);
* memory per robot of the vector env at N = 16384 (tracemalloc: every array the env holds);
* Gymnasium's own ``gymnasium.utils.performance`` figures beside ours: ``benchmark_step`` (steps/s
  through ``gym.make`` with random actions sampled each step, resets on episode ends counted in
  the time) and ``benchmark_init`` (``gym.make`` + first reset per second), for each id and
  ``CartPole-v1``; one run of ``--gym-seconds`` each.

Each figure: a warm-up, then ``--repeats`` timed repetitions; the median and the min..max spread.
It is a benchmark, not a test: nothing here asserts a speed.
"""

from __future__ import annotations

import math
import statistics
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv
from gymnasium.utils.performance import benchmark_init, benchmark_step

import linefollow_env  # noqa: F401  (registers the ids)
from linefollow_env import LineFollowVectorEnv, accelerated, threads
from linefollow_env.jsonio import write_json
from linefollow_env.route import Arc, Route, Straight
from linefollow_env.scenario import Scenario

VECTOR_SIZES = (1, 64, 1024, 4096, 16384)
SINGLE_IDS = ("LineFollowManoeuvre3-v0", "LineFollowManoeuvre5-v0", "LineFollowPWM-v0")
#: Seconds per gymnasium.utils.performance figure (its own default is 5).
GYM_SECONDS = 2.0
GYM_SECONDS_QUICK = 0.5
ROBOT_STEPS_PER_REPEAT = 200_000
#: At most this many env steps per repetition (N = 1 would otherwise take 200 000 steps).
MAX_STEPS_PER_REPEAT = 20_000
#: Distinct random action batches cycled through (sampled once, so sampling is not timed).
RANDOM_BATCHES = 16
#: Untimed steps after the reset, before any timing: longer than an episode under random actions
#: (~120 steps on Route-3, ~20 for CartPole), so the timed steps hold resets at their steady rate.
#: Without them a repetition at N = 16384 (12 steps) timed the first episodes' reset-free start.
STEADY_STATE_STEPS = 300
#: The last of those steps, over which the episode ends per robot-step are counted (reported).
COUNTED_STEPS = 100
#: Sizes at which the thread scaling is measured.
THREAD_SIZES = (4096, 16384)
TARGETS = {
    "single_step_ratio": 0.7,
    "vector_4096_ratio": 0.5,
    "vector_16384_rate": 12e6,
    "reset_ms": 1.0,
    "long_route_cost_ratio": 1.2,
    "bytes_per_robot": 1024,
}


def measure(run: Callable[[], float], repeats: int) -> dict[str, float]:
    """Median, min and max of ``run()`` (a rate or a time) over repeats, after one warm-up."""
    run()
    values = [run() for _ in range(repeats)]
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def single_step_rate(make: Callable[[], gym.Env], steps: int) -> Callable[[], float]:
    env = make()
    env.action_space.seed(0)  # before sampling: the same 256 actions every run (ours and CartPole's alike)
    actions = [env.action_space.sample() for _ in range(256)]
    env.reset(seed=0)

    def run() -> float:
        start = time.perf_counter()
        for k in range(steps):
            _, _, terminated, truncated, _ = env.step(actions[k & 255])
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - start)

    return run


def vector_rate(
    env: Any, n: int, random_actions: bool = False, stats: dict[str, float] | None = None
) -> Callable[[], float]:
    """Robot-steps/s of ``env.step``: one constant action batch, or ``RANDOM_BATCHES`` random valid
    batches in turn (robots leave the route; the env's autoresets happen inside the timed steps),
    from ``STEADY_STATE_STEPS`` steps after the reset on. ``stats`` (if given) receives
    ``episode_ends_per_robot_step``, counted over the last ``COUNTED_STEPS`` of those steps."""
    env.reset(seed=0)
    env.action_space.seed(0)
    batches = [np.asarray(env.action_space.sample()) for _ in range(RANDOM_BATCHES if random_actions else 1)]
    steps = max(5, min(MAX_STEPS_PER_REPEAT, ROBOT_STEPS_PER_REPEAT // n))
    ends = 0
    for k in range(STEADY_STATE_STEPS):
        _, _, terminated, truncated, _ = env.step(batches[k % len(batches)])
        if k >= STEADY_STATE_STEPS - COUNTED_STEPS:
            ends += int(np.count_nonzero(terminated | truncated))
    if stats is not None:
        stats["episode_ends_per_robot_step"] = ends / (COUNTED_STEPS * n)

    def run() -> float:
        start = time.perf_counter()
        for k in range(steps):
            env.step(batches[k % len(batches)])
        return n * steps / (time.perf_counter() - start)

    return run


def thread_scaling(n: int, repeats: int) -> dict[str, Any]:
    """Random-action robot-steps/s at ``n`` with the kernel on one thread, on all numba threads,
    and with the env's automatic choice (numba's thread count: ``threads``)."""
    out: dict[str, Any] = {"threads": accelerated.get_num_threads()}
    try:
        for policy in ("serial", "parallel", "auto"):
            threads.ThreadChoice.policy = policy
            env = LineFollowVectorEnv(n, route="route3")
            out[policy] = measure(vector_rate(env, n, True), repeats)
            if policy == "auto":
                out["auto_parallel_share"] = parallel_share(env)
    finally:
        threads.ThreadChoice.policy = "auto"
    out["parallel_speedup"] = out["parallel"]["median"] / out["serial"]["median"]
    return out


def parallel_share(env: LineFollowVectorEnv) -> float:
    """The share of ``env``'s kernel steps that ran on all numba threads (the rest: on one)."""
    serial, parallel = env.sim.threads.calls_on
    return parallel / max(1, serial + parallel)


def long_route(length_m: float) -> Scenario:
    """A winding route of about ``length_m``: straights and alternating 40 m-radius arcs."""
    pieces: list[Straight | Arc] = []
    total, sign = 0.0, 1.0
    while total < length_m:
        pieces += [Straight(20.0), Arc(40.0, sign * math.radians(30))]
        total += 20.0 + 40.0 * math.radians(30)
        sign = -sign
    route = Route(pieces, (0.0, 0.0), math.pi / 2, name=f"winding_{length_m:.0f}m")
    return Scenario(route.name, route)


def memory_per_robot(n: int) -> float:
    """Bytes held per robot by a vector env of ``n`` robots after a reset and a step.

    A small env is built and stepped first, so imports and the numba compilation (one-off,
    not per robot) are not counted."""
    warm = LineFollowVectorEnv(2, route="route3")
    warm.reset(seed=0)
    warm.step(np.full(2, 5))
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    env = LineFollowVectorEnv(n, route="route3")
    env.reset(seed=0)
    env.step(np.full(n, 5))
    used = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    del env
    return used / n


def sb3_fps(repeats: int) -> dict[str, Any] | None:
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv

        from linefollow_agents.sb3 import LineFollowSB3VecEnv
    except ImportError:
        return None
    n, timesteps = 16, 16 * 256

    def train(make_env: Callable[[], Any]) -> Callable[[], float]:
        def run() -> float:
            model = PPO("MlpPolicy", make_env(), n_steps=256, batch_size=1024, n_epochs=1, seed=0, device="cpu")
            start = time.perf_counter()
            model.learn(total_timesteps=timesteps)
            return timesteps / (time.perf_counter() - start)

        return run

    ours = measure(train(lambda: LineFollowSB3VecEnv(n, route="route1", action_mode="pwm")), repeats)
    dummy = measure(
        train(lambda: DummyVecEnv([lambda: gym.make("LineFollowPWM-v0", route="route1") for _ in range(n)])), repeats
    )
    return {"num_envs": n, "ours_fps": ours, "dummy_fps": dummy, "ratio": ours["median"] / dummy["median"]}


def gymnasium_figures(seconds: float) -> dict[str, dict[str, float]]:
    """``benchmark_step`` (steps/s) and ``benchmark_init`` (inits/s) of gymnasium.utils.performance,
    with their ratios to ``CartPole-v1``'s."""
    out: dict[str, dict[str, float]] = {}
    for env_id in ("CartPole-v1", *SINGLE_IDS):
        kwargs = {} if env_id == "CartPole-v1" else {"route": "route1"}
        env = gym.make(env_id, **kwargs)
        env.action_space.seed(0)
        out[env_id] = {
            "benchmark_step_per_s": benchmark_step(env, target_duration=seconds, seed=0),
            "benchmark_init_per_s": benchmark_init(lambda e=env_id, k=kwargs: gym.make(e, **k), seconds, seed=0),
        }
    cartpole = out["CartPole-v1"]
    for env_id in SINGLE_IDS:
        for key in ("benchmark_step_per_s", "benchmark_init_per_s"):
            out[env_id][key.replace("_per_s", "_ratio")] = out[env_id][key] / cartpole[key]
    return out


def run_benchmark(repeats: int = 5, quick: bool = False, gym_seconds: float | None = None) -> dict[str, Any]:
    steps = 2_000 if quick else 20_000
    sizes = VECTOR_SIZES[:3] if quick else VECTOR_SIZES
    results: dict[str, Any] = {"repeats": repeats}
    cartpole = measure(single_step_rate(lambda: gym.make("CartPole-v1"), steps), repeats)
    results["single"] = {"CartPole-v1": cartpole}
    for env_id in SINGLE_IDS:
        rate = measure(single_step_rate(lambda env_id=env_id: gym.make(env_id, route="route1"), steps), repeats)
        results["single"][env_id] = {**rate, "ratio": rate["median"] / cartpole["median"]}

    results["reset_ms"] = {}
    for route in ("route1", "route2", "route3", "route4"):
        env = gym.make("LineFollow-v0", route=route)

        def reset_time(env: gym.Env = env) -> float:
            start = time.perf_counter()
            for _ in range(200):
                env.reset()
            return (time.perf_counter() - start) / 200 * 1e3

        results["reset_ms"][route] = measure(reset_time, repeats)

    results["vector"] = {}
    for n in sizes:
        env, cartpole_env = LineFollowVectorEnv(n, route="route3"), CartPoleVectorEnv(n)
        ends: dict[str, float] = {}
        cartpole_ends: dict[str, float] = {}
        ours = measure(vector_rate(env, n, True, ends), repeats)
        share = parallel_share(env)
        theirs = measure(vector_rate(cartpole_env, n, True, cartpole_ends), repeats)
        ours_constant = measure(vector_rate(env, n), repeats)
        theirs_constant = measure(vector_rate(cartpole_env, n), repeats)
        results["vector"][n] = {
            "ours": ours,
            "parallel_share": share,
            "CartPoleVectorEnv": theirs,
            "ratio": ours["median"] / theirs["median"],
            "episode_ends_per_robot_step": ends["episode_ends_per_robot_step"],
            "CartPoleVectorEnv_episode_ends_per_robot_step": cartpole_ends["episode_ends_per_robot_step"],
            "ours_constant": ours_constant,
            "CartPoleVectorEnv_constant": theirs_constant,
            "ratio_constant": ours_constant["median"] / theirs_constant["median"],
        }
    results["threads"] = {n: thread_scaling(n, repeats) for n in THREAD_SIZES if n in sizes}

    long, short = long_route(10_000.0), long_route(50.0)
    cost = {}
    for name, scenario in (("10km", long), ("50m", short)):
        rate = measure(vector_rate(LineFollowVectorEnv(1024, route=scenario), 1024), repeats)
        cost[name] = {"route_length_m": scenario.route.total_length_m, "robot_steps_per_s": rate}
    cost["cost_ratio"] = cost["50m"]["robot_steps_per_s"]["median"] / cost["10km"]["robot_steps_per_s"]["median"]
    results["route_length"] = cost
    results["bytes_per_robot_16384"] = memory_per_robot(1024 if quick else 16384)
    results["sb3"] = None if quick else sb3_fps(max(1, repeats // 2))
    seconds = gym_seconds if gym_seconds is not None else (GYM_SECONDS_QUICK if quick else GYM_SECONDS)
    results["gymnasium_performance"] = {"seconds": seconds, **gymnasium_figures(seconds)}
    return results


def target_checks(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Each target of :data:`TARGETS` that this run measured: the measured median, the bound, met or not."""
    checks: dict[str, dict[str, Any]] = {}

    def check(key: str, name: str, value: float, at_least: bool) -> None:
        bound = TARGETS[key]
        checks[name] = {
            "value": value,
            "target": (">= " if at_least else "<= ") + f"{bound:g}",
            "met": bool(value >= bound if at_least else value <= bound),
        }

    for env_id, value in results["single"].items():
        if "ratio" in value:
            check("single_step_ratio", f"single {env_id} ratio", value["ratio"], True)
    for route, value in results["reset_ms"].items():
        check("reset_ms", f"reset {route} ms", value["median"], False)
    if 4096 in results["vector"]:
        check("vector_4096_ratio", "vector N=4096 ratio", results["vector"][4096]["ratio"], True)
    if 16384 in results["vector"]:
        check("vector_16384_rate", "vector N=16384 robot-steps/s", results["vector"][16384]["ours"]["median"], True)
    check("long_route_cost_ratio", "route length cost ratio", results["route_length"]["cost_ratio"], False)
    check("bytes_per_robot", "memory bytes per robot", results["bytes_per_robot_16384"], False)
    return checks


def _verdict(check: dict[str, Any]) -> str:
    return f"(target {check['target']}: {'met' if check['met'] else 'NOT met'})"


def format_results(results: dict[str, Any]) -> str:
    def spread(m: dict[str, float], fmt: str = "{:,.0f}") -> str:
        return f"{fmt.format(m['median'])} ({fmt.format(m['min'])}..{fmt.format(m['max'])})"

    checks = target_checks(results)
    lines = ["single env, steps/s through gym.make (median (min..max)):"]
    for name, value in results["single"].items():
        ratio = f"   ratio {value['ratio']:.2f} {_verdict(checks[f'single {name} ratio'])}" if "ratio" in value else ""
        lines.append(f"  {name:<26}{spread(value):>34}{ratio}")
    lines.append("reset, ms per call:")
    for route, value in results["reset_ms"].items():
        lines.append(f"  {route:<26}{spread(value, '{:.3f}'):>34}   {_verdict(checks[f'reset {route} ms'])}")
    lines.append(
        f"vector env, robot-steps/s, ours vs CartPoleVectorEnv, random valid actions ({RANDOM_BATCHES} batches "
        "sampled before the timing and cycled, for both; resets counted):"
    )
    for n, value in results["vector"].items():
        verdict = f"   {_verdict(checks['vector N=4096 ratio'])}" if n == 4096 else ""
        if n == 16384 and "vector N=16384 robot-steps/s" in checks:
            verdict = f"   {_verdict(checks['vector N=16384 robot-steps/s'])}"
        lines.append(
            f"  N={n:<6} ours {spread(value['ours']):>32}   CartPole {spread(value['CartPoleVectorEnv']):>34}"
            f"   ratio {value['ratio']:.3f}   2 threads in {value['parallel_share']:.0%} of steps   episodes "
            f"ended per 1000 robot-steps: ours {value['episode_ends_per_robot_step'] * 1e3:.1f}, CartPole "
            f"{value['CartPoleVectorEnv_episode_ends_per_robot_step'] * 1e3:.1f}{verdict}"
        )
    if any("ours_constant" in value for value in results["vector"].values()):
        lines.append("vector env, robot-steps/s, one constant action:")
        for n, value in results["vector"].items():
            lines.append(
                f"  N={n:<6} ours {spread(value['ours_constant']):>32}   CartPole "
                f"{spread(value['CartPoleVectorEnv_constant']):>34}   ratio {value['ratio_constant']:.3f}"
            )
    for n, value in results.get("threads", {}).items():
        lines.append(
            f"threads, N={n}, random actions: 1 thread {spread(value['serial'])}, {value['threads']} threads "
            f"{spread(value['parallel'])} ({value['parallel_speedup']:.2f}x), automatic {spread(value['auto'])} "
            f"(all threads in {value['auto_parallel_share']:.0%} of steps)"
        )
    cost = results["route_length"]
    lines.append(
        f"route length: 50 m {cost['50m']['robot_steps_per_s']['median']:,.0f} vs "
        f"{cost['10km']['route_length_m'] / 1000:.1f} km {cost['10km']['robot_steps_per_s']['median']:,.0f} "
        f"robot-steps/s: cost ratio {cost['cost_ratio']:.3f} {_verdict(checks['route length cost ratio'])}"
    )
    lines.append(
        f"memory per robot: {results['bytes_per_robot_16384']:.0f} bytes {_verdict(checks['memory bytes per robot'])}"
    )
    if results.get("sb3"):
        sb3 = results["sb3"]
        lines.append(
            f"SB3 PPO fps, {sb3['num_envs']} envs: adapter {spread(sb3['ours_fps'])} vs DummyVecEnv "
            f"{spread(sb3['dummy_fps'])}: ratio {sb3['ratio']:.2f}"
        )
    gym_figures = results.get("gymnasium_performance")
    if gym_figures:
        lines.append(
            f"gymnasium.utils.performance ({gym_figures['seconds']:g} s each; random actions sampled per "
            "step, resets counted):"
        )
        for name, value in gym_figures.items():
            if name == "seconds":
                continue
            ratios = (
                f"   ratios {value['benchmark_step_ratio']:.2f} / {value['benchmark_init_ratio']:.2f}"
                if "benchmark_step_ratio" in value
                else ""
            )
            lines.append(
                f"  {name:<26}benchmark_step {value['benchmark_step_per_s']:>10,.0f} steps/s   "
                f"benchmark_init {value['benchmark_init_per_s']:>8,.0f} /s{ratios}"
            )
    lines.append(f"targets met: {sum(c['met'] for c in checks.values())} of {len(checks)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from .cli import Parser, float_in, int_in, writable_file

    parser = Parser(prog="linefollow benchmark", description=__doc__)
    parser.add_argument("--repeats", type=int_in(1), default=5, help="timed repetitions per figure")
    parser.add_argument("--quick", action="store_true", help="fewer steps and sizes (a smoke run)")
    parser.add_argument(
        "--gym-seconds",
        type=float_in(0.0, low_open=True, unit=" s"),
        default=None,
        help=f"seconds per gymnasium.utils.performance figure (default {GYM_SECONDS:g}, "
        f"{GYM_SECONDS_QUICK:g} with --quick)",
    )
    parser.add_argument("--out", default="results/benchmark.json", help="JSON output")
    args = parser.parse_args(argv)
    out = writable_file(args.out, suffix=".json", make_folder=True)
    results = run_benchmark(args.repeats, args.quick, args.gym_seconds)
    text = format_results(results)
    print(text)
    write_json(out, {**results, "targets": target_checks(results)}, default=str)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    from .cli import module_main

    raise SystemExit(module_main("benchmark"))
