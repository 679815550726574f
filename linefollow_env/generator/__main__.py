"""``python -m linefollow_env.generator [N] [PRESET ...]``: the completion study of the hand-coded
3- and 5-manoeuvre modes on the routes of seeds 0..N-1 of each preset (default: all, N = 1000).

A ``__main__`` module of its own, so running it does not re-execute the generator module that
``import linefollow_env`` has already imported (runpy's "found in sys.modules" warning).
"""

from __future__ import annotations

import sys
import time

from . import PRESETS, RouteGeneratorConfig, completion_study


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        n = int(argv[0]) if argv else 1000
    except ValueError:
        n = 0
    if n < 1:
        print(
            f"python -m linefollow_env.generator: N={argv[0]!r} is invalid: expected a positive integer (routes)",
            file=sys.stderr,
        )
        return 2
    presets = argv[1:] or list(PRESETS)
    unknown = [p for p in presets if p not in PRESETS]
    if unknown:
        print(
            f"python -m linefollow_env.generator: preset {unknown[0]!r} is invalid: expected one of {list(PRESETS)}",
            file=sys.stderr,
        )
        return 2
    for preset in presets:
        config = RouteGeneratorConfig.coerce(preset)
        for levels in (3, 5):
            start = time.perf_counter()
            study = completion_study(n, config=config, levels=levels)
            elapsed = time.perf_counter() - start
            rate = f"{study['completed']}/{study['n']} completed ({100 * study['rate']:.1f} %)"
            print(
                f"{preset:12s} {levels}-manoeuvre: {rate}, lateral RMSE {study['lateral_rmse_m']:.4f} m, "
                f"in {elapsed:.1f} s"
            )
            print("  causes:", dict(study["causes"]))
            for failure in study["failures"][:10]:
                print("  ", failure)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
