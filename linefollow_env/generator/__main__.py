"""``python -m linefollow_env.generator [N] [PRESET ...]``: the completion study of the hand-coded
3- and 5-manoeuvre modes on the routes of seeds 0..N-1 of each preset (default: all, N = 1000).

A ``__main__`` module of its own, so running it does not re-execute the generator module that
``import linefollow_env`` has already imported (runpy's "found in sys.modules" warning).
"""

from __future__ import annotations

import argparse
import sys
import time

from . import MAX_BATCH_ROUTES, PRESETS, RouteGeneratorConfig, completion_study


def _routes(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_BATCH_ROUTES:
        raise argparse.ArgumentTypeError(f"N={text!r} is invalid: expected an integer 1..{MAX_BATCH_ROUTES} (routes)")
    return n


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m linefollow_env.generator",
        description="Completion study of the hand-coded 3- and 5-manoeuvre modes on generated routes, per preset.",
    )
    parser.add_argument("n", nargs="?", type=_routes, default=1000, metavar="N", help="routes per preset: seeds 0..N-1")
    parser.add_argument("presets", nargs="*", metavar="PRESET", help=f"any of {list(PRESETS)} (default: all)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    n, presets = args.n, args.presets or list(PRESETS)
    unknown = [p for p in presets if p not in PRESETS]
    if unknown:
        parser.error(f"preset {unknown[0]!r} is invalid: expected one of {list(PRESETS)}")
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
