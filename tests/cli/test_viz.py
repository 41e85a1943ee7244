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
from matplotlib.patches import Ellipse, Patch
from numpy.typing import NDArray
from PIL import Image

from clusterspace import cluster, viz
from clusterspace.angles import wrap
from clusterspace.avoidance import ObstacleField
from clusterspace.metrics import MetricsParams
from clusterspace.missions import Mission, MissionSpec, WaypointPath
from clusterspace.result import SimResult
from clusterspace.status import STATUS_NAMES
from clusterspace.viz.style import ROBOT_COLORS, robot_color

SHAPE = (2.0, 2.0, math.pi / 3)   # p, q (m), β (rad)
RATE = 0.1                        # rad/s: the patrol's θc rate
DT = 0.1                          # s
DURATION = 50.0                   # s
HELD = slice(100, 110)            # ticks marked "held"
STALE = 300                       # a tick marked "stale"
LAG = 0.05                        # rad: θc lags behind, so it wraps a few ticks before the desired θc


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
    mission = Mission(name="synthetic patrol" if with_target else "synthetic move", cluster="triangle",
                      initial_poses=initial,
                      mission=spec, duration=DURATION, target=target,
                      metrics=MetricsParams(transient=5.0))
    target_xy = centre if with_target else np.full((len(t), 2), np.nan)
    return SimResult(
        mission=mission, definition=definition, t=t, robots=robots, target=target_xy,
        cluster=definition.forward(robots), desired=desired, desired_velocity=np.zeros_like(desired),
        measured_robots=robots.copy(), measured_target=target_xy.copy(),
        target_estimate=np.concatenate([target_xy, np.zeros_like(target_xy)], axis=1),
        commands=np.zeros((len(t), 3, 3)), status=status, condition=np.ones(len(t)), metrics={},
        obstacles=np.zeros((len(t), 0, 2)), measured_obstacles=np.zeros((len(t), 0, 2)),
        stalled=np.zeros((len(t), 3), dtype=bool),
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
        assert min(image.shape[:2]) > 300   # 150 dpi figures, several inches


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
    assert len(_patches(ax, "robot")) == 6 * 3
    assert len(_texts(ax, "time-label")) == 6
    assert _texts(ax, "time-label")[0] == "t = 0 s"
    stars = _lines(ax, "target-marker")
    assert len(stars) == 1
    assert stars[0].get_marker() == "*"
    assert len(stars[0].get_xdata()) == 6
    assert len(_patches(ax, "detection")) == len(_patches(ax, "avoidance")) == 6
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "x (m)"
    assert ax.get_ylabel() == "y (m)"
    assert "synthetic patrol" in ax.get_title()
    labels = [text.get_text() for text in fig.legends[0].get_texts()]
    assert {"robot 1", "robot 2", "robot 3", "target", "formation"} <= set(labels)


def test_plot_paths_at_given_instants(result: SimResult) -> None:
    ax = viz.plot_paths(result, instants=[0.0, 20.0, 40.0]).axes[0]
    assert len(_patches(ax, "formation")) == 3
    assert _texts(ax, "time-label") == ["t = 0 s", "t = 20 s", "t = 40 s"]
    star = _lines(ax, "target-marker")[0]
    np.testing.assert_allclose(star.get_xdata(), [0.0, 4.0, 8.0], atol=1e-9)


def test_plot_paths_rejects_instants_outside_the_run(result: SimResult) -> None:
    with pytest.raises(ValueError, match="outside the run"):
        viz.plot_paths(result, instants=[80.0])


def test_plot_paths_into_given_axes(result: SimResult) -> None:
    fig = Figure()
    ax = fig.add_subplot()
    assert viz.plot_paths(result, ax=ax) is fig
    assert ax.get_legend() is not None
    assert isinstance(result.plot_paths(), Figure)   # SimResult delegates here


def test_plot_paths_without_target(move_result: SimResult) -> None:
    ax = viz.plot_paths(move_result).axes[0]
    assert len(_lines(ax, "robot-trail")) == 3
    assert len(_patches(ax, "formation")) == 6
    assert not _lines(ax, "target-trail")
    assert not any(line.get_marker() == "*" for line in ax.lines)
    assert not _patches(ax, "detection")
    assert not _patches(ax, "avoidance")


def _circling(n: int) -> SimResult:
    """n robots on a circle of 1.5 m around a static target (an n-robot cluster: pair, polygon(n))."""
    definition = cluster("pair") if n == 2 else cluster("polygon", n=n)
    t = np.arange(0.0, 10.0, 0.5)
    angle = 0.2 * t[:, None] + 2 * np.pi * np.arange(n) / n
    robots = np.stack([1.5 * np.cos(angle), 1.5 * np.sin(angle), angle + np.pi / 2], axis=-1)
    robots = robots.reshape(len(t), 3 * n)
    mission = Mission(name=f"{n} robots", cluster=definition.name, cluster_size=None if n == 2 else n,
                      duration=10.0, initial_poses=((0.0, 0.0, 0.0),) * n,
                      mission=MissionSpec(type="escort", shape=(1.0,) * len(definition.shape_variables)),
                      target=WaypointPath(((0.0, 0.0),)))
    zeros = np.zeros((len(t), 3 * n))
    return SimResult(mission=mission, definition=definition, t=t, robots=robots, target=np.zeros((len(t), 2)),
                     cluster=zeros, desired=zeros, desired_velocity=zeros, measured_robots=robots,
                     measured_target=np.zeros((len(t), 2)), target_estimate=np.zeros((len(t), 4)),
                     commands=np.zeros((len(t), n, 3)), status=np.zeros(len(t), dtype=np.int8),
                     condition=np.ones(len(t)), metrics={}, obstacles=np.zeros((len(t), 0, 2)),
                     measured_obstacles=np.zeros((len(t), 0, 2)), stalled=np.zeros((len(t), n), dtype=bool))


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
        *(["shape angle error (°)"] * angles)]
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


def test_plot_errors_groups_units_and_data(result: SimResult) -> None:
    fig = viz.plot_errors(result)
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == [
        "position error (m)", "orientation error (°)", "shape error (m)", "shape angle error (°)"]
    assert axes[-1].get_xlabel() == "t (s)"
    assert all(axes[0].get_shared_x_axes().joined(axes[0], ax) for ax in axes)
    raw = result.desired[:, 2] - result.cluster[:, 2]
    assert np.abs(raw).max() > math.pi     # θc crosses ±π: the error must be wrapped
    theta = _line(axes[1], "θc")
    np.testing.assert_allclose(theta, np.degrees(wrap(raw)), atol=1e-9)
    assert np.abs(theta).max() < 30.0
    np.testing.assert_allclose(_line(axes[0], "xc"), result.desired[:, 0] - result.cluster[:, 0])
    np.testing.assert_allclose(_line(axes[2], "q"), result.desired[:, 7] - result.cluster[:, 7])
    assert [line.get_label() for line in axes[3].lines if not line.get_label().startswith("_")] == ["β"]


def test_plot_errors_marks_transient_and_statuses(result: SimResult) -> None:
    bottom = viz.plot_errors(result).axes[-1]
    labels = [text.get_text() for text in bottom.get_legend().get_texts()]
    assert "status: held" in labels
    assert "status: stale" in labels
    assert "status: ok" not in labels
    assert "transient" in labels
    bands = {c.get_label(): c for c in bottom.collections if c.get_gid() == "status"}
    assert len(bands["status: held"].get_paths()) == 1      # one run of held ticks
    x = bands["status: stale"].get_paths()[0].vertices[:, 0]
    assert x.min() < result.t[STALE] < x.max()
    spans = [p for p in bottom.patches if p.get_gid() == "transient"]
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
    assert np.min(np.hypot(*np.diff(centroids, axis=0).T)) > 0.25
