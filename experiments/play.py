"""linefollow play: drive the robot by keyboard, for teaching and for debugging routes.

Manoeuvre modes: the left/right arrows step the manoeuvre level one level left/right (hold to
keep turning harder), down returns to straight. PWM mode: up/down raise/lower both duties by a
small step (DUTY_STEP), left/right shift duty from one wheel to the other. Steer mode: left/right
step the steering by STEER_STEP, down returns to straight (the speed is always cruise). r restarts, v toggles the
top/driver view, Esc or closing the window quits. Needs the [render] extra (pygame-ce).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: PWM change per key press.
DUTY_STEP = 0.05
#: Steering change per key press (steer mode; full scale 1 is the 5-manoeuvre mode's hardest turn).
STEER_STEP = 0.1
KEYS = ("left", "right", "up", "down")


def next_action(action: Any, key: str, action_mode: str, levels: int, cruise_duty: float) -> Any:
    """The action after pressing ``key`` (one of :data:`KEYS`), from the current ``action``."""
    if key not in KEYS:
        raise ValueError(f"key={key!r} is invalid: expected one of {KEYS}")
    if action_mode == "pwm":
        left, right = (float(v) for v in action)
        change = {
            "up": (DUTY_STEP, DUTY_STEP),
            "down": (-DUTY_STEP, -DUTY_STEP),
            "left": (-DUTY_STEP, DUTY_STEP),
            "right": (DUTY_STEP, -DUTY_STEP),
        }[key]
        return np.clip(np.array([left + change[0], right + change[1]], dtype=np.float32), -1.0, 1.0)
    if action_mode == "steer":
        steer = float(action[0])
        steer = {"left": steer - STEER_STEP, "right": steer + STEER_STEP, "up": steer, "down": 0.0}[key]
        return np.clip(np.array([steer], dtype=np.float32), -1.0, 1.0)
    level = int(action) - levels
    if key == "left":
        level = max(level - 1, -levels)
    elif key == "right":
        level = min(level + 1, levels)
    elif key == "down":
        level = 0
    return level + levels


def initial_action(action_mode: str, levels: int, cruise_duty: float) -> Any:
    if action_mode == "pwm":
        return np.array([cruise_duty, cruise_duty], dtype=np.float32)
    if action_mode == "steer":
        return np.zeros(1, dtype=np.float32)
    return levels


def main(argv: list[str] | None = None) -> int:
    from .cli import Parser

    parser = Parser(prog="linefollow play", description=__doc__)
    parser.add_argument(
        "--route", default="route1", help="a shipped scenario's name (route1..route4, competition1..4, ..) or a file"
    )
    parser.add_argument(
        "--mode",
        default="manoeuvre5",
        choices=["manoeuvre3", "manoeuvre5", "pwm", "steer"],
        help="action mode: the paper's 3- or 5-manoeuvre commands, the two duties, or steering at cruise",
    )
    parser.add_argument("--view", default="top", choices=["top", "driver"], help="the observer's or the driver's view")
    args = parser.parse_args(argv)

    import gymnasium as gym
    import pygame

    import linefollow_env  # noqa: F401  (registers the ids)
    from linefollow_env.scenario import resolve_scenario

    resolve_scenario(args.route)  # a bad file is reported before a window opens

    env = gym.make(
        "linefollow_env:LineFollow-v0", route=args.route, action_mode=args.mode, render_mode="human", view=args.view
    )
    base = env.unwrapped
    cruise = base.robot.manoeuvres.cruise_duty
    action = initial_action(args.mode, base.levels, cruise)
    env.reset(seed=0)
    names = {pygame.K_LEFT: "left", pygame.K_RIGHT: "right", pygame.K_UP: "up", pygame.K_DOWN: "down"}
    running = True
    while running:
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                running = False
            elif event.type == pygame.KEYDOWN and event.key in names:
                action = next_action(action, names[event.key], args.mode, base.levels, cruise)
            elif event.type == pygame.KEYDOWN and event.key == pygame.K_r:
                env.reset()
                action = initial_action(args.mode, base.levels, cruise)
            elif event.type == pygame.KEYDOWN and event.key == pygame.K_v:
                base.view = "driver" if base.view == "top" else "top"
                base.close()
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            print(f"episode over: completed={info.get('is_success')}, metrics={info.get('episode_metrics')}")
            env.reset()
            action = initial_action(args.mode, base.levels, cruise)
    env.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    from .cli import module_main

    raise SystemExit(module_main("play"))
