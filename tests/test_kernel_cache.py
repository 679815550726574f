"""numba's cache of the kernels follows every file they are compiled from (linefollow_env/kernel_cache.py).

numba alone keys a cached kernel on its defining file: the vector env's kernel, built from
``accelerated.py``'s step and ``state.py``'s columns, was loaded as valid after those files changed
(found when an edit of ``accelerated.py`` left the vector env reading noise rows out of bounds)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")
from linefollow_env import accelerated, kernel_cache, segment_search, vector_kernel

PACKAGE = Path(kernel_cache.__file__).parent

#: Run in a fresh interpreter on a copy of the package (imported as ``lfcopy``): compile (or load)
#: one cached kernel and print whether numba loaded it from the cache.
PROBE = """
import sys
sys.path.insert(0, sys.argv[1])
import lfcopy.segment_search as a
a._atan2(1.0, 2.0)
print(sum(a._atan2.stats.cache_hits.values()), sum(a._atan2.stats.cache_misses.values()))
"""


def test_every_kernel_of_the_package_is_keyed_on_all_its_sources():
    kernels = [
        segment_search._atan2,
        segment_search._nearest,
        accelerated.step_kernel,
        accelerated.reset_kernel,
        accelerated.metrics_kernel,
    ]
    kernels += [vector_kernel.vector_step_kernel, vector_kernel.vector_step_kernel_parallel]
    for kernel in kernels:
        locator = kernel._cache._impl.locator
        assert type(locator).__name__.startswith("KernelSources"), kernel
        assert locator.get_source_stamp() == kernel_cache.sources_stamp(PACKAGE)


def test_the_stamp_changes_with_any_source_and_only_with_them(tmp_path):
    for name in kernel_cache.KERNEL_SOURCES:
        shutil.copy(PACKAGE / name, tmp_path / name)
    stamp = kernel_cache.sources_stamp(tmp_path)
    assert stamp == kernel_cache.sources_stamp(PACKAGE)
    (tmp_path / "vector.py").write_text("# not a kernel source\n")
    assert kernel_cache.sources_stamp(tmp_path) == stamp
    for name in kernel_cache.KERNEL_SOURCES:
        original = (tmp_path / name).read_bytes()
        (tmp_path / name).write_bytes(original + b"\n")
        assert kernel_cache.sources_stamp(tmp_path) != stamp, name
        (tmp_path / name).write_bytes(original)
    assert kernel_cache.sources_stamp(tmp_path) == stamp


def test_a_cached_kernel_is_compiled_again_after_another_source_changed(tmp_path):
    shutil.copytree(PACKAGE, tmp_path / "lfcopy", ignore=shutil.ignore_patterns("__pycache__"))

    def cache_hits_and_misses() -> tuple[int, int]:
        out = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path)], capture_output=True, text=True, check=True)
        hits, misses = out.stdout.split()
        return int(hits), int(misses)

    assert cache_hits_and_misses() == (0, 1)  # compiled and saved
    assert cache_hits_and_misses() == (1, 0)  # loaded
    with (tmp_path / "lfcopy" / "state.py").open("a") as state_file:  # not the kernel's own file
        state_file.write("\n# a column layout that changed\n")
    assert cache_hits_and_misses() == (0, 1)  # numba's own key would have loaded the old build
    assert cache_hits_and_misses() == (1, 0)
