"""The eq. 27-30 avoidance field around one obstacle: potential contours and avoidance velocities."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from clusterspace.avoidance import ObstacleField, avoidance_velocities, ellipsoidal_distance, potential
from clusterspace.viz.scene import draw_field
from clusterspace.viz.style import COLUMN, DPI, paper_style

__all__ = ["plot_field"]


def plot_field(field: ObstacleField, *, gain: tuple[float, float] = (0.5, 0.5), max_speed: float = 0.5,
               extent: float | None = None, ax: Axes | None = None, width: float = COLUMN) -> Figure:
    """Contours of the potential V (eq. 28, log scale) and arrows of the avoidance velocity
    ``-(k_ax ∂V/∂x, k_ay ∂V/∂y)`` capped at ``max_speed`` (eqs. 29-30, sign corrected), for an obstacle at
    the origin; an arrow one grid step long is ``max_speed`` (the x label says so). The detection (R) and
    avoidance (r) regions are drawn as in :func:`plot_paths`. A new figure is ``width`` inches wide (one
    column of a paper)."""
    with paper_style():
        if ax is None:
            fig = Figure(figsize=(width, 0.86 * width), dpi=DPI, layout="constrained")
            ax = fig.add_subplot()
        else:
            fig = ax.figure  # type: ignore[assignment]
        half = extent or 1.3 * field.detection * max(field.nu, field.xi)
        grid = np.linspace(-half, half, 241)
        X, Y = np.meshgrid(grid, grid)
        center = np.zeros(2)
        d = ellipsoidal_distance(X, Y, 0.0, 0.0, field.nu, field.xi)
        V = potential(d, field.detection, field.avoidance)
        shown = np.where((V > 0) & np.isfinite(V), V, np.nan)
        levels = np.logspace(-3, 3, 13)
        contours = ax.contourf(X, Y, np.clip(shown, levels[0], levels[-1]), levels=levels, cmap="Blues",
                               norm="log", alpha=0.8)
        fig.colorbar(contours, ax=ax, label="potential V (eq. 28)", shrink=0.9)
        coarse = np.linspace(-half, half, 21)
        CX, CY = np.meshgrid(coarse, coarse)
        samples = np.stack([CX, CY], axis=-1)
        velocity = avoidance_velocities(samples, (0.0, 0.0), field, gain, max_speed)
        active = ellipsoidal_distance(CX, CY, 0.0, 0.0, field.nu, field.xi) < field.detection
        ax.quiver(CX[active], CY[active], velocity[active][:, 0], velocity[active][:, 1], angles="xy",
                  scale_units="xy", scale=max_speed / (coarse[1] - coarse[0]), color="0.15", width=0.004)
        draw_field(ax, center, field, edgecolor="0.1")
        ax.plot([0], [0], marker="X", color="0.1", markersize=6, linestyle="none")
        ax.set_xlabel(f"$x - x_a$ (m); arrows: one grid step = {max_speed:g} m/s")
        ax.set_ylabel("$y - y_a$ (m)")
        ax.set_aspect("equal")
        ax.set_title(f"R = {field.detection:g} m, r = {field.avoidance:g} m, ν = {field.nu:g}, "
                     f"ξ = {field.xi:g}")
    return fig
