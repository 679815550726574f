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
