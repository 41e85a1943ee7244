"""Figures of a Monte Carlo batch: metrics against the varied parameters.

:func:`plot_sweep` draws one metric against one varied parameter, a line per value of another;
:func:`plot_sweep_metrics` draws several metrics, a panel each, against the first varied parameter (what
``clusterspace batch --vary`` writes as ``sweep.png``). Both show the mean over the seeds at each grid
point with the 5-95 % band of the episodes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from clusterspace.viz.style import COLUMN, DPI, PAGE, paper_style

if TYPE_CHECKING:
    from clusterspace.sim.batch import BatchResult

__all__ = ["plot_sweep", "plot_sweep_metrics"]


Series = list[tuple[str | None, NDArray[np.bool_]]]


def _series(table: dict[str, NDArray[Any]], names: Sequence[str]) -> Series:
    """One ``(label, rows)`` per combination of the values of ``names`` (one unlabelled series without);
    the label is the values, ``"0.05, 0.2"`` (the legend's title names the parameters)."""
    rows = len(next(iter(table.values())))
    if not names:
        return [(None, np.ones(rows, dtype=bool))]
    values = np.column_stack([np.asarray(table[n], dtype=np.float64) for n in names])
    return [(", ".join(f"{v:g}" for v in combo), (values == combo).all(axis=1))
            for combo in sorted(set(map(tuple, values.tolist())))]


def _draw(ax: Axes, table: dict[str, NDArray[Any]], metric: str, x: str, rows: NDArray[np.bool_],
          label: str | None) -> None:
    """Mean of ``metric`` at each value of ``x`` over ``rows``, with the 5-95 % band shaded."""
    xs = sorted(set(table[x][rows].tolist()))
    stats = []
    for value in xs:
        values = table[metric][rows & (table[x] == value)]
        values = values[np.isfinite(values)]
        stats.append((values.mean(), *np.percentile(values, [5, 95])) if values.size else (np.nan,) * 3)
    mean, low, high = np.array(stats).T
    (line,) = ax.plot(xs, mean, marker="o", markersize=3, label=label)
    ax.fill_between(xs, low, high, color=line.get_color(), alpha=0.15, linewidth=0)


def plot_sweep(batch: BatchResult, metric: str, x: str, series: str | None = None, *,
               xlabel: str | None = None, ylabel: str | None = None, series_label: str | None = None,
               width: float = COLUMN) -> Figure:
    """Mean of ``metric`` over the seeds at each value of parameter ``x`` (a line per value of ``series``,
    in a legend below titled ``series_label``, by default the parameter's name), with the 5-95 % band of
    the episodes shaded. Names are columns of :meth:`BatchResult.table` (``"tracking_rmse"``,
    ``"tracker.latency"``, ...). The figure is ``width`` inches wide."""
    table = batch.table()
    for name in [metric, x, *([series] if series else [])]:
        if name not in table:
            raise KeyError(f"{name!r} is not a column of the batch; columns: {', '.join(table)}")
    with paper_style():
        fig = Figure(figsize=(width, 0.75 * width + 0.35 * bool(series)), dpi=DPI, layout="constrained")
        ax = fig.add_subplot()
        for label, rows in _series(table, [series] if series else []):
            _draw(ax, table, metric, x, rows, label)
        ax.set_xlabel(xlabel or x)
        ax.set_ylabel(ylabel or metric)
        ax.grid(True, alpha=0.5)
        seeds = len(set(batch.seeds))
        ax.set_title(f"{batch.mission.name}: mean of {seeds} seeds, 5-95 % band")
        if series:
            handles, labels = ax.get_legend_handles_labels()
            fig.legend(handles, labels, title=series_label or series, loc="outside lower center",
                       ncols=min(5, len(labels)), frameon=False)
    return fig


def plot_sweep_metrics(batch: BatchResult, metrics: Sequence[str], *, units: dict[str, str] | None = None,
                       width: float = PAGE) -> Figure:
    """One panel per metric (those of ``metrics`` the batch has finite values of that are not all the
    same): its mean over the seeds against the first varied parameter, a line per combination of the
    other varied parameters, with the 5-95 % band shaded. ``units`` maps a metric to its unit for the
    axis label. Raises ``ValueError`` for a batch that varies nothing or whose metrics do not vary."""
    table = batch.table()
    varied = list(batch.parameters[0]) if batch.parameters else []
    if not varied:
        raise ValueError("the batch varies no parameter: there is nothing to plot a metric against")
    def varies(metric: str) -> bool:
        values = table[metric][np.isfinite(table[metric])] if metric in table else np.zeros(0)
        return values.size > 0 and bool(np.ptp(values) > 0)

    shown = [m for m in metrics if varies(m)]
    if not shown:
        raise ValueError(f"none of the metrics {', '.join(metrics)} varies over the batch")
    x, rest = varied[0], varied[1:]
    columns = 2 if len(shown) == 4 else min(3, len(shown))   # rows as full as they can be
    rows = math.ceil(len(shown) / columns)
    with paper_style():
        fig = Figure(figsize=(width, 0.45 + 1.9 * rows + 0.4 * bool(rest)), dpi=DPI, layout="constrained")
        axes = fig.subplots(rows, columns, squeeze=False)
        for ax, metric in zip(axes.flat, shown, strict=False):
            for label, selected in _series(table, rest):
                _draw(ax, table, metric, x, selected, label)
            unit = (units or {}).get(metric)
            ax.set_ylabel(f"{metric} ({unit})" if unit else metric)
            ax.set_xlabel(x)
            ax.grid(True, alpha=0.5)
        for ax in axes.flat[len(shown):]:
            ax.set_visible(False)
        if rest:
            handles, labels = axes.flat[0].get_legend_handles_labels()
            fig.legend(handles, labels, title=", ".join(rest), loc="outside lower center",
                       ncols=min(6, len(labels)), frameon=False)
        seeds = len(set(batch.seeds))
        fig.suptitle(f"{batch.mission.name}: mean of {seeds} seeds per grid point, 5-95 % band")
    return fig
