"""Every figure the docs and the README quote comes from the code.

Each test finds the sentence (or table row) that quotes a figure, with ``{}`` where the numbers are, and
compares the numbers printed there with what the code computes now: a printed ``0.015`` must be the
computed value rounded to three decimals, a printed ``9`` to the unit. When the code changes a figure,
the test names the sentence to update; when the sentence changes, the test no longer finds it and says
so. Sentences that state a bound ("within 0.05 m") are checked as bounds.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import math
import re
import runpy
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest
import yaml

import clusterspace as cs
from clusterspace.avoidance import AvoidanceParams, ObstacleField, avoidance_velocities
from clusterspace.cli import main
from clusterspace.io.missions import load_mission, parse_mission
from clusterspace.result import SimResult
from clusterspace.robots import RobotParams

ROOT = Path(__file__).resolve().parents[2]
NUMBER = r"([−-]?\d[\d,]*(?:\.\d+)?)"
#: The paper's tracking figures (Sec. IV-B), x and y in m: constants of the paper, not of the code.
PAPER = {"escort": (0.027, 0.063), "patrol": (0.023, 0.013)}


@functools.cache
def text(doc: str) -> str:
    """A doc's text with every run of whitespace (line breaks too) as one space."""
    return " ".join((ROOT / doc).read_text(encoding="utf-8").split())


def quoted(doc: str, pattern: str) -> list[str]:
    """The numbers printed at the ``{}`` of ``pattern`` in ``doc`` (the pattern must occur once)."""
    regex = re.escape(" ".join(pattern.split())).replace(re.escape("{}"), NUMBER)
    found = re.findall(regex, text(doc))
    assert len(found) == 1, f"{doc}: {len(found)} places say {pattern!r} (the sentence changed?)"
    groups = found[0]
    return [groups] if isinstance(groups, str) else list(groups)


def value(printed: str) -> float:
    return float(printed.replace("−", "-").replace(",", ""))


def says(doc: str, pattern: str, *computed: float) -> None:
    """``doc`` prints each of ``computed`` at the ``{}`` of ``pattern``, rounded to the digits it shows."""
    printed = quoted(doc, pattern)
    assert len(printed) == len(computed), pattern
    for shown, figure in zip(printed, computed, strict=True):
        decimals = len(shown.split(".")[1]) if "." in shown else 0
        assert abs(value(shown) - figure) <= 0.5 * 10**-decimals + 1e-12, (
            f"{doc}: {pattern!r} says {shown}, the code gives {figure:.6g}")


@functools.cache
def run(name: str, seed: int | None = None) -> SimResult:
    return cs.simulate(load_mission(name), seed=seed)


def tracking(result: SimResult) -> tuple[float, float, float, float]:
    m = result.metrics
    return (m["tracking_rmse_x"], m["tracking_rmse_y"], m["measured_tracking_rmse_x"],
            m["measured_tracking_rmse_y"])


def at(result: SimResult, t: float) -> int:
    return int(np.argmin(np.abs(result.t - t)))


def noise_floor(mission: cs.Mission) -> float:
    """The noise per axis of the measured centroid minus the measured target: σ·√(1/n + 1)."""
    return mission.tracker.position_noise * math.sqrt(1 / len(mission.initial_poses) + 1)


# -- README: the results against the paper ------------------------------------------------------------

@pytest.mark.parametrize("name", ["escort", "patrol"])
def test_readme_table_sets_truth_and_measured_beside_the_paper(name: str) -> None:
    says("README.md", f"| `{name}` | {{}} m | {{}} m | {{}} m | {{}} m | {{}} m | {{}} m |",
         *tracking(run(name)), *PAPER[name])


def test_readme_seed_range_noise_floor_and_what_the_paper_implies() -> None:
    patrol_y = [run("patrol", seed).metrics["tracking_rmse_y"] for seed in range(1, 7)]
    says("README.md", "over seeds 1–6 patrol's true y figure ranges from {} m to {} m", min(patrol_y),
         max(patrol_y))
    escort = load_mission("escort")
    says("README.md", "σ·√(1 + 1/n) per axis, {} m for our σ = {} cm", noise_floor(escort),
         100 * escort.tracker.position_noise)
    (robots,) = quoted("README.md", "on the n = {} robots and on the target")
    assert len(escort.initial_poses) == value(robots)
    # The measured figures of the table are the floor, give or take 5 %; the paper's are far below it.
    measured = tracking(run("escort"))[2:] + tracking(run("patrol"))[2:]
    assert all(abs(m / noise_floor(escort) - 1) < 0.05 for m in measured)
    says("README.md", "(ours are {}–{} m; a little below {} m where", min(measured), max(measured),
         noise_floor(escort))
    below = (PAPER["escort"][0], *PAPER["patrol"])
    assert max(below) < noise_floor(escort) / 2
    says("README.md", "Three of the paper's four figures are well below that, {} m to {} m", min(below),
         max(below))
    says("README.md", "(its escort y, {} m, is about our floor)", PAPER["escort"][1])
    assert abs(PAPER["escort"][1] / noise_floor(escort) - 1) < 0.1
    paper_y = PAPER["patrol"][1]
    says("README.md", "(patrol y, {} m, would need σ ≤ {} m", paper_y, paper_y / math.sqrt(1 + 1 / 3))
    says("README.md", "Seed 1, after the {} s transient", escort.metrics.transient)


def test_readme_assumptions_are_the_builtin_missions() -> None:
    escort, patrol = load_mission("escort"), load_mission("patrol")
    target = escort.target
    assert target is not None
    assert patrol.target == target
    (start, end) = target.waypoints
    assert end[1] == start[1]                                     # a straight path
    p, q, beta = escort.mission.shape
    assert p == q
    assert beta == pytest.approx(math.pi / 3)
    says("README.md", "| formation | equilateral triangle, {} m sides | the paper |", p)
    says("README.md", "| target | a straight path, stopping at t = {} s | the paper |", target.end_time)
    says("README.md", "| target path | {} m at {} m/s, leaving at t = {} s | ours |",
         math.dist(start, end), target.speed, target.start_time)
    says("README.md", "| patrol rate | {} °/s | ours |", math.degrees(patrol.mission.rate))
    tracker = escort.tracker
    says("README.md", "| tracker | {} Hz, {} s latency, noise {} m and {} rad (1σ) | ours |", tracker.rate,
         tracker.latency, tracker.position_noise, tracker.heading_noise)
    assert escort.robots.model == "differential_drive"
    says("README.md", "| robots | differential drive, {} m/s and {} rad/s | ours (Pioneer 3-DX: {} m/s) |",
         escort.robots.max_speed, escort.robots.max_turn_rate, RobotParams().max_speed)
    says("README.md", "| transient | {} s | ours", escort.metrics.transient)
    for other in (patrol,):
        assert (other.tracker, other.robots.max_speed, other.metrics) == (tracker, escort.robots.max_speed,
                                                                          escort.metrics)


# -- docs/missions.md: the worked examples ------------------------------------------------------------

def test_missions_escort_example() -> None:
    res = run("escort")
    says("docs/missions.md", "form the triangle in about {} s (`settling_time`", res.metrics["settling_time"])
    says("docs/missions.md", "the true tracking RMSE is about {} m in x and {} m in y; computed from the "
         "measurements (noise σ = {} m) it is about {} m and {} m: about the {} m of noise that this",
         *tracking(res)[:2], res.mission.tracker.position_noise, *tracking(res)[2:], noise_floor(res.mission))
    says("docs/missions.md", "The paper reports {} m and {} m from its tracker", *PAPER["escort"])
    field = res.mission.avoidance.target
    assert field is not None
    says("docs/missions.md", "The closest any robot comes to the target is about {} m, just outside the "
         "detection radius R = {} m", res.metrics["min_target_distance"], field.detection)
    places = np.hypot(*cs.cluster("triangle").inverse([0, 0, 0, 0, 0, 0, *res.mission.mission.shape])
                      .reshape(3, 3)[:, :2].T)
    says("docs/missions.md", "every robot is 2/√3 = {} m from the target once the formation has formed",
         *set(np.round(places, 12)))


def test_missions_patrol_example_and_its_kinematics_block() -> None:
    res = run("patrol")
    says("docs/missions.md", "Tracking RMSE after 40 s is about {} m in x and {} m in y (the paper: {} m and "
         "{} m)", *tracking(res)[:2], *PAPER["patrol"])
    i40, i100 = at(res, 40.0), at(res, 100.0)
    turned = np.unwrap(res.cluster[:, 2])
    says("docs/missions.md", "θc grows by about {}° between t = 40 s and t = 100 s",
         math.degrees(turned[i100] - turned[i40]))
    relative = res.poses[:, 0, :2] - res.cluster[:, :2]
    polar = np.unwrap(np.arctan2(relative[:, 1], relative[:, 0]))
    # "... falls by the same amount"
    assert polar[i100] - polar[i40] == pytest.approx(-(turned[i100] - turned[i40]), abs=0.02)
    block = re.search(r"```python\n(import numpy as np\nimport clusterspace as cs\n\ntri = .*?)```",
                      (ROOT / "docs/missions.md").read_text(), re.S)
    assert block is not None
    printed = io.StringIO()
    with redirect_stdout(printed):
        exec(compile(block.group(1), "docs/missions.md", "exec"), {})
    comment = re.search(r"# (\[.*\])", block.group(1))
    assert comment is not None
    numbers = [float(x) for x in printed.getvalue().strip(" []\n").split()]
    assert [f"{x:.4f}" for x in numbers] == comment.group(1).strip("[]").split()


def test_missions_oriented_escort_example() -> None:
    res = run("oriented_escort")
    target = res.mission.target
    assert target is not None
    corner = target.start_time + math.dist(*target.waypoints[:2]) / target.speed
    says("docs/missions.md", "The target moves east from t = {} s, turns north at (12, 0) at t = {} s and "
         "stops at t = {} s", target.start_time, corner, target.end_time)
    desired = np.degrees(res.desired[:, 2])
    says("docs/missions.md", "at the default `turn_rate` of {} °/s: {}° at t = 155 s, {}° at t = 160 s, "
         "about {}° by t = 170 s", math.degrees(res.mission.mission.turn_rate), desired[at(res, 155.0)],
         desired[at(res, 160.0)], desired[at(res, 170.0)])
    says("docs/missions.md", "After the stop it holds the last value, about {}° in this run", desired[-1])
    says("docs/missions.md", "Tracking RMSE after 40 s is about {} m in x and {} m in y; the closest "
         "approach to the target is about {} m", *tracking(res)[:2], res.metrics["min_target_distance"])


def test_missions_entrapment_example() -> None:
    res = run("entrapment")
    spec = res.mission.mission
    says("docs/missions.md", "The robots surround the target with 4 m sides ({} m from the target)",
         spec.shape[0] / math.sqrt(3))
    says("docs/missions.md", "shrink linearly from 4 m to 2 m ({} m at 65 s, {} m at 80 s)",
         res.desired[at(res, 65.0), 6], res.desired[at(res, 80.0), 6])
    assert spec.final_shape is not None
    says("docs/missions.md", "and stay at 2 m ({} m from the target) afterwards",
         spec.final_shape[0] / math.sqrt(3))
    bound = value(quoted("docs/missions.md", "the true p follows within {} m")[0])
    after = res.t >= spec.contract_start
    assert np.abs(res.desired[after, 6] - res.cluster[after, 6]).max() <= bound
    says("docs/missions.md", "Tracking RMSE after 40 s is about {} m in x and {} m in y. ### `move`",
         *tracking(res)[:2])


def test_missions_move_examples() -> None:
    res = run("move")
    goal = np.array(res.mission.mission.goal[:2])
    arrived = np.flatnonzero(np.all(np.isclose(res.desired[:, :2], goal), axis=1))[0]
    says("docs/missions.md", "reaches the goal (6, 0) at t = {} s", res.t[arrived])
    off = np.abs(cs.wrap(res.cluster[:, 2] - math.pi / 2))
    within = np.flatnonzero(off < 0.01)[0]
    outside = np.flatnonzero(off >= 0.03)[-1]
    says("docs/missions.md", "θc first comes within 0.01 rad of 90° at t = {} s and stays within 0.03 rad "
         "({}°) of it from t = {} s on", res.t[within], math.degrees(0.03), res.t[outside + 1])
    says("docs/missions.md", "`final_position_error` is about {} m", res.metrics["final_position_error"])
    step = res.mission.replace(mission=dataclasses.replace(res.mission.mission, speed=None))
    stepped = cs.simulate(step)
    near = np.hypot(*(stepped.cluster[:, :2] - goal).T) < 0.1
    says("docs/missions.md", "its centroid within 0.1 m of the goal after about {} s",
         stepped.t[np.argmax(near)])
    block = re.search(r"```yaml\n(name: move_waypoints\n.*?)```", (ROOT / "docs/missions.md").read_text(),
                      re.S)
    assert block is not None
    waypoints = cs.simulate(parse_mission(block.group(1), source="docs/missions.md"))
    spec = waypoints.mission.mission
    passed = [waypoints.t[np.argmin(np.hypot(*(waypoints.desired[:, :2] - np.array(p)).T))]
              for p in (*spec.waypoints, spec.goal[:2])]
    says("docs/missions.md", "passing the waypoints at t = {} s and {} s and reaching the goal at t = {} s",
         *passed)


def _leader_file(tmp_path: Path) -> Path:
    path = tmp_path / "leader.yaml"
    path.write_text((ROOT / "src/clusterspace/data/missions/escort.yaml").read_text()
                    .replace("cluster: triangle", "cluster: triangle_leader"))
    return path


def _ring_file(tmp_path: Path) -> Path:
    """patrol_hexagon with 24 robots on a 7 m circle (docs/missions.md's feasibility warning)."""
    data = yaml.safe_load((ROOT / "src/clusterspace/data/missions/patrol_hexagon.yaml").read_text())
    n, radius = 24, 7.0
    data["name"], data["cluster"] = "ring24", {"name": "polygon", "n": n}
    data["mission"]["shape"] = {"r1": radius, **{f"{key}{i + 1}": value for i in range(1, n - 1)
                                                 for key, value in (("r", radius), ("a", f"{15 * i}deg"))}}
    angles = [math.radians(15 * i) for i in range(n)]
    data["robots"]["initial_poses"] = [[8 * math.cos(a), 8 * math.sin(a), 0.0] for a in angles]
    path = tmp_path / "ring24.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _block_after(doc: str, marker: str) -> list[str]:
    """The lines of the first ```text block after ``marker`` in ``doc``."""
    source = (ROOT / doc).read_text()
    block = re.search(r"```text\n(.*?)```", source[source.index(marker):], re.S)
    assert block is not None, marker
    return block.group(1).splitlines()


def test_missions_shows_what_validate_and_run_print(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    _leader_file(tmp_path)
    shown = _block_after("docs/missions.md", "**Warnings.**")
    assert main(shown[0].removeprefix("$ clusterspace ").split()) == 0
    assert capsys.readouterr().out.splitlines() == shown[1:]
    _ring_file(tmp_path)
    shown = _block_after("docs/missions.md", "24 robots on a 7 m circle")
    assert main(shown[0].removeprefix("$ clusterspace ").split()) == 0
    assert capsys.readouterr().out.splitlines() == shown[1:]
    summary = _block_after("docs/missions.md", "each tracking figure named for what it compares")
    assert main(["run", "escort", "--no-plots", "--out", str(tmp_path / "escort")]) == 0
    assert capsys.readouterr().out.splitlines()[:len(summary)] == summary


# -- docs/avoidance.md ---------------------------------------------------------------------------------

def _push(field: ObstacleField, gain: float, d: float) -> float:
    """The uncapped avoidance speed (m/s) at eq. 27 distance ``d`` of a circular field."""
    return float(np.hypot(*avoidance_velocities(np.array([[d, 0.0]]), (0.0, 0.0), field, (gain, gain),
                                                1e12)[0]))


def _where(field: ObstacleField, gain: float, speed: float) -> float:
    """The distance at which the push reaches ``speed`` (it falls from r to R): bisection."""
    low, high = field.avoidance * (1 + 1e-9), field.detection
    for _ in range(100):
        middle = (low + high) / 2
        low, high = (middle, high) if _push(field, gain, middle) > speed else (low, middle)
    return low


def test_avoidance_choosing_the_parameters() -> None:
    doc = "docs/avoidance.md"
    R, r, k = (value(x) for x in quoted(doc, "The field is steep: with R = {} m, r = {} m and k = {} m²/s"))
    field = ObstacleField(detection=R, avoidance=r)
    cap = load_mission("obstacle").robots.max_speed
    says(doc, "the push is {} m/s at d = {} m, reaches the {} m/s cap of the built-in missions at d = {} m, "
         "and would be {} m/s at d = {} m without the cap", 0.02, _where(field, k, 0.02), cap,
         _where(field, k, cap), _push(field, k, 1.25), 1.25)
    radius = RobotParams().radius
    says(doc, "the robot's radius (`robots.radius`, {} m for a Pioneer 3-DX)", radius)
    says(doc, "r ≥ obstacle radius + {} m", radius)
    a = RobotParams().max_acceleration
    says(doc, "it needs about v²/(2a) ({} m at {} m/s and {} m/s²)", 0.25**2 / (2 * a), 0.25, a)
    says(doc, "the robots of a 2 m triangle sit {} m from its centroid, outside the target's R = {} m",
         2 / math.sqrt(3), AvoidanceParams().target.detection)


@pytest.mark.parametrize("name", ["obstacle", "obstacle_split"])
def test_avoidance_results_table(name: str) -> None:
    m = run(name).metrics
    says("docs/avoidance.md", f"| `{name}` | {{}} m | {{}} m | {{}} s | {{}} s |", m["final_position_error"],
         m["obstacle_clearance"][0], m["deformed_time"], m["recovery_time"])


def _sides(mission: cs.Mission, seed: int) -> str:
    """On which side each robot passes the obstacle at the origin: L (north) or R, where it crosses x = 0."""
    poses = cs.simulate(mission, seed=seed).poses
    return "".join("L" if poses[np.argmin(np.abs(poses[:, i, 0])), i, 1] > 0 else "R"
                   for i in range(poses.shape[1]))


def _split(xi: float, offset: float) -> cs.Mission:
    """obstacle_split with the obstacle's ξ and robot 1's path ``offset`` m north of where it runs."""
    base = load_mission("obstacle_split")
    obstacle = base.obstacles[0]
    obstacle = dataclasses.replace(obstacle, field=dataclasses.replace(obstacle.field, xi=xi))
    goal = base.mission.goal
    return base.replace(obstacles=(obstacle,),
                        initial_poses=tuple((x, y + offset, a) for x, y, a in base.initial_poses),
                        mission=dataclasses.replace(base.mission, goal=(goal[0], goal[1] + offset, goal[2])))


def test_avoidance_what_splits_the_formation_in_obstacle_split() -> None:
    doc = "docs/avoidance.md"
    base = load_mission("obstacle_split")
    (offset,) = (value(x) for x in quoted(doc, "robot 1 is headed {} m to the right of (south of) the "
                                               "obstacle's centre"))
    assert base.initial_poses[0][1] == base.mission.goal[1] == -offset   # its path: y = -0.1
    assert base.obstacles[0].position == (0.0, 0.0)
    seeds = range(1, 6)
    count, first, last, xi, everyone = quoted(
        doc, "The split is the same\non {} of seeds {}–{} with ξ = {} (on the other robot 1 goes left too) "
             "and on all {} with a circular field")
    assert [first, last, xi, everyone] == ["1", "5", f"{base.obstacles[0].field.xi:g}", "5"]
    sides = [_sides(base, s) for s in seeds]
    assert sides.count("RLR") == int(count)                             # robot 2 left, robots 1 and 3 right
    assert set(sides) - {"RLR"} <= {"LLR"}
    assert {_sides(_split(1.0, 0.0), s) for s in seeds} == {"RLR"}       # the ellipse does not decide it
    through = {_sides(_split(base.obstacles[0].field.xi, offset), s)[0] for s in seeds}
    assert through == {"L", "R"}                                        # through the centre: the noise
    assert {_sides(_split(base.obstacles[0].field.xi, 2 * offset), s)[0] for s in seeds} == {"L"}


# -- docs/batch.md ------------------------------------------------------------------------------------

def _monte_carlo() -> list[dict[str, str]]:
    with (ROOT / "docs/figures/monte_carlo.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_batch_table_is_the_committed_study() -> None:
    rows = {(float(r["position_noise"]), float(r["latency"])): r for r in _monte_carlo()}
    for noise in (0.01, 0.05, 0.10, 0.20):
        says("docs/batch.md", f"| {noise:.2f} | {{}} | {{}} | {{}} | {{}} |",
             *(float(rows[noise, latency]["tracking_rmse_mean"]) for latency in (0.0, 0.1, 0.3, 0.5)))
    says("docs/batch.md", "at 0.05 m noise the error is {} m", float(rows[0.05, 0.0]["tracking_rmse_mean"]))
    says("docs/batch.md", "The closest any of the {} episodes came to the target was {} m (avoidance radius "
         "{} m)", sum(int(r["episodes"]) for r in rows.values()),
         min(float(r["min_target_distance_min"]) for r in rows.values()), AvoidanceParams().target.avoidance)
    example = runpy.run_path(str(ROOT / "examples/monte_carlo.py"))
    points = len(example["NOISE"]) * len(example["LATENCY"])
    says("docs/batch.md", "200 seeds per point ({} episodes)", points * 200)
    assert len(rows) == points


def test_batch_study_is_what_the_code_gives_now() -> None:
    """A grid point of the committed study, run again: the CSV (so the table and the figure) is current.
    When the engine changes these figures, run ``examples/monte_carlo.py docs/figures`` again."""
    row = next(r for r in _monte_carlo() if (r["position_noise"], r["latency"]) == ("0.05", "0.1"))
    batch = cs.simulate_batch(load_mission("escort"), int(row["episodes"]),
                              vary={"tracker.position_noise": [0.05], "tracker.latency": [0.1]})
    rmse = batch.table()["tracking_rmse"]
    assert f"{np.mean(rmse):.5f}" == row["tracking_rmse_mean"]
    assert f"{np.percentile(rmse, 95):.5f}" == row["tracking_rmse_p95"]
    assert f"{np.min(batch.table()['min_target_distance']):.4f}" == row["min_target_distance_min"]


def test_batch_shows_what_a_sweep_prints(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    shown = _block_after("docs/batch.md", "with the 5–95 % band of the seeds")
    assert main(shown[0].removeprefix("$ clusterspace ").split()) == 0
    printed = capsys.readouterr().out.splitlines()
    assert re.sub(r"in \d+\.\d s", "", printed[0]) == re.sub(r"in \d+\.\d s", "", shown[1])   # not the time
    assert printed[1:] == shown[2:]


def test_batch_shows_what_a_sweep_of_a_flag_prints(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """The safety filter on and off: the table docs/batch.md shows, and the figure it shows is that
    command's sweep.png (its size; regenerate it with the command and the copy the caption gives)."""
    from PIL import Image

    monkeypatch.chdir(tmp_path)
    shown = _block_after("docs/batch.md", "One command compares")
    assert main(shown[0].removeprefix("$ clusterspace ").split()) == 0
    printed = capsys.readouterr().out.splitlines()
    assert re.sub(r"in \d+\.\d s", "", printed[0]) == re.sub(r"in \d+\.\d s", "", shown[1])
    assert printed[1:] == shown[2:]
    caption = ("`runs/filter/sweep.png` of the command above (copied to "
               "`docs/figures/sweep_safety_filter.png`)")
    assert caption in text("docs/batch.md")
    with Image.open(tmp_path / "runs/filter/sweep.png") as made, \
            Image.open(ROOT / "docs/figures/sweep_safety_filter.png") as committed:
        assert made.size == committed.size


def test_batch_shows_what_a_bad_vary_says(capsys: pytest.CaptureFixture[str]) -> None:
    shown = _block_after("docs/batch.md", "a mission file's words; a bad")
    for item, line in zip(["safety.enabled=maybe", "robots.model=holonomc", "name=a"], shown, strict=True):
        assert main(["batch", "escort", "--seeds", "1", "--vary", item]) == 2
        assert capsys.readouterr().err == line + "\n"


def test_every_builtin_mission_file_parses_as_yaml_with_its_description() -> None:
    """The descriptions `clusterspace list` prints say what the missions do (obstacle_split: the offset)."""
    split = yaml.safe_load((ROOT / "src/clusterspace/data/missions/obstacle_split.yaml").read_text())
    assert "0.1 m left of robot 1's path" in split["description"]
    assert split["robots"]["initial_poses"][0][1] == -0.1
