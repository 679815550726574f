"""Which build of the step kernel runs: the serial one or the parallel one on all numba threads.

:class:`ThreadChoice` times both now and then and runs the one that has lately been faster (the
kernels themselves live in ``accelerated.py``; results never depend on the choice).
"""

from __future__ import annotations

import ctypes
import os
import sys
import time
from pathlib import Path
from typing import Any

from . import accelerated

#: From this many robots on, the kernel may run its loop on all cores (threads cost ~10 us a call).
PARALLEL_MIN_ROBOTS = 1024
#: Calls between two trial runs of the kernel build not in use, so that the choice follows the load;
#: each trial that confirms the choice doubles the interval, up to THREAD_PROBE_MAX calls.
THREAD_PROBE_EVERY = 32
THREAD_PROBE_MAX = 1024
#: Weight of a new timing in the running mean time per call of the build in use.
THREAD_TIMING_WEIGHT = 0.25
#: Timed calls of a trial; the trial's figure is their median. On a shared host one call in ten or
#: so runs 1.5-3x long (the other core taken for a moment); a single timed call that fell on one
#: kept the serial build in use at N = 16384 for a quarter of the benchmark's steps, where two
#: threads ran 1.8x faster in every call around it.
THREAD_TRIAL_CALLS = 3
#: ``ThreadChoice.policy`` values: "auto" (the faster build lately), "parallel" (always on all
#: numba threads), "serial" (always one thread); the benchmark sets them to show thread scaling.
THREAD_POLICIES = ("auto", "parallel", "serial")
SERIAL, PARALLEL = 0, 1
#: The TBB runtime as the ``tbb`` wheel (the ``[fast]`` extra) installs it, under the environment's prefix.
TBB_LIBRARIES = ("lib/libtbb.so.12", "lib/libtbb.12.dylib")
#: ``NUMBA_THREADING_LAYER`` values under which numba takes TBB when it can load it: its default
#: order, "tbb" itself, and the safe / threadsafe / forksafe groups, which list TBB first; "omp" and
#: "workqueue" name a layer without it.
TBB_LAYER_CHOICES = ("default", "tbb", "safe", "threadsafe", "forksafe")


def load_tbb(prefix: str = sys.prefix) -> bool:
    """Make numba's TBB threading layer loadable, if the ``tbb`` wheel is installed: whether it is.

    numba tries its threading layers in the order TBB (work stealing: a worker that is late, or
    descheduled, leaves its share of the loop to the others), OpenMP (fixed halves), workqueue, and
    takes the first that loads. pip's ``tbb`` puts ``libtbb`` under the environment's ``lib/``, where
    the loader does not look, so numba finds no TBB and falls back to OpenMP; loading the library
    here, before numba starts its threads, lets numba's own look-up find it. Without the wheel
    nothing changes (OpenMP, as before); a layer the user chose (``NUMBA_THREADING_LAYER``) is kept:
    TBB is loaded only for a choice that may take it (:data:`TBB_LAYER_CHOICES`; with "tbb" itself,
    skipping it left numba no layer it could load: the first parallel step raised)."""
    layer = os.environ.get("NUMBA_THREADING_LAYER", "default").strip().lower() or "default"
    if not accelerated.AVAILABLE or layer not in TBB_LAYER_CHOICES:
        return False
    for name in TBB_LIBRARIES:
        library = Path(prefix) / name
        if library.is_file():
            try:
                ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
            except OSError:  # an unusable build: numba takes its next layer
                return False
            return True
    return False


load_tbb()


class ThreadChoice:
    """Runs a step on all numba threads or on one, whichever has lately been faster.

    A parallel region ends when its slowest thread does: on a machine whose other cores are busy
    with other jobs the worker threads wait to be scheduled, and two threads ran ~10x slower than
    one (measured on the 2-core machine while two other jobs ran); on an idle machine they run
    ~1.8x faster. Results never depend on the choice (every robot's step is the same operations
    on its own rows); only the time does.

    The build in use keeps a running mean of its time per call. The other one is tried after
    :data:`THREAD_PROBE_EVERY` calls, and that trial's time *replaces* its figure (a figure from
    long ago says nothing of the load now: blended into a mean, one slow early timing kept the
    parallel build out for thousands of calls after the load had gone); the faster figure then
    decides. A trial is :data:`THREAD_TRIAL_CALLS` timed calls in a row, its figure their median
    (one call that a moment's load made slow does not decide); a trial of the parallel build starts
    with one more call, untimed: it wakes the worker threads. While trials confirm the choice they
    come ever more rarely (a call of the slow build costs up to ~10 serial steps on a busy
    machine), up to every :data:`THREAD_PROBE_MAX` calls. ``calls_on`` counts the calls run on each build (the benchmark
    reports the share).
    """

    policy = "auto"

    def __init__(self) -> None:
        self.seconds = [0.0, 0.0]  # time per call: serial, parallel (0: not yet timed)
        self.runs = [0, 0]  # a build's first run is not timed (it loads or compiles the build)
        self.calls_on = [0, 0]
        self.use = SERIAL  # the build chosen
        self.calls = 0  # calls since the last trial
        self.interval = THREAD_PROBE_EVERY  # calls until the next trial of the build not in use
        self.warmed = False  # the parallel trial's untimed first call has run
        self.trial_times: list[float] = []  # the timed calls of the trial under way

    def run(self, arguments: tuple, kernels: tuple[Any, Any] | None = None) -> Any:
        """Run ``kernels`` (serial build, parallel build; default the step kernel's) on
        ``arguments``, one of the two builds: the kernel's return value."""
        if self.policy not in THREAD_POLICIES:
            raise ValueError(f"ThreadChoice.policy={self.policy!r} is invalid: expected one of {list(THREAD_POLICIES)}")
        builds = kernels or (accelerated.step_kernel, accelerated.step_kernel_parallel)
        if self.policy == "serial" or accelerated.get_num_threads() < 2:
            return self._run(SERIAL, builds, arguments)[1]
        if self.policy == "parallel":
            return self._run(PARALLEL, builds, arguments)[1]
        untimed = [k for k in (SERIAL, PARALLEL) if self.seconds[k] == 0.0]
        self.calls += 1
        trial = not untimed and (bool(self.trial_times) or self.calls >= self.interval)
        if trial and self.use == SERIAL and not self.warmed:
            # A parallel trial's first call wakes the worker threads and moves their half of the
            # state into their core's cache: timed, it lost to the serial build even where two
            # threads run 1.9x faster, and the trials then grew rarer (the benchmark's N=4096 run
            # stayed on one thread in 98 % of its steps). That call is run, not timed.
            self.warmed = True
            self.calls -= 1  # the timed trial is the next call
            return self._run(PARALLEL, builds, arguments)[1]
        build = untimed[0] if untimed else (1 - self.use if trial else self.use)
        elapsed, result = self._run(build, builds, arguments)
        self.runs[build] += 1
        if self.runs[build] == 1:
            return result
        mean = self.seconds[build]
        if trial:  # a fresh figure: the median of the trial's calls
            self.trial_times.append(elapsed)
            if len(self.trial_times) < THREAD_TRIAL_CALLS:
                return result
            self.seconds[build] = sorted(self.trial_times)[len(self.trial_times) // 2]
            self.trial_times, self.warmed = [], False
        elif mean == 0.0:  # a first timing
            self.seconds[build] = elapsed
        else:
            self.seconds[build] = mean + THREAD_TIMING_WEIGHT * (elapsed - mean)
        if untimed and len(untimed) > 1:
            return result
        faster = SERIAL if self.seconds[SERIAL] <= self.seconds[PARALLEL] else PARALLEL
        if trial:
            self.calls = 0
            self.interval = THREAD_PROBE_EVERY if faster != self.use else min(2 * self.interval, THREAD_PROBE_MAX)
        self.use = faster
        return result

    def _run(self, build: int, builds: tuple[Any, Any], arguments: tuple) -> tuple[float, Any]:
        """Run ``builds[build]`` (SERIAL or PARALLEL) on ``arguments``: the seconds it took, its result."""
        start = time.perf_counter()
        result = builds[build](*arguments)
        self.calls_on[build] += 1
        return time.perf_counter() - start, result
