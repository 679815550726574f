"""Render one frame of each view (top, driver) to ``docs/`` (needs the ``[render]`` extra).

``python -m linefollow_experiments.docs_frames [--route route3] [--steps 1700] [--out docs]``
drives the 5-manoeuvre controller that many steps into the route and saves
``render_top_view.png`` and ``render_driver_view.png``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import linefollow_env  # noqa: F401  (registers the ids)
from linefollow_agents.manoeuvre import ManoeuvreController


def save_frames(route: str, steps: int, out: Path) -> list[Path]:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import pygame

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for view in ("top", "driver"):
        env = gym.make("LineFollow-v0", route=route, render_mode="rgb_array", view=view)
        observation, _ = env.reset(seed=0)
        controller = ManoeuvreController(5)
        for _ in range(steps):
            observation, *_ = env.step(controller.act(observation))
        frame = env.render()
        path = out / f"render_{view}_view.png"
        pygame.image.save(pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2))), str(path))
        paths.append(path)
        env.close()
    return paths


def main(argv: list[str] | None = None) -> int:
    """The command line: one line on stderr and exit 2 for a bad argument (the ``linefollow`` CLI's rules)."""
    from .cli import Parser, int_in, run, writable_dir

    prog = "python -m linefollow_experiments.docs_frames"

    def frames(rest: list[str]) -> int:
        parser = Parser(prog=prog, description=__doc__)
        parser.add_argument("--route", default="route3", help="a shipped route or a scenario file")
        parser.add_argument("--steps", type=int_in(0), default=1700, help="5-manoeuvre steps before the frame")
        parser.add_argument("--out", default="docs", help="folder the PNGs go to")
        args = parser.parse_args(rest)
        for path in save_frames(args.route, args.steps, writable_dir(args.out)):
            print(path)
        return 0

    return run(prog, frames, sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    raise SystemExit(main())
