"""``clusterspace study``: run a study; write its summary, its episodes and a figure of its hardest case."""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path
from typing import Any

from clusterspace.console import compiling, progress_bar, show_progress

__all__ = ["add_commands", "table"]

#: The columns of episodes.csv after group, index and seed.
COLUMNS = ("tracking_rmse", "final_position_error", "entered_avoidance_region", "min_robot_separation",
           "min_obstacle_distance", "target_clearance", "stalled_time", "longest_stall")

_LABELS = {
    "episodes": "episodes", "region_entries": "avoidance-region entries",
    "body_overlaps": "robot-body overlaps",
    "unsafe_episodes": "episodes with unsafe ticks", "unsafe_ticks": "unsafe ticks", "failed": "failed jobs",
    "stalled_episodes": "episodes with a stall", "min_clearance": "smallest region clearance (m)",
    "min_body_gap": "smallest gap between bodies (m)",
    "median_tracking_rmse": "median escort tracking RMSE (m)"}


def table(rows: dict[str, dict[str, Any]]) -> str:
    """The study's summary (:func:`clusterspace.studies.safety.summarise`) as a text table, one column per
    group."""
    def cell(value: object) -> str:
        return "-" if value is None else f"{value:.3f}" if isinstance(value, float) else str(value)

    lines = [f"{'':<32}" + "".join(f"{g:>15}" for g in rows)]
    for key, label in _LABELS.items():
        lines.append(f"{label:<32}" + "".join(f"{cell(rows[g][key]):>15}" for g in rows))
    return "\n".join(lines)


def _cmd_safety(args: argparse.Namespace) -> int:
    from clusterspace.studies.safety import hardest, hardest_title, run_study, summarise, without_filter

    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    change = without_filter if args.filter == "off" else None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with compiling():
        study = run_study(args.episodes, args.seed, change=change,
                          progress=progress_bar(show_progress()))
    elapsed = time.perf_counter() - start
    rows = summarise(study)
    text = (f"safety study: {args.episodes} episodes, seed {args.seed}, safety filter {args.filter}, "
            f"{elapsed:.1f} s\n{table(rows)}\n")
    (out / "summary.txt").write_text(text)
    (out / "summary.json").write_text(json.dumps({"episodes": args.episodes, "seed": args.seed,
                                                  "filter": args.filter, "groups": rows}, indent=2) + "\n")
    with open(out / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["group", "index", "seed", *COLUMNS, "unsafe_ticks"])
        for e, m in zip(study.episodes, study.metrics, strict=True):
            writer.writerow([e.group, e.index, e.seed, *(m.get(c) for c in COLUMNS),
                             m["status_ticks"]["unsafe"]])
    written = ["summary.txt", "summary.json", "episodes.csv"]
    if not args.no_figure:
        from clusterspace import viz
        from clusterspace.sim import simulate

        episode, metrics = hardest(study)
        figure = viz.plot_paths(simulate(episode.mission, seed=episode.seed), width=viz.style.PAGE,
                                title=hardest_title(episode, metrics))
        viz.save_figure(figure, out / "hardest.png")
        written.append("hardest.png")
    print(text, end="")
    print(f"wrote {', '.join(written)} to {out}/")
    broken = rows["all"]["region_entries"] or rows["all"]["body_overlaps"]
    return 1 if broken else 0


def add_commands(sub: Any) -> None:
    """Add ``study`` and its subcommands to the ``clusterspace`` parser's subparsers."""
    study = sub.add_parser("study", help="run a randomized study with the batch engine",
                           description="Run a randomized study and write summary.txt, summary.json, "
                                       "episodes.csv and a figure of its hardest case.")
    kinds = study.add_subparsers(dest="study", required=True, metavar="STUDY", parser_class=sub._parser_class)
    safety = kinds.add_parser(
        "safety", help="escorts and moves among static and moving obstacles: is anything hit?",
        description="Draw randomized escorts and moves among static and moving obstacles (four groups: "
                    "escort, escort_moving, move, move_moving; see docs/safety.md), run them with the batch "
                    "engine and count avoidance-region entries, robot-body overlaps, ticks with no safe "
                    "command, failed jobs and stalls. Exits 1 if any region was entered or any two bodies "
                    "overlapped.")
    safety.add_argument("--episodes", type=int, default=1000, metavar="N",
                        help="episodes, split evenly over the four groups (default 1000)")
    safety.add_argument("--seed", type=int, default=1, help="seed of the scenario generator (default 1)")
    safety.add_argument("--filter", choices=("on", "off"), default="on",
                        help="run with the safety filter (default) or without it, for comparison")
    safety.add_argument("--out", metavar="DIR", default="runs/study-safety",
                        help="output directory (default: runs/study-safety/)")
    safety.add_argument("--no-figure", action="store_true", help="skip hardest.png")
    safety.set_defaults(func=_cmd_safety)
