"""The ``clusterspace`` command: argument parsing, files and exit codes.

User errors (bad input, a singular configuration, a bad mission file, a bad flag) are printed as one line
on stderr and exit with status 2; there is never a traceback for them. A run that stops part-way writes what
it has and exits with status 1. SIGINT (Ctrl-C) and SIGTERM end a command with its files consistent, one
line on stderr and the exit status 130 or 143 (128 + the signal's number).

Flags that mirror a mission field (``--duration``, ``--seed``, ``--first-seed``) are checked by that field's
spec (:mod:`clusterspace.parameters`), the others by specs of their own, so a flag and a mission file
accept the same values with the same message.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clusterspace._version import __version__
from clusterspace.console import (
    COMPILE_NOTICE,
    SIGNALS,
    check_duration,
    compiling,
    controller_kernels,
    duration_spec,
    load_mission,
    load_plugins,
    output_folder,
    plugin_option,
    progress_bar,
    seed_spec,
    show_progress,
)
from clusterspace.errors import (
    EXIT_FAILED,
    EXIT_USAGE,
    USER_ERRORS,
    EmptyRunError,
    Interrupted,
    OneLineParser,
    flag_type,
    report_user_error,
)
from clusterspace.parameters import Spec, field_spec
from clusterspace.pilot.command import add_command as _add_pilot_command
from clusterspace.ros2.commands import PORT, SPEED
from clusterspace.ros2.commands import add_commands as _add_ros2_commands
from clusterspace.studies.commands import add_commands as _add_study_commands

if TYPE_CHECKING:
    from clusterspace.io.mcap import LiveView
    from clusterspace.missions import Mission
    from clusterspace.result import SimResult
    from clusterspace.sim.batch import Value

__all__ = ["main"]

#: Figure formats of --format (clusterspace.viz.FORMATS, without importing matplotlib for --help).
FIGURE_FORMATS = ("png", "pdf", "svg")

def _parse_numbers(text: str, what: str, names: Sequence[str], units: Sequence[str]) -> list[float]:
    """Parse ``"a,b,c;d,e,f"`` into one number per name of ``names``; the ``rad`` entries may be strings
    like ``60deg``. Errors name the variables expected."""
    from clusterspace.angles import parse_angle
    from clusterspace.parameters import MAX_ANGLE, MAX_POSITION

    fields = [f.strip() for f in text.replace(";", ",").split(",") if f.strip()]
    if len(fields) != len(names):
        raise ValueError(f"{what} needs {len(names)} comma- or semicolon-separated numbers "
                         f"({', '.join(names)}), got {len(fields)}")
    values = []
    for field, name, unit in zip(fields, names, units, strict=True):
        try:
            number = float(field)
        except ValueError:
            if unit != "rad":
                raise ValueError(f"{what}: {name} = {field!r} is not a number ({unit})") from None
            try:
                values.append(parse_angle(field))
            except ValueError as exc:
                raise ValueError(f"{what}: {name}: {exc}") from None
        else:
            bound = MAX_ANGLE if unit == "rad" else MAX_POSITION if unit == "m" else None
            if not math.isfinite(number) or (bound is not None and abs(number) > bound.value):
                within = f" of magnitude at most {bound.value:g} {unit} ({bound.why})" if bound else ""
                raise ValueError(f"{what}: {name} = {field}: expected a finite number{within}")
            values.append(parse_angle(number) if unit == "rad" else number)
    return values


#: The flags whose value is a list of numbers, which may begin with a minus sign ("-1,0,0;..."): argparse
#: would take it for an option.
_NUMBER_LISTS = ("--poses", "--cluster")


def _attach_number_lists(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--poses -1,0,0`` written as ``--poses=-1,0,0``."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] in _NUMBER_LISTS and re.match(r"-\.?\d", arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def _format_rows(names: Sequence[str], values: Sequence[float], units: Sequence[str]) -> str:
    rows = []
    for name, raw, unit in zip(names, values, units, strict=True):
        value = 0.0 if abs(raw) < 5e-12 else float(raw)  # no "-0.000000" from rounding noise
        extra = f"  ({math.degrees(value):9.3f} deg)" if unit == "rad" else ""
        rows.append(f"  {name:<8} {value:12.6f} {unit:<3}{extra}".rstrip())
    return "\n".join(rows)


def _cmd_kinematics(args: argparse.Namespace) -> int:
    from clusterspace.clusters import cluster

    load_plugins(args)
    definition = cluster(args.cluster_name, n=args.robots)
    robot_units = ["m", "m", "rad"] * definition.n_robots
    if args.poses is not None:
        R = np.array(_parse_numbers(args.poses, "--poses", definition.robot_labels, robot_units))
    else:
        C_in = np.array(_parse_numbers(args.cluster, "--cluster", definition.variables, definition.units))
        R = definition.inverse(C_in)
    C = definition.forward(R)
    print(f"cluster {definition.name} ({definition.n_robots} robots)")
    print("robot space:")
    print(_format_rows(definition.robot_labels, list(R), robot_units))
    print("cluster space:")
    print(_format_rows(definition.variables, list(C), definition.units))
    print(f"condition number κ_F of J: {float(definition.condition_number(R)):.3f}")
    return 0


def _summary(result: SimResult) -> str:
    """What ``run`` and ``replay`` print: each figure named for what it compares. A simulated run has the
    truth (true centroid - true target) and what the tracker measured (measured centroid - measured
    target, the paper's figure); a live run (a bridge's log) only the measurements."""
    m = result.metrics
    live = result.origin == "live"

    def fmt(value: object, unit: str) -> str:
        return f"{value:.4f} {unit}" if isinstance(value, float) else "n/a"

    def angle(value: object) -> str:
        return f"{value:.4f} rad ({math.degrees(value):.2f}°)" if isinstance(value, float) else "n/a"

    source = "live on robots: the poses are the tracker's, there is no truth" if live else "simulated"
    lines = [f"mission {result.mission.name} ({result.definition.name}"
             + ("" if live else f", seed {result.mission.seed}") + f"): {m['duration']:.1f} s {source}"]
    if result.mission.target is not None:
        after = f", after {result.mission.metrics.transient:g} s" if result.mission.metrics.transient else ""
        lines.append(f"  tracking RMSE x / y (centroid − target{after})")
        rows = ([("measured", "tracking_rmse_x", "tracking_rmse_y")] if live else
                [("truth", "tracking_rmse_x", "tracking_rmse_y"),
                 ("measured (as the paper)", "measured_tracking_rmse_x", "measured_tracking_rmse_y")])
        for label, kx, ky in rows:
            lines.append(f"    {label:<28} {fmt(m.get(kx), 'm')} / {fmt(m.get(ky), 'm')}")
    lines.append(f"  {'orientation RMSE':<30} {angle(m['orientation_rmse'])}")
    shape = ", ".join(f"{k} {fmt(v, result.definition.units[result.definition.index(k)])}"
                      for k, v in m["shape_rmse"].items())
    lines.append(f"  {'shape RMSE':<30} {shape}")
    for key in ("min_target_distance", "min_obstacle_distance", "min_robot_separation",
                "final_position_error"):
        if m.get(key) is not None:
            lines.append(f"  {key.replace('_', ' '):<30} {fmt(m[key], 'm')}")
    settling = m.get("settling_time")
    lines.append(f"  {'settling time':<30} {fmt(settling, 's') if settling is not None else 'not settled'}")
    if result.mission.safety.enabled:
        filtered = m.get("safety_filtered_ticks", 0)
        changes = (f" (mean change {m['safety_mean_change']:.3f} m/s, largest "
                   f"{m['safety_max_change']:.3f} m/s)" if filtered else "")
        lines.append(f"  {'safety filter':<30} changed the commands at {filtered} of {m['ticks']} ticks"
                     f"{changes}, {m['status_ticks'].get('unsafe', 0)} unsafe")
    abnormal = {k: v for k, v in m["status_ticks"].items() if k != "ok" and v}
    if abnormal:
        counts = ", ".join(f"{k} {v}" for k, v in abnormal.items())
        lines.append(f"  {'controller status ticks':<30} {counts}")
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from clusterspace.io.mcap import LiveView
    from clusterspace.io.reader import read_text
    from clusterspace.io.runs import RUN_FILES, claim_folder, write_run
    from clusterspace.preflight import check_mission
    from clusterspace.sim import simulate

    mission = load_mission(args, args.mission)
    check_duration(mission, args.duration)
    seed = mission.seed if args.seed is None else args.seed
    view = LiveView(port=args.port) if args.live else None   # a busy port is said before a folder is made
    try:
        if args.out:   # refuse an earlier run before simulating, not after
            claim_folder(Path(args.out), RUN_FILES, force=args.force, inputs=[Path(mission.source)])
    except BaseException:
        if view is not None:
            view.stop()
        raise
    bars = show_progress() and not args.live   # a live run shows itself
    for problem in check_mission(mission):
        print(f"clusterspace: warning: {mission.source}: {problem}", file=sys.stderr)
    with compiling():
        if view is not None:
            result = _simulate_live(mission, args, view)
        else:
            result = simulate(mission, seed=args.seed, duration=args.duration,
                              progress=progress_bar(bars))
    text = read_text(Path(mission.source), mission.source, "mission file")   # the file load_mission read
    out = output_folder(args, Path("runs") / mission.name, f"seed{seed}")
    written: list[Path] = []
    try:
        written = write_run(result, out, plots=not args.no_plots, animate=args.animate, mission_text=text,
                            force=args.force, format=args.format, inputs=[Path(mission.source)],
                            progress=_writing(bars and (args.animate or not args.no_plots)),
                            animation_progress=progress_bar(bars and args.animate, "animation.gif"))
    except KeyboardInterrupt as exc:
        print(f"clusterspace: interrupted ({Interrupted.name_of(exc)}) while writing the run; "
              f"{result.failure + '; ' if result.failure else ''}metrics.json and run.log in {out}/ say "
              "which files were written", file=sys.stderr)
        return Interrupted.status_of(exc)
    print(_summary(result))
    if result.t.size and result.t[-1] < mission.metrics.transient:
        print(f"note: the run ({result.t[-1]:g} s) ended inside metrics.transient "
              f"({mission.metrics.transient:g} s), so the tracking statistics are empty")
    print(f"wrote {len(written)} files to {out}/: " + ", ".join(p.name for p in written))
    if result.ended == "interrupted":
        print(f"clusterspace: run {result.failure or 'interrupted'}; wrote "
              f"{', '.join(p.name for p in written) or 'nothing'} to {out}/", file=sys.stderr)
        return SIGNALS.status()
    if result.failure:
        print(f"clusterspace: error: run failed: {result.failure} (partial results in {out}/)",
              file=sys.stderr)
        return EXIT_FAILED
    return _collided(result, f"results in {out}/")


def _writing(enabled: bool) -> Callable[[str], None] | None:
    """Say on stderr which file is being written (only on a terminal): figures and animations take
    seconds after the simulation's progress bar reaches 100 %."""
    if not enabled:
        return None

    def say(name: str) -> None:
        sys.stderr.write(f"\rwriting {name} ...{' ' * 20}")
        sys.stderr.flush()

    return say


def _parse_vary(items: Sequence[str], mission: Mission) -> dict[str, list[Value]]:
    """``["tracker.latency=0,0.1", "safety.enabled=true,false", ...]`` -> ``{"tracker.latency": [0.0, 0.1],
    "safety.enabled": [True, False], ...}``: each value read and checked by the field's spec as a mission
    file's would be (flags as true/false, on/off, yes/no or 1/0; choices by name), then against the
    mission's rules; errors name ``--vary``."""
    from clusterspace.parameters import parse_text
    from clusterspace.sim.batch import apply_parameters, parameter_spec

    vary: dict[str, list[Value]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key or not values.strip():
            raise ValueError(f"--vary expects KEY=V1,V2,... (e.g. tracker.latency=0,0.1 or "
                             f"safety.enabled=true,false), got {item!r}")
        try:
            spec = parameter_spec(mission, key)
        except KeyError as exc:
            raise ValueError(f"--vary {key}: {exc.args[0]}") from None
        parsed = []
        for text in (v.strip() for v in values.split(",")):
            if not text:
                continue
            try:
                value = parse_text(spec, text)
                apply_parameters(mission, {key: value})
            except ValueError as exc:
                raise ValueError(f"--vary {key}={text}: {exc}") from None
            parsed.append(value)
        vary[key] = parsed
    return vary


def _parse_plot(text: str | None, vary: dict[str, list[Value]]) -> tuple[str, ...] | None:
    """``"tracking_rmse,min_body_gap"`` -> the metrics of the sweep's figure (None: the default), each a
    metric of ``clusterspace.metrics.METRIC_INFO``; errors name ``--plot``."""
    if text is None:
        return None
    from clusterspace.metrics import check_metrics

    if not vary:
        raise ValueError("--plot: the sweep's figure shows metrics against a varied parameter; give --vary")
    try:
        return check_metrics([name.strip() for name in text.split(",") if name.strip()])
    except ValueError as exc:
        raise ValueError(f"--plot: {exc}") from None


def _cmd_batch(args: argparse.Namespace) -> int:
    from clusterspace.io.runs import BATCH_FILES, claim_folder, summary_table, write_batch
    from clusterspace.sim.batch import MAX_EPISODES, simulate_batch

    mission = load_mission(args, args.mission)
    check_duration(mission, args.duration)
    last = args.first_seed + args.seeds - 1
    if field_spec(type(mission), "seed").problem(last) is not None:
        raise ValueError(f"--first-seed + --seeds - 1: expected a seed, at most {2**63 - 1}, got {last}")
    vary = _parse_vary(args.vary or [], mission)
    plot = _parse_plot(args.plot, vary)
    episodes = args.seeds * math.prod(len(v) for v in vary.values())
    if episodes > MAX_EPISODES:
        raise ValueError(f"--seeds × --vary: expected at most {MAX_EPISODES:,} episodes, got {episodes:,}")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    if args.out:
        claim_folder(Path(args.out), BATCH_FILES, force=args.force)
    bars = show_progress()
    client = executor = None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise ValueError("--scheduler needs dask.distributed: pip install 'clusterspace[dask]'") from None
        client = Client(args.scheduler, timeout="10s")
        executor = client.get_executor()
    start = time.perf_counter()
    try:
        with compiling():
            batch = simulate_batch(mission, list(seeds), vary=vary, duration=args.duration, executor=executor,
                                   chunk_size=args.chunk_size, progress=progress_bar(bars))
    finally:
        if client is not None:
            client.close()
    elapsed = time.perf_counter() - start
    out = output_folder(args, Path("runs") / f"{mission.name}-batch", f"seeds{args.first_seed}-{last}")
    written = write_batch(batch, out, force=args.force, format=args.format, metrics=plot)
    summary = batch.summary()
    print(f"batch {mission.name}: {summary['episodes']} episodes in {elapsed:.1f} s, "
          f"{summary['failures']} failed")
    if batch.varied:   # a sweep: its figures per grid point, not pooled over the grid
        print("\n".join(_sweep_table(batch.varied, summary["points"])))
        print("  (per grid point; every metric of every point in summary.txt, the figure in sweep."
              f"{args.format})")
    else:
        print("\n".join(summary_table(summary["metrics"], _BATCH_SUMMARY)))
    print(f"wrote {', '.join(p.name for p in written)} to {out}/")
    if batch.interrupted:
        print(f"clusterspace: batch {batch.interrupted}; wrote the {summary['episodes']} episodes that "
              f"completed to {out}/", file=sys.stderr)
        return SIGNALS.status()
    return EXIT_FAILED if summary["failures"] else 0


#: The columns of a sweep's table on the terminal: (metric, statistic) for the metrics a batch has.
_SWEEP_COLUMNS = (("tracking_rmse", "mean"), ("tracking_rmse", "p95"), ("final_position_error", "mean"),
                  ("min_target_distance", "min"), ("min_obstacle_distance", "min"),
                  ("min_robot_separation", "min"))


def _sweep_table(varied: Sequence[str], points: Sequence[dict[str, Any]]) -> list[str]:
    """One row per grid point: its values, its episodes and failures, and the figures of
    :data:`_SWEEP_COLUMNS` that the batch has."""
    from clusterspace.metrics import METRIC_INFO
    from clusterspace.parameters import show_value

    columns = [(m, stat) for m, stat in _SWEEP_COLUMNS if any(m in p["metrics"] for p in points)]
    values = [[show_value(p["parameters"][name]) for name in varied] for p in points]
    widths = [max(len(name), 8, *(len(row[k]) for row in values)) + 2 for k, name in enumerate(varied)]
    widths += [max(len(m), 11) + 2 for m, _ in columns]
    names = [*varied, *(m for m, _ in columns)]
    stats = [""] * len(varied) + [f"{stat} ({METRIC_INFO[m].unit})" for m, stat in columns]
    lines = ["  " + "".join(f"{n:<{w}}" for n, w in zip(names, widths, strict=True)) + "episodes  failed",
             ("  " + "".join(f"{s:<{w}}" for s, w in zip(stats, widths, strict=True))).rstrip()]
    for point, cells in zip(points, values, strict=True):
        cells += [f"{point['metrics'][m][stat]:.4g}" if m in point["metrics"] else "n/a"
                  for m, stat in columns]
        lines.append("  " + "".join(f"{c:<{w}}" for c, w in zip(cells, widths, strict=True))
                     + f"{point['episodes']:<10}{point['failures']}")
    return lines


_BATCH_SUMMARY = ("tracking_rmse_x", "tracking_rmse_y", "tracking_rmse", "measured_tracking_rmse_x",
                  "measured_tracking_rmse_y", "orientation_rmse", "min_target_distance",
                  "min_obstacle_distance", "min_robot_separation", "settling_time", "final_position_error",
                  "safety_filtered_ticks", "safety_mean_change", "safety_max_change", "status_ticks.unsafe")


def _simulate_live(mission: Mission, args: argparse.Namespace, view: LiveView) -> SimResult:
    """Simulate at ``args.speed`` times real time (a step per tick of :func:`clusterspace.clock.ticks`),
    publishing every tick on ``view`` (a Foxglove WebSocket) as it is computed. Ctrl-C ends the run early;
    what ran is kept."""
    from clusterspace.clock import ticks
    from clusterspace.io.mcap import RunRecorder
    from clusterspace.sim.live import LiveSession

    try:
        print(f"live view: connect Foxglove to ws://127.0.0.1:{view.port} (Ctrl-C ends the run)", flush=True)
        recorder = RunRecorder(mission, mission.definition(), live=view)
        session = LiveSession(mission, args.seed, keep=True)
        try:
            for _ in itertools.islice(ticks(session.dt, speed=args.speed), mission.ticks(args.duration)):
                recorder.log_tick(session.step())
        except KeyboardInterrupt as exc:
            return session.result(f"interrupted ({Interrupted.name_of(exc)}) at t = "
                                  f"{session.ticks * session.dt:.2f} s", ended="interrupted")
        return session.result()
    finally:
        view.stop()


def _cmd_replay(args: argparse.Namespace) -> int:
    from clusterspace.io.mcap import read_mcap
    from clusterspace.io.reader import file_kind
    from clusterspace.io.runs import REPLAY_FOLDER, write_run

    load_plugins(args)
    path = Path(args.log)
    kind = file_kind(path)
    if kind != "a file":
        raise ValueError(f"{path}: no such run log" if kind is None
                         else f"{path}: expected a run log, got {kind}")
    result, text = read_mcap(path)
    # Never into the run's own files: the log's folder keeps the run's record whole.
    out = Path(args.out) if args.out else path.parent / REPLAY_FOLDER
    written = write_run(result, out, plots=not args.no_plots, mission_text=text, mcap=False,
                        trajectory=args.trajectory, force=args.force, format=args.format,
                        notes=[f"replayed from {path}"], inputs=[path])
    print(_summary(result))
    print(f"re-created {', '.join(p.name for p in written)} in {out}/ from {path}")
    if result.failure:
        print(f"clusterspace: error: {path}: {result.failure}", file=sys.stderr)
        return EXIT_FAILED
    return _collided(result, f"replayed from {path}")


def _collided(result: SimResult, where: str) -> int:
    """0, or EXIT_FAILED saying so when the run's robot bodies overlapped: a collision is no success."""
    from clusterspace.metrics import overlapped

    collided = overlapped(result.metrics)
    if collided is None:
        return 0
    print(f"clusterspace: error: the run completed, but {collided} ({where})", file=sys.stderr)
    return EXIT_FAILED


def _cmd_validate(args: argparse.Namespace) -> int:
    from clusterspace.preflight import check_mission

    for name in args.missions:
        m = load_mission(args, name)
        problems = check_mission(m)
        print(f"{m.source}: ok ({m.mission.type} mission {m.name!r}, {m.cluster}, "
              f"{len(m.initial_poses)} robots, {m.duration:g} s)"
              + (f", {len(problems)} warning{'s' * (len(problems) > 1)}:" if problems else ""))
        for problem in problems:
            print(f"  warning: {problem}")
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    """Compile the kernels of the simulation (``run``, ``batch``) and of the live controller (``bridge``)
    now, so that the first run does not wait for them."""
    from clusterspace._jit import JIT, cache_dir, needs_compile
    from clusterspace.io.missions import load_mission
    from clusterspace.sim import simulate
    from clusterspace.sim.batch import simulate_batch

    if not JIT:
        print("clusterspace: kernels run as Python (CLUSTERSPACE_JIT=0): nothing to compile")
        return 0
    names = [name for name in ("simulation", "controller") if needs_compile(name)]
    if not names:
        print(f"clusterspace: the simulation and controller kernels are compiled already (in {cache_dir()})")
        return 0
    start = time.perf_counter()
    mission = load_mission("escort")
    if "simulation" in names:
        from clusterspace.preflight import check_mission

        with compiling():
            check_mission(mission)                     # the checks `validate` and `run` make first ...
            simulate(mission, duration=0.5)            # ... one episode, as `run` does ...
            simulate_batch(mission, 2, duration=0.5)   # ... and a batch
    controller_kernels(mission)
    print(f"clusterspace: compiled the {' and '.join(names)} kernels in {time.perf_counter() - start:.0f} s "
          f"(into {cache_dir()})")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    """Print a mission file (a built-in's as shipped, with its comments), or with ``--all`` the mission as
    validated, every key with its value (the defaults filled in): a file to start from."""
    from clusterspace.io.missions import dump_mission, load_mission, mission_path
    from clusterspace.io.reader import read_text

    if args.all:
        sys.stdout.write(dump_mission(load_mission(args.mission)))
    else:
        path = mission_path(args.mission)
        sys.stdout.write(read_text(path, str(path), "mission file"))
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    from clusterspace.io.missions import builtin_missions

    missions = builtin_missions()
    width = max(map(len, missions), default=0)
    for name, description in missions.items():
        print(f"{name:<{width}}  {description}")
    return 0


def _robots_spec() -> Spec:
    from clusterspace.io.missions import ROBOTS

    return ROBOTS


_SEEDS = Spec("integer", "episodes per parameter point", sign="positive", high=1_000_000,
              why="the table of a batch's metrics is kept in memory")
_CHUNK = Spec("integer", "episodes per task", sign="positive", high=100_000, why="a chunk is one batched "
              "simulation in memory")


def _output_options(parser: argparse.ArgumentParser, what: str, default: str) -> None:
    """``--out`` (its default described by ``default``) and ``--force`` of a command that writes a
    ``what`` (run, batch) into a folder."""
    parser.add_argument("--out", metavar="DIR", help=f"output directory; it must not hold a {what} yet (see "
                                                     f"--force). Default: {default}")
    parser.add_argument("--force", action="store_true", help=f"replace the {what} already in --out")


def _figure_options(parser: argparse.ArgumentParser) -> None:
    """``--no-plots`` and ``--format`` of the run's figures."""
    parser.add_argument("--no-plots", action="store_true", help="skip paths.png and errors.png")
    parser.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                        help="file format of the figures: png (default, 200 dpi), pdf or svg (vector)")


def _build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="clusterspace",
                     description="Cluster space control for teams of mobile robots.")
    parser.add_argument("--version", action="version", version=f"clusterspace {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser)

    kin = sub.add_parser(
        "kinematics", help="convert robot poses to cluster variables or back",
        description="Print the cluster variables of robot poses (--poses), or the robot poses of a "
                    "cluster state (--cluster), with names and units. Angles are radians, or strings "
                    "like 60deg.")
    group = kin.add_mutually_exclusive_group(required=True)
    group.add_argument("--poses", metavar="POSES",
                       help='robot poses "x1,y1,θ1;x2,y2,θ2;..." (m, m, rad)')
    group.add_argument("--cluster", metavar="STATE",
                       help="cluster state in the definition's variable order, e.g. "
                            '"xc,yc,θc,φ1,φ2,φ3,p,q,β" for the triangle (m and rad)')
    kin.add_argument("--cluster-name", default="triangle", metavar="NAME",
                     help="cluster definition: pair, triangle (default), triangle_leader, square, polygon "
                          "(with --robots), or a user cluster: one that a --plugin registers or an installed "
                          "package provides (entry point group clusterspace.clusters). docs/clusters.md "
                          "lists the built-ins' variables")
    kin.add_argument("--robots", type=flag_type(_robots_spec), metavar="N",
                     help="number of robots, for sized clusters (polygon)")
    plugin_option(kin, "the cluster is looked up")
    kin.set_defaults(func=_cmd_kinematics)

    run = sub.add_parser(
        "run", help="simulate a mission and write its results",
        description="Simulate a mission (a built-in name or a YAML file) and write metrics.json, "
                    "trajectory.csv, run.log, run.mcap (opens in Foxglove), mission.yaml, paths.png and "
                    "errors.png (or .pdf, .svg) to the output directory. A mission that the robots cannot "
                    "do as asked (see `clusterspace validate`) runs with a warning. A run that fails "
                    "part-way still writes what it has, and exits 1. The first run after installing "
                    "compiles the simulation kernels (about a minute, once).")
    run.add_argument("mission", metavar="FILE_OR_NAME", help="mission file or built-in mission name")
    plugin_option(run)
    _output_options(run, "run", "a new folder runs/<mission name>/<date>-<time>-seed<N>/ for every run, with "
                    "runs/<mission name>/latest pointing at the newest")
    run.add_argument("--seed", type=flag_type(seed_spec), help="random seed (default: the mission file's)")
    run.add_argument("--duration", type=flag_type(duration_spec), metavar="S",
                     help="simulated time in s (default: the file's)")
    _figure_options(run)
    run.add_argument("--animate", action="store_true", help="also write animation.gif")
    run.add_argument("--live", action="store_true",
                     help="simulate in real time and serve the run on a Foxglove WebSocket "
                          "(ws://127.0.0.1:PORT) as it happens")
    run.add_argument("--port", type=flag_type(PORT), default=8765,
                     help="port of the live view (default 8765; 0: any free port)")
    run.add_argument("--speed", type=flag_type(SPEED), default=1.0,
                     help="with --live, times real time (default 1)")
    run.set_defaults(func=_cmd_run)

    rep = sub.add_parser(
        "replay", help="re-create metrics.json and the figures from a run.mcap",
        description="Read a run.mcap written by `clusterspace run`, `bridge --mcap` or `pilot` and write "
                    "metrics.json, run.log and the figures again (recomputed from the logged arrays), into "
                    "a folder of their own: the run the log belongs to is never changed.")
    rep.add_argument("log", metavar="RUN.mcap", help="the run log")
    _output_options(rep, "replay", "replay/ beside the log")
    _figure_options(rep)
    rep.add_argument("--trajectory", action="store_true", help="also write trajectory.csv")
    plugin_option(rep, "the log's mission is read (the log's own plugins are not imported: a log is data, "
                       "not code to run)")
    rep.set_defaults(func=_cmd_replay)

    bat = sub.add_parser(
        "batch", help="run many seeded episodes of a mission (Monte Carlo)",
        description="Run --seeds episodes of a mission for every combination of --vary values and write "
                    "episodes.csv (one row per episode: seed, varied values, metrics), episodes.parquet "
                    "(with pyarrow installed), summary.json and summary.txt (per grid point, and all "
                    "episodes together) and, with --vary, sweep.png: the metrics (--plot) against the "
                    "varied values. Exits 1 if any episode failed.")
    bat.add_argument("mission", metavar="FILE_OR_NAME", help="mission file or built-in mission name")
    plugin_option(bat, "the mission is read; the workers of --scheduler load it too")
    bat.add_argument("--seeds", type=flag_type(_SEEDS), required=True, metavar="N",
                     help="episodes per parameter point")
    bat.add_argument("--first-seed", type=flag_type(seed_spec), default=0, metavar="S",
                     help="seeds are S .. S+N-1 (default 0)")
    bat.add_argument("--vary", action="append", metavar="KEY=V1,V2,...",
                     help="vary a mission field (dotted): a number (tracker.latency=0,0.2, "
                          "control.position.kp=0.5,1), a flag (safety.enabled=true,false; also on/off, "
                          "yes/no, 1/0), a choice by name (robots.model=differential_drive,holonomic), or "
                          "initial_jitter (m); repeat for a grid")
    bat.add_argument("--plot", metavar="METRIC[,METRIC...]",
                     help="the metrics of sweep.png, a panel each (e.g. tracking_rmse,min_body_gap; any "
                          "number or flag of metrics.json). Default: those of tracking_rmse, "
                          "final_position_error, min_target_distance, min_obstacle_distance, "
                          "min_robot_separation, stalled_time that vary")
    bat.add_argument("--duration", type=flag_type(duration_spec), metavar="S",
                     help="simulated time per episode (s)")
    bat.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                     help="file format of sweep.png: png (default), pdf or svg")
    _output_options(bat, "batch", "a new folder runs/<mission name>-batch/<date>-<time>-seeds<S>-<E>/, with "
                    "latest beside it")
    bat.add_argument("--scheduler", metavar="ADDRESS",
                     help="run the chunks on a Dask cluster (e.g. tcp://127.0.0.1:8786)")
    bat.add_argument("--chunk-size", type=flag_type(_CHUNK), default=100, metavar="N",
                     help="episodes per task (default 100)")
    bat.set_defaults(func=_cmd_batch)

    val = sub.add_parser("validate", help="check mission files without running them",
                         description="Parse and validate mission files; print one line per file, and a "
                                     "warning for each thing the robots cannot do as asked (a robot's place "
                                     "in the formation inside the target's regions, as with a cluster "
                                     "whose frame sits on a robot asked to escort; robots' bodies "
                                     "overlapping in the formation).")
    val.add_argument("missions", nargs="+", metavar="FILE", help="mission files or built-in names")
    plugin_option(val, "the missions are read")
    val.set_defaults(func=_cmd_validate)

    lst = sub.add_parser("list", help="list the built-in missions", description="List the built-in "
                         "missions with their descriptions.")
    lst.set_defaults(func=_cmd_list)

    show = sub.add_parser("show", help="print a mission file (a built-in's: a file to start from)",
                          description="Print a mission file to stdout: a built-in's as shipped, with its "
                                      "comments (`clusterspace show escort > my_escort.yaml` gives a file to "
                                      "edit), or with --all the mission as validated, every key with its "
                                      "value, the defaults filled in.")
    show.add_argument("mission", metavar="FILE_OR_NAME", help="mission file or built-in mission name")
    show.add_argument("--all", action="store_true", help="every key, with the defaults filled in")
    show.set_defaults(func=_cmd_show)

    comp = sub.add_parser("compile", help="compile the kernels now (once per installation)",
                          description="Compile the kernels that run, batch and bridge use (the simulation "
                                      "and the live controller) into the cache (~/.cache/clusterspace/, or "
                                      "$CLUSTERSPACE_CACHE_DIR), so that the first run does not wait for "
                                      "them. Commands compile them anyway when needed; this takes a minute "
                                      "or two, once per installation and version.")
    comp.set_defaults(func=_cmd_compile)
    _add_ros2_commands(sub)
    _add_study_commands(sub)
    _add_pilot_command(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = _build_parser()
    try:
        with SIGNALS.installed(), COMPILE_NOTICE.watching():
            args = parser.parse_args(_attach_number_lists(sys.argv[1:] if argv is None else argv))
            status: int = args.func(args)
    except BrokenPipeError:  # the reader went away (`clusterspace ... | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:
        print(f"clusterspace: interrupted ({Interrupted.name_of(exc)})", file=sys.stderr)
        return Interrupted.status_of(exc)
    except MemoryError:
        print("clusterspace: error: out of memory: the run is too large for this machine (validate says how "
              "much a recorded run holds; `batch` keeps no trajectory)", file=sys.stderr)
        return EXIT_USAGE
    except EmptyRunError as exc:   # a failed run, not the user's error
        print(f"clusterspace: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except USER_ERRORS as exc:
        return report_user_error(exc)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
