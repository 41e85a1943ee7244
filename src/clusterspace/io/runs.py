"""Writing a run to disk: ``metrics.json``, ``trajectory.csv``, ``run.log``, the mission and the figures.

This and :mod:`clusterspace.cli` are the only modules that write files. :func:`write_run` writes whatever
the result holds — a run that failed part-way is written too, with the reason in ``metrics.json``
(``failure``) and ``run.log``.
"""

from __future__ import annotations

import datetime
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clusterspace import __version__
from clusterspace.result import SimResult
from clusterspace.status import STATUS_NAMES

if TYPE_CHECKING:
    from clusterspace.sim.batch import BatchResult

__all__ = ["METRIC_UNITS", "SWEEP_METRICS", "point_label", "status_events", "summary_table",
           "trajectory_columns", "write_batch", "write_metrics", "write_run", "write_trajectory"]


def _clean(value: Any) -> Any:
    """JSON-safe copy: NaN and inf become null, numpy scalars become Python numbers."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_metrics(result: SimResult, path: Path) -> Path:
    """``metrics.json``: the run's metrics plus the mission name, seed and source."""
    payload = {"mission": result.mission.name, "source": result.mission.source,
               "seed": result.mission.seed, **result.metrics}
    path.write_text(json.dumps(_clean(payload), indent=2) + "\n")
    return path


def trajectory_columns(result: SimResult) -> list[str]:
    """Column names of ``trajectory.csv``."""
    d = result.definition
    cols = ["t", "status"]
    for i in range(1, d.n_robots + 1):
        cols += [f"x{i}", f"y{i}", f"theta{i}"]
    for i in range(1, d.n_robots + 1):
        cols += [f"measured_x{i}", f"measured_y{i}", f"measured_theta{i}"]
    for i in range(1, d.n_robots + 1):
        cols += [f"cmd_v{i}", f"cmd_vlateral{i}", f"cmd_omega{i}"]
    cols += ["target_x", "target_y", "measured_target_x", "measured_target_y",
             "estimated_target_x", "estimated_target_y", "estimated_target_vx", "estimated_target_vy"]
    cols += list(d.variables) + [f"desired_{v}" for v in d.variables] + ["condition"]
    return cols


def write_trajectory(result: SimResult, path: Path) -> Path:
    """``trajectory.csv``: one row per control tick (truth, measurements, commands, cluster states)."""
    T = len(result.t)
    columns = [result.t[:, None], result.status[:, None].astype(float), result.robots,
               result.measured_robots, result.commands.reshape(T, -1), result.target,
               result.measured_target, result.target_estimate, result.cluster, result.desired,
               result.condition[:, None]]
    names = trajectory_columns(result)
    table = np.hstack(columns) if T else np.zeros((0, len(names)))
    header = ",".join(names)
    with path.open("w") as fh:
        fh.write(header + "\n")
        for row in table:
            status = STATUS_NAMES[int(row[1])]
            fh.write(f"{row[0]:.4f},{status}," + ",".join(f"{v:.6g}" for v in row[2:]) + "\n")
    return path


def status_events(result: SimResult) -> list[str]:
    """Lines "t = …: <status>" each time the controller's status changes."""
    events = []
    previous = 0
    for t, code in zip(result.t, result.status, strict=True):
        if code != previous:
            events.append(f"t = {t:8.2f} s: {STATUS_NAMES[int(code)]}")
            previous = int(code)
    return events


def write_run(result: SimResult, directory: Path, *, plots: bool = True, animate: bool = False,
              mission_text: str | None = None, mcap: bool = True, trajectory: bool = True,
              format: str = "png", animation_progress: Callable[[int, int], None] | None = None
              ) -> list[Path]:
    """Write the run into ``directory`` (created); return the files written.

    Always ``metrics.json`` and ``run.log``; ``trajectory.csv`` unless ``trajectory`` is false;
    ``run.mcap`` (the Foxglove log, :mod:`clusterspace.io.mcap`) unless ``mcap`` is false;
    ``mission.yaml`` when the mission's text is given; ``paths.<format>`` and ``errors.<format>``
    (``png``, ``pdf`` or ``svg``) unless ``plots`` is false; ``animation.gif`` when ``animate``
    (``animation_progress(done, total)`` after each frame).
    """
    directory.mkdir(parents=True, exist_ok=True)
    written = [write_metrics(result, directory / "metrics.json")]
    if trajectory:
        written.append(write_trajectory(result, directory / "trajectory.csv"))
    if mission_text is not None:
        (directory / "mission.yaml").write_text(mission_text)
        written.append(directory / "mission.yaml")
    if mcap:
        from clusterspace.io.mcap import write_mcap

        written.append(write_mcap(result, directory / "run.mcap", mission_text))
    figure_error = None
    if (plots or animate) and len(result.t) > 1:
        from clusterspace import viz

        try:
            if plots:
                written += viz.save_figures(result, directory, format=format)
            if animate:
                written.append(viz.animate(result, directory / "animation.gif", progress=animation_progress))
        except (ValueError, RuntimeError, OSError) as exc:  # a figure must not lose the run's data
            figure_error = f"figures not written: {type(exc).__name__}: {exc}"
    log = [f"clusterspace {__version__}, {datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds')}",
           f"mission {result.mission.name} from {result.mission.source}, seed {result.mission.seed}",
           f"cluster {result.definition.name}, {result.n_robots} robots, {result.mission.robots.model}",
           f"{'ran live' if result.origin == 'live' else 'simulated'} "
           f"{result.metrics.get('duration', 0.0):.2f} s in {len(result.t)} ticks",
           "status changes:", *(f"  {e}" for e in status_events(result) or ["  none: ok throughout"])]
    if result.failure:
        log.append(f"FAILED: {result.failure}")
    if figure_error:
        log.append(figure_error)
    (directory / "run.log").write_text("\n".join(log) + "\n")
    written.append(directory / "run.log")
    return written


def write_batch(batch: BatchResult, directory: Path, *, format: str = "png") -> list[Path]:
    """Write a batch: ``episodes.csv``, ``episodes.parquet`` (when pyarrow is installed),
    ``summary.json`` and ``summary.txt`` (all episodes, and each grid point of a sweep) and, for a sweep,
    ``sweep.<format>`` (:func:`clusterspace.viz.plot_sweep_metrics` of :data:`SWEEP_METRICS`); return
    the files written."""
    directory.mkdir(parents=True, exist_ok=True)
    table = batch.table()
    names = list(table)
    rows = len(batch)
    csv = directory / "episodes.csv"
    with csv.open("w") as fh:
        fh.write(",".join(names) + "\n")
        for i in range(rows):
            fh.write(",".join(_cell(table[name][i]) for name in names) + "\n")
    written = [csv]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pass
    else:
        pq.write_table(pa.table({name: table[name] for name in names}), directory / "episodes.parquet")
        written.append(directory / "episodes.parquet")
    summary = batch.summary()
    payload = {"mission": batch.mission.name, "source": batch.mission.source, **summary}
    (directory / "summary.json").write_text(json.dumps(_clean(payload), indent=2) + "\n")
    lines = [f"{batch.mission.name}: {summary['episodes']} episodes, {summary['failures']} failed"]
    if batch.varied:
        lines[0] += f"; {len(summary['points'])} grid points of {', '.join(batch.varied)}"
        for point in summary["points"]:
            lines += ["", f"{point_label(point['parameters'])}: {point['episodes']} episodes, "
                          f"{point['failures']} failed", *summary_table(point["metrics"])]
        lines += ["", "all episodes together:"]
    lines += summary_table(summary["metrics"])
    for failure in summary["failed_episodes"]:
        lines.append(f"episode {failure['episode']} failed: {failure['reason']}")
    (directory / "summary.txt").write_text("\n".join(lines) + "\n")
    written += [directory / "summary.json", directory / "summary.txt"]
    if batch.varied:
        from clusterspace import viz

        try:
            fig = viz.plot_sweep_metrics(batch, SWEEP_METRICS, units=METRIC_UNITS)
        except ValueError:   # nothing varies (e.g. every episode failed at once): no figure to draw
            pass
        else:
            written.append(viz.save_figure(fig, directory / f"sweep.{format}"))
    return written


#: The metrics of a sweep's figure (those a batch has), and the units of the batch's headline metrics.
SWEEP_METRICS = ("tracking_rmse", "final_position_error", "min_target_distance", "min_obstacle_distance",
                 "min_robot_separation", "stalled_time")
METRIC_UNITS = {"tracking_rmse": "m", "tracking_rmse_x": "m", "tracking_rmse_y": "m",
                "measured_tracking_rmse_x": "m", "measured_tracking_rmse_y": "m", "orientation_rmse": "rad",
                "final_position_error": "m", "min_target_distance": "m", "min_obstacle_distance": "m",
                "min_robot_separation": "m", "settling_time": "s", "stalled_time": "s"}


def point_label(parameters: dict[str, float]) -> str:
    """``"tracker.latency = 0.2, tracker.position_noise = 0.05"``: a grid point's values."""
    return ", ".join(f"{name} = {value:g}" for name, value in parameters.items())


def summary_table(metrics: dict[str, dict[str, float | int]], names: Sequence[str] | None = None
                  ) -> list[str]:
    """Lines of a table of summary statistics (``BatchResult.summary()["metrics"]``): a header, then one
    row per metric of ``names`` (default all) that has statistics."""
    lines = [f"  {'metric':<34}{'count':>7}{'mean':>11}{'std':>11}{'p5':>11}{'p50':>11}{'p95':>11}"]
    for name in names if names is not None else list(metrics):
        s = metrics.get(name)
        if s:
            lines.append(f"  {name:<34}{s['count']:>7}" + "".join(f"{s[k]:>11.4g}" for k in
                                                                    ("mean", "std", "p5", "p50", "p95")))
    return lines


def _cell(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return "" if not math.isfinite(value) else f"{value:.10g}"
    text = str(value)
    return f'"{text}"' if "," in text or '"' in text else text
