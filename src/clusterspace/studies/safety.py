"""The safety study: randomized escorts and moves among static and moving obstacles, run with the batch
engine, counted for what a team running real robots must know — region entries, body overlaps, ticks with
no safe command, failed jobs — and the tracking where no obstacle is near.

Four groups of episodes, drawn by one seeded generator (:func:`scenarios`):

- ``escort``: the built-in escort with 2 static obstacles beside the target's path (1–3 m either side of it,
  4–15 m along it);
- ``escort_moving``: the same with 3 obstacles, each moving with probability one half at 0.02–0.15 m/s in a
  random direction;
- ``move``: the built-in ``obstacle`` move with 3 static obstacles in the way (within 1.5 m of the straight
  line from the start to the goal, 3–10 m along it from the start);
- ``move_moving``: the same with 2 obstacles, half of them moving.

Every obstacle has the field of the built-in ``obstacle`` mission (R = 1.5 m, r = 0.5 m); centres are at
least 3 m apart and clear of the robots' start and of the goal; every robot's start position is moved by up
to 0.4 m. Every scenario runs with the default reshaping (``reshape``; the built-in ``obstacle`` switches it
off to reproduce the paper's Fig. 3). An escort fails when its tracking RMSE exceeds 0.3 m, a move when it
ends more than 0.2 m from its goal.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clusterspace.avoidance import ObstacleField
from clusterspace.missions import Mission, Obstacle
from clusterspace.reshape import ReshapeParams

__all__ = ["GROUPS", "Episode", "clearance", "hardest", "hardest_title", "run_study", "scenarios",
           "summarise", "without_filter", "worst"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]

#: The groups of the study: (name, built-in mission, obstacles, moving fraction, failure threshold (m)).
GROUPS: tuple[tuple[str, str, int, float, float], ...] = (
    ("escort", "escort", 2, 0.0, 0.3),
    ("escort_moving", "escort", 3, 0.5, 0.3),
    ("move", "obstacle", 3, 0.0, 0.2),
    ("move_moving", "obstacle", 2, 0.5, 0.2),
)
FIELD = ObstacleField(detection=1.5, avoidance=0.5)
SEPARATION = 3.0          # m between obstacle centres
JITTER = 0.4              # m, the largest start offset of a robot
SPEEDS = (0.02, 0.15)     # m/s, of a moving obstacle
CLEAR = 2.5               # m between an obstacle centre and every robot's start (and a move's goal)


@dataclasses.dataclass(frozen=True)
class Episode:
    """One scenario of the study."""

    group: str
    index: int               # within its group
    seed: int                # the simulation's seed
    mission: Mission


def _place(rng: np.random.Generator, count: int, draw: Callable[[], tuple[float, float]],
           keep_clear: Array) -> list[tuple[float, float]]:
    """``count`` centres from ``draw``, at least :data:`SEPARATION` apart and :data:`CLEAR` from every point
    of ``keep_clear (m, 2)`` (rejection sampling)."""
    for _ in range(1_000):  # a fresh set each time: a greedy set may leave no room for the last centre
        centres: list[tuple[float, float]] = []
        for _ in range(100 * count):
            c = draw()
            if (all(math.dist(c, o) >= SEPARATION for o in centres)
                    and np.all(np.hypot(*(keep_clear - np.asarray(c)).T) >= CLEAR)):
                centres.append(c)
                if len(centres) == count:
                    return centres
    raise RuntimeError("could not place the obstacles of a study scenario")  # pragma: no cover


def group_mission(group: str, base: Mission, rng: np.random.Generator) -> Mission:
    """One random scenario of ``group`` from its built-in ``base`` mission."""
    _, _, count, moving, _ = next(g for g in GROUPS if g[0] == group)
    poses = np.array(base.initial_poses, dtype=np.float64)
    radius = JITTER * np.sqrt(rng.uniform(size=len(poses)))
    angle = rng.uniform(0.0, 2.0 * math.pi, len(poses))
    poses[:, 0] += radius * np.cos(angle)
    poses[:, 1] += radius * np.sin(angle)
    if base.mission.goal is not None:
        start = poses[:, :2].mean(axis=0)
        goal = np.asarray(base.mission.goal[:2])
        along = (goal - start) / np.linalg.norm(goal - start)
        across = np.array([-along[1], along[0]])

        def draw() -> tuple[float, float]:
            c = start + rng.uniform(3.0, 10.0) * along + rng.uniform(-1.5, 1.5) * across
            return float(c[0]), float(c[1])
        keep = np.vstack([poses[:, :2], goal[None]])
    else:
        assert base.target is not None
        a, b = (np.asarray(w, dtype=np.float64) for w in base.target.waypoints[:2])
        along = (b - a) / np.linalg.norm(b - a)
        across = np.array([-along[1], along[0]])

        def draw() -> tuple[float, float]:
            side = rng.choice((-1.0, 1.0)) * rng.uniform(1.0, 3.0)
            c = a + rng.uniform(4.0, 15.0) * along + side * across
            return float(c[0]), float(c[1])
        keep = poses[:, :2]
    obstacles = []
    for centre in _place(rng, count, draw, keep):
        velocity = (0.0, 0.0)
        if rng.uniform() < moving:
            speed, heading = rng.uniform(*SPEEDS), rng.uniform(0.0, 2.0 * math.pi)
            velocity = (float(speed * math.cos(heading)), float(speed * math.sin(heading)))
        obstacles.append(Obstacle(field=FIELD, position=centre, velocity=velocity))
    return base.replace(name=group, obstacles=tuple(obstacles), reshape=ReshapeParams(),
                        initial_poses=tuple(tuple(float(v) for v in p) for p in poses))


def scenarios(episodes: int, seed: int = 1) -> list[Episode]:
    """``episodes`` scenarios, split evenly over :data:`GROUPS` (the first groups get the remainder), drawn
    from ``seed``."""
    from clusterspace.io.missions import load_mission

    rng = np.random.default_rng(seed)
    out = []
    for g, (group, builtin, *_rest) in enumerate(GROUPS):
        base = load_mission(builtin)
        share = episodes // len(GROUPS) + (1 if g < episodes % len(GROUPS) else 0)
        for i in range(share):
            out.append(Episode(group, i, int(rng.integers(1, 2**31)), group_mission(group, base, rng)))
    return out


@dataclasses.dataclass(frozen=True)
class Study:
    """The study's episodes and their metrics (the keys of ``metrics.json``), in the same order."""

    episodes: list[Episode]
    metrics: list[dict[str, Any]]


def without_filter(mission: Mission) -> Mission:
    """``mission`` with the safety filter off: the paper's field alone (the study's comparison)."""
    return mission.replace(safety=dataclasses.replace(mission.safety, enabled=False))


def run_study(episodes: int, seed: int = 1, *, change: Callable[[Mission], Mission] | None = None,
              progress: Progress | None = None) -> Study:
    """Draw :func:`scenarios` and run each group as one batch (metrics only); ``change`` edits every
    scenario's mission first (e.g. to switch the safety filter off)."""
    from clusterspace.sim import episode_metrics

    drawn = scenarios(episodes, seed)
    if change is not None:
        drawn = [dataclasses.replace(e, mission=change(e.mission)) for e in drawn]
    metrics: list[dict[str, Any]] = []
    done = 0
    for group, *_rest in GROUPS:
        members = [e for e in drawn if e.group == group]
        if not members:
            continue

        def step(finished: int, total: int, offset: int = done, size: int = len(members)) -> None:
            if progress is not None:
                progress(offset + round(size * finished / max(total, 1)), len(drawn))
        metrics += episode_metrics([e.mission for e in members], [e.seed for e in members], progress=step)
        done += len(members)
    return Study(drawn, metrics)


def _failed(group: str, m: dict[str, Any]) -> bool:
    threshold = next(g[4] for g in GROUPS if g[0] == group)
    figure = m["tracking_rmse"] if group.startswith("escort") else m["final_position_error"]
    return figure is None or not figure <= threshold


def summarise(study: Study) -> dict[str, Any]:
    """Per group and in total: episodes, region entries, body overlaps (robot centres closer than
    ``2·robots.radius``), episodes with unsafe ticks and their count, failed jobs, stalls, the smallest
    clearances, and the median tracking RMSE of the escorts."""
    rows: dict[str, dict[str, Any]] = {}
    for group in [*[g[0] for g in GROUPS], "all"]:
        pairs = [(e, m) for e, m in zip(study.episodes, study.metrics, strict=True)
                 if group in ("all", e.group)]
        if not pairs:
            continue
        clearances = [c for c in (clearance(e, m) for e, m in pairs) if math.isfinite(c)]
        gaps = [m["min_robot_separation"] - 2.0 * e.mission.robots.radius for e, m in pairs
                if m["min_robot_separation"] is not None]
        tracking = [m["tracking_rmse"] for e, m in pairs if e.group.startswith("escort")
                    and m["tracking_rmse"] is not None]
        rows[group] = {
            "episodes": len(pairs),
            "region_entries": sum(bool(m["entered_avoidance_region"]) for _, m in pairs),
            "body_overlaps": sum(g < 0 for g in gaps),
            "unsafe_episodes": sum(m["status_ticks"]["unsafe"] > 0 for _, m in pairs),
            "unsafe_ticks": sum(m["status_ticks"]["unsafe"] for _, m in pairs),
            "failed": sum(_failed(e.group, m) for e, m in pairs),
            "stalled_episodes": sum(m["stalled_time"] > 0 for _, m in pairs),
            "min_clearance": min(clearances) if clearances else None,
            "min_body_gap": min(gaps) if gaps else None,
            "median_tracking_rmse": float(np.median(tracking)) if tracking else None,
        }
    return rows


def worst(study: Study, key: Callable[[Episode, dict[str, Any]], float], count: int = 5
          ) -> Sequence[tuple[Episode, dict[str, Any]]]:
    """The ``count`` episodes with the smallest ``key``."""
    pairs = list(zip(study.episodes, study.metrics, strict=True))
    return sorted(pairs, key=lambda p: key(*p))[:count]


def clearance(episode: Episode, metrics: dict[str, Any]) -> float:
    """The smallest clearance (m) of an episode's robots to any obstacle's or the target's avoidance region
    (``obstacle_clearance``, ``target_clearance``); infinite without regions."""
    values = [c for c in [*metrics["obstacle_clearance"], metrics["target_clearance"]] if c is not None]
    return min(values, default=math.inf)


def hardest(study: Study) -> tuple[Episode, dict[str, Any]]:
    """The episode that came closest to an avoidance region (:func:`clearance`), with its metrics: the
    study's ``hardest.png``."""
    return worst(study, clearance, 1)[0]


def hardest_title(episode: Episode, metrics: dict[str, Any]) -> str:
    """The title of the hardest episode's figure: which episode it is and its figures of merit,
    ``"escort_moving episode 412, seed 1234"`` and ``"min. clearance 0.059 m, min. body gap 0.213 m"`` on two
    lines (the episode is its group's, as in ``episodes.csv``)."""
    gap = metrics.get("min_body_gap")
    merit = f"min. clearance {clearance(episode, metrics):.3f} m" + (
        f", min. body gap {gap:.3f} m" if gap is not None else "")
    return f"{episode.group} episode {episode.index}, seed {episode.seed}\n{merit}"
