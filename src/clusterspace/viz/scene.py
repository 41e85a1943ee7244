"""The plane of a run, drawn to scale: robots, formation, target, obstacles, their regions, and a goal.

Everything is drawn in data units (metres): a robot is a circle of ``robots.radius``, the target a star
and an obstacle a cross of the same radius (the paper's target is one of its robots), never larger than
the body's avoidance region. :func:`plot_paths <clusterspace.viz.plot_paths>` and
:func:`animate <clusterspace.viz.animate>` draw with these functions and label what they draw in one
:class:`Legend`, so that both show the same entries.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cbook import normalize_kwargs
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.legend import Legend as MplLegend
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Ellipse, Patch, Polygon
from matplotlib.ticker import MultipleLocator
from matplotlib.typing import LineStyleType
from numpy.typing import ArrayLike, NDArray

from clusterspace.avoidance import ObstacleField
from clusterspace.result import SimResult
from clusterspace.viz.style import (
    FORMATION_COLOR,
    GOAL_COLOR,
    OBSTACLE_COLOR,
    REGION_COLOR,
    TARGET_COLOR,
    TARGET_FACE,
    TRACK_COLOR,
    region_label,
    robot_color,
)

__all__ = ["Legend", "body_handles", "body_radius", "cross_vertices", "draw_body", "draw_field",
           "draw_formation", "draw_goal", "draw_path", "draw_track", "extent", "figure_size", "frame",
           "heading_segments", "obstacle_stations", "place_legend", "robot_radius", "star_vertices"]

Array = NDArray[np.float64]

#: The heading tick runs from a robot's centre this many radii along its yaw.
HEADING_LENGTH = 1.8


class Legend:
    """The entries of a figure's legend in the order they were first added, one per label."""

    def __init__(self) -> None:
        self.entries: dict[str, Artist] = {}

    def add(self, label: str, handle: Artist) -> None:
        self.entries.setdefault(label, handle)

    @property
    def handles(self) -> list[Artist]:
        return list(self.entries.values())

    @property
    def labels(self) -> list[str]:
        return list(self.entries)


def robot_radius(result: SimResult) -> float:
    """The robots' radius (m), ``robots.radius`` of the mission: every figure draws them to this scale."""
    return float(result.mission.robots.radius)


def body_radius(result: SimResult, field: ObstacleField | None) -> float:
    """Radius (m) to draw the target or an obstacle with: the robots' radius, at most the smaller
    semi-axis of the body's avoidance region."""
    radius = robot_radius(result)
    if field is not None:
        radius = min(radius, field.avoidance * min(field.nu, field.xi))
    return radius


def star_vertices(center: ArrayLike, radius: float, points: int = 5) -> Array:
    """Vertices ``(2·points, 2)`` of a star of outer radius ``radius`` (m) at ``center``, a point up."""
    angle = math.pi / 2 + np.arange(2 * points) * math.pi / points
    reach = np.where(np.arange(2 * points) % 2 == 0, radius, 0.45 * radius)
    vertices: Array = np.asarray(center, dtype=np.float64) + np.stack([reach * np.cos(angle),
                                                                       reach * np.sin(angle)], -1)
    return vertices


def cross_vertices(center: ArrayLike, radius: float) -> Array:
    """Vertices ``(12, 2)`` of an "X" at ``center`` whose farthest corners are ``radius`` (m) from it."""
    w = 0.2 * radius                      # half the width of an arm
    a = math.sqrt(radius**2 - w**2)       # how far an arm reaches
    plus = np.array([(a, -w), (a, w), (w, w), (w, a), (-w, a), (-w, w),
                     (-a, w), (-a, -w), (-w, -w), (-w, -a), (w, -a), (w, -w)])
    c = s = math.sqrt(0.5)                # turned by 45 degrees: a "+" becomes an "X"
    vertices: Array = np.asarray(center, dtype=np.float64) + plus @ np.array([[c, s], [-s, c]])
    return vertices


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
        props: dict[str, Any] = {"fill": False, "edgecolor": REGION_COLOR, "linewidth": 0.8,
                                 "linestyle": linestyle, "zorder": 1.0, "label": "_nolegend_", "gid": gid}
        if "color" in style:  # a colour given for both edge and face replaces the default edge colour
            del props["edgecolor"]
        props.update(style)
        ellipse = Ellipse(xy, 2 * radius * field.nu, 2 * radius * field.xi, **props)
        ax.add_patch(ellipse)
        patches.append(ellipse)
    return patches[0], patches[1]


def body_handles(legend: Legend, kind: str, field: ObstacleField | None) -> None:
    """Add the legend entries of the target (``kind="target"``) or of an obstacle (``"obstacle"``), as
    :func:`draw_body` draws them, and of its field's two regions (their radii in the labels)."""
    target = kind == "target"
    legend.add(kind, Line2D([], [], linestyle="none", marker="*", markersize=8, markerfacecolor=TARGET_FACE,
                            markeredgecolor=TARGET_COLOR, markeredgewidth=0.5) if target else
               Line2D([], [], linestyle="none", marker="X", markersize=6, color=OBSTACLE_COLOR))
    if field is None:
        return
    styles: tuple[tuple[str, LineStyleType], ...] = (("detection", ":"), ("avoidance", "--"))
    for region, linestyle in styles:
        legend.add(region_label(kind, region, field),
                   Line2D([], [], color=REGION_COLOR if target else OBSTACLE_COLOR,
                          linestyle=linestyle, linewidth=0.8))


def draw_formation(ax: Axes, pose: Array, radius: float) -> tuple[Polygon, list[Circle], LineCollection]:
    """Draw one instant of the formation: polygon, robots and heading ticks.

    ``pose`` ``(n, 3)`` rows ``(x, y, θ)`` (m, m, rad, yaw counter-clockwise from +x). The polygon joins
    robots 1..n in order and closes; each robot is a circle of ``radius`` (m) in its colour with a tick
    from its centre along its heading. Returns the artists (gids ``"formation"``, ``"robot"``,
    ``"heading"``) so that an animation can move them.
    """
    polygon = Polygon(pose[:, :2], closed=True, fill=False, edgecolor=FORMATION_COLOR, linewidth=0.8,
                      zorder=3.0, gid="formation")
    ax.add_patch(polygon)
    circles = []
    for i, (x, y, _) in enumerate(pose):
        circle = Circle((x, y), radius, facecolor=robot_color(i), edgecolor="black", linewidth=0.4,
                        alpha=0.9, zorder=4.0, gid="robot")
        ax.add_patch(circle)
        circles.append(circle)
    ticks = LineCollection(list(heading_segments(pose, radius)), colors="black", linewidths=0.8,
                           zorder=5.0, gid="heading")
    ax.add_collection(ticks, autolim=False)
    return polygon, circles, ticks


def heading_segments(pose: Array, radius: float) -> Array:
    """Heading ticks ``(n, 2, 2)``: from each robot's centre 1.8 radii along its yaw. ``pose`` ``(n, 3)``."""
    start = pose[:, :2]
    end = start + HEADING_LENGTH * radius * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1)
    return np.stack([start, end], axis=1)


def robot_handles(legend: Legend, n: int) -> None:
    """Legend entries of the robots (trail and body in the robot's colour) and the formation."""
    for i in range(n):
        legend.add(f"robot {i + 1}", Line2D([], [], color=robot_color(i), marker="o", markersize=4,
                                            markeredgecolor="black", markeredgewidth=0.4))
    legend.add("formation", Line2D([], [], color=FORMATION_COLOR, linewidth=0.8))


def draw_body(ax: Axes, kind: str, center: ArrayLike, radius: float) -> Polygon:
    """The target (``kind="target"``, a gold star) or an obstacle (``"obstacle"``, a dark cross) at
    ``center``, ``radius`` (m) from its centre to its points; gid ``"target-marker"`` or
    ``"obstacle-marker"``."""
    if kind == "target":
        patch = Polygon(star_vertices(center, radius), closed=True, facecolor=TARGET_FACE,
                        edgecolor=TARGET_COLOR, linewidth=0.5, zorder=8.0, gid="target-marker")
    else:
        patch = Polygon(cross_vertices(center, radius), closed=True, facecolor=OBSTACLE_COLOR,
                        edgecolor=OBSTACLE_COLOR, linewidth=0.3, zorder=8.0, gid="obstacle-marker")
    ax.add_patch(patch)
    return patch


def target_field(result: SimResult) -> ObstacleField | None:
    return result.mission.avoidance.target


def has_target(result: SimResult) -> bool:
    return bool(np.isfinite(result.target).all(axis=1).any())


def goal_pose(result: SimResult) -> Array | None:
    """For a ``move`` mission, the robots' places ``(n, 3)`` in the final desired cluster state (the goal
    formation); None for other missions or when it is not known."""
    if result.mission.mission.kind.follows_target or len(result.t) == 0:
        return None
    final = result.desired[-1]
    if not np.isfinite(final).all():
        return None
    try:
        return np.asarray(result.definition.inverse(final), dtype=np.float64).reshape(-1, 3)
    except (ValueError, ArithmeticError):   # a singular goal shape cannot be drawn
        return None


def draw_goal(ax: Axes, result: SimResult, legend: Legend) -> None:
    """For a ``move`` mission: the desired centroid's path (dashed) and the goal formation (its polygon
    and robots' outlines at scale, dashed), as the paper's Figs. 3-4 mark the final position."""
    if result.mission.mission.kind.follows_target:
        return
    desired = result.desired[:, :2]
    finite = np.isfinite(desired).all(axis=1)
    if finite.any():
        ax.plot(desired[finite, 0], desired[finite, 1], color=GOAL_COLOR, linewidth=0.8, linestyle="--",
                zorder=1.5, gid="desired-path")
        legend.add("desired centroid path", Line2D([], [], color=GOAL_COLOR, linewidth=0.8, linestyle="--"))
    goal = goal_pose(result)
    if goal is None:
        return
    radius = robot_radius(result)
    ax.add_patch(Polygon(goal[:, :2], closed=True, fill=False, edgecolor=GOAL_COLOR, linewidth=0.7,
                         linestyle="--", zorder=1.5, gid="goal-formation"))
    for x, y, _ in goal:
        ax.add_patch(Circle((x, y), radius, fill=False, edgecolor=GOAL_COLOR, linewidth=0.6,
                            linestyle="--", zorder=1.5, gid="goal-robot"))
    xc, yc, thetac = result.desired[-1, :3]
    text = [f"{v:.3g}".replace("-", "−") for v in (xc, yc, math.degrees(thetac))]
    legend.add(f"goal: xc = {text[0]} m, yc = {text[1]} m, θc = {text[2]}°",
               Line2D([], [], color=GOAL_COLOR, linewidth=0.7, linestyle="--", marker="o", markersize=4,
                      markerfacecolor="none"))


def _reach(field: ObstacleField) -> Array:
    """The half-widths (m) of a field's detection region along x and y."""
    return np.array([field.detection * field.nu, field.detection * field.xi])


def _bounds(result: SimResult, moving: bool) -> list[Array]:
    """Boxes ``(2, 2)`` (rows low, high; m) of what the plane shows: every finite robot position with its
    body, the target with its detection region, each static obstacle with its region, a move mission's
    desired path and goal formation; with ``moving``, each moving obstacle at its stations with its
    region."""
    radius = robot_radius(result)
    boxes: list[Array] = []

    def add(xy: Array, reach: ArrayLike = 0.0) -> None:
        xy = xy.reshape(-1, 2)
        xy = xy[np.isfinite(xy).all(axis=1)]
        if len(xy):
            reach = np.asarray(reach, dtype=np.float64)
            boxes.append(np.stack([xy.min(axis=0) - reach, xy.max(axis=0) + reach]))

    add(result.poses[..., :2], radius)
    field = target_field(result)
    add(result.target, 0.0 if field is None else _reach(field))
    for i, obstacle in enumerate(result.mission.obstacles):
        if not obstacle.moving:
            add(result.obstacles[:1, i], _reach(obstacle.field))
        elif moving:
            add(result.obstacles[obstacle_stations(result, i), i], _reach(obstacle.field))
    if not result.mission.mission.kind.follows_target:
        add(result.desired[:, :2])
        goal = goal_pose(result)
        if goal is not None:
            add(goal[:, :2], radius)
    return boxes


def obstacle_stations(result: SimResult, index: int) -> list[int]:
    """The ticks at which the plane shows moving obstacle ``index`` (its body and time; a paths figure its
    regions at the first): its closest approach to any robot, then the first and the last tick at which its
    detection region touches what the plane shows of the run without moving obstacles (the robots, the
    target, ...: an obstacle that drives far away leaves the figure), each only when it lies at least the
    detection region's diameter from those kept (their bodies and times stay apart); empty for an obstacle
    never seen."""
    track = result.obstacles[:, index]
    seen = np.flatnonzero(np.isfinite(track).all(axis=1))
    if len(seen) == 0:
        return []
    gaps = np.hypot(*(result.poses[seen, :, :2] - track[seen, None, :]).transpose(2, 0, 1))
    gaps = np.where(np.isfinite(gaps), gaps, np.inf).min(axis=1)
    field = result.mission.obstacles[index].field
    boxes = _bounds(result, moving=False)
    low = np.min([b[0] for b in boxes], axis=0) - _reach(field)
    high = np.max([b[1] for b in boxes], axis=0) + _reach(field)
    inside = seen[((track[seen] >= low) & (track[seen] <= high)).all(axis=1)]
    apart = 2.0 * field.detection * max(field.nu, field.xi)
    kept: list[int] = []
    for tick in (int(seen[np.argmin(gaps)]), *(int(inside[k]) for k in (0, -1) if len(inside))):
        if all(math.dist(track[tick], track[k]) >= apart for k in kept):
            kept.append(tick)
    return kept


def extent(result: SimResult) -> tuple[tuple[float, float], tuple[float, float]]:
    """Limits ``((x0, x1), (y0, y1))`` (m) that hold every finite robot and target position of the run with
    the robots' bodies, the detection regions of the target and the obstacles (a moving one at its
    :func:`obstacle_stations`: its track may leave the figure), and a move mission's desired path and goal
    formation; with a margin of 3 robot radii and room for the time labels above the formations."""
    radius = robot_radius(result)
    boxes = _bounds(result, moving=True)
    if not boxes:
        return (-1.0, 1.0), (-1.0, 1.0)
    low = np.min([b[0] for b in boxes], axis=0) - 3 * radius
    high = np.max([b[1] for b in boxes], axis=0) + 3 * radius
    span = max(float(high[0] - low[0]), float(high[1] - low[1]), 1e-9)
    high[1] += 0.06 * span   # the time labels above the topmost formation
    return (float(low[0]), float(high[0])), (float(low[1]), float(high[1]))


def grid_step(span: float, lines: float) -> float:
    """The round spacing (m: 1, 2, 2.5 or 5 times a power of ten) nearest to ``lines`` grid lines over
    ``span`` metres."""
    raw = max(span, 1e-9) / lines
    power = 10.0 ** math.floor(math.log10(raw))
    return min((m * power for m in (1.0, 2.0, 2.5, 5.0, 10.0)), key=lambda step: abs(math.log(step / raw)))


def frame(ax: Axes, xlim: tuple[float, float], ylim: tuple[float, float], title: str) -> None:
    """Show ``xlim`` x ``ylim`` (from :func:`extent`) at equal aspect, with about six grid lines along x
    and four along y: the axes' box takes the shape of the limits (:func:`fit_height` sizes the figure to
    it). The ticks do not depend on the size of the axes, so that the layout settles. The axes are
    labelled in metres, with a grid and ``title``."""
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ax.xaxis.set_major_locator(MultipleLocator(grid_step(xlim[1] - xlim[0], 6)))
    ax.yaxis.set_major_locator(MultipleLocator(grid_step(ylim[1] - ylim[0], 4)))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.5)
    ax.set_title(title)


def draw_path(ax: Axes, legend: Legend, label: str, xy: Array, color: str, linestyle: LineStyleType,
              gid: str) -> Line2D:
    """The path ``xy (T, 2)`` (m) of the target or an obstacle, thin, and its legend entry ``label``."""
    legend.add(label, Line2D([], [], color=color, linewidth=0.8, linestyle=linestyle))
    line: Line2D = ax.plot(xy[:, 0], xy[:, 1], color=color, linewidth=0.8, linestyle=linestyle, zorder=2.0,
                           gid=gid)[0]
    return line


def draw_track(ax: Axes, legend: Legend, xy: Array, xlim: tuple[float, float], ylim: tuple[float, float]
               ) -> Line2D:
    """The track ``xy (T, 2)`` (m) of a moving obstacle: a wide light line with an arrowhead, pointing the
    way it moves, where it ends or last leaves the plane ``xlim`` x ``ylim`` (none where it has not moved),
    and its legend entry "obstacle track"."""
    legend.add("obstacle track", Line2D([], [], color=TRACK_COLOR, linewidth=2.0, solid_capstyle="round"))
    shown = (np.isfinite(xy).all(axis=1) & (xy[:, 0] >= xlim[0]) & (xy[:, 0] <= xlim[1])
             & (xy[:, 1] >= ylim[0]) & (xy[:, 1] <= ylim[1]))
    finite = xy[:int(np.flatnonzero(shown)[-1]) + 1] if shown.any() else xy[:0]
    finite = finite[np.isfinite(finite).all(axis=1)]
    line: Line2D = ax.plot(xy[:, 0], xy[:, 1], color=TRACK_COLOR, linewidth=2.0, solid_capstyle="round",
                           zorder=1.2, gid="obstacle-track")[0]
    if len(finite) > 1:
        end = finite[-1]
        back = np.flatnonzero(np.hypot(*(finite - end).T) > 0.05)   # from a point 5 cm or more before it
        if len(back):
            before = finite[back[-1]]
            ax.annotate("", xy=(float(end[0]), float(end[1])), xytext=(float(before[0]), float(before[1])),
                        arrowprops={"arrowstyle": "-|>,head_length=0.6,head_width=0.3", "color": TRACK_COLOR,
                                    "linewidth": 0.0, "shrinkA": 0.0, "shrinkB": 0.0, "mutation_scale": 10.0},
                        zorder=1.2, gid="obstacle-track-end", annotation_clip=False).set_in_layout(False)
    return line


def figure_size(xlim: tuple[float, float], ylim: tuple[float, float], width: float, legend_rows: int
                ) -> tuple[float, float]:
    """Figure size (in), ``width`` wide, whose axes show ``xlim`` x ``ylim`` at equal aspect above a
    legend of ``legend_rows`` rows; the axes are at most as tall as the figure is wide."""
    axes_width = width - 0.55                      # the y label and tick labels
    ratio = (ylim[1] - ylim[0]) / max(xlim[1] - xlim[0], 1e-12)
    axes_height = min(max(axes_width * ratio, 0.3 * width), width)
    return width, axes_height + 0.65 + 0.14 * legend_rows


def place_legend(fig: Figure, legend: Legend, xlim: tuple[float, float], ylim: tuple[float, float],
                 width: float) -> MplLegend:
    """The legend below the axes, in as many columns (at most 4, fewer on a narrow figure) as fit the
    figure's width; the figure's height then leaves room for its rows (:func:`figure_size`)."""
    FigureCanvasAgg(fig)   # a canvas to measure text with (saving in another format swaps it)
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    columns = 2 if width < 5.0 else 3 if width < 7.0 else 4
    while True:
        placed = fig.legend(legend.handles, legend.labels, loc="outside lower center", ncols=columns,
                            frameon=False)
        if columns == 1 or placed.get_window_extent(renderer).width <= 0.97 * width * fig.dpi:
            break
        placed.remove()
        columns -= 1
    fig.set_size_inches(figure_size(xlim, ylim, width, -(-len(legend.labels) // columns)))
    fit_height(fig, fig.axes[0], xlim, ylim)
    return placed


def fit_height(fig: Figure, ax: Axes, xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
    """Make the figure as tall as the layout needs for ``ax`` to show ``xlim`` x ``ylim`` at equal aspect
    across its whole width (the axes at most 1.3 times as tall as the figure is wide). The layout engine
    places the title and labels around the space it gives the axes, so that space must already have the
    axes' shape: otherwise the axes shrink inside it and the title can end up outside the figure."""
    ratio = (ylim[1] - ylim[0]) / max(xlim[1] - xlim[0], 1e-12)
    for _ in range(4):
        fig.draw_without_rendering()
        width, height = fig.get_size_inches()
        box = ax.get_position(original=True)
        wanted = min(box.width * width * ratio, 1.3 * width)
        if abs(wanted - box.height * height) < 0.01:
            return
        fig.set_size_inches(width, height + wanted - box.height * height)
