"""Draw a scenario to a PNG: the line at its width, every robot at its start, obstacles, patches.

A quick look at a scenario file before running it: ``python -m linefollow_experiments.view_scenario
routes/two_robots.xml --out two_robots.png`` (or a paper route's name: ``route3``). Brightness is
drawn as grey level (the floor as the sensors see it); robots as their footprint outline, wheels
and sensor array, obstacles hatched in red.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from linefollow_env.collisions import rectangle_corners
from linefollow_env.scenario import (
    CLEARANCE_MARGIN_M,
    COMPETITION_ROUTES,
    PAPER_ROUTES,
    Scenario,
    ScenarioError,
    example_path,
    resolve_scenario,
)
from linefollow_env.sensors import sensor_positions
from linefollow_env.start import start_pose_on_route
from linefollow_env.tracks import find_crossings

#: The drawing's size, and the resolutions accepted (600 dpi: a 4800-pixel square, ~90 MB while drawing).
FIGURE_SIZE_IN = 8.0
DPI_RANGE = (10, 600)
#: Space around the drawn scenario, and the narrowest the drawing may be as a share of its height.
MARGIN_M = 2.0
MIN_ASPECT = 0.45
ROBOT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def _resolve(spec: str) -> Scenario:
    """A path, a paper route's or competition track's name, or any shipped example's stem (``two_robots``)."""
    path = Path(spec)
    named = (*PAPER_ROUTES, *COMPETITION_ROUTES)
    if path.suffix == ".xml" or path.exists() or spec in named:
        return resolve_scenario(path if spec not in named else spec)
    from .cli import CliError

    try:
        return resolve_scenario(example_path(spec))
    except ScenarioError:
        raise CliError(
            f"{spec!r} is neither a file nor a shipped scenario: give a scenario XML path, "
            f"a paper route or competition track ({', '.join(named)}) or a shipped example's name"
        ) from None


def _line_polygons(scenario: Scenario, spacing_m: float = 0.05) -> list[np.ndarray]:
    """Outlines ``(P, 2)`` of the painted line, one per stretch between gaps: the centreline offset
    by half the width on both sides (square ends at gaps; a crossing is two stretches' overlap,
    filled by the non-zero winding rule)."""
    route = scenario.route
    half = route.line_width_m / 2.0
    polygons = []
    for points, heading in route.painted_stretches(spacing_m):
        normal = np.column_stack([-np.sin(heading), np.cos(heading)])
        polygons.append(np.concatenate([points + half * normal, (points - half * normal)[::-1]]))
    return polygons


def draw_scenario(scenario: Scenario, out: str | Path, dpi: int = 150) -> Path:
    """Draw ``scenario`` to the PNG ``out`` and return its path (``dpi`` within :data:`DPI_RANGE`)."""
    if not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise ValueError(f"dpi={dpi!r} is invalid: expected {DPI_RANGE[0]}..{DPI_RANGE[1]}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    ground = scenario.ground
    assert ground is not None
    fig, ax = plt.subplots(figsize=(FIGURE_SIZE_IN, FIGURE_SIZE_IN), layout="constrained")
    grey = str(ground.brightness)
    ax.set_facecolor(grey)
    # The line at its width, and its centreline.
    gaps = f", {len(scenario.route.gaps)} gap(s)" if scenario.route.gaps else ""
    for k, outline in enumerate(_line_polygons(scenario)):
        label = f"line ({scenario.route.line_width_m:g} m wide{gaps})" if k == 0 else None
        ax.add_patch(
            Polygon(outline, closed=True, color=str(scenario.floor.line_brightness), lw=0, zorder=2, label=label)
        )
    for k, crossing in enumerate(find_crossings(scenario.route, scenario.route.line_width_m + CLEARANCE_MARGIN_M)):
        ax.plot(
            *crossing.xy_m,
            marker="x",
            color="tab:purple",
            ms=9,
            mew=1.5,
            zorder=4,
            ls="",
            label="crossing" if k == 0 else None,
        )
        ax.annotate(
            f"{crossing.angle_deg:.0f}°",
            crossing.xy_m,
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=7,
            color="tab:purple",
            zorder=4,
        )
    centre = scenario.route.polyline(0.1)
    ax.plot(centre[:, 0], centre[:, 1], color="k", lw=0.3, ls=":", zorder=3)
    sx, sy = scenario.route.start_xy_m
    ex, ey = scenario.route.end_xy_m
    ax.plot([sx], [sy], marker="o", color="tab:green", ms=6, zorder=4, ls="", label="route start")
    ax.plot([ex], [ey], marker="s", color="tab:red", ms=6, zorder=4, ls="", label="route end")
    # Obstacles.
    for k, obstacle in enumerate(scenario.objects):
        label = "obstacle" if k == 0 else None
        style = {"facecolor": "mistyrose", "edgecolor": "tab:red", "hatch": "///", "lw": 1.2, "zorder": 5}
        if obstacle.kind == "circle":
            ax.add_patch(Circle((obstacle.x_m, obstacle.y_m), obstacle.radius_m, label=label, **style))
        else:
            ax.add_patch(Polygon(_corners(obstacle.as_rectangle()), closed=True, label=label, **style))
        ax.annotate(obstacle.name, (obstacle.x_m, obstacle.y_m), fontsize=7, ha="center", va="center", zorder=6)
    # Robots at their starts.
    outlines: list[np.ndarray] = []
    for index, robot in enumerate(scenario.robots):
        colour = ROBOT_COLOURS[index % len(ROBOT_COLOURS)]
        params = robot.params
        pose = np.array(start_pose_on_route(scenario.route, robot.start, params))
        body = robot.body.rectangle(pose)[0]
        outlines.append(_corners(body))
        ax.add_patch(
            Polygon(
                _corners(body),
                closed=True,
                fill=False,
                edgecolor=colour,
                lw=1.5,
                zorder=7,
                label=f"robot {robot.name!r}",
            )
        )
        x, y, theta = pose
        c, s = math.cos(theta), math.sin(theta)
        for side in (1, -1):
            wx = x - side * params.track_width_m / 2 * s
            wy = y + side * params.track_width_m / 2 * c
            wheel = (wx, wy, theta, params.wheel_radius_m, 0.02)
            ax.add_patch(Polygon(_corners(wheel), closed=True, color=colour, zorder=7))
        sensors = sensor_positions(pose[None, :], params.sensors)[0]
        ax.plot(sensors[:, 0], sensors[:, 1], ls="", marker="o", ms=2.5, color=colour, zorder=8)
        ax.annotate(
            "",
            xy=(x + 0.6 * c, y + 0.6 * s),
            xytext=(x, y),
            arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2},
            zorder=8,
        )
    ax.set_aspect("equal")
    ax.autoscale_view()
    shapes = (*scenario.objects, *ground.patches)
    points = [centre, *(_corners(o.as_rectangle()) for o in shapes if o.kind == "rectangle")]
    points += [
        np.array([[o.x_m - o.radius_m, o.y_m - o.radius_m], [o.x_m + o.radius_m, o.y_m + o.radius_m]])
        for o in shapes
        if o.kind == "circle"
    ]
    points += outlines  # the robots: the scale bar must not cover a start pose
    allpts = np.concatenate(points)
    lo, hi = allpts.min(axis=0) - MARGIN_M, allpts.max(axis=0) + MARGIN_M
    span = np.maximum(hi - lo, MIN_ASPECT * (hi - lo)[::-1])  # a straight route is not a sliver
    lo, hi = (lo + hi - span) / 2, (lo + hi + span) / 2
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    if ground.textured:
        # The textured ground as the model defines it (Ground.brightness_at), under everything.
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 400), np.linspace(lo[1], hi[1], 400))
        shade = ground.brightness_at(np.stack([gx, gy], axis=-1))
        ax.imshow(
            shade,
            cmap="gray",
            vmin=0.0,
            vmax=1.0,
            origin="lower",
            extent=(lo[0], hi[0], lo[1], hi[1]),
            zorder=0,
            interpolation="bilinear",
        )
        ax.set_aspect("equal")
    span = float(max(hi - lo))
    bar = 10 ** math.floor(math.log10(span / 4))
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            bar,
            f"{bar:g} m",
            emptiest_corner(allpts, lo, hi),
            pad=0.5,
            color="white",
            frameon=False,
            size_vertical=span / 300,
        )
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    textured = " (textured ground: the sensors read it)" if ground.textured else ""
    ax.set_title(
        f"{scenario.name}: {scenario.route.total_length_m:.1f} m, {len(scenario.robots)} robot(s), "
        f"{len(scenario.objects)} object(s){textured}",
        fontsize=10,
    )
    fig.legend(loc="outside lower center", ncol=3, fontsize=8)  # below the drawing: it hides nothing
    out = Path(out)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


def emptiest_corner(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
    """The corner of the box ``lo``..``hi`` (a matplotlib location) with the fewest ``points`` near it."""
    rel = (points - lo) / (hi - lo)
    right, left, low, high = rel[:, 0] > 0.7, rel[:, 0] < 0.3, rel[:, 1] < 0.12, rel[:, 1] > 0.88
    boxes = {
        "lower right": right & low,
        "lower left": left & low,
        "upper right": right & high,
        "upper left": left & high,
    }
    return min(boxes, key=lambda corner: int(boxes[corner].sum()))  # ties: the order above (lower right first)


def _corners(rect: Sequence[float]) -> np.ndarray:
    return rectangle_corners(np.asarray(rect, dtype=float))


def main(argv: Sequence[str] | None = None) -> int:
    """``view_scenario SCENARIO [--out PNG]``: draw a scenario file or shipped route to a PNG."""
    from .cli import Parser, int_in, writable_file

    parser = Parser(prog="linefollow view", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="a scenario XML path, a paper route (route1..route4) or a shipped example")
    parser.add_argument("--out", default=None, help="PNG to write (default: <scenario name>.png)")
    parser.add_argument(
        "--dpi",
        type=int_in(*DPI_RANGE),
        default=150,
        help=f"resolution, {DPI_RANGE[0]}..{DPI_RANGE[1]} (the figure is {FIGURE_SIZE_IN:g} in wide)",
    )
    args = parser.parse_args(argv)
    out = writable_file(args.out, suffix=".png") if args.out else None  # checked before the work
    scenario = _resolve(args.scenario)
    out = out or writable_file(f"{scenario.name}.png", suffix=".png")
    print(draw_scenario(scenario, out, args.dpi))
    return 0


if __name__ == "__main__":  # pragma: no cover
    from .cli import module_main

    raise SystemExit(module_main("view"))
