"""``python -m linefollow_env.generator [N]``: the completion study of the 5-manoeuvre mode on N generated routes.

A ``__main__`` module of its own, so running it does not re-execute the generator module that
``import linefollow_env`` has already imported (runpy's "found in sys.modules" warning).
"""

from __future__ import annotations

import sys
import time

from . import completion_study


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
    start = time.perf_counter()
    study = completion_study(n)
    elapsed = time.perf_counter() - start
    print(f"{study['completed']}/{study['n']} completed ({100 * study['rate']:.1f} %) in {elapsed:.1f} s")
    print("causes:", dict(study["causes"]))
    for failure in study["failures"][:50]:
        print(failure)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
