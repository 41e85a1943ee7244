"""Colours, sizes, fonts and labels shared by every figure and the animation.

One colour per robot everywhere: robot 1 red, robot 2 green, robot 3 blue (as in the paper's figures),
then the rest of matplotlib's qualitative palette. Cluster variables are drawn in black and greys with
line styles, so that no error curve is ever mistaken for a robot. Figures are sized for a paper:
:data:`COLUMN` (one column, 3.5 in) or :data:`PAGE` (the full width, 7.16 in) wide, with the fonts of
:data:`PAPER` (7-9 pt), so that they stay readable when placed at that width. Nothing here creates a
figure.
"""

from __future__ import annotations

import re
from contextlib import AbstractContextManager
from typing import Any, cast

from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from clusterspace.avoidance import ObstacleField
from clusterspace.missions import Mission
from clusterspace.status import STATUS_NAMES

__all__ = ["COLUMN", "DPI", "FORMATION_COLOR", "GOAL_COLOR", "OBSTACLE_COLOR", "PAGE", "PAPER",
           "REGION_COLOR", "ROBOT_COLORS", "TARGET_COLOR", "TARGET_FACE", "TRACK_COLOR", "TRANSIENT_COLOR",
           "paper_style", "region_label", "robot_color", "robot_hex_colors", "root_figure", "status_color",
           "status_name", "time_label", "title_of", "variable_label", "variable_style"]

#: Width (in) of one column of a two-column paper, and of the whole text (IEEE's 3.5 in and 7.16 in).
COLUMN = 3.5
PAGE = 7.16
#: Resolution (dots per inch) of the figures, for PNG files and for ``fig.savefig`` without ``dpi``.
DPI = 200

#: Font sizes and line widths of every figure (matplotlib rc parameters), for print at the figure's size.
PAPER: dict[str, object] = {
    "font.size": 8.0,
    "axes.titlesize": 9.0,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "legend.fontsize": 7.0,
    "figure.titlesize": 9.0,
    "axes.linewidth": 0.6,
    "grid.linewidth": 0.4,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "lines.linewidth": 1.0,
    "legend.handlelength": 2.2,
    "legend.borderaxespad": 0.3,
    "legend.columnspacing": 1.2,
    "svg.fonttype": "none",      # text stays text in SVG ...
    "pdf.fonttype": 42,          # ... and TrueType in PDF, so that journals accept it
    "svg.hashsalt": "clusterspace",   # the same SVG for the same figure
}

#: Robot i (1-based) has colour ``ROBOT_COLORS[(i - 1) % len(ROBOT_COLORS)]``.
ROBOT_COLORS: tuple[str, ...] = (
    "tab:red", "tab:green", "tab:blue",            # the paper's robots 1, 2, 3
    "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray",
)
#: Colour and line style of the k-th cluster variable of an axis: black and a grey, then other dashes.
VARIABLE_STYLES: tuple[tuple[str, str], ...] = (
    ("black", "-"), ("0.55", "-"), ("black", "--"), ("0.55", "--"),
    ("black", ":"), ("0.55", ":"), ("black", "-."), ("0.55", "-."),
)
TARGET_COLOR = "black"        # the target's trail and the star's edge
TARGET_FACE = "gold"          # the star's face
OBSTACLE_COLOR = "0.25"       # obstacles, their regions and time labels
TRACK_COLOR = "0.68"          # a moving obstacle's track (light and wide: not a formation's edge)
GOAL_COLOR = "0.35"           # a move mission's desired centroid path and goal formation
FORMATION_COLOR = "0.3"       # the formation polygon
REGION_COLOR = "0.55"         # the target's detection and avoidance regions
TRANSIENT_COLOR = "0.92"      # shading of the transient in error plots
#: Colours of the controller statuses other than "ok" (names from ``STATUS_NAMES``).
STATUS_COLORS: dict[str, str] = {
    "held": "#e6b800",
    "stale": "#e65c00",
    "near_singular": "#8c5ab4",
    "singular": "#1a1a1a",
    "stalled": "#7f7f7f",
}

_GREEK = {"theta": "θ", "phi": "φ", "beta": "β", "alpha": "α", "gamma": "γ", "psi": "ψ", "delta": "δ"}
_GREEK_PREFIX = re.compile(r"^(" + "|".join(sorted(_GREEK, key=len, reverse=True)) + r")(.*)$")


def robot_hex_colors(n: int) -> list[str]:
    """The colours of robots 1..n as ``#rrggbb`` (for pages and other non-matplotlib views)."""
    return [to_hex(robot_color(i)) for i in range(n)]


def paper_style() -> AbstractContextManager[None]:
    """matplotlib's rc parameters set to :data:`PAPER` while a figure is made."""
    return rc_context(cast(Any, PAPER))


def robot_color(index: int) -> str:
    """Colour of the robot with 0-based ``index`` (robot 1 is index 0); the palette repeats after 10."""
    return ROBOT_COLORS[index % len(ROBOT_COLORS)]


def variable_style(k: int) -> dict[str, str]:
    """Line colour and style of the ``k``-th (0-based) variable of an error axis."""
    color, linestyle = VARIABLE_STYLES[k % len(VARIABLE_STYLES)]
    return {"color": color, "linestyle": linestyle}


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


def title_of(mission: Mission) -> str:
    """The mission's name, with its type when the name does not say it: ``"patrol"``,
    ``"obstacle (move)"``."""
    kind = mission.mission.type
    return mission.name if kind in mission.name else f"{mission.name} ({kind})"


def region_label(what: str, region: str, field: ObstacleField) -> str:
    """Legend text of a field's region, with its radius: ``"target avoidance region, r = 0.4 m"``; the
    detection region's also gives ``ν``, ``ξ`` when the regions are ellipses. ``region``:
    ``"detection"`` or ``"avoidance"``."""
    if region == "avoidance":
        return f"{what} avoidance region, r = {field.avoidance:g} m"
    shape = "" if field.nu == field.xi == 1.0 else f" (ν = {field.nu:g}, ξ = {field.xi:g})"
    return f"{what} detection region, R = {field.detection:g} m{shape}"


def root_figure(ax: Axes) -> Figure:
    """The top-level figure that holds ``ax`` (also when ``ax`` is in a subfigure)."""
    fig = ax.figure
    return fig if isinstance(fig, Figure) else fig.figure
