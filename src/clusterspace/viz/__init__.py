"""Figures and animations of a :class:`~clusterspace.result.SimResult` (the only matplotlib importer).

- :func:`plot_paths`: robot and target paths with the formation at a few instants (paper Figs. 6-7);
- :func:`plot_errors`: cluster-variable errors (desired - actual) over time, by group;
- :func:`animate`: an animated GIF of the run;
- :func:`save_figures`: ``paths.png`` and ``errors.png`` into a directory;
- :func:`draw_field`: the detection and avoidance regions of an eq. 27-28 field;
- :func:`plot_field`: the potential and avoidance velocities around one obstacle;
- :func:`plot_sweep`: a Monte Carlo batch's metric against a varied parameter.

The figures are :class:`matplotlib.figure.Figure` objects that pyplot does not manage, so nothing here
selects a backend or needs a display; save them with ``fig.savefig``, display them in a notebook, or pass
``ax`` from ``matplotlib.pyplot.subplots`` to :func:`plot_paths` to use pyplot.
"""

from __future__ import annotations

import os
from pathlib import Path

from clusterspace.result import SimResult
from clusterspace.viz.animation import animate
from clusterspace.viz.errors import plot_errors
from clusterspace.viz.field import plot_field
from clusterspace.viz.paths import draw_field, plot_paths
from clusterspace.viz.sweep import plot_sweep

__all__ = ["animate", "draw_field", "plot_errors", "plot_field", "plot_paths", "plot_sweep", "save_figures"]

#: Resolution of the files :func:`save_figures` writes.
DPI = 150


def save_figures(result: SimResult, directory: str | os.PathLike[str]) -> list[Path]:
    """Write ``paths.png`` (:func:`plot_paths`) and ``errors.png`` (:func:`plot_errors`) at 150 dpi.

    Creates ``directory`` if needed; returns the paths written.
    """
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fig in (("paths.png", plot_paths(result)), ("errors.png", plot_errors(result))):
        path = folder / name
        fig.savefig(path, dpi=DPI)
        fig.clear()  # not managed by pyplot: nothing to close, but free the artists now
        written.append(path)
    return written
