"""Robot and target paths in the plane, like the paper's Figs. 3-4 and 6-7.

:func:`plot_paths` draws each robot's trail, the target's trail, and at a few instants the formation
polygon, the robots with their headings, the target (a star) and its avoidance and detection regions.
:func:`draw_field` draws the regions of one eq. 27-28 field (also used for obstacles).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.cbook import normalize_kwargs
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, Patch
from numpy.typing import ArrayLike, NDArray

from clusterspace.avoidance import ObstacleField
from clusterspace.result import SimResult
from clusterspace.viz.style import (
    REGION_COLOR,
    TARGET_COLOR,
    TARGET_FACE,
    draw_formation,
    extent,
    figure_size,
    robot_color,
    robot_radius,
    root_figure,
    time_label,
)

__all__ = ["DEFAULT_INSTANTS", "draw_field", "instant_indices", "plot_paths"]

Array = NDArray[np.float64]

#: How many instants :func:`plot_paths` shows by default (evenly spaced, first and last tick included).
DEFAULT_INSTANTS = 6


def draw_field(ax: Axes, center_xy: ArrayLike, field: ObstacleField, **style: Any) -> tuple[Ellipse, Ellipse]:
    """Draw the detection and avoidance regions of an eq. 27-28 field centred at ``center_xy`` (m).

    The regions are the level sets ``d = R`` and ``d = r`` of eq. 27,
    ``d = sqrt(((x - xa)/ν)² + ((y - ya)/ξ)²)``: ellipses with semi-axes ``(R·ν, R·ξ)`` and ``(r·ν, r·ξ)``
    along x and y (circles when ν = ξ). Detection is dotted, avoidance dashed, both light grey and
    unfilled; ``style`` (matplotlib patch properties such as ``color``, ``alpha``, ``linewidth``) overrides
    that for both. Returns ``(detection, avoidance)`` (gids ``"detection"`` and ``"avoidance"``), without
    legend labels; set them with ``set_label``.
    """
    center = np.asarray(center_xy, dtype=np.float64)
    if center.shape != (2,) or not np.isfinite(center).all():
        raise ValueError(f"center_xy must be a finite (x, y) pair in metres, got {center_xy!r}")
    xy = (float(center[0]), float(center[1]))
    style = normalize_kwargs(style, Patch)
    patches = []
    for radius, linestyle, gid in ((field.detection, ":", "detection"), (field.avoidance, "--", "avoidance")):
        props: dict[str, Any] = {"fill": False, "edgecolor": REGION_COLOR, "linewidth": 0.9,
                                 "linestyle": linestyle, "zorder": 1.0, "label": "_nolegend_", "gid": gid}
        if "color" in style:  # a colour given for both edge and face replaces the default edge colour
            del props["edgecolor"]
        props.update(style)
        ellipse = Ellipse(xy, 2 * radius * field.nu, 2 * radius * field.xi, **props)
        ax.add_patch(ellipse)
        patches.append(ellipse)
    return patches[0], patches[1]


def instant_indices(result: SimResult, instants: Sequence[float] | ArrayLike | None = None
                    ) -> NDArray[np.intp]:
    """Tick indices (sorted, unique) of the instants to draw.

    ``instants`` are times (s), each mapped to the nearest tick; they must lie within the run. ``None``:
    :data:`DEFAULT_INSTANTS` ticks evenly spaced over the ticks with finite robot poses, first and last
    included, leaving out an instant whose formation has barely moved before the next one is drawn
    (its centroid within a quarter of the formation's size), so that a formation at rest is drawn once.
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
            if np.hypot(*(centroid[index] - centroid[keep[-1]])) > 0.25 * max(size, 1e-9):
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


def plot_paths(result: SimResult, *, instants: Sequence[float] | ArrayLike | None = None,
               ax: Axes | None = None) -> Figure:
    """Paths of the robots and the target, with the formation at a few instants (paper Figs. 6-7).

    Draws, in metres with equal aspect: each robot's trail (robot 1 red, 2 green, 3 blue, then a
    qualitative palette), the target's trail; and at each of ``instants`` (times in s, nearest tick;
    default about six evenly spaced, first and last included) the formation polygon (robots 1..n joined in
    order and closed) labelled with its time, the robots as circles with a heading tick, the target as a
    star and its detection (dotted) and avoidance (dashed) regions. A run without a target (all-NaN
    ``result.target``, e.g. a move mission) simply has none of the target's artists.

    ``ax``: draw into these axes (e.g. from ``matplotlib.pyplot.subplots``); by default a new figure that
    is not managed by pyplot (save it with ``fig.savefig``). Returns the figure.
    """
    indices = instant_indices(result, instants)
    poses = result.poses
    target = result.target
    radius = robot_radius(poses)
    if ax is None:
        fig = Figure(figsize=figure_size(*extent(result, radius)), layout="constrained")
        ax = fig.add_subplot()
        own_figure = True
    else:
        fig = root_figure(ax)
        own_figure = False

    for i in range(result.n_robots):
        ax.plot(poses[:, i, 0], poses[:, i, 1], color=robot_color(i), linewidth=1.2, zorder=2.0,
                label=f"robot {i + 1}", gid="robot-trail")
    has_target = bool(np.isfinite(target).all(axis=1).any())
    if has_target:
        ax.plot(target[:, 0], target[:, 1], color=TARGET_COLOR, linewidth=1.0, linestyle="-.",
                zorder=2.0, label="target path", gid="target-trail")

    for k, index in enumerate(indices):
        pose = poses[index]
        if not np.isfinite(pose).all():
            continue
        polygon, _, _ = draw_formation(ax, pose, radius)
        if k == 0:
            polygon.set_label("formation")
        centre = pose[:, :2].mean(axis=0)  # labels at the centroids' x spread out as the cluster moves
        ax.text(float(centre[0]), float(pose[:, 1].max()) + 1.5 * radius, time_label(float(result.t[index])),
                ha="center", va="bottom", fontsize=8, color="0.2", zorder=7.0, gid="time-label")

    target_ticks = [i for i in indices if np.isfinite(target[i]).all()]
    field = result.mission.avoidance.target
    if target_ticks:
        if field is not None:
            for k, index in enumerate(target_ticks):
                detection, avoidance = draw_field(ax, target[index], field)
                if k == 0:
                    detection.set_label(f"detection region (R = {field.detection:g} m)")
                    avoidance.set_label(f"avoidance region (r = {field.avoidance:g} m)")
        ax.plot(target[target_ticks, 0], target[target_ticks, 1], linestyle="none", marker="*",
                markersize=15, markerfacecolor=TARGET_FACE, markeredgecolor=TARGET_COLOR,
                markeredgewidth=0.8, zorder=8.0, label="target", gid="target-marker")

    for i, obstacle in enumerate(result.mission.obstacles):
        track = result.obstacles[:, i]
        shown = [int(index) for index in indices] if obstacle.moving else [0]
        if obstacle.moving:
            ax.plot(track[:, 0], track[:, 1], color="0.35", linewidth=0.8, linestyle=":", zorder=2.0,
                    label="obstacle path" if i == 0 else None, gid="obstacle-trail")
        for k, index in enumerate(shown):
            detection, avoidance = draw_field(ax, track[index], obstacle.field, edgecolor="0.25")
            if i == 0 and k == 0:
                detection.set_label("obstacle detection region (R)")
                avoidance.set_label("obstacle avoidance region (r)")
        ax.plot(track[shown, 0], track[shown, 1], linestyle="none", marker="X", markersize=8,
                color="0.2", zorder=8.0, label="obstacle" if i == 0 else None, gid="obstacle-marker")

    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, linewidth=0.5, alpha=0.5)
    ax.margins(0.06)
    mission = result.mission
    ax.set_title(f"{mission.name} ({mission.mission.type}): paths")
    if own_figure:
        fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=8)
    else:
        ax.legend(loc="best", fontsize=8)
    return fig

