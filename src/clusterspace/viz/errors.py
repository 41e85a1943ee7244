"""Cluster-variable errors over time: desired minus actual, grouped as the controller regulates them.

Groups (one axis each, shared time axis): position ``(xc, yc)`` in m, orientation ``θc`` in degrees,
shape lengths in m, shape angles in degrees, and for holonomic robots the headings ``φi`` in degrees
(differential-drive robots do not regulate φi, so it is not shown). Angular errors are wrapped to
[-180°, 180°). By the cluster-vector convention the first three variables are the centroid and the
orientation and the next n the headings (:attr:`ClusterDefinition.heading_variables`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from numpy.typing import NDArray

from clusterspace.angles import wrap
from clusterspace.result import SimResult
from clusterspace.viz.style import TRANSIENT_COLOR, status_color, status_name, variable_label

__all__ = ["cluster_errors", "plot_errors"]

Array = NDArray[np.float64]

#: Height of the status band along the bottom axis, as a fraction of the axis height.
_BAND = 0.06


@dataclasses.dataclass(frozen=True)
class _Group:
    ylabel: str
    indices: tuple[int, ...]
    degrees: bool


def cluster_errors(result: SimResult) -> Array:
    """Errors ``desired - cluster`` ``(T, 3n)`` in cluster units, angular variables wrapped to [-π, π)."""
    error = result.desired - result.cluster
    angular = result.definition.angular
    error[:, angular] = wrap(error[:, angular])
    return error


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


def _status_band(ax: Axes, t: Array, status: NDArray[np.int8]) -> None:
    """Mark the runs of ticks whose status is not ``ok`` along the bottom of ``ax``, one entry per status."""
    if len(t) == 0:
        return
    half = np.diff(t) / 2 if len(t) > 1 else np.zeros(0)
    first = half[0] if len(half) else 0.0
    last = half[-1] if len(half) else 0.0
    edges = np.concatenate([[t[0] - first], t[:-1] + half, [t[-1] + last]])
    for code in np.unique(status):
        if code == 0:
            continue
        mask = np.concatenate([[0], (status == code).astype(np.int8), [0]])
        change = np.diff(mask)
        starts, stops = np.flatnonzero(change == 1), np.flatnonzero(change == -1)
        boxes = [[(edges[a], 0.0), (edges[b], 0.0), (edges[b], _BAND), (edges[a], _BAND)]
                 for a, b in zip(starts, stops, strict=True)]
        band = PolyCollection(boxes, facecolors=status_color(int(code)), edgecolors=status_color(int(code)),
                              linewidths=0.8,  # so that a single tick stays visible
                              transform=ax.get_xaxis_transform(), zorder=5.0,
                              label=f"status: {status_name(int(code))}", gid="status")
        ax.add_collection(band, autolim=False)


def plot_errors(result: SimResult) -> Figure:
    """Cluster-variable errors (desired - actual) over time, in stacked axes by group.

    Each variable is one line labelled with its name (``"xc"``, ``"θc"``, ``"β"``, ...); angles are in
    degrees. The transient (``t < mission.metrics.transient``) is shaded; ticks whose controller status is
    not ``ok`` are marked by a coloured band along the bottom axis, one legend entry per status present.
    Returns a new figure (not managed by pyplot).
    """
    t = result.t
    error = cluster_errors(result)
    groups = _groups(result)
    fig = Figure(figsize=(8.0, 1.0 + 2.0 * len(groups)), layout="constrained")
    axes = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
    transient = result.mission.metrics.transient
    names = result.definition.variables
    for ax, group in zip(axes, groups, strict=True):
        if len(t) and transient > t[0]:
            ax.axvspan(float(t[0]), min(transient, float(t[-1])), color=TRANSIENT_COLOR, linewidth=0,
                       zorder=0.0, label="transient" if ax is axes[-1] else "_nolegend_", gid="transient")
        ax.axhline(0.0, color="0.5", linewidth=0.6, zorder=1.0, label="_nolegend_")
        for i in group.indices:
            values = np.degrees(error[:, i]) if group.degrees else error[:, i]
            ax.plot(t, values, linewidth=1.0, zorder=2.0, label=variable_label(names[i]))
        ax.set_ylabel(group.ylabel)
        ax.grid(True, linewidth=0.5, alpha=0.5)
    _status_band(axes[-1], t, result.status)
    for ax in axes:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
    axes[-1].set_xlabel("t (s)")
    if len(t):
        axes[-1].set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    fig.suptitle(f"{result.mission.name}: cluster errors (desired − actual)")
    return fig
