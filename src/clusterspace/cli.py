"""The ``clusterspace`` command: argument parsing, files and exit codes.

User errors (bad input, a singular configuration, a bad mission file) are printed as one line on stderr
and exit with status 2; there is never a traceback for them.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clusterspace import __version__
from clusterspace.errors import USER_ERRORS, OneLineParser, report_user_error
from clusterspace.pilot.command import add_command as _add_pilot_command
from clusterspace.ros2.commands import add_commands as _add_ros2_commands
from clusterspace.studies.commands import add_commands as _add_study_commands

if TYPE_CHECKING:
    from clusterspace.missions import Mission
    from clusterspace.result import SimResult

__all__ = ["main"]

#: Figure formats of --format (clusterspace.viz.FORMATS, without importing matplotlib for --help).
FIGURE_FORMATS = ("png", "pdf", "svg")

def _parse_numbers(text: str, size: int, what: str, angular: Sequence[bool]) -> list[float]:
    """Parse ``"a,b,c;d,e,f"`` into ``size`` numbers; angle entries may be strings like ``60deg``."""
    from clusterspace.angles import parse_angle

    fields = [f.strip() for f in text.replace(";", ",").split(",") if f.strip()]
    if len(fields) != size:
        raise ValueError(f"{what} needs {size} comma- or semicolon-separated numbers, got {len(fields)}")
    values = []
    for field, is_angle in zip(fields, angular, strict=True):
        if is_angle:
            values.append(parse_angle(field if not _is_number(field) else float(field)))
        else:
            try:
                values.append(float(field))
            except ValueError:
                raise ValueError(f"{what}: {field!r} is not a number") from None
    return values


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _format_rows(names: Sequence[str], values: Sequence[float], units: Sequence[str]) -> str:
    rows = []
    for name, raw, unit in zip(names, values, units, strict=True):
        value = 0.0 if abs(raw) < 5e-12 else float(raw)  # no "-0.000000" from rounding noise
        extra = f"  ({math.degrees(value):9.3f} deg)" if unit == "rad" else ""
        rows.append(f"  {name:<8} {value:12.6f} {unit:<3}{extra}".rstrip())
    return "\n".join(rows)


def _cmd_kinematics(args: argparse.Namespace) -> int:
    from clusterspace.clusters import cluster

    definition = cluster(args.cluster_name, n=args.robots)
    if args.poses is not None:
        angular = [k % 3 == 2 for k in range(definition.size)]
        R = np.array(_parse_numbers(args.poses, definition.size, "--poses", angular))
    else:
        C_in = np.array(_parse_numbers(args.cluster, definition.size, "--cluster", list(definition.angular)))
        R = definition.inverse(C_in)
    C = definition.forward(R)
    robot_units = ["m", "m", "rad"] * definition.n_robots
    print(f"cluster {definition.name} ({definition.n_robots} robots)")
    print("robot space:")
    print(_format_rows(definition.robot_labels, list(R), robot_units))
    print("cluster space:")
    print(_format_rows(definition.variables, list(C), definition.units))
    print(f"condition number of J: {float(definition.condition_number(R)):.3f}")
    return 0


def _progress_bar(enabled: bool, label: str = "simulating") -> Callable[[int, int], None] | None:
    """A one-line progress bar on stderr, named ``label`` (only on a terminal, never in CI)."""
    if not enabled:
        return None
    start = time.perf_counter()
    shown = [-1]

    def update(done: int, total: int) -> None:
        if time.perf_counter() - start < 1.0 and done < total:
            return
        percent = 100 * done // total
        if percent == shown[0]:
            return
        shown[0] = percent
        bar = "#" * (percent // 4)
        sys.stderr.write(f"\r{label} [{bar:<25}] {percent:3d}%")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return update


def _show_progress() -> bool:
    """Progress bars on a terminal only, never in CI."""
    return sys.stderr.isatty() and not os.environ.get("CI")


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
    for label, key in (("min target distance", "min_target_distance"),
                       ("min obstacle distance", "min_obstacle_distance"),
                       ("min robot separation", "min_robot_separation"),
                       ("final position error", "final_position_error")):
        if m.get(key) is not None:
            lines.append(f"  {label:<30} {fmt(m[key], 'm')}")
    settling = m.get("settling_time")
    lines.append(f"  {'settling time':<30} {fmt(settling, 's') if settling is not None else 'not settled'}")
    abnormal = {k: v for k, v in m["status_ticks"].items() if k != "ok" and v}
    if abnormal:
        counts = ", ".join(f"{k} {v}" for k, v in abnormal.items())
        lines.append(f"  {'controller status ticks':<30} {counts}")
    return "\n".join(lines)


def _warn(mission: Mission) -> list[str]:
    """The pre-flight problems of ``mission`` (:func:`clusterspace.preflight.check_mission`)."""
    from clusterspace.preflight import check_mission

    return check_mission(mission)


@contextlib.contextmanager
def _compiling(name: str = "simulation") -> Iterator[None]:
    """Say so on stderr when the kernels behind a command will compile (the first run after installing):
    otherwise a minute without output looks like a hang."""
    from clusterspace._jit import mark_compiled, needs_compile

    if needs_compile(name):
        print(f"clusterspace: compiling the {name} kernels for this installation (once; about a minute) ...",
              file=sys.stderr, flush=True)
    yield
    mark_compiled(name)


def _cmd_run(args: argparse.Namespace) -> int:
    from clusterspace.io.missions import load_mission
    from clusterspace.io.runs import write_run
    from clusterspace.sim import simulate

    mission = load_mission(args.mission)
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be positive, got {args.duration}")
    out = Path(args.out) if args.out else Path("runs") / mission.name
    show_progress = _show_progress()
    for problem in _warn(mission):
        print(f"clusterspace: warning: {mission.source}: {problem}", file=sys.stderr)
    with _compiling():
        if args.live:
            result = _simulate_live(mission, args)
        else:
            result = simulate(mission, seed=args.seed, duration=args.duration,
                              progress=_progress_bar(show_progress))   # a live run shows itself
    text = Path(mission.source).read_text(encoding="utf-8")   # the file load_mission validated
    written = write_run(result, out, plots=not args.no_plots, animate=args.animate, mission_text=text,
                        format=args.format,
                        animation_progress=_progress_bar(show_progress and args.animate, "animation.gif"))
    print(_summary(result))
    if result.t.size and result.t[-1] < mission.metrics.transient:
        print(f"note: the run ({result.t[-1]:g} s) ended inside metrics.transient "
              f"({mission.metrics.transient:g} s), so the tracking statistics are empty")
    print(f"wrote {len(written)} files to {out}/: " + ", ".join(p.name for p in written))
    if result.failure:
        print(f"clusterspace: error: run failed: {result.failure} (partial results in {out}/)",
              file=sys.stderr)
        return 1
    return 0


def _parse_vary(items: Sequence[str]) -> dict[str, list[float]]:
    """``["tracker.latency=0,0.1,0.2", ...]`` -> ``{"tracker.latency": [0.0, 0.1, 0.2], ...}``."""
    vary: dict[str, list[float]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise ValueError(f"--vary expects KEY=V1,V2,... (e.g. tracker.latency=0,0.1), got {item!r}")
        try:
            vary[key.strip()] = [float(v) for v in values.split(",") if v.strip()]
        except ValueError:
            raise ValueError(f"--vary {key.strip()}: values must be numbers, got {values!r}") from None
    return vary


def _cmd_batch(args: argparse.Namespace) -> int:
    from clusterspace.io.missions import load_mission
    from clusterspace.io.runs import summary_table, write_batch
    from clusterspace.sim.batch import simulate_batch

    mission = load_mission(args.mission)
    if args.seeds < 1:
        raise ValueError(f"--seeds must be at least 1, got {args.seeds}")
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be positive, got {args.duration}")
    vary = _parse_vary(args.vary or [])
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    out = Path(args.out) if args.out else Path("runs") / f"{mission.name}-batch"
    show_progress = _show_progress()
    client = None
    executor = None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise ValueError("--scheduler needs dask.distributed: pip install 'clusterspace[dask]'") from None
        client = Client(args.scheduler, timeout="10s")
        executor = client.get_executor()
    start = time.perf_counter()
    try:
        with _compiling():
            batch = simulate_batch(mission, list(seeds), vary=vary, duration=args.duration, executor=executor,
                                   chunk_size=args.chunk_size, progress=_progress_bar(show_progress))
    finally:
        if client is not None:
            client.close()
    elapsed = time.perf_counter() - start
    written = write_batch(batch, out, format=args.format)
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
    return 1 if summary["failures"] else 0


#: The columns of a sweep's table on the terminal: (metric, statistic) for the metrics a batch has.
_SWEEP_COLUMNS = (("tracking_rmse", "mean"), ("tracking_rmse", "p95"), ("final_position_error", "mean"),
                  ("min_target_distance", "min"), ("min_obstacle_distance", "min"),
                  ("min_robot_separation", "min"))


def _sweep_table(varied: Sequence[str], points: Sequence[dict[str, Any]]) -> list[str]:
    """One row per grid point: its values, its episodes and failures, and the figures of
    :data:`_SWEEP_COLUMNS` that the batch has."""
    from clusterspace.io.runs import METRIC_UNITS

    columns = [(m, stat) for m, stat in _SWEEP_COLUMNS if any(m in p["metrics"] for p in points)]
    widths = [max(len(name), 8) + 2 for name in varied] + [max(len(m), 11) + 2 for m, _ in columns]
    names = [*varied, *(m for m, _ in columns)]
    stats = [""] * len(varied) + [f"{stat} ({METRIC_UNITS.get(m, '')})" for m, stat in columns]
    lines = ["  " + "".join(f"{n:<{w}}" for n, w in zip(names, widths, strict=True)) + "episodes  failed",
             ("  " + "".join(f"{s:<{w}}" for s, w in zip(stats, widths, strict=True))).rstrip()]
    for point in points:
        cells = [f"{point['parameters'][name]:g}" for name in varied]
        cells += [f"{point['metrics'][m][stat]:.4g}" if m in point["metrics"] else "n/a"
                  for m, stat in columns]
        lines.append("  " + "".join(f"{c:<{w}}" for c, w in zip(cells, widths, strict=True))
                     + f"{point['episodes']:<10}{point['failures']}")
    return lines


_BATCH_SUMMARY = ("tracking_rmse_x", "tracking_rmse_y", "tracking_rmse", "measured_tracking_rmse_x",
                  "measured_tracking_rmse_y", "orientation_rmse", "min_target_distance",
                  "min_obstacle_distance",
                  "min_robot_separation", "settling_time", "final_position_error")


def _simulate_live(mission: Mission, args: argparse.Namespace) -> SimResult:
    """Simulate at ``args.speed`` times real time, publishing every tick on a Foxglove WebSocket as it is
    computed. Ctrl-C ends the run early; what ran is kept."""
    from clusterspace.io.mcap import LiveView, RunRecorder
    from clusterspace.sim.live import LiveSession

    if not args.speed > 0:
        raise ValueError(f"--speed must be positive, got {args.speed}")
    view = LiveView(port=args.port)
    try:
        print(f"live view: connect Foxglove to ws://127.0.0.1:{view.port} (Ctrl-C ends the run)", flush=True)
        recorder = RunRecorder(mission, mission.definition(), live=view)
        session = LiveSession(mission, args.seed, keep=True)
        start = time.perf_counter()
        try:
            for _ in range(mission.ticks(args.duration)):
                delay = session.t / args.speed - (time.perf_counter() - start)
                if delay > 0:
                    time.sleep(delay)
                recorder.log_tick(**session.step())
        except KeyboardInterrupt:
            return session.result(f"interrupted at t = {session.ticks * session.dt:.2f} s")
        return session.result()
    finally:
        view.stop()


def _cmd_replay(args: argparse.Namespace) -> int:
    from clusterspace.io.mcap import read_mcap
    from clusterspace.io.runs import write_run

    path = Path(args.log)
    if not path.is_file():
        raise ValueError(f"{path}: no such run log")
    result, text = read_mcap(path)
    out = Path(args.out) if args.out else path.parent
    written = write_run(result, out, plots=not args.no_plots, mission_text=text, mcap=False,
                        trajectory=args.trajectory, format=args.format)
    print(_summary(result))
    print(f"re-created {', '.join(p.name for p in written)} in {out}/ from {path}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from clusterspace.io.missions import load_mission

    for name in args.missions:
        m = load_mission(name)
        problems = _warn(m)
        print(f"{m.source}: ok ({m.mission.type} mission {m.name!r}, {m.cluster}, "
              f"{len(m.initial_poses)} robots, {m.duration:g} s)"
              + (f", {len(problems)} warning{'s' * (len(problems) > 1)}:" if problems else ""))
        for problem in problems:
            print(f"  warning: {problem}")
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    """Compile the kernels of ``run`` and ``batch`` now, so that the first run does not wait for them."""
    from clusterspace._jit import JIT, cache_dir, needs_compile
    from clusterspace.io.missions import load_mission
    from clusterspace.sim import simulate
    from clusterspace.sim.batch import simulate_batch

    if not JIT:
        print("clusterspace: kernels run as Python (CLUSTERSPACE_JIT=0): nothing to compile")
        return 0
    if not needs_compile("simulation"):
        print(f"clusterspace: the simulation kernels are compiled already (in {cache_dir()})")
        return 0
    start = time.perf_counter()
    with _compiling():
        mission = load_mission("escort")
        simulate(mission, duration=0.5)            # one episode, as `run` does ...
        simulate_batch(mission, 2, duration=0.5)   # ... and a batch
    print(f"clusterspace: compiled the simulation kernels in {time.perf_counter() - start:.0f} s "
          f"(into {cache_dir()})")
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    from clusterspace.io.missions import builtin_missions

    missions = builtin_missions()
    width = max(map(len, missions), default=0)
    for name, description in missions.items():
        print(f"{name:<{width}}  {description}")
    return 0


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
                          "(with --robots) or a registered user cluster")
    kin.add_argument("--robots", type=int, metavar="N", help="number of robots, for sized clusters (polygon)")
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
    run.add_argument("--out", metavar="DIR", help="output directory (default: runs/<mission name>/)")
    run.add_argument("--seed", type=int, help="random seed (default: the mission file's)")
    run.add_argument("--duration", type=float, metavar="S", help="simulated time in s (default: the file's)")
    run.add_argument("--no-plots", action="store_true", help="skip paths.png and errors.png")
    run.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                     help="file format of the figures: png (default, 200 dpi), pdf or svg (vector)")
    run.add_argument("--animate", action="store_true", help="also write animation.gif")
    run.add_argument("--live", action="store_true",
                     help="simulate in real time and serve the run on a Foxglove WebSocket "
                          "(ws://127.0.0.1:PORT) as it happens")
    run.add_argument("--port", type=int, default=8765, help="port of the live view (default 8765)")
    run.add_argument("--speed", type=float, default=1.0,
                     help="with --live, times real time (default 1)")
    run.set_defaults(func=_cmd_run)

    rep = sub.add_parser(
        "replay", help="re-create metrics.json and the figures from a run.mcap",
        description="Read a run.mcap written by `clusterspace run` and write metrics.json, run.log and the "
                    "figures again (recomputed from the logged arrays).")
    rep.add_argument("log", metavar="RUN.mcap", help="the run log")
    rep.add_argument("--out", metavar="DIR", help="output directory (default: the log's directory)")
    rep.add_argument("--no-plots", action="store_true", help="skip paths.png and errors.png")
    rep.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                     help="file format of the figures: png (default, 200 dpi), pdf or svg (vector)")
    rep.add_argument("--trajectory", action="store_true", help="also write trajectory.csv")
    rep.set_defaults(func=_cmd_replay)

    bat = sub.add_parser(
        "batch", help="run many seeded episodes of a mission (Monte Carlo)",
        description="Run --seeds episodes of a mission for every combination of --vary values and write "
                    "episodes.csv (one row per episode: seed, varied values, metrics), episodes.parquet "
                    "(with pyarrow installed), summary.json and summary.txt (per grid point, and all "
                    "episodes together) and, with --vary, sweep.png: the metrics against the varied "
                    "values. Exits 1 if any episode failed.")
    bat.add_argument("mission", metavar="FILE_OR_NAME", help="mission file or built-in mission name")
    bat.add_argument("--seeds", type=int, required=True, metavar="N", help="episodes per parameter point")
    bat.add_argument("--first-seed", type=int, default=0, metavar="S",
                     help="seeds are S .. S+N-1 (default 0)")
    bat.add_argument("--vary", action="append", metavar="KEY=V1,V2,...",
                     help="vary a numeric mission field (dotted, e.g. tracker.latency=0,0.2 or "
                          "control.position.kp=0.5,1) or initial_jitter (m); repeat for a grid")
    bat.add_argument("--duration", type=float, metavar="S", help="simulated time per episode (s)")
    bat.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                     help="file format of sweep.png: png (default), pdf or svg")
    bat.add_argument("--out", metavar="DIR", help="output directory (default: runs/<mission name>-batch/)")
    bat.add_argument("--scheduler", metavar="ADDRESS",
                     help="run the chunks on a Dask cluster (e.g. tcp://127.0.0.1:8786)")
    bat.add_argument("--chunk-size", type=int, default=100, metavar="N",
                     help="episodes per task (default 100)")
    bat.set_defaults(func=_cmd_batch)

    val = sub.add_parser("validate", help="check mission files without running them",
                         description="Parse and validate mission files; print one line per file, and a "
                                     "warning for each thing the robots cannot do as asked (a robot's place "
                                     "in the formation inside the target's regions, as with a cluster "
                                     "whose frame sits on a robot asked to escort; robots' bodies "
                                     "overlapping in the formation).")
    val.add_argument("missions", nargs="+", metavar="FILE", help="mission files or built-in names")
    val.set_defaults(func=_cmd_validate)

    lst = sub.add_parser("list", help="list the built-in missions", description="List the built-in "
                         "missions with their descriptions.")
    lst.set_defaults(func=_cmd_list)

    comp = sub.add_parser("compile", help="compile the simulation kernels now (once per installation)",
                          description="Compile the kernels that run and batch use, into the cache "
                                      "(~/.cache/clusterspace/, or $CLUSTERSPACE_CACHE_DIR), so that the "
                                      "first run does not wait for them. Runs compile them anyway when "
                                      "needed; this takes about a minute, once per installation and "
                                      "version.")
    comp.set_defaults(func=_cmd_compile)
    _add_ros2_commands(sub)
    _add_study_commands(sub, _compiling, _progress_bar)
    _add_pilot_command(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        status: int = args.func(args)
    except BrokenPipeError:  # the reader went away (`clusterspace ... | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except USER_ERRORS as exc:
        return report_user_error(exc)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
