"""An animated GIF of a run: the scene of :func:`~clusterspace.viz.plot_paths`, moving, with the same
legend — robots to scale with their recent trails, the formation, the target and the obstacles with their
regions (a moving one along its whole track), and for a ``move`` mission the desired centroid path and the
goal formation."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, Polygon
from numpy.typing import NDArray
from PIL import Image

from clusterspace.result import SimResult
from clusterspace.viz.scene import (
    Legend,
    body_handles,
    body_radius,
    cross_vertices,
    draw_body,
    draw_field,
    draw_formation,
    draw_goal,
    draw_path,
    draw_track,
    extent,
    figure_size,
    frame,
    has_target,
    heading_segments,
    place_legend,
    robot_handles,
    robot_radius,
    star_vertices,
    target_field,
)
from clusterspace.viz.style import (
    OBSTACLE_COLOR,
    PAGE,
    TARGET_COLOR,
    paper_style,
    robot_color,
    status_name,
    title_of,
)

__all__ = ["Frames", "animate"]

Array = NDArray[np.float64]


def frame_indices(n_ticks: int, max_frames: int) -> NDArray[np.intp]:
    """At most ``max_frames`` tick indices evenly spaced over ``n_ticks`` ticks, first and last included."""
    if n_ticks <= 0:
        raise ValueError("the result has no ticks to animate")
    count = min(n_ticks, max_frames)
    return np.unique(np.round(np.linspace(0, n_ticks - 1, count)).astype(np.intp))


class Frames:
    """The animation's figure (``figure``, ``width`` inches wide) and :meth:`show`, which moves its artists
    to one tick. ``trail``: seconds of each robot's and the target's recent path to show."""

    def __init__(self, result: SimResult, *, trail: float = 10.0, width: float = PAGE) -> None:
        self.result, self.trail = result, trail
        poses = result.poses
        self.radius = robot_radius(result)
        xlim, ylim = extent(result)
        legend = Legend()
        with paper_style():
            self.figure = fig = Figure(figsize=figure_size(xlim, ylim, width, 0), layout="constrained")
            ax = fig.add_subplot()
            frame(ax, xlim, ylim, title_of(result.mission))

            robot_handles(legend, result.n_robots)
            self.trails = [ax.plot([], [], color=robot_color(i), linewidth=1.0, zorder=2.0)[0]
                           for i in range(result.n_robots)]
            self.polygon, self.circles, self.ticks = draw_formation(ax, np.nan_to_num(poses[0]), self.radius)
            draw_goal(ax, result, legend)

            self.target_trail: Line2D | None = None
            self.star: Polygon | None = None
            self.regions: tuple[Ellipse, ...] = ()
            self.star_radius = body_radius(result, target_field(result))
            if has_target(result):
                first = result.target[np.flatnonzero(np.isfinite(result.target).all(axis=1))[0]]
                self.target_trail = draw_path(ax, legend, "target path", result.target[:0], TARGET_COLOR,
                                              "-.", "target-trail")
                field = target_field(result)
                body_handles(legend, "target", field)
                if field is not None:
                    self.regions = draw_field(ax, first, field)
                self.star = draw_body(ax, "target", first, self.star_radius)

            self.obstacles: list[tuple[Polygon, tuple[Ellipse, Ellipse], float]] = []
            for i, obstacle in enumerate(result.mission.obstacles):
                body_handles(legend, "obstacle", obstacle.field)
                start = np.nan_to_num(result.obstacles[0, i])
                size = body_radius(result, obstacle.field)
                if obstacle.moving:
                    draw_track(ax, legend, result.obstacles[:, i], xlim, ylim)
                self.obstacles.append((draw_body(ax, "obstacle", start, size),
                                       draw_field(ax, start, obstacle.field, edgecolor=OBSTACLE_COLOR), size))

            self.clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, ha="left", va="top",
                                 bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.85})
            self.legend = place_legend(fig, legend, xlim, ylim, width)
            # The layout is settled (place_legend drew it): keep it for every frame rather than lay the
            # figure out again at each one, which took most of the time of writing a GIF.
            fig.draw_without_rendering()
            fig.set_layout_engine(None)

    def show(self, index: int) -> None:
        """Move the artists to tick ``index``."""
        result = self.result
        t, poses, target = result.t, result.poses, result.target
        recent = slice(int(np.searchsorted(t, t[index] - self.trail, side="left")), int(index) + 1)
        for i, line in enumerate(self.trails):
            line.set_data(poses[recent, i, 0], poses[recent, i, 1])
        pose = poses[index]
        visible = bool(np.isfinite(pose).all())
        for artist in (self.polygon, self.ticks, *self.circles):
            artist.set_visible(visible)
        if visible:
            self.polygon.set_xy(pose[:, :2])
            for circle, (x, y, _) in zip(self.circles, pose, strict=True):
                circle.set_center((float(x), float(y)))
            self.ticks.set_segments(list(heading_segments(pose, self.radius)))
        if self.target_trail is not None and self.star is not None:
            self.target_trail.set_data(target[recent, 0], target[recent, 1])
            _move(self.star, self.regions, target[index], star_vertices(target[index], self.star_radius))
        for i, (cross, regions, size) in enumerate(self.obstacles):
            here = result.obstacles[index, i]
            _move(cross, regions, here, cross_vertices(here, size))
        code = int(result.status[index])
        self.clock.set_text(f"t = {t[index]:.1f} s" + ("" if code == 0 else f"  [{status_name(code)}]"))


def _move(marker: Polygon, regions: tuple[Ellipse, ...], here: Array, vertices: Array) -> None:
    """Show the target or an obstacle (its ``marker`` at ``vertices`` and its ``regions``) at ``here``, or
    hide it where that is not finite."""
    shown = bool(np.isfinite(here).all())
    for artist in (marker, *regions):
        artist.set_visible(shown)
    if shown:
        marker.set_xy(vertices)
        for region in regions:
            region.set_center((float(here[0]), float(here[1])))


def animate(result: SimResult, path: str | os.PathLike[str], *, fps: int = 10, max_frames: int = 200,
            trail: float = 10.0, dpi: float = 120.0, width: float = PAGE,
            progress: Callable[[int, int], None] | None = None) -> Path:
    """Write an animated GIF of the run to ``path`` (which must end in ``.gif``) and return its path.

    Each frame shows what :func:`~clusterspace.viz.plot_paths` draws, at one instant and with the same
    legend: the robots to scale with a heading tick and their trails over the last ``trail`` seconds, the
    formation polygon, the target (a star) with its trail and its detection and avoidance regions, the
    obstacles with theirs, a move mission's desired path and goal, and the time (with the controller
    status when it is not ``ok``). Ticks are subsampled evenly to at most ``max_frames`` frames, played at
    ``fps`` frames per second, ``width`` inches wide at ``dpi``. ``progress(done, total)`` is called after
    each frame. Frames are drawn with matplotlib's Agg renderer and written by Pillow, with one palette
    of 256 colours for the whole GIF; no display is needed.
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
    scene = Frames(result, trail=trail, width=width)
    scene.figure.set_dpi(dpi)
    canvas: Any = FigureCanvasAgg(scene.figure)   # Agg's draw and buffer_rgba are not annotated
    images: list[Image.Image] = []
    palette: Image.Image | None = None
    for done, index in enumerate(frames, start=1):
        scene.show(int(index))
        canvas.draw()
        image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba()).convert("RGB")
        # One palette, from the first frame, for every frame: mapping to it is quick, where choosing a
        # palette per frame took most of the time of writing the GIF; the first frame has every colour.
        palette = palette or image.quantize(colors=256)
        images.append(image.quantize(palette=palette, dither=Image.Dither.NONE))
        if progress is not None:
            progress(done, len(frames))
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps),
                   loop=0)
    return out
