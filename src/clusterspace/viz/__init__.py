"""Figures and animations of a :class:`~clusterspace.result.SimResult` (the only matplotlib importer).

- :func:`plot_paths`: robot and target paths with the formation at a few instants (paper Figs. 3-4, 6-7);
- :func:`plot_errors`: cluster-variable errors (desired - actual) over time, by group, with a
  steady-state view and the controller status;
- :func:`animate`: an animated GIF of the run, with the legend of :func:`plot_paths`;
- :func:`save_figures`: ``paths`` and ``errors`` into a directory, as PNG, PDF or SVG;
- :func:`draw_field`: the detection and avoidance regions of an eq. 27-28 field;
- :func:`plot_field`: the potential and avoidance velocities around one obstacle;
- :func:`plot_sweep`, :func:`plot_sweep_metrics`: a Monte Carlo batch's metrics against varied
  parameters.

Everything in the plane is drawn to scale: robots are circles of ``robots.radius``. Figures are sized for a
paper (:data:`~clusterspace.viz.style.COLUMN` or :data:`~clusterspace.viz.style.PAGE` wide, fonts of 7-9
pt, :data:`~clusterspace.viz.style.DPI` dots per inch). They are :class:`matplotlib.figure.Figure`
objects that pyplot does not manage, so nothing here selects a backend or needs a display; save them with
``fig.savefig`` (any format matplotlib writes), display them in a notebook, or pass ``ax`` from
``matplotlib.pyplot.subplots`` to :func:`plot_paths` to use pyplot.
"""

from __future__ import annotations

import os
from pathlib import Path

from clusterspace.result import SimResult
from clusterspace.viz.animation import animate
from clusterspace.viz.errors import plot_errors
from clusterspace.viz.field import plot_field
from clusterspace.viz.paths import plot_paths
from clusterspace.viz.scene import draw_field
from clusterspace.viz.style import DPI, paper_style
from clusterspace.viz.sweep import plot_sweep, plot_sweep_metrics

__all__ = ["DPI", "FORMATS", "animate", "draw_field", "plot_errors", "plot_field", "plot_paths", "plot_sweep",
           "plot_sweep_metrics", "save_figure", "save_figures"]

#: The file formats :func:`save_figures` writes: PNG (at :data:`DPI`) or vector PDF and SVG.
FORMATS = ("png", "pdf", "svg")


def save_figure(fig: object, path: Path) -> Path:
    """Save a figure to ``path``, in the format its suffix names (one of :data:`FORMATS`; PNG at
    :data:`DPI`), and free its artists; returns ``path``."""
    from matplotlib.figure import Figure

    if not isinstance(fig, Figure):
        raise TypeError(f"expected a matplotlib Figure, got {type(fig).__name__}")
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"figures are written as {', '.join(FORMATS)}; got {path.name!r}")
    undated = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}   # the same figure, the same file
    with paper_style():   # its text as text (SVG) and TrueType (PDF), and SVG ids that do not change
        fig.savefig(path, dpi=DPI, format=fmt, metadata=undated.get(fmt))
    fig.clear()  # not managed by pyplot: nothing to close, but free the artists now
    return path


def save_figures(result: SimResult, directory: str | os.PathLike[str], *, format: str = "png") -> list[Path]:
    """Write ``paths.<format>`` (:func:`plot_paths`) and ``errors.<format>`` (:func:`plot_errors`), with
    ``format`` one of :data:`FORMATS`.

    Creates ``directory`` if needed; returns the paths written.
    """
    if format not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {format!r}")
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    return [save_figure(plot_paths(result), folder / f"paths.{format}"),
            save_figure(plot_errors(result), folder / f"errors.{format}")]
