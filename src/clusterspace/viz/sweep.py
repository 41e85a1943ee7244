"""Figures of a Monte Carlo batch: a metric against one varied parameter, one line per value of another."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from clusterspace.sim.batch import BatchResult

__all__ = ["plot_sweep"]


def plot_sweep(batch: BatchResult, metric: str, x: str, series: str | None = None, *,
               xlabel: str | None = None, ylabel: str | None = None) -> Figure:
    """Mean of ``metric`` over the seeds at each value of parameter ``x`` (a line per value of ``series``),
    with the 5-95 % band of the episodes shaded. Names are columns of :meth:`BatchResult.table`
    (``"tracking_rmse"``, ``"tracker.latency"``, ...)."""
    table = batch.table()
    for name in (metric, x, *([series] if series else [])):
        if name not in table:
            raise KeyError(f"{name!r} is not a column of the batch; columns: {', '.join(table)}")
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    groups = sorted(set(table[series].tolist())) if series else [None]
    for group in groups:
        rows = table[series] == group if series else np.ones(len(batch), dtype=bool)
        xs = sorted(set(table[x][rows].tolist()))
        stats = []
        for value in xs:
            values = table[metric][rows & (table[x] == value)]
            values = values[np.isfinite(values)]
            stats.append((values.mean(), *np.percentile(values, [5, 95])) if values.size else (np.nan,) * 3)
        mean, low, high = np.array(stats).T
        label = f"{series} = {group:g}" if series else None
        (line,) = ax.plot(xs, mean, marker="o", label=label)
        ax.fill_between(xs, low, high, color=line.get_color(), alpha=0.15, linewidth=0)
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(ylabel or metric)
    ax.grid(True, linewidth=0.5, alpha=0.5)
    seeds = len(set(batch.seeds))
    ax.set_title(f"{batch.mission.name}: mean over {seeds} seeds, 5-95 % band")
    if series:
        ax.legend(fontsize=8)
    return fig
