"""Cluster-variable errors over time: desired minus actual, grouped as the controller regulates them.

Groups (one row of axes each, sharing the time axis): position ``(xc, yc)`` in m, orientation ``θc`` in
degrees, shape lengths in m, shape angles in degrees, and for holonomic robots the headings ``φi`` in
degrees (differential-drive robots do not regulate φi, so it is not shown). Every axis states its unit;
angular errors are wrapped to [-180°, 180°). By the cluster-vector convention the first three variables
are the centroid and the orientation and the next n the headings
(:attr:`ClusterDefinition.heading_variables`).

The left column shows the whole run; the right column the steady state — after the transient
(``metrics.transient``), or after the formation settled when there is no transient — on its own scale,
where errors of centimetres are visible. The controller's status (when it was not ``ok`` throughout) has a
strip of its own along the bottom.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from numpy.typing import NDArray

from clusterspace.result import SimResult
from clusterspace.viz.style import (
    DPI,
    PAGE,
    TRANSIENT_COLOR,
    paper_style,
    status_color,
    status_name,
    title_of,
    variable_label,
    variable_style,
)

__all__ = ["plot_errors"]

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class _Group:
    ylabel: str
    indices: tuple[int, ...]
    degrees: bool


def cluster_errors(result: SimResult) -> Array:
    """Errors ``desired - cluster`` ``(T, 3n)`` in cluster units, angular variables wrapped to [-π, π)."""
    return result.definition.wrap_cluster(result.desired - result.cluster)


def _groups(result: SimResult) -> list[_Group]:
    definition = result.definition
    shape = [definition.index(v) for v in definition.shape_variables]
    groups = [
        _Group("position error (m)", (0, 1), False),
        _Group("orientation error (°)", (2,), True),
        _Group("shape error (m)", tuple(i for i in shape if definition.units[i] == "m"), False),
        _Group("shape angle error (°)", tuple(i for i in shape if definition.units[i] == "rad"), True),
    ]
    if result.mission.robots.model == "holonomic":
        headings = tuple(definition.index(v) for v in definition.heading_variables)
        groups.append(_Group("heading error (°)", headings, True))
    return [g for g in groups if g.indices]


def steady_start(result: SimResult) -> tuple[float, str] | None:
    """Where the steady-state view starts (s) and what it is called: the end of ``metrics.transient``, or
    without one the ``settling_time`` of the run's metrics. None when neither leaves a part of the run, or
    when the view would show nothing new: no group's largest error after the start is below a third of
    its largest over the run."""
    t = result.t
    if len(t) < 2:
        return None
    transient = float(result.mission.metrics.transient)
    settling = result.metrics.get("settling_time")
    if transient > t[0]:
        start, name = transient, "after the transient"
    elif isinstance(settling, float) and settling > t[0]:
        start, name = settling, "after settling"
    else:
        return None
    if start >= t[-1] - 0.05 * (t[-1] - t[0]):
        return None
    error = np.abs(cluster_errors(result))
    later = t >= start
    for group in _groups(result):
        columns = list(group.indices)
        whole = np.nanmax(error[:, columns], initial=0.0)
        if np.nanmax(error[later][:, columns], initial=0.0) < whole / 3:
            return start, name
    return None


def _edges(t: Array) -> Array:
    """Boundaries ``(T + 1,)`` of the ticks: half-way between ticks, half a tick beyond the ends."""
    half = np.diff(t) / 2
    first = half[0] if len(half) else 0.5
    last = half[-1] if len(half) else 0.5
    return np.concatenate([[t[0] - first], t[:-1] + half, [t[-1] + last]])


def _status_strip(ax: Axes, t: Array, status: NDArray[np.int8]) -> list[tuple[Patch, str]]:
    """Colour the runs of ticks whose status is not ``ok`` across ``ax``; the legend entries."""
    edges = _edges(t)
    entries = []
    for code in np.unique(status):
        if code == 0:
            continue
        color = status_color(int(code))
        mask = np.concatenate([[0], (status == code).astype(np.int8), [0]])
        change = np.diff(mask)
        for a, b in zip(np.flatnonzero(change == 1), np.flatnonzero(change == -1), strict=True):
            ax.axvspan(float(edges[a]), float(edges[b]), color=color, linewidth=0.6,  # one tick stays visible
                       gid="status")
        entries.append((Patch(facecolor=color, edgecolor=color), status_name(int(code))))
    ax.set_yticks([])
    ax.set_ylabel("status", rotation=0, ha="right", va="center")
    return entries


def plot_errors(result: SimResult, *, width: float = PAGE, title: str | None = None) -> Figure:
    """Cluster-variable errors (desired - actual) over time, in rows of axes by group.

    Each variable is one line labelled with its name (``"xc"``, ``"θc"``, ``"β"``, ...), in black or grey
    with a line style (never a robot's colour); angles are in degrees and lengths in metres, as each axis
    says. Left: the whole run, with the transient (``t < metrics.transient``) shaded. Right, when there is
    one (:func:`steady_start`): the steady state on its own scale. Ticks whose controller status is not
    ``ok`` are coloured in a status strip below, one legend entry per status present. ``width`` (in,
    default :data:`~clusterspace.viz.style.PAGE`, the width of a paper's text); ``title``: the figure's
    title, by default the mission's name (``""`` for none). Returns a new figure (not managed by pyplot).
    """
    t = result.t
    error = cluster_errors(result)
    groups = _groups(result)
    strip = bool(np.any(result.status != 0))
    steady = steady_start(result)
    rows = len(groups) + strip
    columns = 1 + (steady is not None)
    names = result.definition.variables
    transient = float(result.mission.metrics.transient)
    with paper_style():
        fig = Figure(figsize=(width, 0.55 + 1.25 * len(groups) + 0.4 * strip), dpi=DPI, layout="constrained")
        axes = fig.subplots(rows, columns, sharex="col", squeeze=False,
                            height_ratios=[1.0] * len(groups) + [0.22] * strip)
        windows = [np.ones(len(t), dtype=bool)]
        entries: list[tuple[Patch, str]] = []
        if steady is not None:
            windows.append(t >= steady[0])
        for column, window in enumerate(windows):
            for row, group in enumerate(groups):
                ax = axes[row, column]
                if column == 0 and len(t) and transient > t[0]:
                    ax.axvspan(float(t[0]), min(transient, float(t[-1])), color=TRANSIENT_COLOR, linewidth=0,
                               zorder=0.0, gid="transient")
                ax.axhline(0.0, color="0.6", linewidth=0.5, zorder=1.0)
                for k, i in enumerate(group.indices):
                    values = np.degrees(error[window, i]) if group.degrees else error[window, i]
                    ax.plot(t[window], values, linewidth=0.9, zorder=2.0, label=variable_label(names[i]),
                            **variable_style(k))
                ax.set_ylabel(group.ylabel)
                ax.grid(True, alpha=0.5)
            if strip:
                drawn = _status_strip(axes[-1, column], t[window], result.status[window])
                if column == 0:   # every status of the run, in the legend
                    entries = drawn
            last = axes[-1, column]
            last.set_xlabel("t (s)")
            shown = t[window]
            if len(shown):
                end = float(shown[-1]) if shown[-1] > shown[0] else float(shown[0]) + 1.0
                last.set_xlim(float(shown[0]), end)
        for row in range(len(groups)):
            handles, labels = axes[row, 0].get_legend_handles_labels()
            if row == 0 and len(t) and transient > t[0]:
                handles.append(Patch(facecolor=TRANSIENT_COLOR, edgecolor="0.8"))
                labels.append("transient")
            axes[row, -1].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                                 borderaxespad=0.0, frameon=False)
        if strip:
            axes[-1, -1].legend(*zip(*entries, strict=True), loc="center left", bbox_to_anchor=(1.02, 0.5),
                                borderaxespad=0.0, frameon=False, ncols=max(1, min(3, len(entries))))
            for column in range(columns):   # the strip shows ticks only, no grid lines across its colours
                axes[-1, column].grid(False)
        axes[0, 0].set_title("whole run")
        if steady is not None:
            axes[0, 1].set_title(f"{steady[1]} (t ≥ {steady[0]:g} s)")
        fig.suptitle(f"{title_of(result.mission)}: cluster errors, desired − actual" if title is None
                     else title)
    return fig
