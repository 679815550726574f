"""Compile the numba kernels once, ahead of use: ``python -m linefollow_env.warmup [--jobs 2]``.

numba compiles a kernel the first time it runs and caches the machine code on disk beside the
package (``__pycache__/*.nbi``, ``*.nbc``), so only the first use after an install pays: about
35 s of CPU before a single env's first step, 50 s more before a vector env's, 90 s more before
its first two-thread step (measured on this project's 2-core machine). Processes that start
together before the cache is written (pytest-xdist workers, Ray workers) each compile the same
kernels. This module compiles them all in one go, by driving the envs that use them: the
single env, a small vector env (the serial one-call step) and a large one (the parallel builds;
those two parts run in two processes with ``--jobs 2``). ``make test`` runs it before the suite.
Without numba (no ``[fast]`` extra) there is nothing to compile and it returns at once.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

from . import accelerated, threads

#: Robots of the vector env of each part: a few (the serial builds), from the threads' cut-over on (the parallel ones).
SERIAL_ROBOTS = 4
PARALLEL_ROBOTS = threads.PARALLEL_MIN_ROBOTS
#: Steps each env is driven (the vector env's first steps reset robots, its later ones step them).
STEPS = 20
PARTS = ("serial", "parallel")


def warm(part: str) -> None:
    """Compile the kernels of ``part``: ``"serial"`` (single env, small vector env) or ``"parallel"``."""
    import gymnasium as gym

    from .vector import LineFollowVectorEnv

    if part not in PARTS:
        raise ValueError(f"part={part!r} is invalid: expected one of {list(PARTS)}")
    if part == "serial":
        for mode, action in (("manoeuvre5", 5), ("pwm", np.array([0.6, 0.6], dtype=np.float32))):
            env = gym.make("linefollow_env:LineFollow-v0", route="route3", action_mode=mode)
            env.reset(seed=0)
            for _ in range(STEPS):
                env.step(action)
            env.close()
    n = SERIAL_ROBOTS if part == "serial" else PARALLEL_ROBOTS
    saved = threads.ThreadChoice.policy
    threads.ThreadChoice.policy = part  # this part's builds, whatever the thread choice would time
    try:
        vector = LineFollowVectorEnv(n, route="route3", action_mode="manoeuvre5")
        vector.reset(seed=0)
        for _ in range(STEPS):
            vector.step(np.full(n, 5))
        vector.close()
    finally:
        threads.ThreadChoice.policy = saved


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m linefollow_env.warmup", description=__doc__.split("\n")[0])
    parser.add_argument("--jobs", type=int, choices=(1, 2), default=1, help="processes to compile in (default: 1)")
    parser.add_argument("--part", choices=PARTS, help=argparse.SUPPRESS)  # one part, in a child process
    args = parser.parse_args(argv)
    if not accelerated.AVAILABLE:
        print("numba is not installed: nothing to compile")
        return 0
    started = time.perf_counter()
    if args.part:
        warm(args.part)
        return 0
    if args.jobs == 2:
        child = subprocess.Popen([sys.executable, "-m", "linefollow_env.warmup", "--part", "parallel"])
        warm("serial")
        if child.wait() != 0:
            return child.returncode
    else:
        for part in PARTS:
            warm(part)
    print(f"numba kernels compiled and cached in {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
