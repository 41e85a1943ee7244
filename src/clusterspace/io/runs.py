"""Writing a run to disk: ``metrics.json``, ``trajectory.csv``, ``run.log``, the mission and the figures.

This and :mod:`clusterspace.cli` are the only modules that write files. Runs never lie and are never lost:

- **Whole files only.** Every file is written under a temporary name in a staging folder inside the run's
  folder and moved into place when it is complete; ``metrics.json`` and ``run.log`` come last and say how
  the run ended (``end``: completed, failed at t, interrupted) and which files it has. An interruption
  while writing (SIGINT, SIGTERM) leaves the files already in place, writes ``metrics.json`` and
  ``run.log`` saying so, and raises it again.
- **No silent replacement.** :func:`new_run_folder` gives every run its own folder (``<parent>/<time>-seed
  <seed>/``) and points ``<parent>/latest`` at it; :func:`claim_folder` refuses a folder that already
  holds a run's files unless told to replace them (``--force``), and then removes them first, so that a
  folder never mixes two runs.

:func:`write_run` writes whatever the result holds: a run that failed part-way is written too, with the
reason in ``metrics.json`` (``failure``, ``end``) and ``run.log``.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import math
import os
import shutil
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clusterspace._version import __version__
from clusterspace.channels import columns, csv_cells
from clusterspace.errors import Interrupted, OutputError
from clusterspace.io.reader import file_kind
from clusterspace.metrics import overlapped
from clusterspace.parameters import show_value
from clusterspace.result import SimResult
from clusterspace.status import STATUS_NAMES

if TYPE_CHECKING:
    from clusterspace.sim.batch import BatchResult

__all__ = ["BATCH_FILES", "REPLAY_FOLDER", "RUN_FILES", "claim_folder", "new_run_folder", "summary_table",
           "write_batch", "write_run", "write_trajectory"]

#: Every file a run folder can hold (``clusterspace run``, ``replay``).
RUN_FILES = ("metrics.json", "trajectory.csv", "run.log", "mission.yaml", "run.mcap",
             *(f"{name}.{kind}" for name in ("paths", "errors") for kind in ("png", "pdf", "svg")),
             "animation.gif")
#: Every file a batch folder can hold (``clusterspace batch``).
BATCH_FILES = ("episodes.csv", "episodes.parquet", "summary.json", "summary.txt",
               *(f"sweep.{kind}" for kind in ("png", "pdf", "svg")))
#: The link in a parent folder of runs to its newest run.
LATEST = "latest"
#: Where ``clusterspace replay`` writes by default: this folder beside the log.
REPLAY_FOLDER = "replay"


# -- folders ---------------------------------------------------------------------------------------------

def new_run_folder(parent: Path, label: str) -> Path:
    """A new folder ``parent/<YYYYmmdd-HHMMSS>-<label>`` (``-2``, ``-3``, ... when that exists), created,
    with the symbolic link ``parent/latest`` pointing at it (replaced atomically; left out where the file
    system has no symbolic links)."""
    _check_folder(parent)
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    for k in range(1, 10_000):
        folder = parent / (f"{stamp}-{label}" if k == 1 else f"{stamp}-{label}-{k}")
        try:
            folder.mkdir(parents=True)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(f"{folder}: cannot create the run folder: {exc.strerror or exc}") from None
        _point_latest(parent, folder.name)
        return folder
    raise OutputError(f"{parent}: cannot find a free name for a new run folder")


def _point_latest(parent: Path, name: str) -> None:
    link, temporary = parent / LATEST, parent / f".{LATEST}-{os.getpid()}"
    if link.exists() and not link.is_symlink():
        return   # a folder of the user's called "latest": not ours to replace
    with contextlib.suppress(OSError, NotImplementedError):
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
        temporary.symlink_to(name, target_is_directory=True)
        os.replace(temporary, link)


def _check_folder(directory: Path) -> None:
    kind = file_kind(directory)
    if kind is not None and kind != "a directory":
        raise OutputError(f"{directory}: expected a folder for the output, got {kind}")


def claim_folder(directory: Path, names: Sequence[str], *, force: bool = False,
                 inputs: Sequence[Path] = ()) -> None:
    """Make ``directory`` ready for an output whose files are among ``names`` (:data:`RUN_FILES` or
    :data:`BATCH_FILES`): create it; refuse it when it already holds any of them (another run's), unless
    ``force``, which removes them first, so that a folder never mixes two runs. Refused even with ``force``:
    a folder that holds another kind of output (a batch's files in a run's folder, the reverse, or a
    ``latest`` link beside runs of their own folders), and removing one of ``inputs`` (the mission file
    being run, the log being replayed). Raises :class:`OutputError`."""
    _check_folder(directory)
    foreign = [name for name in (*RUN_FILES, *BATCH_FILES, LATEST)
               if name not in names and os.path.lexists(directory / name)]
    if foreign:
        raise OutputError(f"{directory}: holds another kind of output ({', '.join(foreign)}); give another "
                          "--out")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{directory}: cannot create the output folder: {exc.strerror or exc}") from None
    present = [name for name in names if os.path.lexists(directory / name)]
    if not present:
        return
    if not force:
        raise OutputError(f"{directory}: already holds a run ({', '.join(present)}); pass --force to replace "
                          "it, or give another --out")
    read = {os.path.realpath(path) for path in inputs}
    for name in present:
        if os.path.realpath(directory / name) in read:
            raise OutputError(f"{directory / name}: --force would remove it, and this command reads it; give "
                              "another --out")
    for name in present:
        path = directory / name
        if path.is_dir() and not path.is_symlink():
            raise OutputError(f"{path}: expected a file the run may replace, got a directory")
        try:
            path.unlink()
        except OSError as exc:
            raise OutputError(f"{path}: cannot remove the earlier run's file: {exc.strerror or exc}"
                              ) from None


@contextlib.contextmanager
def _staging(directory: Path) -> Iterator[Path]:
    """A staging folder inside ``directory`` for files being written, removed on leaving."""
    stage = directory / f".writing-{os.getpid()}"
    shutil.rmtree(stage, ignore_errors=True)
    try:
        stage.mkdir()
    except OSError as exc:
        raise OutputError(f"{directory}: cannot write into the folder: {exc.strerror or exc}") from None
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _publish(staged: Path, directory: Path) -> Path:
    """Move a complete file from the staging folder into ``directory`` (atomic on one file system)."""
    target = directory / staged.name
    try:
        os.replace(staged, target)
    except OSError as exc:
        raise OutputError(f"{target}: cannot write: {exc.strerror or exc}") from None
    return target


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back inside the block (a few milliseconds of final writes), then delivered."""
    block = getattr(signal, "pthread_sigmask", None)
    if block is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = block(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        block(signal.SIG_SETMASK, previous)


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


def _end(result: SimResult, files: Sequence[str], interrupted: str | None) -> dict[str, Any]:
    """How the run ended and what it left: ``metrics.json``'s ``end``."""
    t = float(result.t[-1]) if len(result.t) else 0.0
    reason: str | None
    if interrupted is not None:
        state, reason = "interrupted", f"{interrupted} while its files were written"
        if result.failure:
            reason = f"{result.failure}; then {reason}"
    else:
        state, reason = result.ended, result.failure
    collided = overlapped(result.metrics)
    if collided is not None:   # never a plain success
        reason = f"{reason}; {collided}" if reason else collided
    return {"state": state, "t": t, "reason": reason, "collided": collided is not None,
            "files": [*files, "metrics.json", "run.log"]}


def write_metrics(result: SimResult, path: Path, end: dict[str, Any] | None = None) -> Path:
    """``metrics.json``: the run's metrics plus the mission name, seed and source, and ``end`` (how the
    run ended and which files it has)."""
    payload = {"mission": result.mission.name, "source": result.mission.source,
               "seed": result.mission.seed, **result.metrics,
               "end": end if end is not None else _end(result, [], None)}
    path.write_text(json.dumps(_clean(payload), indent=2) + "\n", encoding="utf-8")
    return path


def write_trajectory(result: SimResult, path: Path) -> Path:
    """``trajectory.csv``: one row per control tick, the columns of :func:`clusterspace.channels.columns`
    (truth, measurements, commands, cluster states, ...: every channel the table puts in it)."""
    with path.open("w", encoding="utf-8") as fh:
        fh.write(",".join(columns(result.definition)) + "\n")
        for i, t in enumerate(result.t):
            row = {"t": t, **{name: a[i] for name, a in result.channels.items()}}
            fh.write(",".join(csv_cells(row)) + "\n")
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


def _run_log(result: SimResult, end: dict[str, Any], notes: Sequence[str]) -> str:
    lines = [f"clusterspace {__version__}, "
             f"{datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds')}",
             f"mission {result.mission.name} from {result.mission.source}, seed {result.mission.seed}",
             f"cluster {result.definition.name}, {result.n_robots} robots, {result.mission.robots.model}",
             f"{'ran live' if result.origin == 'live' else 'simulated'} "
             f"{result.metrics.get('duration', 0.0):.2f} s in {len(result.t)} ticks",
             "status changes:", *(f"  {e}" for e in status_events(result) or ["none: ok throughout"])]
    if result.failure and end["state"] == "failed":
        lines.append(f"FAILED: {result.failure}")
    elif end["state"] == "interrupted":
        lines.append(f"INTERRUPTED: {end['reason']}")
    else:
        lines.append(f"ended: {end['state']} at t = {end['t']:.2f} s")
    collided = overlapped(result.metrics)
    if collided is not None:
        lines.append(f"COLLIDED: {collided}")
    lines += list(notes)
    lines.append(f"files: {', '.join(end['files'])}")
    return "\n".join(lines) + "\n"


def write_run(result: SimResult, directory: Path, *, plots: bool = True, animate: bool = False,
              mission_text: str | None = None, mcap: bool = True, trajectory: bool = True,
              force: bool = False, progress: Callable[[str], None] | None = None, format: str = "png",
              animation_progress: Callable[[int, int], None] | None = None,
              notes: Sequence[str] = (), inputs: Sequence[Path] = ()) -> list[Path]:
    """Write the run into ``directory`` (created; :func:`claim_folder` refuses it when it holds a run's
    files, unless ``force``, which removes them, but never one of ``inputs``); return the files written.

    ``trajectory.csv`` unless ``trajectory`` is false; ``mission.yaml`` when the mission's text is given;
    ``run.mcap`` (the Foxglove log, :mod:`clusterspace.io.mcap`) unless ``mcap`` is false;
    ``paths.<format>`` and ``errors.<format>`` (``png``, ``pdf`` or ``svg``) unless ``plots`` is false;
    ``animation.gif`` when ``animate`` (``animation_progress(done, total)`` after each frame); then always
    ``metrics.json`` and ``run.log``. Each file appears whole or not at all. ``progress(name)`` is called
    before each file. An interruption while writing is raised again once ``metrics.json`` and ``run.log``
    say what was written. ``notes`` are lines for ``run.log`` (where a replay's run came from).
    """
    from clusterspace.io.mcap import write_mcap

    say = progress or (lambda name: None)
    writers: list[tuple[str, Callable[[Path], object]]] = []
    if trajectory:
        writers.append(("trajectory.csv", lambda stage: write_trajectory(result, stage / "trajectory.csv")))
    if mission_text is not None:
        writers.append(("mission.yaml", lambda stage: (stage / "mission.yaml").write_text(
            mission_text, encoding="utf-8")))
    if mcap:
        writers.append(("run.mcap", lambda stage: write_mcap(result, stage / "run.mcap", mission_text)))
    figure_labels = [f"paths.{format}, errors.{format}", "animation.gif"]
    if (plots or animate) and len(result.t) > 1:
        from clusterspace import viz

        if plots:
            writers.append((figure_labels[0], lambda stage: viz.save_figures(result, stage, format=format)))
        if animate:
            writers.append((figure_labels[1], lambda stage: viz.animate(result, stage / "animation.gif",
                                                                        progress=animation_progress)))
    claim_folder(directory, RUN_FILES, force=force, inputs=inputs)
    written: list[Path] = []
    notes = list(notes)
    interrupted: KeyboardInterrupt | None = None
    with _staging(directory) as stage:
        try:
            for label, write in writers:
                say(label)
                try:
                    write(stage)
                except (ValueError, RuntimeError) as exc:
                    if label in figure_labels:   # a figure must not lose the run's data
                        notes.append(f"{label} not written: {type(exc).__name__}: {exc}")
                        continue
                    raise
                except OSError as exc:
                    raise OutputError(f"{directory / label}: cannot write: {exc.strerror or exc}") from None
                for staged in sorted(stage.iterdir()):
                    written.append(_publish(staged, directory))
        except KeyboardInterrupt as exc:
            interrupted = exc
        with _signals_deferred():
            end = _end(result, [p.name for p in written],
                       None if interrupted is None else f"interrupted ({Interrupted.name_of(interrupted)})")
            write_metrics(result, stage / "metrics.json", end)
            (stage / "run.log").write_text(_run_log(result, end, notes), encoding="utf-8")
            written += [_publish(stage / "metrics.json", directory), _publish(stage / "run.log", directory)]
    if interrupted is not None:
        raise interrupted
    return written


def write_batch(batch: BatchResult, directory: Path, *, force: bool = False, format: str = "png",
                metrics: Sequence[str] | None = None) -> list[Path]:
    """Write a batch: ``episodes.csv``, ``episodes.parquet`` (when pyarrow is installed),
    ``summary.json`` and ``summary.txt`` (all episodes, and each grid point of a sweep) and, for a sweep,
    ``sweep.<format>`` (:func:`clusterspace.viz.plot_sweep_metrics` of ``metrics``, by default those of
    :data:`~clusterspace.metrics.SWEEP_METRICS` that vary), each whole or not at all (see
    :func:`claim_folder` for ``force``); return the files written."""
    claim_folder(directory, BATCH_FILES, force=force)
    table = batch.table()
    names = list(table)
    written: list[Path] = []
    with _staging(directory) as stage:
        with (stage / "episodes.csv").open("w", encoding="utf-8") as fh:
            fh.write(",".join(names) + "\n")
            for i in range(len(batch)):
                fh.write(",".join(_cell(table[name][i]) for name in names) + "\n")
        written.append(_publish(stage / "episodes.csv", directory))
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            pass
        else:
            pq.write_table(pa.table({name: table[name] for name in names}), stage / "episodes.parquet")
            written.append(_publish(stage / "episodes.parquet", directory))
        summary = batch.summary()
        payload = {"mission": batch.mission.name, "source": batch.mission.source, **summary,
                   "interrupted": batch.interrupted}
        (stage / "summary.json").write_text(json.dumps(_clean(payload), indent=2) + "\n", encoding="utf-8")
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
        if batch.interrupted:
            lines.append(f"INTERRUPTED: {batch.interrupted}")
        (stage / "summary.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
        written += [_publish(stage / "summary.json", directory), _publish(stage / "summary.txt", directory)]
        if batch.varied:
            from clusterspace import viz

            try:
                fig = viz.plot_sweep_metrics(batch, metrics)
            except ValueError:   # no default metric varies (e.g. every episode failed at once): no figure
                pass
            else:
                written.append(_publish(viz.save_figure(fig, stage / f"sweep.{format}"), directory))
    return written


def point_label(parameters: dict[str, Any]) -> str:
    """``"tracker.latency = 0.2, safety.enabled = false"``: a grid point's values."""
    return ", ".join(f"{name} = {show_value(value)}" for name, value in parameters.items())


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
    if isinstance(value, bool | np.bool_):
        return show_value(bool(value))
    if isinstance(value, float | np.floating):
        return "" if not math.isfinite(value) else f"{value:.10g}"
    text = str(value)
    return f'"{text}"' if "," in text or '"' in text else text
