"""Robot and target paths in the plane, like the paper's Figs. 3-4 and 6-7.

:func:`plot_paths` draws each robot's trail, the target's trail, and at a few instants the formation
polygon, the robots with their headings, the target and its avoidance and detection regions, the
obstacles, and for a ``move`` mission the desired centroid path and the goal formation — all to scale
(:mod:`clusterspace.viz.scene`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from clusterspace.result import SimResult
from clusterspace.viz.labels import Box, Label, place_labels
from clusterspace.viz.scene import (
    Legend,
    body_handles,
    body_radius,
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
    obstacle_stations,
    place_legend,
    robot_handles,
    robot_radius,
    target_field,
)
from clusterspace.viz.style import (
    COLUMN,
    DPI,
    OBSTACLE_COLOR,
    TARGET_COLOR,
    paper_style,
    robot_color,
    root_figure,
    time_label,
    title_of,
)

__all__ = ["draw_field", "instant_indices", "plot_paths"]

Array = NDArray[np.float64]

#: How many instants :func:`plot_paths` shows by default (evenly spaced, first and last tick included).
DEFAULT_INSTANTS = 6


def instant_indices(result: SimResult, instants: Sequence[float] | ArrayLike | None = None
                    ) -> NDArray[np.intp]:
    """Tick indices (sorted, unique) of the instants to draw.

    ``instants`` are times (s), each mapped to the nearest tick; they must lie within the run. ``None``:
    :data:`DEFAULT_INSTANTS` ticks evenly spaced over the ticks with finite robot poses, first and last
    included, leaving out an instant whose formation has not moved clear of the next one drawn (its
    centroid within the formation's size, the largest robot-to-centroid distance), so that a formation at
    rest is drawn once and formations and their time labels do not overlap.
    """
    t = result.t
    if len(t) == 0:
        raise ValueError("the result has no ticks to plot")
    if instants is None:
        valid = np.flatnonzero(np.isfinite(result.robots).all(axis=1))
        if len(valid) == 0:
            raise ValueError("the result has no tick with finite robot poses to plot")
        count = min(DEFAULT_INSTANTS, len(valid))
        picked = np.unique(valid[np.round(np.linspace(0, len(valid) - 1, count)).astype(np.intp)])
        xy = result.robots.reshape(len(t), -1, 3)[..., :2]
        centroid = xy.mean(axis=1)
        size = float(np.nanmax(np.hypot(*(xy[picked[-1]] - centroid[picked[-1]]).T)))
        keep = [int(picked[-1])]
        for index in picked[-2::-1]:  # from the end: a later, resting formation wins
            if np.hypot(*(centroid[index] - centroid[keep[-1]])) > max(size, 1e-9):
                keep.append(int(index))
        return np.array(sorted(keep), dtype=np.intp)
    times = np.atleast_1d(np.asarray(instants, dtype=np.float64))
    if times.ndim != 1 or not np.isfinite(times).all():
        raise ValueError(f"instants must be a sequence of finite times in seconds, got {instants!r}")
    tol = 0.5 * float(np.min(np.diff(t))) if len(t) > 1 else 0.0
    outside = (times < t[0] - tol) | (times > t[-1] + tol)
    if outside.any():
        raise ValueError(f"instant {times[outside][0]:g} s is outside the run, which covers "
                         f"{t[0]:g} s to {t[-1]:g} s")
    return np.unique(np.abs(t[None, :] - times[:, None]).argmin(axis=1))


def draw_plane(ax: Axes, result: SimResult, indices: Sequence[int] | NDArray[np.intp],
               legend: Legend) -> tuple[list[Label], list[Box]]:
    """Draw the static part of a plane figure: trails, the target's path, the goal; at the ticks
    ``indices`` the formation and the target with its regions; every static obstacle with its regions, and
    every moving one as its track with its body at a few stations (:func:`obstacle_stations`) and its
    regions where it came closest to a robot. Returns the time labels to place (a formation's, a moving
    obstacle's at each station) and the boxes (m) of the bodies drawn, for
    :func:`~clusterspace.viz.labels.place_labels`."""
    poses = result.poses
    target = result.target
    radius = robot_radius(result)
    labels: list[Label] = []
    bodies: list[Box] = []
    robot_handles(legend, result.n_robots)
    for i in range(result.n_robots):
        ax.plot(poses[:, i, 0], poses[:, i, 1], color=robot_color(i), linewidth=1.0, zorder=2.0,
                gid="robot-trail")
    draw_goal(ax, result, legend)
    if has_target(result):
        draw_path(ax, legend, "target path", target, TARGET_COLOR, "-.", "target-trail")

    for index in indices:
        pose = poses[index]
        if not np.isfinite(pose).all():
            continue
        draw_formation(ax, pose, radius)
        bodies += [_box(xy, radius) for xy in pose[:, :2]]
        low, high = pose[:, :2].min(axis=0) - radius, pose[:, :2].max(axis=0) + radius
        labels.append(Label(time_label(float(result.t[index])), (*low, *high), "0.2", "time-label"))

    field = target_field(result)
    shown = [int(i) for i in indices if np.isfinite(target[i]).all()]
    if shown:
        body_handles(legend, "target", field)
        if field is not None:
            for index in shown:
                draw_field(ax, target[index], field)
        size = body_radius(result, field)
        for index in shown:
            draw_body(ax, "target", target[index], size)
            bodies.append(_box(target[index], size))

    for i, obstacle in enumerate(result.mission.obstacles):
        track = result.obstacles[:, i]
        stations = obstacle_stations(result, i) if obstacle.moving else [0]
        stations = [index for index in stations if np.isfinite(track[index]).all()]
        if not stations:
            continue
        body_handles(legend, "obstacle", obstacle.field)
        size = body_radius(result, obstacle.field)
        if obstacle.moving:
            draw_track(ax, legend, track, *extent(result))
        draw_field(ax, track[stations[0]], obstacle.field, edgecolor=OBSTACLE_COLOR)   # closest, or static
        for index in stations:
            draw_body(ax, "obstacle", track[index], size)
            bodies.append(_box(track[index], size))
            if obstacle.moving:
                labels.append(Label(time_label(float(result.t[index])), _box(track[index], size),
                                    OBSTACLE_COLOR, "obstacle-time-label",
                                    sides=("below", "above", "right", "left"), italic=True))
    return labels, bodies


def _box(xy: ArrayLike, reach: float) -> Box:
    """The box (m) of a body of radius ``reach`` at ``xy``."""
    x, y = (float(v) for v in np.asarray(xy, dtype=np.float64)[:2])
    return (x - reach, y - reach, x + reach, y + reach)


def plot_paths(result: SimResult, *, instants: Sequence[float] | ArrayLike | None = None,
               ax: Axes | None = None, width: float = COLUMN, title: str | None = None) -> Figure:
    """Paths of the robots and the target, with the formation at a few instants (paper Figs. 3-4, 6-7).

    Draws to scale, in metres with equal aspect: each robot's trail (robot 1 red, 2 green, 3 blue, then
    a qualitative palette) and the target's; at each of ``instants`` (times in s, nearest tick; default
    about six evenly spaced, first and last included) the formation polygon labelled with its time, the
    robots as circles of ``robots.radius`` with a heading tick, the target as a star and its detection
    (dotted) and avoidance (dashed) regions; every static obstacle with its regions; every moving one as
    its track (a wide light line, an arrowhead where it ends) with its body, labelled with the time, where
    it came closest to a robot (with its regions) and at its start and end when those are clear of that;
    and for a ``move`` mission the desired centroid path and the goal formation (dashed). The legend names
    each region with its radius. The time labels are placed where no two overlap
    (:func:`~clusterspace.viz.labels.place_labels`).

    ``ax``: draw into these axes (e.g. from ``matplotlib.pyplot.subplots``), with the legend inside them;
    by default a new figure ``width`` inches wide (:data:`~clusterspace.viz.style.COLUMN`, one column of
    a paper) with the legend below, not managed by pyplot (save it with ``fig.savefig``). ``title``: the
    axes' title, by default the mission's name (``""`` for none). Returns the figure.
    """
    indices = instant_indices(result, instants)
    legend = Legend()
    with paper_style():
        xlim, ylim = extent(result)
        own = ax is None
        if ax is None:
            fig = Figure(figsize=figure_size(xlim, ylim, width, 0), dpi=DPI, layout="constrained")
            ax = fig.add_subplot()
        else:
            fig = root_figure(ax)
        labels, bodies = draw_plane(ax, result, indices, legend)
        frame(ax, xlim, ylim, title_of(result.mission) if title is None else title)
        if own:
            place_legend(fig, legend, xlim, ylim, width)
        else:
            ax.legend(legend.handles, legend.labels, loc="best")
        place_labels(ax, labels, bodies)   # in the figure's final layout
    return fig
