"""linefollow view's drawing: the legend and the scale bar never sit on the scenario."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from linefollow_experiments.view_scenario import emptiest_corner


def test_the_scale_bar_goes_to_a_corner_with_nothing_in_it():
    lo, hi = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    start = np.array([[9.5, 0.5]])  # a start pose in the lower right
    line = np.column_stack([np.linspace(0.5, 9.5, 50), np.full(50, 9.5)])  # a line along the top
    assert emptiest_corner(np.concatenate([start, line]), lo, hi) == "lower left"
    assert emptiest_corner(line, lo, hi) == "lower right"


def test_view_puts_its_legend_below_the_drawing(tmp_path, monkeypatch):
    import matplotlib.figure

    from linefollow_experiments.view_scenario import _resolve, draw_scenario

    seen = []
    original = matplotlib.figure.Figure.savefig

    def spy(self, *args, **kwargs):
        seen.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    out = draw_scenario(_resolve("two_robots"), tmp_path / "two.png", dpi=40)
    assert out.stat().st_size > 5_000
    (fig,) = seen
    (ax,) = fig.axes
    assert ax.get_legend() is None and len(fig.legends) == 1  # a figure legend, outside the axes
    fig.canvas.draw()
    legend_box = fig.legends[0].get_window_extent()
    assert legend_box.y1 <= ax.get_window_extent().y0 + 1  # entirely below the drawing
    width, height = np.diff(ax.get_xlim())[0], np.diff(ax.get_ylim())[0]
    assert width >= 0.45 * height - 1e-9
