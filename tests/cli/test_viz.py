"""Figures and animation of a synthetic run: what is drawn, in which units, and the files written."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Ellipse, Patch
from numpy.typing import NDArray
from PIL import Image

from clusterspace import cluster, viz
from clusterspace.angles import wrap
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.missions import MetricsParams, Mission, MissionSpec, Obstacle, WaypointPath
from clusterspace.result import SimResult
from clusterspace.robots import RobotParams
from clusterspace.status import STATUS_NAMES
from clusterspace.viz.animation import Frames
from clusterspace.viz.style import ROBOT_COLORS, robot_color

SHAPE = (2.0, 2.0, math.pi / 3)   # p, q (m), β (rad)
RATE = 0.1                        # rad/s: the patrol's θc rate
DT = 0.1                          # s
DURATION = 50.0                   # s
HELD = slice(100, 110)            # ticks marked "held"
STALE = 300                       # a tick marked "stale"
LAG = 0.05                        # rad: θc lags behind, so it wraps a few ticks before the desired θc
RADIUS = 0.2                      # m: robots.radius of the synthetic runs (not the default 0.26)
TARGET_FIELD = ObstacleField(detection=1.0, avoidance=0.15)   # r below RADIUS: the star must shrink to it
STATIC = Obstacle(field=ObstacleField(detection=0.8, avoidance=0.3), position=(2.0, 3.0))
MOVING = Obstacle(field=ObstacleField(detection=0.6, avoidance=0.25, xi=1.5),
                  path=WaypointPath(((6.0, 0.0), (6.0, 4.0)), speed=0.1))


def _result(*, with_target: bool = True) -> SimResult:
    """Three robots patrolling around a target that moves along +x (or a move mission without target)."""
    definition = cluster("triangle")
    t = np.arange(0.0, DURATION, DT)
    path = WaypointPath(((0.0, 0.0), (10.0, 0.0)), speed=0.2)
    centre = path.state(t)[0] if with_target else np.stack([0.1 * t, 0.05 * t], axis=-1)
    desired = np.zeros((len(t), 9))
    desired[:, :2] = centre
    desired[:, 2] = wrap(RATE * t)
    desired[:, 6:] = SHAPE
    offset = np.array([0.5, -0.3, 0.4, 0.0, 0.0, 0.0, 0.3, -0.2, 0.1]) * np.exp(-t / 5.0)[:, None]
    offset[:, 2] += LAG
    robots = definition.inverse(desired + offset)
    status = np.zeros(len(t), dtype=np.int8)
    status[HELD] = STATUS_NAMES.index("held")
    status[STALE] = STATUS_NAMES.index("stale")
    if with_target:
        spec = MissionSpec(type="patrol", shape=SHAPE, rate=RATE)
        target: WaypointPath | None = path
    else:
        spec = MissionSpec(type="move", shape=SHAPE, goal=(5.0, 2.5, 0.0))
        target = None
    initial = tuple((float(x), float(y), float(a)) for x, y, a in robots[0].reshape(3, 3))
    obstacles = () if with_target else (STATIC, MOVING)
    mission = Mission(name="synthetic patrol" if with_target else "synthetic move", cluster="triangle",
                      initial_poses=initial, robots=RobotParams(radius=RADIUS),
                      mission=spec, duration=DURATION, target=target, obstacles=obstacles,
                      avoidance=AvoidanceParams(target=TARGET_FIELD),
                      metrics=MetricsParams(transient=10.0))
    target_xy = centre if with_target else np.full((len(t), 2), np.nan)
    tracks = np.stack([o.state(t)[0] for o in obstacles], axis=1) if obstacles else np.zeros((len(t), 0, 2))
    return SimResult(
        mission=mission, definition=definition, t=t, robots=robots, target=target_xy,
        cluster=definition.forward(robots), desired=desired, desired_velocity=np.zeros_like(desired),
        measured_robots=robots.copy(), measured_target=target_xy.copy(),
        target_estimate=np.concatenate([target_xy, np.zeros_like(target_xy)], axis=1),
        commands=np.zeros((len(t), 3, 3)), status=status, condition=np.ones(len(t)), metrics={},
        obstacles=tracks, measured_obstacles=tracks.copy(),
        stalled=np.zeros((len(t), 3), dtype=bool), reshaped=np.zeros(len(t), dtype=bool),
        safety_change=np.zeros(len(t)),
    )


@pytest.fixture(scope="module")
def result() -> SimResult:
    return _result()


@pytest.fixture(scope="module")
def move_result() -> SimResult:
    return _result(with_target=False)


def _lines(ax: Axes, gid: str) -> list[Line2D]:
    return [line for line in ax.lines if line.get_gid() == gid]


def _patches(ax: Axes, gid: str) -> list[Patch]:
    return [patch for patch in ax.patches if patch.get_gid() == gid]


def _texts(ax: Axes, gid: str) -> list[str]:
    return [text.get_text() for text in ax.texts if text.get_gid() == gid]


def test_save_figures_writes_two_pngs(result: SimResult, tmp_path: Path) -> None:
    paths = viz.save_figures(result, tmp_path / "figures")
    assert [p.name for p in paths] == ["paths.png", "errors.png"]
    for path in paths:
        assert path.stat().st_size > 0
        image = mpimg.imread(path)
        assert image.ndim == 3
        assert image.shape[2] == 4          # RGBA
        assert min(image.shape[:2]) > 300   # 200 dpi figures, several inches
    with Image.open(paths[0]) as png:      # one column of a paper wide, at 200 dpi
        assert png.size[0] == round(viz.style.COLUMN * viz.DPI)


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_save_figures_as_vector_graphics(result: SimResult, tmp_path: Path, fmt: str) -> None:
    paths = viz.save_figures(result, tmp_path, format=fmt)
    assert [p.name for p in paths] == [f"paths.{fmt}", f"errors.{fmt}"]
    head = paths[0].read_bytes()[:200]
    assert head.startswith(b"%PDF") if fmt == "pdf" else b"<svg" in paths[0].read_bytes()[:2000]
    if fmt == "svg":   # text stays text, not paths: editable and searchable
        assert "<text" in paths[0].read_text()
    assert paths[0].read_bytes() == viz.save_figures(result, tmp_path / "again", format=fmt)[0].read_bytes()
    with pytest.raises(ValueError, match="format"):
        viz.save_figures(result, tmp_path, format="jpg")


def _star_radius(patch: Patch) -> float:
    """How far the vertices of a star or cross reach from its centre (m)."""
    xy = np.unique(patch.get_xy(), axis=0)   # type: ignore[attr-defined]   # a closed polygon repeats one
    return float(np.max(np.hypot(*(xy - xy.mean(axis=0)).T)))


def test_plot_paths_draws_trails_formations_and_target(result: SimResult) -> None:
    fig = viz.plot_paths(result)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    trails = _lines(ax, "robot-trail")
    assert len(trails) == 3
    assert [to_rgba(line.get_color()) for line in trails] == [to_rgba(c) for c in
                                                              ("tab:red", "tab:green", "tab:blue")]
    np.testing.assert_array_equal(trails[1].get_xydata(), result.poses[:, 1, :2])
    assert len(_lines(ax, "target-trail")) == 1
    formations = _patches(ax, "formation")
    assert len(formations) == 6                                   # the default instants
    np.testing.assert_allclose(formations[0].get_xy()[:3], result.poses[0, :, :2])   # first tick
    np.testing.assert_allclose(formations[-1].get_xy()[:3], result.poses[-1, :, :2])  # last tick
    robots = _patches(ax, "robot")
    assert len(robots) == 6 * 3
    assert all(isinstance(c, Circle) and c.get_radius() == RADIUS for c in robots)   # to scale
    assert len(_texts(ax, "time-label")) == 6
    assert _texts(ax, "time-label")[0] == "t = 0 s"
    stars = _patches(ax, "target-marker")
    assert len(stars) == 6
    np.testing.assert_allclose([np.unique(p.get_xy(), axis=0).mean(axis=0)   # type: ignore[attr-defined]
                                for p in stars], result.target[viz.paths.instant_indices(result)], atol=1e-9)
    # The star is no larger than the avoidance region it sits in (r = 0.15 m, the robots 0.2 m).
    assert all(_star_radius(p) == pytest.approx(TARGET_FIELD.avoidance) for p in stars)
    assert len(_patches(ax, "detection")) == len(_patches(ax, "avoidance")) == 6
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "x (m)"
    assert ax.get_ylabel() == "y (m)"
    assert ax.get_title() == "synthetic patrol"          # the name says the type: not repeated
    labels = [text.get_text() for text in fig.legends[0].get_texts()]
    assert labels == ["robot 1", "robot 2", "robot 3", "formation", "target path", "target",
                      "target detection region, R = 1 m", "target avoidance region, r = 0.15 m"]


def test_plot_paths_at_given_instants(result: SimResult) -> None:
    ax = viz.plot_paths(result, instants=[0.0, 20.0, 40.0]).axes[0]
    assert len(_patches(ax, "formation")) == 3
    assert _texts(ax, "time-label") == ["t = 0 s", "t = 20 s", "t = 40 s"]
    stars = _patches(ax, "target-marker")
    np.testing.assert_allclose([np.unique(p.get_xy(), axis=0)[:, 0].mean()   # type: ignore[attr-defined]
                                for p in stars], [0.0, 4.0, 8.0], atol=1e-9)


def test_plot_paths_rejects_instants_outside_the_run(result: SimResult) -> None:
    with pytest.raises(ValueError, match="outside the run"):
        viz.plot_paths(result, instants=[80.0])


def test_plot_paths_into_given_axes(result: SimResult) -> None:
    fig = Figure()
    ax = fig.add_subplot()
    assert viz.plot_paths(result, ax=ax) is fig
    assert ax.get_legend() is not None


def test_plot_paths_of_a_move_mission_with_obstacles(move_result: SimResult) -> None:
    """No target; the goal formation and the desired centroid path, as in the paper's Figs. 3-4; every
    obstacle's regions labelled with their radii; a moving one as its track, with its body and time at its
    closest approach to a robot (with its regions there) and at its start and end."""
    fig = viz.plot_paths(move_result)
    ax = fig.axes[0]
    instants = len(viz.paths.instant_indices(move_result))
    assert len(_lines(ax, "robot-trail")) == 3
    assert len(_patches(ax, "formation")) == instants
    assert not _lines(ax, "target-trail")
    assert not _patches(ax, "target-marker")
    (desired,) = _lines(ax, "desired-path")
    np.testing.assert_array_equal(desired.get_xydata(), move_result.desired[:, :2])
    (goal,) = _patches(ax, "goal-formation")
    np.testing.assert_allclose(goal.get_xy()[:3],
                               move_result.definition.inverse(move_result.desired[-1]).reshape(3, 3)[:, :2])
    assert all(c.get_radius() == RADIUS for c in _patches(ax, "goal-robot"))
    crosses = _patches(ax, "obstacle-marker")
    track = move_result.obstacles[:, 1]
    gaps = np.hypot(*(move_result.poses[:, :, :2] - track[:, None, :]).transpose(2, 0, 1)).min(axis=1)
    stations = viz.scene.obstacle_stations(move_result, 1)
    # Closest at the end of its 4 m (the robots head for it): the end is that station; the start is clear.
    assert stations == [int(np.argmin(gaps)), 0]
    assert stations[0] >= len(track) - 2
    assert len(crosses) == 1 + len(stations)   # the static obstacle once, the moving one at its stations
    centres = [np.unique(p.get_xy(), axis=0).mean(axis=0) for p in crosses]   # type: ignore[attr-defined]
    np.testing.assert_allclose(centres, [STATIC.position, *track[stations]], atol=1e-9)
    regions = [e.get_center() for e in _patches(ax, "detection")]   # type: ignore[attr-defined]
    np.testing.assert_allclose(regions, [STATIC.position, track[stations[0]]])   # the moving one's: closest
    (line,) = _lines(ax, "obstacle-track")
    np.testing.assert_array_equal(line.get_xydata(), track)
    assert _texts(ax, "obstacle-time-label") == [viz.style.time_label(move_result.t[k]) for k in stations]
    assert _star_radius(crosses[0]) == pytest.approx(RADIUS)   # a body of the robots' size ...
    assert _star_radius(crosses[1]) == pytest.approx(RADIUS)   # ... inside r = 0.25·min(ν, ξ)
    labels = [text.get_text() for text in fig.legends[0].get_texts()]
    xc, yc, thetac = move_result.desired[-1, :3]
    assert -90 < math.degrees(thetac) < -45                   # the label writes a minus sign, not a hyphen
    assert labels == [
        "robot 1", "robot 2", "robot 3", "formation", "desired centroid path",
        f"goal: xc = {xc:.3g} m, yc = {yc:.3g} m, θc = −{-math.degrees(thetac):.3g}°", "obstacle",
        "obstacle detection region, R = 0.8 m", "obstacle avoidance region, r = 0.3 m",
        "obstacle detection region, R = 0.6 m (ν = 1, ξ = 1.5)", "obstacle avoidance region, r = 0.25 m",
        "obstacle track"]


def test_animation_has_the_legend_of_the_paths(result: SimResult, move_result: SimResult) -> None:
    for run in (result, move_result):
        frames = Frames(run)
        paths = [text.get_text() for text in viz.plot_paths(run).legends[0].get_texts()]
        assert [text.get_text() for text in frames.legend.get_texts()] == paths
        frames.show(len(run.t) - 1)
        ax = frames.figure.axes[0]
        robots = _patches(ax, "robot")
        assert [c.get_radius() for c in robots] == [RADIUS] * 3
        np.testing.assert_allclose([c.get_center() for c in robots], run.poses[-1, :, :2])


def _circling(n: int) -> SimResult:
    """n robots on a circle of 1.5 m around a static target (an n-robot cluster: pair, polygon(n))."""
    definition = cluster("pair") if n == 2 else cluster("polygon", n=n)
    t = np.arange(0.0, 10.0, 0.5)
    angle = 0.2 * t[:, None] + 2 * np.pi * np.arange(n) / n
    robots = np.stack([1.5 * np.cos(angle), 1.5 * np.sin(angle), angle + np.pi / 2], axis=-1)
    robots = robots.reshape(len(t), 3 * n)
    mission = Mission(name=f"{n} robots", cluster=definition.name, cluster_size=None if n == 2 else n,
                      duration=10.0,
                      initial_poses=tuple(tuple(map(float, pose)) for pose in robots[0].reshape(n, 3)),
                      mission=MissionSpec(type="escort", shape=(1.0,) * len(definition.shape_variables)),
                      target=WaypointPath(((0.0, 0.0),)))
    zeros = np.zeros((len(t), 3 * n))
    return SimResult(mission=mission, definition=definition, t=t, robots=robots, target=np.zeros((len(t), 2)),
                     cluster=zeros, desired=zeros, desired_velocity=zeros, measured_robots=robots,
                     measured_target=np.zeros((len(t), 2)), target_estimate=np.zeros((len(t), 4)),
                     commands=np.zeros((len(t), n, 3)), status=np.zeros(len(t), dtype=np.int8),
                     condition=np.ones(len(t)), metrics={}, obstacles=np.zeros((len(t), 0, 2)),
                     measured_obstacles=np.zeros((len(t), 0, 2)), stalled=np.zeros((len(t), n), dtype=bool),
                     reshaped=np.zeros(len(t), dtype=bool), safety_change=np.zeros(len(t)))


@pytest.mark.parametrize("n", [2, 4, 12])
def test_plot_paths_any_number_of_robots(n: int, tmp_path: Path) -> None:
    result = _circling(n)
    ax = viz.plot_paths(result, instants=[0.0, 5.0]).axes[0]
    trails = _lines(ax, "robot-trail")
    assert len(trails) == n
    assert len({to_rgba(line.get_color()) for line in trails}) == min(n, len(ROBOT_COLORS))
    formations = _patches(ax, "formation")
    assert len(formations) == 2
    assert len(formations[0].get_xy()) == n + 1            # closed: back to robot 1
    assert len(_patches(ax, "robot")) == 2 * n
    angles = any(result.definition.units[result.definition.index(v)] == "rad"
                 for v in result.definition.shape_variables)
    assert [ax.get_ylabel() for ax in viz.plot_errors(result).axes] == [   # shape angles: a 4th axis
        "position error (m)", "orientation error (°)", "shape error (m)",
        *(["shape angle error (°)"] * angles)]   # one column: a run without transient or settling
    assert angles == (n > 2)
    assert viz.animate(result, tmp_path / "ring.gif", max_frames=3).stat().st_size > 0


def test_draw_field_ellipses_follow_eq_27() -> None:
    ax = Figure().add_subplot()
    field = ObstacleField(detection=1.5, avoidance=0.5, nu=2.0, xi=0.5)
    detection, avoidance = viz.draw_field(ax, (1.0, -2.0), field, color="tab:purple")
    assert isinstance(detection, Ellipse)
    assert detection.center == (1.0, -2.0)
    assert (detection.width, detection.height) == pytest.approx((2 * 1.5 * 2.0, 2 * 1.5 * 0.5))
    assert (avoidance.width, avoidance.height) == pytest.approx((2 * 0.5 * 2.0, 2 * 0.5 * 0.5))
    assert to_rgba(detection.get_edgecolor()) == to_rgba("tab:purple")
    with pytest.raises(ValueError, match="center_xy"):
        viz.draw_field(ax, (1.0, math.nan), field)


def test_robot_colours_are_distinct_for_ten_robots() -> None:
    assert [robot_color(i) for i in range(3)] == ["tab:red", "tab:green", "tab:blue"]
    assert len({to_rgba(robot_color(i)) for i in range(len(ROBOT_COLORS))}) == len(ROBOT_COLORS)


def _line(ax: Axes, label: str) -> NDArray[np.float64]:
    (line,) = [line for line in ax.lines if line.get_label() == label]
    return np.asarray(line.get_ydata(), dtype=np.float64)


def _error_axes(fig: Figure) -> tuple[list[Axes], list[Axes]]:
    """The whole-run column and the steady-state column of an errors figure (rows top to bottom)."""
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    return axes[0::2], axes[1::2]


def test_plot_errors_groups_units_and_data(result: SimResult) -> None:
    fig = viz.plot_errors(result)
    whole, steady = _error_axes(fig)
    labels = ["position error (m)", "orientation error (°)", "shape error (m)", "shape angle error (°)"]
    assert [ax.get_ylabel() for ax in whole] == [*labels, "status"]
    assert [ax.get_ylabel() for ax in steady] == [*labels, "status"]   # every axis states its unit
    assert whole[-1].get_xlabel() == steady[-1].get_xlabel() == "t (s)"
    assert all(whole[0].get_shared_x_axes().joined(whole[0], ax) for ax in whole)
    raw = result.desired[:, 2] - result.cluster[:, 2]
    assert np.abs(raw).max() > math.pi     # θc crosses ±π: the error must be wrapped
    theta = _line(whole[1], "θc")
    np.testing.assert_allclose(theta, np.degrees(wrap(raw)), atol=1e-9)
    assert np.abs(theta).max() < 30.0
    np.testing.assert_allclose(_line(whole[0], "xc"), result.desired[:, 0] - result.cluster[:, 0])
    np.testing.assert_allclose(_line(whole[2], "q"), result.desired[:, 7] - result.cluster[:, 7])
    assert [line.get_label() for line in whole[3].lines if not line.get_label().startswith("_")] == ["β"]
    robot_colours = {to_rgba(c) for c in ROBOT_COLORS}
    assert not any(to_rgba(line.get_color()) in robot_colours for ax in fig.axes for line in ax.lines)


def test_plot_errors_shows_the_steady_state_on_its_own_scale(result: SimResult) -> None:
    whole, steady = _error_axes(viz.plot_errors(result))
    transient = result.mission.metrics.transient
    assert steady[0].get_title() == f"after the transient (t ≥ {transient:g} s)"
    xc = _line(steady[0], "xc")
    later = result.t >= transient
    np.testing.assert_allclose(xc, result.desired[later, 0] - result.cluster[later, 0])
    low, high = steady[0].get_ylim()                       # scaled to what is left after the transient
    assert high - low < 0.5 * np.ptp(whole[0].get_ylim())
    assert steady[-1].get_xlim()[0] == pytest.approx(transient, abs=DT)


def test_plot_errors_marks_transient_and_statuses_in_a_strip(result: SimResult) -> None:
    whole, steady = _error_axes(viz.plot_errors(result))
    strip = steady[-1]
    labels = [text.get_text() for text in strip.get_legend().get_texts()]
    assert labels == ["held", "stale"]
    assert not strip.get_yticks().size                      # a strip of colours, not a scale
    bands = [p for p in whole[-1].patches if p.get_gid() == "status"]
    assert len(bands) == 2                                  # one run of held ticks, one stale tick
    stale = bands[1].get_bbox()
    assert stale.x0 < result.t[STALE] < stale.x1
    assert not any(p.get_gid() == "status" for ax in whole[:-1] for p in ax.patches)   # nothing hidden
    assert "transient" in [t.get_text() for t in steady[0].get_legend().get_texts()]
    spans = [p for p in whole[0].patches if p.get_gid() == "transient"]
    assert len(spans) == 1


def test_animate_writes_a_gif_with_at_most_max_frames(result: SimResult, tmp_path: Path) -> None:
    out = viz.animate(result, tmp_path / "run.gif", fps=5, max_frames=12)
    assert out == tmp_path / "run.gif"
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert 2 <= gif.n_frames <= 12


def test_animate_without_target(move_result: SimResult, tmp_path: Path) -> None:
    out = viz.animate(move_result, tmp_path / "move.gif", max_frames=5)
    with Image.open(out) as gif:
        assert 2 <= gif.n_frames <= 5


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"path": "run.mp4"}, "must end in .gif"),
    ({"fps": 0}, "fps"),
    ({"max_frames": 0}, "max_frames"),
])
def test_animate_rejects_bad_arguments(result: SimResult, tmp_path: Path, kwargs: dict[str, object],
                                       message: str) -> None:
    path = tmp_path / str(kwargs.pop("path", "run.gif"))
    with pytest.raises(ValueError, match=message):
        viz.animate(result, path, **kwargs)  # type: ignore[arg-type]


def test_default_instants_draw_a_resting_formation_once() -> None:
    """The escort's target stops at t = 200 s: of the evenly spaced instants, t = 208 s and t = 260 s
    show the same formation at rest, and only the last of them is drawn."""
    import clusterspace as cs
    from clusterspace.viz.paths import instant_indices

    res = cs.simulate(cs.load_mission("escort"))
    picked = instant_indices(res)
    times = res.t[picked].tolist()
    assert times[0] == 0.0
    assert times[-1] == res.t[-1]
    assert not any(200.0 < t < res.t[-1] for t in times)
    centroids = res.robots.reshape(len(res.t), -1, 3)[picked, :, :2].mean(axis=1)
    assert np.min(np.hypot(*np.diff(centroids, axis=0).T)) > 2 / math.sqrt(3)   # clear of each other


# -- every figure kind, as a reviewer would check it --------------------------------------------------

def _escaping(fig: Figure) -> list[str]:
    """What is drawn outside the figure: each axes with everything it draws (title, labels, the tick labels
    shown, its legend, texts that are not clipped), the figure's legends and texts."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    box = fig.bbox
    out = []
    parts = [(f"axes {ax.get_title()!r}", ax.get_tightbbox(renderer)) for ax in fig.axes if ax.get_visible()]
    parts += [("legend", legend.get_window_extent(renderer)) for legend in fig.legends]
    parts += [(f"text {text.get_text()!r}", text.get_window_extent(renderer)) for text in fig.texts
              if text.get_text()]
    for name, extent in parts:
        if extent is None:
            continue
        if (extent.x0 < box.x0 - 1 or extent.y0 < box.y0 - 1 or extent.x1 > box.x1 + 1
                or extent.y1 > box.y1 + 1):
            out.append(f"{name} at {extent.bounds} outside the figure {box.bounds}")
    return out


def _robots_at_scale(fig: Figure, radius: float) -> None:
    """Every robot circle is ``radius`` metres in the data, as drawn on the figure."""
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    per_metre = ax.transData.transform((1.0, 0.0))[0] - ax.transData.transform((0.0, 0.0))[0]
    robots = _patches(ax, "robot")
    assert robots
    for circle in robots:
        assert circle.get_radius() == radius
        assert circle.get_window_extent(renderer).width == pytest.approx(2 * radius * per_metre, rel=0.02)


@pytest.fixture(scope="module")
def missions() -> dict[str, SimResult]:
    import clusterspace as cs

    return {name: cs.simulate(cs.load_mission(name)) for name in BUILTIN}


BUILTIN = ("escort", "obstacle_split", "patrol_hexagon")


@pytest.mark.parametrize("name", BUILTIN)
def test_figures_of_builtin_missions_are_to_scale_and_inside(missions: dict[str, SimResult],
                                                             name: str) -> None:
    run = missions[name]
    paths = viz.plot_paths(run)
    assert not _escaping(paths)
    _robots_at_scale(paths, run.mission.robots.radius)
    legend = [text.get_text() for text in paths.legends[0].get_texts()]
    assert legend[:run.n_robots] == [f"robot {i}" for i in range(1, run.n_robots + 1)]
    moving = run.mission.mission.type == "move"
    field = run.mission.obstacles[0].field if moving else run.mission.avoidance.target
    assert any(f"R = {field.detection:g} m" in label for label in legend)   # each region with its radius
    assert any(f"r = {field.avoidance:g} m" in label for label in legend)
    assert not _escaping(viz.plot_errors(run))
    frames = Frames(run)
    frames.show(len(run.t) // 2)
    assert not _escaping(frames.figure)
    _robots_at_scale(frames.figure, run.mission.robots.radius)


def test_field_and_sweep_figures_are_inside(tmp_path: Path) -> None:
    import clusterspace as cs

    assert not _escaping(viz.plot_field(ObstacleField(detection=1.5, avoidance=0.5, nu=1.0, xi=1.2)))
    batch = cs.simulate_batch(cs.load_mission("escort"), 2, duration=45.0,
                              vary={"tracker.latency": [0.0, 0.4], "tracker.position_noise": [0.02, 0.1]})
    sweep = viz.plot_sweep(batch, "tracking_rmse", "tracker.latency", "tracker.position_noise")
    assert not _escaping(sweep)
    # Names and units from the schema: the field's spec, the metric's entry of METRIC_INFO.
    assert (sweep.axes[0].get_xlabel(), sweep.axes[0].get_ylabel()) == ("tracker latency (s)",
                                                                         "tracking RMSE (m)")
    assert sweep.legends[0].get_title().get_text() == "tracker position noise (m)"
    default = viz.plot_sweep_metrics(batch)
    assert not _escaping(default)
    shown = [ax for ax in default.axes if ax.get_visible()]
    assert batch.table()["stalled_time"].max() == 0.0                 # so its panel is left out by default
    assert [ax.get_ylabel() for ax in shown] == ["tracking RMSE (m)", "min. target distance (m)",
                                                 "min. robot separation (m)"]
    assert {ax.get_xlabel() for ax in shown} == {"tracker latency (s)"}
    assert [t.get_text() for t in default.legends[0].get_texts()] == ["0.02", "0.1"]
    assert default.legends[0].get_title().get_text() == "tracker position noise (m)"
    chosen = viz.plot_sweep_metrics(batch, ["min_body_gap", "stalled_time", "entered_avoidance_region"])
    assert not _escaping(chosen)   # every chosen metric gets its panel, one that does not vary too
    assert [ax.get_ylabel() for ax in chosen.axes if ax.get_visible()] == [
        "min. body gap (m)", "time stalled (s)", "avoidance region entered"]
    with pytest.raises(ValueError, match=r"unknown metric 'tracking_rms' \(did you mean 'tracking_rmse'\?\); "
                                         r"expected one of duration, ticks, tracking_rmse_x"):
        viz.plot_sweep_metrics(batch, ["tracking_rms"])
    with pytest.raises(ValueError, match="varies no parameter"):
        viz.plot_sweep_metrics(cs.simulate_batch(cs.load_mission("escort"), 2, duration=5.0),
                               ["tracking_rmse"])


def test_sweep_figures_of_a_flag_and_a_choice_are_categorical() -> None:
    """A flag or a choice along x is an axis of categories by name (true/false, the choices), with the
    points side by side and 5-95 % bars; along the legend, series named by value."""
    import clusterspace as cs

    batch = cs.simulate_batch(cs.load_mission("escort"), 2, duration=20.0,
                              vary={"safety.enabled": [True, False],
                                    "robots.model": ["differential_drive", "holonomic"]})
    fig = viz.plot_sweep_metrics(batch, ["min_robot_separation", "tracking_rmse"])
    assert not _escaping(fig)
    for ax in fig.axes:
        assert ax.get_xlabel() == "safety enabled"
        assert [t.get_text() for t in ax.get_xticklabels()] == ["true", "false"]
    assert fig.legends[0].get_title().get_text() == "robots model"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["differential_drive", "holonomic"]
    assert "5-95 % bars" in fig.get_suptitle()
    one = viz.plot_sweep(batch, "tracking_rmse", "robots.model", "safety.enabled")
    assert not _escaping(one)
    assert [t.get_text() for t in one.axes[0].get_xticklabels()] == ["differential_drive", "holonomic"]
    assert one.legends[0].get_title().get_text() == "safety enabled"
    assert [t.get_text() for t in one.legends[0].get_texts()] == ["true", "false"]


# -- time labels never overlap ------------------------------------------------------------------------

def _label_boxes(fig: Figure) -> list[tuple[str, tuple[float, float, float, float]]]:
    """The time labels of a saved figure and their boxes (px), as rendered at the figure's resolution."""
    import io

    from matplotlib.text import Text

    fig.savefig(io.BytesIO(), format="png", dpi=viz.DPI)
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    return [(text.get_text(), tuple(Text.get_window_extent(text, renderer).extents))
            for text in fig.axes[0].texts if text.get_gid() in ("time-label", "obstacle-time-label")]


@pytest.mark.parametrize("name", ["obstacle", "obstacle_split", "escort_moving 2", "move_moving 0"])
def test_time_labels_never_overlap(name: str) -> None:
    """Every formation's and moving obstacle's time label is drawn, inside the axes, and no two overlap,
    as the saved figure renders them: on the built-in obstacle missions and two scenarios of the safety
    study with moving obstacles (of `scenarios(40, 1)`; with each label at its preferred side, above a
    formation and below an obstacle, two labels of each would overlap)."""
    import clusterspace as cs
    from clusterspace.studies.safety import scenarios

    if " " in name:
        group, index = name.split()
        episode = next(e for e in scenarios(40, 1) if e.group == group and e.index == int(index))
        mission, seed = episode.mission, episode.seed
    else:
        mission = cs.load_mission(name)
        seed = mission.seed
    run = cs.simulate(mission, seed=seed)
    fig = viz.plot_paths(run)
    boxes = _label_boxes(fig)
    moving = [i for i, o in enumerate(mission.obstacles) if o.moving]
    stations = sum(len(viz.scene.obstacle_stations(run, i)) for i in moving)
    assert len(boxes) == len(viz.paths.instant_indices(run)) + stations   # none left out
    assert (stations > 0) == (" " in name)
    frame = fig.axes[0].get_window_extent()
    for text, (x0, y0, x1, y1) in boxes:
        assert frame.x0 <= x0, text
        assert x1 <= frame.x1, text
        assert frame.y0 <= y0, text
        assert y1 <= frame.y1, text
    for k, (a, (ax0, ay0, ax1, ay1)) in enumerate(boxes):
        for b, (bx0, by0, bx1, by1) in boxes[k + 1:]:
            assert ax1 <= bx0 or bx1 <= ax0 or ay1 <= by0 or by1 <= ay0, f"{a!r} overlaps {b!r}"


def test_place_labels_leaves_out_what_has_no_room() -> None:
    """Twenty labels of one small box: those drawn do not overlap, the rest are left out."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Text

    from clusterspace.viz.labels import Label, place_labels

    fig = Figure(figsize=(2.0, 1.5), dpi=viz.DPI)
    ax = fig.add_subplot()
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    drawn = place_labels(ax, [Label(f"t = {k} s", (4.9, 4.9, 5.1, 5.1), "black", "time-label")
                              for k in range(20)])
    assert 4 <= len(drawn) < 20
    FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    boxes = [Text.get_window_extent(text, renderer) for text in drawn]
    assert not any(a.overlaps(b) for k, a in enumerate(boxes) for b in boxes[k + 1:])
    far = [text for text in drawn if text.arrow_patch is not None]
    assert far   # a label pushed away from its box is tied to it by a leader line
