"""Rendering (pygame-ce, headless) and video recording."""

from __future__ import annotations

import builtins

import gymnasium as gym
import numpy as np
import pytest

import linefollow_env  # noqa: F401

pygame = pytest.importorskip("pygame")


@pytest.fixture(autouse=True)
def headless(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")


@pytest.mark.parametrize("view", ["top", "driver"])
def test_rgb_array_frames_have_the_screen_shape_and_change_while_moving(view):
    env = gym.make("LineFollow-v0", route="route1", render_mode="rgb_array", view=view)
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(5)
    second = env.render()
    assert first.shape == second.shape == (480, 640, 3) and first.dtype == np.uint8
    assert not np.array_equal(first, second)
    assert pygame.display.get_surface() is None, "rgb_array must not open a window"


def test_top_and_driver_views_differ():
    frames = []
    for view in ("top", "driver"):
        env = gym.make("LineFollow-v0", route="route3", render_mode="rgb_array", view=view)
        env.reset(seed=0)
        frames.append(env.render())
    assert not np.array_equal(*frames)


def test_lit_sensors_are_drawn():
    env = gym.make("LineFollow-v0", route="route1", render_mode="rgb_array", view="driver")
    env.reset(seed=0)  # reading 00011000: two sensors lit
    frame = env.render()
    from linefollow_env.rendering import COLOURS

    lit = np.all(frame == np.array(COLOURS["sensor_on"], dtype=np.uint8), axis=-1)
    assert lit.sum() > 10


def test_unknown_view_is_rejected():
    with pytest.raises(ValueError, match="view='side'"):
        gym.make("LineFollow-v0", view="side")
    with pytest.raises(ValueError, match="view='side'"):  # the vector env checks at construction too
        gym.make_vec("LineFollow-v0", num_envs=2, vectorization_mode="vector_entry_point", view="side")


def test_record_video_writes_an_mp4(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.wrappers.RecordVideo(
        gym.make("LineFollow-v0", route="route1", render_mode="rgb_array", max_episode_steps=60),
        str(tmp_path / "videos"),
        episode_trigger=lambda _: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    done = False
    while not done:
        *_, terminated, truncated, _ = env.step(5)
        done = terminated or truncated
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert videos[0].read_bytes()[4:8] == b"ftyp", "not an MP4 container"


def test_missing_pygame_raises_dependency_not_installed(monkeypatch):
    import sys

    real_import = builtins.__import__

    def no_pygame(name, *args, **kwargs):
        if name == "pygame" or name.startswith("pygame."):
            raise ImportError("No module named 'pygame'")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "pygame", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_pygame)
    env = gym.make("LineFollow-v0", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(gym.error.DependencyNotInstalled, match=r"linefollow-env\[render\]"):
        env.render()


def _rotated_line_frame(view: str):
    """A frame with the line 35 degrees off the screen's axes (the robot starts turned against it)."""
    import math

    from linefollow_env import LineFollowEnv, Route, Scenario, StartPose, Straight

    route = Route([Straight(40.0)], (0.0, 0.0), 0.0, name="straight")
    scenario = Scenario("straight", route, StartPose(progress_m=10.0, heading_offset_rad=math.radians(35.0)))
    env = LineFollowEnv(route=scenario, render_mode="rgb_array", view=view)
    env.reset(seed=0)
    frame = env.render()
    return env, frame


@pytest.mark.parametrize("view", ["driver", "top"])
def test_a_rotated_line_is_a_solid_band_without_holes(view):
    from linefollow_env.rendering import COLOURS, MINIMAP_SIZE_PX, SCALE_PX_PER_M, SCREEN_SIZE_PX

    env, frame = _rotated_line_frame(view)
    renderer = env.unwrapped._renderer
    x, y, theta = (float(v) for v in env.unwrapped.sim.pose[0])
    to_screen = renderer._transform(x, y, theta)
    half_px = env.unwrapped.scenario.route.line_width_m / 2 * SCALE_PX_PER_M[view]
    # Sample the band's interior (1.5 px inside each edge) along the line, away from the robot,
    # the HUD (top left), the minimap (top right) and the screen's edges.
    s = np.linspace(0.0, 40.0, 4001)
    centre = to_screen(np.column_stack([s, np.zeros_like(s)]))
    tangent = centre[-1] - centre[0]
    tangent /= np.linalg.norm(tangent)
    normal = np.array([-tangent[1], tangent[0]])
    robot_px = to_screen(np.array([x, y]))
    width, height = SCREEN_SIZE_PX
    inside, checked = 0, 0
    for offset in np.linspace(-(half_px - 1.5), half_px - 1.5, 9):
        for cx, cy in centre + offset * normal:
            px, py = round(cx), round(cy)
            if not (2 <= px < width - 2 and 2 <= py < height - 2) or np.hypot(px - robot_px[0], py - robot_px[1]) < 90:
                continue
            if (py < 90 and px < 330) or (py < MINIMAP_SIZE_PX + 10 and px > width - MINIMAP_SIZE_PX - 10):
                continue
            checked += 1
            inside += tuple(frame[py, px]) == COLOURS["line"]
    assert checked > 1000
    assert inside == checked, f"{checked - inside} of {checked} interior pixels are not line-coloured (holes)"


def test_the_hud_has_a_panel_behind_its_text():
    import math

    from linefollow_env import LineFollowEnv, Route, Scenario, StartPose, Straight
    from linefollow_env.rendering import COLOURS

    # A line heading up-left from the screen's centre (top view): it runs under the HUD (top left).
    route = Route([Straight(40.0)], (0.0, 0.0), 3 * math.pi / 4, name="diagonal")
    env = LineFollowEnv(route=Scenario("diagonal", route, StartPose(progress_m=5.0)), render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    line = np.array(COLOURS["line"])
    is_line = (frame == line).all(axis=-1)
    assert is_line[100:200, 100:300].any(), "the line should cross this part of the screen"
    assert is_line[90:, :].sum() > 1000
    assert not is_line[8:76, 8:300].any(), "the line shows through the HUD's text"
