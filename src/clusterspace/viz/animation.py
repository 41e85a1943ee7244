"""An animated GIF of a run: robots, their recent trails, the formation polygon and the target."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse
from numpy.typing import NDArray

from clusterspace.result import SimResult
from clusterspace.viz.paths import draw_field
from clusterspace.viz.style import (
    TARGET_COLOR,
    TARGET_FACE,
    draw_formation,
    extent,
    figure_size,
    heading_segments,
    robot_color,
    robot_radius,
    status_name,
)

__all__ = ["animate", "frame_indices"]

Array = NDArray[np.float64]


def frame_indices(n_ticks: int, max_frames: int) -> NDArray[np.intp]:
    """At most ``max_frames`` tick indices evenly spaced over ``n_ticks`` ticks, first and last included."""
    if n_ticks <= 0:
        raise ValueError("the result has no ticks to animate")
    count = min(n_ticks, max_frames)
    return np.unique(np.round(np.linspace(0, n_ticks - 1, count)).astype(np.intp))


def animate(result: SimResult, path: str | os.PathLike[str], *, fps: int = 10, max_frames: int = 200,
            trail: float = 10.0, dpi: float = 100.0) -> Path:
    """Write an animated GIF of the run to ``path`` (which must end in ``.gif``) and return its path.

    Each frame shows the robots (circles in their colours with a heading tick) and their trails over the
    last ``trail`` seconds, the formation polygon, the target (a star) with its trail and its detection and
    avoidance regions, and the time (with the controller status when it is not ``ok``). Ticks are
    subsampled evenly to at most ``max_frames`` frames, played at ``fps`` frames per second. Uses
    matplotlib's :class:`~matplotlib.animation.PillowWriter`; no display is needed.
    """
    out = Path(path)
    if out.suffix.lower() != ".gif":
        raise ValueError(f"animate writes a GIF: the path must end in .gif, got {str(path)!r}")
    if isinstance(fps, bool) or not isinstance(fps, int) or fps < 1:
        raise ValueError(f"fps must be a positive integer (frames per second), got {fps!r}")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 1:
        raise ValueError(f"max_frames must be a positive integer, got {max_frames!r}")
    if not (math.isfinite(trail) and trail >= 0):
        raise ValueError(f"trail must be a non-negative number of seconds, got {trail!r}")
    frames = frame_indices(len(result.t), max_frames)

    t = result.t
    poses = result.poses
    target = result.target
    field = result.mission.avoidance.target
    radius = robot_radius(poses)
    has_target = bool(np.isfinite(target).all(axis=1).any())
    xlim, ylim = extent(result, radius)

    fig = Figure(figsize=figure_size(xlim, ylim, axes_width=8.0), layout="constrained")
    ax = fig.add_subplot()
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, linewidth=0.5, alpha=0.5)
    ax.set_title(f"{result.mission.name} ({result.mission.mission.type})")

    trails = [ax.plot([], [], color=robot_color(i), linewidth=1.2, zorder=2.0, label=f"robot {i + 1}")[0]
              for i in range(result.n_robots)]
    start = poses[frames[0]]
    polygon, circles, ticks = draw_formation(ax, np.nan_to_num(start), radius)
    polygon.set_label("formation")
    target_trail: Line2D | None = None
    star: Line2D | None = None
    regions: tuple[Ellipse, ...] = ()
    if has_target:
        first = target[np.flatnonzero(np.isfinite(target).all(axis=1))[0]]
        target_trail = ax.plot([], [], color=TARGET_COLOR, linewidth=1.0, linestyle="-.", zorder=2.0)[0]
        star = ax.plot([first[0]], [first[1]], linestyle="none", marker="*", markersize=15,
                       markerfacecolor=TARGET_FACE, markeredgecolor=TARGET_COLOR, markeredgewidth=0.8,
                       zorder=8.0, label="target")[0]
        if field is not None:
            regions = draw_field(ax, first, field)
    obstacle_regions = [draw_field(ax, result.obstacles[0, i], ob.field, edgecolor="0.25")
                        for i, ob in enumerate(result.mission.obstacles)]
    clock = ax.text(0.02, 0.98, "", transform=ax.transAxes, ha="left", va="top", fontsize=9,
                    bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.8})
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=8)

    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(out), dpi):
        for index in frames:
            recent = slice(int(np.searchsorted(t, t[index] - trail, side="left")), int(index) + 1)
            for i, line in enumerate(trails):
                line.set_data(poses[recent, i, 0], poses[recent, i, 1])
            pose = poses[index]
            visible = bool(np.isfinite(pose).all())
            for artist in (polygon, ticks, *circles):
                artist.set_visible(visible)
            if visible:
                polygon.set_xy(pose[:, :2])
                for circle, (x, y, _) in zip(circles, pose, strict=True):
                    circle.set_center((float(x), float(y)))
                ticks.set_segments(list(heading_segments(pose, radius)))
            if target_trail is not None and star is not None:
                target_trail.set_data(target[recent, 0], target[recent, 1])
                here = target[index]
                shown = bool(np.isfinite(here).all())
                star.set_visible(shown)
                for region in regions:
                    region.set_visible(shown)
                if shown:
                    star.set_data([here[0]], [here[1]])
                    for region in regions:
                        region.set_center((float(here[0]), float(here[1])))
            for i, shapes in enumerate(obstacle_regions):
                for region in shapes:
                    x, y = result.obstacles[index, i]
                    region.set_center((float(x), float(y)))
            code = int(result.status[index])
            clock.set_text(f"t = {t[index]:.1f} s" + ("" if code == 0 else f"  [{status_name(code)}]"))
            writer.grab_frame()
    return out
