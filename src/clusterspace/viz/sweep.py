"""Figures of a Monte Carlo batch: metrics against the varied parameters.

:func:`plot_sweep` draws one metric against one varied parameter, a line per value of another;
:func:`plot_sweep_metrics` draws several metrics, a panel each, against the first varied parameter (what
``clusterspace batch --vary`` writes as ``sweep.png``). Both show the mean over the seeds at each grid
point with the 5-95 % band of the episodes. A flag or a choice (``safety.enabled``, ``robots.model``) is an
axis of categories, by name: its points stand side by side with 5-95 % bars.

Names and units come from the schema: a parameter is labelled by its dotted name in words and the unit
of its field's spec (``tracker.latency`` -> "tracker latency (s)"), a metric by its entry of
:data:`clusterspace.metrics.METRIC_INFO` ("tracking RMSE (m)").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from clusterspace.metrics import METRIC_INFO, SWEEP_METRICS, check_metrics
from clusterspace.parameters import show_value
from clusterspace.viz.style import COLUMN, DPI, PAGE, paper_style

if TYPE_CHECKING:
    from clusterspace.sim.batch import BatchResult

__all__ = ["plot_sweep", "plot_sweep_metrics"]


Series = list[tuple[str | None, NDArray[np.bool_]]]
Table = dict[str, NDArray[Any]]


def _with_unit(words: str, unit: str) -> str:
    return f"{words} ({unit})" if unit else words


def parameter_label(batch: BatchResult, name: str) -> str:
    """A varied parameter's label: its dotted name in words and its field's unit, ``"tracker latency (s)"``,
    ``"safety enabled"``, ``"initial jitter (m)"``."""
    from clusterspace.sim.batch import parameter_spec

    return _with_unit(name.replace(".", " ").replace("_", " "), parameter_spec(batch.mission, name).unit)


def metric_label(name: str) -> str:
    """A metric's label with its unit (:data:`~clusterspace.metrics.METRIC_INFO`), ``"tracking RMSE (m)"``;
    a column not there (``shape_rmse.p``) by its name."""
    info = METRIC_INFO.get(name)
    return name if info is None else _with_unit(info.label, info.unit)


def _categorical(column: NDArray[Any]) -> bool:
    """Whether a parameter's column holds flags or names rather than numbers."""
    return column.dtype == bool or column.dtype == object


def _levels(column: NDArray[Any]) -> list[Any]:
    """A parameter's values: numbers in increasing order, flags and names in the order of the grid."""
    values = list(dict.fromkeys(column.tolist()))
    return values if _categorical(column) else sorted(values)


def _series(table: Table, names: Sequence[str]) -> Series:
    """One ``(label, rows)`` per combination of the values of ``names`` (one unlabelled series without);
    the label is the values, ``"0.05, true"`` (the legend's title names the parameters)."""
    rows = len(next(iter(table.values())))
    if not names:
        return [(None, np.ones(rows, dtype=bool))]
    present = list(dict.fromkeys(zip(*(table[n].tolist() for n in names), strict=True)))
    order = [_levels(table[n]) for n in names]
    present.sort(key=lambda combo: [levels.index(v) for levels, v in zip(order, combo, strict=True)])
    series: Series = []
    for combo in present:
        selected = np.ones(rows, dtype=bool)
        for name, value in zip(names, combo, strict=True):
            selected &= table[name] == value
        series.append((", ".join(show_value(v) for v in combo), selected))
    return series


def _stats(table: Table, metric: str, x: str, rows: NDArray[np.bool_], levels: Sequence[Any]
           ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mean and 5th and 95th percentiles of ``metric`` over ``rows`` at each of ``levels`` of ``x`` (NaN
    where there is no finite value)."""
    stats = []
    for level in levels:
        values = table[metric][rows & (table[x] == level)]
        values = values[np.isfinite(values)]
        stats.append((values.mean(), *np.percentile(values, [5, 95])) if values.size else (np.nan,) * 3)
    mean, low, high = np.array(stats, dtype=np.float64).reshape(-1, 3).T
    return mean, low, high


def _draw(ax: Axes, table: Table, metric: str, x: str, series: Series) -> None:
    """Each series' mean of ``metric`` against ``x``: a line with the 5-95 % band shaded for a number, a
    point with a 5-95 % bar at each category (side by side, one per series) for a flag or a choice."""
    levels = [v for v in _levels(table[x]) if any((table[x] == v)[rows].any() for _, rows in series)]
    categorical = _categorical(table[x])
    width = 0.5 / len(series)
    for k, (label, rows) in enumerate(series):
        mine = [v for v in levels if (rows & (table[x] == v)).any()]
        mean, low, high = _stats(table, metric, x, rows, mine)
        if categorical:
            at = np.array([levels.index(v) for v in mine]) + (k - (len(series) - 1) / 2) * width
            ax.errorbar(at, mean, yerr=np.abs(np.vstack([mean - low, high - mean])), fmt="o", markersize=3,
                        capsize=2, elinewidth=0.8, label=label)
        else:
            (line,) = ax.plot(mine, mean, marker="o", markersize=3, label=label)
            ax.fill_between(mine, low, high, color=line.get_color(), alpha=0.15, linewidth=0)
    if categorical:
        ax.set_xticks(range(len(levels)), [show_value(v) for v in levels])
        ax.set_xlim(-0.5, len(levels) - 0.5)
    if not np.isfinite(table[metric][np.logical_or.reduce([rows for _, rows in series])]).any():
        ax.text(0.5, 0.5, "no value in any episode", transform=ax.transAxes, ha="center", va="center",
                color="0.4")


def _band(table: Table, x: str) -> str:
    """The title's words for the spread shown: a band along a number, bars at categories."""
    return "5-95 % bars" if _categorical(table[x]) else "5-95 % band"


def plot_sweep(batch: BatchResult, metric: str, x: str, series: str | None = None, *,
               xlabel: str | None = None, ylabel: str | None = None, series_label: str | None = None,
               width: float = COLUMN) -> Figure:
    """Mean of ``metric`` over the seeds at each value of parameter ``x`` (a line per value of ``series``,
    in a legend below titled ``series_label``), with the 5-95 % band of the episodes shaded (bars at the
    categories of a flag or a choice). Names are columns of :meth:`BatchResult.table`
    (``"tracking_rmse"``, ``"tracker.latency"``, ...); the labels default to the schema's
    (:func:`parameter_label`, :func:`metric_label`). The figure is ``width`` inches wide."""
    table = batch.table()
    for name in [metric, x, *([series] if series else [])]:
        if name not in table:
            raise KeyError(f"{name!r} is not a column of the batch; columns: {', '.join(table)}")
    with paper_style():
        fig = Figure(figsize=(width, 0.75 * width + 0.35 * bool(series)), dpi=DPI, layout="constrained")
        ax = fig.add_subplot()
        _draw(ax, table, metric, x, _series(table, [series] if series else []))
        ax.set_xlabel(xlabel or parameter_label(batch, x))
        ax.set_ylabel(ylabel or metric_label(metric))
        ax.grid(True, alpha=0.5)
        seeds = len(set(batch.seeds))
        ax.set_title(f"{batch.mission.name}: mean of {seeds} seeds, {_band(table, x)}")
        if series:
            handles, labels = ax.get_legend_handles_labels()
            fig.legend(handles, labels, title=series_label or parameter_label(batch, series),
                       loc="outside lower center", ncols=min(5, len(labels)), frameon=False)
    return fig


def plot_sweep_metrics(batch: BatchResult, metrics: Sequence[str] | None = None, *,
                       width: float = PAGE) -> Figure:
    """One panel per metric: its mean over the seeds against the first varied parameter, a line per
    combination of the other varied parameters (in a legend below), with the 5-95 % band of the episodes
    (bars at the categories of a flag or a choice); axes labelled with names and units
    (:func:`parameter_label`, :func:`metric_label`).

    ``metrics``: names of :data:`~clusterspace.metrics.METRIC_INFO`, each drawn (a panel without values
    says so); by default those of :data:`~clusterspace.metrics.SWEEP_METRICS` the batch has finite values
    of that are not all the same. Raises ``ValueError`` for an unknown metric (naming those there are), for
    a batch that varies nothing, and when no default metric varies."""
    chosen = None if metrics is None else check_metrics(metrics)
    table = batch.table()
    varied = list(batch.varied)
    if not varied:
        raise ValueError("the batch varies no parameter: there is nothing to plot a metric against")

    def varies(metric: str) -> bool:
        values = table[metric][np.isfinite(table[metric])] if metric in table else np.zeros(0)
        return values.size > 0 and bool(np.ptp(values) > 0)

    shown = list(chosen) if chosen is not None else [m for m in SWEEP_METRICS if varies(m)]
    if not shown:
        raise ValueError(f"none of the metrics {', '.join(SWEEP_METRICS)} varies over the batch")
    x, rest = varied[0], varied[1:]
    series = _series(table, rest)
    columns = 2 if len(shown) == 4 else min(3, len(shown))   # rows as full as they can be
    rows = math.ceil(len(shown) / columns)
    nan = np.full(len(batch), np.nan)
    with paper_style():
        fig = Figure(figsize=(width, 0.45 + 1.9 * rows + 0.4 * bool(rest)), dpi=DPI, layout="constrained")
        axes = fig.subplots(rows, columns, squeeze=False)
        for ax, metric in zip(axes.flat, shown, strict=False):
            _draw(ax, {**table, metric: table.get(metric, nan)}, metric, x, series)
            ax.set_ylabel(metric_label(metric))
            ax.set_xlabel(parameter_label(batch, x))
            ax.grid(True, alpha=0.5)
        for ax in axes.flat[len(shown):]:
            ax.set_visible(False)
        if rest:
            handles, labels = axes.flat[0].get_legend_handles_labels()
            fig.legend(handles, labels, title=", ".join(parameter_label(batch, n) for n in rest),
                       loc="outside lower center", ncols=min(6, len(labels)), frameon=False)
        seeds = len(set(batch.seeds))
        fig.suptitle(f"{batch.mission.name}: mean of {seeds} seeds per grid point, {_band(table, x)}")
    return fig
