"""Colours, labels and small drawing helpers shared by the figures and the animation.

One colour per robot everywhere: robot 1 red, robot 2 green, robot 3 blue (as in the paper's figures),
then a qualitative palette. Nothing here creates a figure.
"""

from __future__ import annotations

import math
import re

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from numpy.typing import NDArray

from clusterspace.result import SimResult
from clusterspace.status import STATUS_NAMES

__all__ = [
    "FORMATION_COLOR",
    "REGION_COLOR",
    "ROBOT_COLORS",
    "STATUS_COLORS",
    "TARGET_COLOR",
    "TARGET_FACE",
    "TRANSIENT_COLOR",
    "draw_formation",
    "extent",
    "figure_size",
    "heading_segments",
    "robot_color",
    "robot_hex_colors",
    "robot_radius",
    "root_figure",
    "status_color",
    "status_name",
    "time_label",
    "variable_label",
]

Array = NDArray[np.float64]

#: Robot i (1-based) has colour ``ROBOT_COLORS[(i - 1) % len(ROBOT_COLORS)]``.
ROBOT_COLORS: tuple[str, ...] = (
    "tab:red", "tab:green", "tab:blue",            # the paper's robots 1, 2, 3
    "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray",
)
TARGET_COLOR = "black"        # the target's trail and the star's edge
TARGET_FACE = "gold"          # the star's face
FORMATION_COLOR = "0.3"       # the formation polygon
REGION_COLOR = "0.6"          # detection and avoidance regions (light)
TRANSIENT_COLOR = "0.92"      # shading of the transient in error plots
#: Colours of the controller statuses other than "ok" (names from ``STATUS_NAMES``).
STATUS_COLORS: dict[str, str] = {
    "held": "#e6b800",
    "stale": "#e65c00",
    "near_singular": "#8c5ab4",
    "singular": "#1a1a1a",
}

_GREEK = {"theta": "θ", "phi": "φ", "beta": "β", "alpha": "α", "gamma": "γ", "psi": "ψ", "delta": "δ"}
_GREEK_PREFIX = re.compile(r"^(" + "|".join(sorted(_GREEK, key=len, reverse=True)) + r")(.*)$")


def robot_hex_colors(n: int) -> list[str]:
    """The colours of robots 1..n as ``#rrggbb`` (for pages and other non-matplotlib views)."""
    from matplotlib.colors import to_hex

    return [to_hex(robot_color(i)) for i in range(n)]


def robot_color(index: int) -> str:
    """Colour of the robot with 0-based ``index`` (robot 1 is index 0); the palette repeats after 10."""
    return ROBOT_COLORS[index % len(ROBOT_COLORS)]


def status_name(code: int) -> str:
    """Name of a status code (``STATUS_NAMES``), or ``"status <code>"`` for an unknown one."""
    return STATUS_NAMES[code] if 0 <= code < len(STATUS_NAMES) else f"status {code}"


def status_color(code: int) -> str:
    """Colour of a status code; grey for one without an entry in :data:`STATUS_COLORS`."""
    return STATUS_COLORS.get(status_name(code), "0.5")


def variable_label(name: str) -> str:
    """A cluster variable's name for a label: ``"thetac"`` -> ``"θc"``, ``"phi2"`` -> ``"φ2"``, ``"p"``."""
    m = _GREEK_PREFIX.match(name)
    return _GREEK[m.group(1)] + m.group(2) if m else name


def time_label(t: float) -> str:
    """``"t = 40 s"``, ``"t = 12.5 s"``: the time rounded to 0.1 s."""
    return f"t = {round(t, 1):g} s"


def robot_radius(poses: Array) -> float:
    """Radius (m) to draw robots with: a fifth of the formation's typical size.

    ``poses`` ``(T, n, 3)``; the size is the median over ticks of the largest robot-to-centroid distance
    (ticks with NaN are left out). 0.1 m when that is not available.
    """
    xy = poses[..., :2]
    finite = np.isfinite(xy).all(axis=(-1, -2))
    if not finite.any():
        return 0.1
    xy = xy[finite]
    spread = np.linalg.norm(xy - xy.mean(axis=-2, keepdims=True), axis=-1).max(axis=-1)
    size = float(np.median(spread))
    return 0.2 * size if math.isfinite(size) and size > 0 else 0.1


def extent(result: SimResult, radius: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Limits ``((x0, x1), (y0, y1))`` (m) that hold every finite robot and target position of the run,
    the target's detection region, and a margin of 3 robot radii."""
    points = [result.robots.reshape(-1, 3)[:, :2], result.target]
    field = result.mission.avoidance.target
    reach = field.detection * np.array([field.nu, field.xi]) if field is not None else np.zeros(2)
    xy = np.concatenate(points)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if len(xy) == 0:
        return (-1.0, 1.0), (-1.0, 1.0)
    target = result.target[np.isfinite(result.target).all(axis=1)]
    low, high = xy.min(axis=0), xy.max(axis=0)
    if len(target):
        low = np.minimum(low, target.min(axis=0) - reach)
        high = np.maximum(high, target.max(axis=0) + reach)
    low, high = low - 3 * radius, high + 3 * radius
    return (float(low[0]), float(high[0])), (float(low[1]), float(high[1]))


def figure_size(xlim: tuple[float, float], ylim: tuple[float, float], *, axes_width: float = 6.5,
                extra_width: float = 2.6, extra_height: float = 1.2) -> tuple[float, float]:
    """Figure size (in) whose axes, ``axes_width`` wide, show ``xlim`` x ``ylim`` at equal aspect.

    ``extra_width`` and ``extra_height`` leave room for an outside legend, labels and the title; the height
    is kept between 3 and 9 inches.
    """
    ratio = (ylim[1] - ylim[0]) / max(xlim[1] - xlim[0], 1e-12)
    height = min(max(axes_width * ratio + extra_height, 3.0), 9.0)
    return axes_width + extra_width, height


def root_figure(ax: Axes) -> Figure:
    """The top-level figure that holds ``ax`` (also when ``ax`` is in a subfigure)."""
    fig = ax.figure
    return fig if isinstance(fig, Figure) else fig.figure


def draw_formation(ax: Axes, pose: Array, radius: float, *, zorder: float = 3.0
                   ) -> tuple[Polygon, list[Circle], LineCollection]:
    """Draw one instant of the formation: polygon, robots and heading ticks.

    ``pose`` ``(n, 3)`` rows ``(x, y, θ)`` (m, m, rad, yaw counter-clockwise from +x). The polygon joins
    robots 1..n in order and closes; each robot is a circle of ``radius`` (m) in its colour with a tick
    from its centre along its heading. Returns the artists (gids ``"formation"``, ``"robot"``,
    ``"heading"``) so that an animation can move them.
    """
    polygon = Polygon(pose[:, :2], closed=True, fill=False, edgecolor=FORMATION_COLOR, linewidth=1.0,
                      zorder=zorder, gid="formation")
    ax.add_patch(polygon)
    circles = []
    for i, (x, y, _) in enumerate(pose):
        circle = Circle((x, y), radius, facecolor=robot_color(i), edgecolor="black", linewidth=0.6,
                        alpha=0.9, zorder=zorder + 1, gid="robot")
        ax.add_patch(circle)
        circles.append(circle)
    ticks = LineCollection(list(heading_segments(pose, radius)), colors="black", linewidths=1.2,
                           zorder=zorder + 2, gid="heading")
    ax.add_collection(ticks, autolim=False)
    return polygon, circles, ticks


def heading_segments(pose: Array, radius: float) -> Array:
    """Heading ticks ``(n, 2, 2)``: from each robot's centre 1.8 radii along its yaw. ``pose`` ``(n, 3)``."""
    start = pose[:, :2]
    end = start + 1.8 * radius * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1)
    return np.stack([start, end], axis=1)
